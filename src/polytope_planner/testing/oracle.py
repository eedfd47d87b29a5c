"""Independent oracles for the polytope sequence: tests and benchmarks compare against them.

- :class:`VisibilityOracle`: exact Euclidean shortest path inside a polygon with holes (the
  union of the polytopes of one region, ``shapely.union_all``) by a reduced visibility graph:
  nodes are the reflex vertices of the free polygon plus the two end points, edges join mutually
  visible pairs whose line is tangent to the boundary at both ends, and scipy's Dijkstra gives
  the distance. Written with shapely + scipy only, sharing no code with
  :mod:`polytope_planner.sequence`.
- :func:`brute_force_best`: every simple route of the adjacency graph between two polytopes,
  each corridor's shortest polyline (funnel), the best one.
- :func:`make_map`: a :class:`PolytopeMap` from plain convex polygons, portals found by
  testing every pair of edges for a shared collinear segment; :func:`grid_map`,
  :func:`guillotine_map` and :func:`triangle_map` build small synthetic maps with it.
- :func:`sample_points`: points uniform by area in one region's polytopes, from a given
  random generator.
"""

import math

import numpy as np
import shapely
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import dijkstra
from shapely.geometry import LineString, Point, Polygon
from shapely.geometry.polygon import orient

from ..maps.polytope_map import Polytope, PolytopeMap, Portal

__all__ = [
    "VisibilityOracle",
    "brute_force_best",
    "make_map",
    "grid_map",
    "guillotine_map",
    "triangle_map",
    "sample_points",
]


def make_map(polys, regions=None, tol=1e-9, primary_region=0) -> PolytopeMap:
    """A polytope map of convex polygons (any orientation); portals = shared edge segments."""
    P = []
    for k, v in enumerate(polys):
        v = np.asarray(v, float)
        x, y = v[:, 0], v[:, 1]
        if 0.5 * (np.dot(x, np.roll(y, -1)) - np.dot(np.roll(x, -1), y)) < 0:
            v = v[::-1]
        P.append(Polytope.from_vertices(v, 0 if regions is None else regions[k]))
    portals = []
    for i in range(len(P)):
        for j in range(i + 1, len(P)):
            vi, vj = P[i].vertices, P[j].vertices
            if (
                vi[:, 0].min() > vj[:, 0].max() + tol
                or vj[:, 0].min() > vi[:, 0].max() + tol
                or vi[:, 1].min() > vj[:, 1].max() + tol
                or vj[:, 1].min() > vi[:, 1].max() + tol
            ):
                continue
            for ei in range(len(vi)):
                a, b = vi[ei], vi[(ei + 1) % len(vi)]
                d = b - a
                length = float(np.linalg.norm(d))
                u = d / length
                nrm = np.array([-u[1], u[0]])
                for ej in range(len(vj)):
                    c, e = vj[ej], vj[(ej + 1) % len(vj)]
                    if abs(np.dot(c - a, nrm)) > tol or abs(np.dot(e - a, nrm)) > tol:
                        continue
                    tc, te = np.dot(c - a, u), np.dot(e - a, u)
                    lo, hi = max(0.0, min(tc, te)), min(length, max(tc, te))
                    if hi - lo > tol:
                        portals.append(Portal(i, j, a + lo * u, a + hi * u, ei, ej))
    return PolytopeMap(P, portals, primary_region=primary_region)


def grid_map(nx, ny, blocked=(), size=1.0) -> PolytopeMap:
    """Unit squares on an nx x ny grid, minus the ``blocked`` (i, j) cells."""
    polys = []
    for i in range(nx):
        for j in range(ny):
            if (i, j) in blocked:
                continue
            x, y = i * size, j * size
            polys.append([[x, y], [x + size, y], [x + size, y + size], [x, y + size]])
    return make_map(polys)


def guillotine_map(rng, n_split=12, width=10.0, height=8.0, drop=0.25, decimals=None):
    """Random guillotine partition of a rectangle (many T-junctions), ``drop`` of it removed."""
    rects = [(0.0, 0.0, width, height)]
    for _ in range(n_split):
        k = int(rng.integers(len(rects)))
        x0, y0, x1, y1 = rects.pop(k)
        if (x1 - x0) > (y1 - y0):
            c = x0 + (x1 - x0) * rng.uniform(0.25, 0.75)
            rects += [(x0, y0, c, y1), (c, y0, x1, y1)]
        else:
            c = y0 + (y1 - y0) * rng.uniform(0.25, 0.75)
            rects += [(x0, y0, x1, c), (x0, c, x1, y1)]
    keep = [r for r in rects if rng.random() > drop]
    if decimals is not None:  # exact coincidences: collinear vertices, shared corners
        keep = [tuple(round(v, decimals) for v in r) for r in keep]
        keep = [r for r in keep if r[2] > r[0] and r[3] > r[1]]
    return make_map([[[a, b], [c, b], [c, d], [a, d]] for a, b, c, d in keep])


