"""Self-intersecting rings made valid with the even-odd rule of the ring.

A contour simplified by Ramer-Douglas-Peucker can cross itself where the obstacle is thin,
and a one-cell wall is traced forth and back (zero width). :func:`make_valid_evenodd` turns
such a ring into what it encloses by the even-odd rule: the faces of the noded ring that it
winds around an odd number of times, plus its zero-width parts as line strings (the map
builder dilates those on both sides, like obstacles).

>>> import shapely
>>> bow_tie = shapely.Polygon([(0, 0), (2, 2), (2, 0), (0, 2)])  # crosses itself at (1, 1)
>>> [(g.geom_type, g.area) for g in make_valid_evenodd([bow_tie])[0].geoms]
[('Polygon', 1.0), ('Polygon', 1.0)]
>>> spike = shapely.Polygon([(0, 0), (4, 0), (4, 2), (6, 2), (4, 2), (4, 4), (0, 4)])
>>> [(g.geom_type, g.area, g.length) for g in make_valid_evenodd([spike])[0].geoms]
[('LineString', 0.0, 2.0), ('Polygon', 16.0, 16.0)]
"""

import numpy as np
import shapely

from .parts import parts as get_parts
from .parts import rings as get_rings

__all__ = ["coverage_union", "make_valid_evenodd"]


def coverage_union(faces):
    """Union of polygons that meet only along shared edges (a polygonised arrangement).

    GEOS's coverage union is exact (no new vertex) and fast, but before GEOS 3.12 it rejects
    some valid coverages; the general union gives the same polygons there.
    """
    try:
        return shapely.coverage_union_all(faces)
    except shapely.errors.GEOSException:
        return shapely.union_all(faces)


