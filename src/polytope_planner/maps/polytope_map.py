"""Polytope map: convex polygons of the free space with their adjacency.

This module holds the data model shared by every later stage (:class:`Polytope`,
:class:`Portal`, :class:`PolytopeMap`) and its file format (``.npz``). The construction
from an occupancy grid lives in :mod:`polytope_planner.maps.builder`.

Coordinates are metres in the map frame. Vertices are counter-clockwise, without repeating
the first vertex; half-spaces ``A x <= b`` have unit-norm rows of ``A``.
"""

import json
from dataclasses import dataclass, field
from typing import Dict, List, Optional, Tuple

import numpy as np

from ..errors import InvalidMapError, InvalidParameterError, MapFileError
from ..options import number

__all__ = [
    "FILE_VERSION",
    "Polytope",
    "Portal",
    "PolytopeMap",
    "halfspaces_from_vertices",
    "polytopes_from_rows",
    "portals_from_rows",
]

#: version of the ``.npz`` format written by :meth:`PolytopeMap.save` (2: ``safety_offset``)
FILE_VERSION = 2


def halfspaces_from_vertices(vertices: np.ndarray) -> Tuple[np.ndarray, np.ndarray]:
    """Unit-normal half-spaces ``A x <= b`` of a convex counter-clockwise polygon.

    Row ``k`` belongs to the edge from vertex ``k`` to vertex ``k + 1``.

    >>> A, b = halfspaces_from_vertices(np.array([[0., 0.], [1., 0.], [1., 1.], [0., 1.]]))
    >>> bool(np.all(A @ np.array([0.5, 0.5]) <= b))
    True
    """
    v = np.asarray(vertices, dtype=float)
    edges = np.roll(v, -1, axis=0) - v
    normals = np.column_stack([edges[:, 1], -edges[:, 0]])  # outward for ccw
    norms = np.linalg.norm(normals, axis=1)
    A = normals / norms[:, None]
    b = np.einsum("ij,ij->i", A, v)
    return A, b


@dataclass(frozen=True)
class Polytope:
    """One convex polygon of the free space.

    Attributes
    ----------
    vertices : (m, 2) array, counter-clockwise, metres.
    A, b : half-spaces ``A x <= b``; row k is the edge vertices[k] -> vertices[k+1].
    region : id of the connected free region the polygon belongs to.
    """

    vertices: np.ndarray
    A: np.ndarray
    b: np.ndarray
    region: int = 0

    @classmethod
    def from_vertices(cls, vertices, region: int = 0) -> "Polytope":
        """The polytope of convex counter-clockwise ``vertices`` ((m, 2), metres), its
        half-spaces computed by :func:`halfspaces_from_vertices`."""
        v = np.asarray(vertices, dtype=float).reshape(-1, 2)
        A, b = halfspaces_from_vertices(v)
        return cls(vertices=v, A=A, b=b, region=int(region))

    @property
    def area(self) -> float:
        """Area (m^2, shoelace formula; positive for counter-clockwise vertices)."""
        x, y = self.vertices[:, 0], self.vertices[:, 1]
        return 0.5 * float(np.dot(x, np.roll(y, -1)) - np.dot(np.roll(x, -1), y))

    @property
    def centroid(self) -> np.ndarray:
        """Mean of the vertices, (2,): a point inside the convex polygon."""
        return self.vertices.mean(axis=0)

    def contains(self, point, tol: float = 1e-9) -> bool:
        """True when ``point`` satisfies every half-space within ``tol`` metres."""
        return bool(np.all(self.A @ np.asarray(point, dtype=float) <= self.b + tol))


@dataclass(frozen=True)
class Portal:
    """The shared boundary segment of two neighbouring polytopes ``i < j``.

    ``edge_i`` / ``edge_j`` are the indices of the edges (half-space rows) of polytope i and
    j that contain the segment. ``a`` and ``b`` are its end points; the segment may be only part
    of an edge when the partition has a T-junction.
    """

    i: int
    j: int
    a: np.ndarray
    b: np.ndarray
    edge_i: int
    edge_j: int

    @property
    def length(self) -> float:
        """Length of the segment (m)."""
        return float(np.linalg.norm(self.b - self.a))

    @property
    def midpoint(self) -> np.ndarray:
        """Middle of the segment, (2,)."""
        return 0.5 * (self.a + self.b)

    def edge_of(self, k: int) -> int:
        """Edge index, in polytope ``k`` (``i`` or ``j``), that contains the segment."""
        return self.edge_i if k == self.i else self.edge_j


def _from_rows(cls, names, rows) -> list:
    """Instances of the frozen dataclass ``cls`` with the fields ``names`` set from each of
    ``rows`` (tuples in field order), as ``cls(*row)`` makes them (the classes have no
    ``__post_init__``) at a third of the cost: the frozen ``__init__`` sets each field through
    ``object.__setattr__`` (a map build makes thousands of them)."""
    new = object.__new__
    out = []
    for row in rows:
        obj = new(cls)
        obj.__dict__.update(zip(names, row))
        out.append(obj)
    return out


def polytopes_from_rows(rows) -> List[Polytope]:
    """:class:`Polytope` objects from ``(vertices, A, b, region)`` tuples, as the constructor
    makes them, without its per-field overhead."""
    return _from_rows(Polytope, ("vertices", "A", "b", "region"), rows)


def portals_from_rows(rows) -> List[Portal]:
    """:class:`Portal` objects from ``(i, j, a, b, edge_i, edge_j)`` tuples, as the
    constructor makes them, without its per-field overhead."""
    return _from_rows(Portal, ("i", "j", "a", "b", "edge_i", "edge_j"), rows)