def triangle_map(rng, n_points=20, size=10.0, drop=0.25):
    """Delaunay triangles of random points, ``drop`` of them removed (pinch points likely)."""
    from scipy.spatial import Delaunay

    pts = rng.uniform(0, size, size=(n_points, 2))
    pts = np.vstack([pts, [[0, 0], [size, 0], [size, size], [0, size]]])
    tri = Delaunay(pts)
    keep = [pts[s] for s in tri.simplices if rng.random() > drop]
    return make_map(keep)


def sample_points(pmap, k, rng, region=None):
    """``k`` points uniform (by area) in the polytopes of ``region`` (default: primary)."""
    region = pmap.primary_region if region is None else region
    polys = [p for p in pmap.polytopes if p.region == region] or list(pmap.polytopes)
    tris, areas = [], []
    for p in polys:
        v = p.vertices
        for i in range(1, len(v) - 1):
            a, b, c = v[0], v[i], v[i + 1]
            ar = 0.5 * abs((b[0] - a[0]) * (c[1] - a[1]) - (b[1] - a[1]) * (c[0] - a[0]))
            if ar > 0:
                tris.append((a, b, c))
                areas.append(ar)
    areas = np.array(areas)
    pick = rng.choice(len(tris), size=k, p=areas / areas.sum())
    out = []
    for t in pick:
        a, b, c = tris[t]
        r1, r2 = rng.random(), rng.random()
        if r1 + r2 > 1:
            r1, r2 = 1 - r1, 1 - r2
        out.append(a + r1 * (b - a) + r2 * (c - a))
    return np.array(out)