def _ring_parity(ring_xy: np.ndarray, px: np.ndarray, py: np.ndarray) -> np.ndarray:
    """Even-odd rule: True where the point (px, py) is inside the closed ring ``ring_xy``
    ((k, 2), first vertex repeated last), by counting the crossings of the ray to +x."""
    a, b = ring_xy[:-1], ring_xy[1:]
    ylo = np.minimum(a[:, 1], b[:, 1])
    yhi = np.maximum(a[:, 1], b[:, 1])
    count = np.zeros(len(px), dtype=np.int64)
    step = max(1, 4_000_000 // max(len(a), 1))  # bound the (points x segments) mask
    for s in range(0, len(px), step):
        Y = py[s : s + step, None]
        pi, si = np.nonzero((ylo <= Y) & (Y < yhi))  # segments spanning the ray's height
        pi += s
        a_, b_ = a[si], b[si]
        xi = a_[:, 0] + (py[pi] - a_[:, 1]) * (b_[:, 0] - a_[:, 0]) / (b_[:, 1] - a_[:, 1])
        count += np.bincount(pi[px[pi] < xi], minlength=len(px))
    return count % 2 == 1


def _face_parity(rings, faces, fring) -> np.ndarray:
    """Per face: True when its own ring winds around it an odd number of times (tested at an
    interior point of the face)."""
    ip = shapely.get_coordinates(shapely.point_on_surface(faces))
    rxy, rid = shapely.get_coordinates(rings, return_index=True)
    rcut = np.searchsorted(rid, np.arange(len(rings) + 1))
    fcut = np.searchsorted(fring, np.arange(len(rings) + 1))
    odd = np.zeros(len(faces), dtype=bool)
    for k in np.unique(fring).tolist():
        f0, f1 = fcut[k], fcut[k + 1]
        odd[f0:f1] = _ring_parity(rxy[rcut[k] : rcut[k + 1]], ip[f0:f1, 0], ip[f0:f1, 1])
    return odd


def _zero_width_edges(faces, fring, odd):
    """Face edges with faces of equal parity on both sides (the outside counting as even),
    as two-point line strings, with the index of their ring.

    The faces of a ring share the noded coordinates bit for bit, so the edges are matched as
    exact undirected segment keys.
    """
    frings, fid = get_rings(faces)
    xy, sid = shapely.get_coordinates(frings, return_index=True)
    same = sid[1:] == sid[:-1]
    p0, p1, f = xy[:-1][same], xy[1:][same], fid[sid[:-1][same]]
    swap = (p0[:, 0] > p1[:, 0]) | ((p0[:, 0] == p1[:, 0]) & (p0[:, 1] > p1[:, 1]))
    q0 = np.where(swap[:, None], p1, p0)
    q1 = np.where(swap[:, None], p0, p1)
    order = np.lexsort((q1[:, 1], q1[:, 0], q0[:, 1], q0[:, 0], fring[f]))
    k4 = np.column_stack([fring[f], q0, q1])[order]
    ne = k4[1:] != k4[:-1]
    start = np.r_[True, ne[:, 0] | ne[:, 1] | ne[:, 2] | ne[:, 3] | ne[:, 4]]
    grp = np.cumsum(start) - 1
    first = order[start]
    cnt = np.bincount(grp)
    n_odd = np.bincount(grp, weights=odd[f[order]])
    line = np.where(cnt >= 2, n_odd != 1, n_odd == 0)
    sel = first[line]
    return shapely.linestrings(np.stack([q0[sel], q1[sel]], axis=1)), fring[f[sel]]


def make_valid_evenodd(polys) -> np.ndarray:
    """Single-ring polygons made valid with the even-odd rule of the ring.

    Each exterior ring is noded and polygonised; a face of the arrangement is kept when the
    ring winds around it an odd number of times (ray crossings at an interior point of the
    face), and the kept faces of a ring are united (an exact coverage union: no new vertex).
    Zero-width parts (face edges with faces of equal parity on both sides, the outside
    counting as even; cut edges and dangles) come out as line strings.

    Like GEOS's make_valid (its "linework" method, the only one before GEOS 3.10) on generic
    rings, but faster on long rings and exact where a ring runs back along itself: GEOS
    dissolves such doubled edges before applying the even-odd rule, which can keep a region
    the ring does not wind around (a notch closed by a doubled edge).

    Parameters
    ----------
    polys : array_like of shapely Polygon
        Only the exterior ring of each is used.

    Returns
    -------
    numpy.ndarray of GeometryCollection
        One per input ring: its kept polygons and zero-width line strings (empty when
        nothing is left).

    Raises
    ------
    shapely.errors.GEOSException
        When GEOS fails to node a ring.
    """
    rings = shapely.get_exterior_ring(np.asarray(polys, dtype=object))
    noded = shapely.node(rings)
    face_sets, zero_width = [], []
    for nd in noded.tolist():
        faces, cuts, dangles, _ = shapely.polygonize_full(get_parts(nd)[0])
        face_sets.append(faces)
        zero_width += [cuts, dangles]
    faces, fring = get_parts(np.array(face_sets, dtype=object))
    zw, zw_ring = get_parts(np.array(zero_width, dtype=object))
    out_geoms = [zw]
    out_ring = [zw_ring // 2]
    if len(faces):
        odd = _face_parity(rings, faces, fring)
        lines, line_ring = _zero_width_edges(faces, fring, odd)
        out_geoms.append(lines)
        out_ring.append(line_ring)
        # kept faces, united per ring where a ring keeps more than one
        kept, kring = faces[odd], fring[odd]
        nk = np.bincount(kring, minlength=len(rings))
        single = nk[kring] == 1
        out_geoms.append(kept[single])
        out_ring.append(kring[single])
        for k in np.nonzero(nk > 1)[0].tolist():
            u, _ = get_parts(coverage_union(kept[kring == k]))
            out_geoms.append(u)
            out_ring.append(np.full(len(u), k))
    geoms = np.concatenate(out_geoms)
    gring = np.concatenate(out_ring).astype(np.int64)
    out = np.empty(len(rings), dtype=object)
    out[:] = shapely.GeometryCollection()  # a ring with nothing left
    if len(geoms):
        o = np.argsort(gring, kind="stable")
        have, idx = np.unique(gring[o], return_inverse=True)
        out[have] = shapely.geometrycollections(geoms[o], indices=idx.ravel())
    return out