@dataclass
class PolytopeMap:
    """Convex polygons of the free space, their adjacency, regions, parameters and timings.

    Attributes
    ----------
    polytopes : list of :class:`Polytope`.
    portals : list of :class:`Portal` (each neighbouring pair once, ``i < j``).
    primary_region : region id that holds the robot (or the largest region).
    frame_id : frame of the coordinates.
    safety_offset : clearance ``o_p`` (metres, >= 0) the polytopes were built to keep from
        every obstacle; 0.0 when the map promises none (e.g. made by hand).
    params : the resolved construction options (metres), JSON-serialisable; a record for
        display, read the offset from ``safety_offset``.
    timings_ms : wall time of each construction step, milliseconds.
    stats : extra figures (free area, covered area, counts), JSON-serialisable.

    Raises
    ------
    InvalidMapError
        ``safety_offset`` is negative or not a finite number.
    """

    polytopes: List[Polytope]
    portals: List[Portal]
    primary_region: int = 0
    frame_id: str = "map"
    safety_offset: float = 0.0
    params: Dict = field(default_factory=dict)
    timings_ms: Dict[str, float] = field(default_factory=dict)
    stats: Dict = field(default_factory=dict)

    def __post_init__(self):
        try:
            self.safety_offset = number(self.safety_offset, "safety_offset", lo=0.0, unit="m")
        except InvalidParameterError as exc:
            raise InvalidMapError(str(exc)) from None
        # filled on the first call of neighbours() (the same dict object all along): a map
        # made by an incremental update (maps/incremental.py) costs no pass over its
        # portals until someone asks
        self._neighbours: Dict[int, List[Tuple[int, int]]] = {}

    def __len__(self) -> int:
        return len(self.polytopes)

    @property
    def regions(self) -> np.ndarray:
        """Region id of each polytope, (n,) int."""
        return np.array([p.region for p in self.polytopes], dtype=int)

    def neighbours(self, k: int) -> List[Tuple[int, int]]:
        """``[(neighbour index, portal index), ...]`` of polytope ``k``."""
        table = self._neighbours
        if not table and self.portals:
            full: Dict[int, List[Tuple[int, int]]] = {}
            for n, p in enumerate(self.portals):
                full.setdefault(p.i, []).append((p.j, n))
                full.setdefault(p.j, []).append((p.i, n))
            table.update(full)  # complete at once: another thread sees all of it or none
        return table.get(k, [])

    def portal_between(self, i: int, j: int) -> Optional[Portal]:
        """The portal of polytopes ``i`` and ``j`` (in either order), or None."""
        for n, k in self.neighbours(i):
            if n == j:
                return self.portals[k]
        return None

    # ------------------------------------------------------------------ file format
    def save(self, path: str) -> None:
        """Write the map to an ``.npz`` file (see :meth:`load`)."""
        counts = np.array([len(p.vertices) for p in self.polytopes], dtype=np.int64)
        verts = (
            np.concatenate([p.vertices for p in self.polytopes])
            if self.polytopes
            else np.zeros((0, 2))
        )
        portals = np.array(
            [[p.i, p.j, p.edge_i, p.edge_j] for p in self.portals], dtype=np.int64
        ).reshape(-1, 4)
        segs = np.array([np.concatenate([p.a, p.b]) for p in self.portals], dtype=float).reshape(
            -1, 4
        )
        meta = {
            "format": "polytope_planner.PolytopeMap",
            "version": FILE_VERSION,
            "primary_region": int(self.primary_region),
            "frame_id": self.frame_id,
            "safety_offset": self.safety_offset,
            "params": self.params,
            "timings_ms": self.timings_ms,
            "stats": self.stats,
        }
        with open(path, "wb") as f:
            np.savez_compressed(
                f,
                counts=counts,
                vertices=verts,
                regions=self.regions,
                portals=portals,
                portal_segments=segs,
                meta=np.array(json.dumps(meta)),
            )

    @classmethod
    def load(cls, path: str) -> "PolytopeMap":
        """Read a map written by :meth:`save`; raises :class:`MapFileError` when malformed.

        Files of version 1 have no ``safety_offset`` entry; it is read from their ``params``
        (0.0 when absent there too).
        """
        try:
            with np.load(path, allow_pickle=False) as z:
                counts = z["counts"]
                verts = z["vertices"]
                regions = z["regions"]
                portals = z["portals"]
                segs = z["portal_segments"]
                meta = json.loads(str(z["meta"]))
        except (OSError, KeyError, ValueError) as exc:
            raise MapFileError("cannot read polytope map %r: %s" % (path, exc)) from exc
        if meta.get("format") != "polytope_planner.PolytopeMap":
            raise MapFileError("%r is not a polytope map file" % (path,))
        offsets = np.concatenate([[0], np.cumsum(counts)])
        polys = [
            Polytope.from_vertices(verts[offsets[k] : offsets[k + 1]], regions[k])
            for k in range(len(counts))
        ]
        ports = [
            Portal(int(r[0]), int(r[1]), s[:2].copy(), s[2:].copy(), int(r[2]), int(r[3]))
            for r, s in zip(portals, segs)
        ]
        params = meta.get("params", {})
        try:
            return cls(
                polytopes=polys,
                portals=ports,
                primary_region=int(meta["primary_region"]),
                frame_id=meta.get("frame_id", "map"),
                safety_offset=meta.get("safety_offset", params.get("safety_offset", 0.0)),
                params=params,
                timings_ms=meta.get("timings_ms", {}),
                stats=meta.get("stats", {}),
            )
        except InvalidMapError as exc:
            raise MapFileError("polytope map %r: %s" % (path, exc)) from exc