class VisibilityOracle:
    """Exact shortest path inside the union of convex polygons (one connected region).

    ``snap`` rounds the union to a grid (m) to merge float noise; ``eps`` is the radius of the
    opening that separates polytopes touching at one point; a segment within ``tol`` of the
    opened polygon counts as free.
    """

    def __init__(self, polygons, eps=1e-5, tol=1e-7, snap=None):
        geoms = [Polygon(np.asarray(v, float)) for v in polygons]
        union = shapely.union_all(geoms)
        if snap:
            union = shapely.set_precision(union, snap)
        if union.geom_type == "Polygon":
            parts = [union]
        else:
            parts = [g for g in union.geoms if g.geom_type == "Polygon"]
        self.parts = [orient(p, 1.0) for p in parts]
        self.union = shapely.MultiPolygon(self.parts) if len(self.parts) > 1 else self.parts[0]
        # a morphological opening by ``eps`` cuts the pinch points where polytopes touch at a
        # single vertex (no portal there, so no corridor can use them) and keeps every reflex
        # corner (to ~1e-4 eps with 64 segments per quarter circle); the visibility test
        # allows ``tol``. The graph's nodes are the reflex vertices of the union itself.
        self.opened = self.union.buffer(-eps, quad_segs=64).buffer(eps, quad_segs=64)
        self.free = self.opened.buffer(tol, join_style="mitre")
        shapely.prepare(self.free)
        self.union_tol = self.union.buffer(tol, join_style="mitre")
        self.eps = eps
        pts, prev, nxt = [], [], []
        for part in self.parts:
            for ring in [part.exterior, *part.interiors]:
                c = np.asarray(ring.coords)[:-1]
                m = len(c)
                if m < 3:
                    continue
                pv = np.roll(c, 1, axis=0)
                nx = np.roll(c, -1, axis=0)
                # free space on the left of every ring (exterior ccw, holes cw): reflex = right turn
                cr = (c[:, 0] - pv[:, 0]) * (nx[:, 1] - c[:, 1]) - (c[:, 1] - pv[:, 1]) * (
                    nx[:, 0] - c[:, 0]
                )
                keep = cr < -1e-12
                pts.append(c[keep])
                prev.append(pv[keep])
                nxt.append(nx[keep])
        self.V = np.concatenate(pts) if pts else np.zeros((0, 2))
        self.Vp = np.concatenate(prev) if prev else np.zeros((0, 2))
        self.Vn = np.concatenate(nxt) if nxt else np.zeros((0, 2))
        n = len(self.V)
        iu, ju = np.triu_indices(n, 1)
        ok = self._tangent(iu, self.V[ju]) & self._tangent(ju, self.V[iu])
        iu, ju = iu[ok], ju[ok]
        vis = self._visible(self.V[iu], self.V[ju])
        iu, ju = iu[vis], ju[vis]
        w = np.hypot(*(self.V[iu] - self.V[ju]).T)
        self.edges = (iu, ju, w)

    def _tangent(self, i, other):
        """True where the line from vertex i to ``other`` leaves both neighbours on one side."""
        v, p, q = self.V[i], self.Vp[i], self.Vn[i]
        d = other - v
        a = d[:, 0] * (p[:, 1] - v[:, 1]) - d[:, 1] * (p[:, 0] - v[:, 0])
        b = d[:, 0] * (q[:, 1] - v[:, 1]) - d[:, 1] * (q[:, 0] - v[:, 0])
        scale = np.hypot(*d.T) * 1e-9
        return a * b >= -scale * (np.abs(a) + np.abs(b) + scale)

    def _visible(self, a, b, free=None):
        free = self.free if free is None else free
        if len(a) == 0:
            return np.zeros(0, dtype=bool)
        out = np.empty(len(a), dtype=bool)
        chunk = 200000
        for s in range(0, len(a), chunk):
            segs = np.stack([a[s : s + chunk], b[s : s + chunk]], axis=1)
            lines = shapely.linestrings(segs)
            out[s : s + chunk] = shapely.covers(free, lines)
        return out

    def contains(self, p):
        return bool(self.free.covers(Point(float(p[0]), float(p[1]))))

    def shortest(self, s, t):
        """(length, (k, 2) path) from s to t; (inf, None) when not connected."""
        s = np.asarray(s, float)
        t = np.asarray(t, float)
        n = len(self.V)
        # near the end points the opening may have shaved a convex corner where s or t lies
        near = shapely.union(Point(s).buffer(20 * self.eps), Point(t).buffer(20 * self.eps))
        free = shapely.union(self.free, shapely.intersection(self.union_tol, near))
        shapely.prepare(free)
        if free.covers(LineString([s, t])):
            return float(np.hypot(*(t - s))), np.array([s, t])
        iu, ju, w = self.edges
        rows, cols, ws = [iu, ju], [ju, iu], [w, w]
        allv = np.arange(n)
        for node, p in ((n, s), (n + 1, t)):
            pp = np.repeat(p[None], n, axis=0)
            ok = self._tangent(allv, pp) if n else np.zeros(0, dtype=bool)
            cand = allv[ok]
            vis = self._visible(np.repeat(p[None], len(cand), axis=0), self.V[cand], free)
            cand = cand[vis]
            d = np.hypot(*(self.V[cand] - p).T)
            rows += [np.full(len(cand), node), cand]
            cols += [cand, np.full(len(cand), node)]
            ws += [d, d]
        r = np.concatenate(rows)
        c = np.concatenate(cols)
        ww = np.concatenate(ws)
        g = coo_matrix((ww + 1e-300, (r, c)), shape=(n + 2, n + 2)).tocsr()
        dist, pred = dijkstra(g, directed=True, indices=n, return_predecessors=True)
        if not math.isfinite(dist[n + 1]):
            return math.inf, None
        path = [n + 1]
        while path[-1] != n:
            path.append(pred[path[-1]])
        path.reverse()
        allp = np.vstack([self.V, s[None], t[None]])
        return float(dist[n + 1]), allp[path]


def brute_force_best(pmap, start, goal, s_poly, g_poly, limit=200000):
    """Shortest corridor polyline over every simple route s_poly -> g_poly (DFS, funnel each).

    Returns (best length, best route, number of routes).
    """
    from ..sequence import corridor_shortest_path

    best = (math.inf, None)
    count = 0
    stack = [(s_poly, [s_poly])]
    while stack:
        k, route = stack.pop()
        if k == g_poly:
            count += 1
            _, length = corridor_shortest_path(pmap, route, start, goal)
            if length < best[0]:
                best = (length, route)
            if count >= limit:
                break
            continue
        for nb, _ in pmap.neighbours(k):
            if nb not in route:
                stack.append((nb, route + [nb]))
    return best[0], best[1], count
