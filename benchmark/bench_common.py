"""What the benchmark modules share: the maps, the configurations run, and reading a result.

A result (``results.json``) is ``{"maps": [record, ...], ...}``; a map record has
``"pairs"``, each pair ``{"ours": {key: entry}, "peers": {name: entry}, ...}`` where ``key`` is
``"<method>/<degree>"`` (``"midpoint/<method>/<degree>"`` for the midpoint rule). The
accessors below (:func:`ours`, :func:`peer`, :func:`values`) collect one field over the pairs,
skipping the pairs where it is missing.
"""

import os
import platform
import sys
from collections import OrderedDict

import numpy as np

from polytope_planner.maps.gridmap import load_map_yaml, load_movingai_map
from polytope_planner.maps.mapgen import demo_map, random_map
from polytope_planner.options import METHODS, PathOptions
from polytope_planner.testing.shared_maps import MAPS_DIR, MOVINGAI_MAPS, SHARED_MAPS

__all__ = [
    "CONFIGS",
    "DEFAULT",
    "DEFAULT_KEY",
    "MAPS",
    "MAPS_DIR",
    "MIDPOINT_KEY",
    "MOVINGAI_RESOLUTION",
    "PEERS",
    "SHORT",
    "label",
    "load_map",
    "med",
    "ours",
    "peer",
    "peer_count",
    "values",
]

#: name -> (kind, relative path or generator argument)
MAPS = OrderedDict(
    [(name, ("yaml", rel)) for name, rel in SHARED_MAPS.items()]
    + [(name, ("movingai", rel)) for name, rel in MOVINGAI_MAPS.items()]
    + [("demo_map", ("demo", None)), ("random_map_7", ("random", 7))]
)
#: MovingAI cells are unitless: one cell = 1 m here, so that the 1-cell doors stay open with
#: the 0.2 m offset (an offset >= half a cell closes them)
MOVINGAI_RESOLUTION = 1.0
#: map name -> its label in tables and figures
SHORT = {
    "tb3_world": "tb3_world",
    "aws_bookstore": "bookstore",
    "aws_small_house": "small_house",
    "nav2_depot": "depot",
    "willow_2010": "willow",
    "nav2_planner_bench_100by100_20": "100by100_20",
    "movingai_room_32room_000": "32room_000",
    "demo_map": "demo_map",
    "random_map_7": "random_map(7)",
}

DEFAULT = PathOptions()
DEFAULT_KEY = "%s/%d" % (DEFAULT.method, DEFAULT.degree)
#: (method, degree): every method at the default degree, degrees 2..5 of the default method
CONFIGS = [(m, DEFAULT.degree) for m in METHODS] + [
    (DEFAULT.method, d) for d in (2, 3, 4, 5) if d != DEFAULT.degree
]
MIDPOINT_KEY = "midpoint/" + DEFAULT_KEY
PEERS = ("astar", "astar_poly", "mcp", "gcs", "global_planner")


def label(name):
    """The short label of a map."""
    return SHORT.get(name, name)


def load_map(name):
    """The GridMap of a benchmark map; None when its file is not on this machine."""
    kind, arg = MAPS[name]
    if kind == "demo":
        return demo_map()
    if kind == "random":
        return random_map(arg)
    path = os.path.join(MAPS_DIR, arg)
    if not os.path.exists(path):
        return None
    if kind == "movingai":
        return load_movingai_map(path, resolution=MOVINGAI_RESOLUTION)
    return load_map_yaml(path)


def med(v):
    """Median of the finite values of ``v`` (NaN when there is none)."""
    v = [x for x in v if x is not None and np.isfinite(x)]
    return float(np.median(v)) if v else float("nan")


def values(rec, fn):
    """``fn(pair)`` over the pairs of a map record, skipping missing (KeyError) and None."""
    out = []
    for pr in rec["pairs"]:
        try:
            v = fn(pr)
        except (KeyError, TypeError):
            continue
        if v is not None:
            out.append(v)
    return out


def ours(rec, key, field):
    """One field of our entries for configuration ``key`` over the pairs."""
    return values(rec, lambda pr: pr["ours"][key][field])


def peer(rec, name, field):
    """One field of peer ``name``'s successful entries over the pairs."""
    return values(rec, lambda pr: pr["peers"][name][field] if pr["peers"][name]["ok"] else None)


def peer_count(rec, name):
    """(pairs the peer ran on, pairs where it returned a path)."""
    n = sum(1 for pr in rec["pairs"] if name in pr.get("peers", {}))
    ok = sum(1 for pr in rec["pairs"] if pr.get("peers", {}).get(name, {}).get("ok"))
    return n, ok


def machine_line(script, argv=None):
    """The "Machine: ..., Command: ..." line that opens a benchmark's report."""
    return (
        "Machine: %s, %s, Python %s, %d CPUs (shared with other jobs). Command: "
        "`build/venv/bin/python benchmark/%s %s`\n"
        % (
            platform.processor() or platform.machine(),
            platform.platform(),
            platform.python_version(),
            os.cpu_count(),
            script,
            " ".join(argv if argv is not None else sys.argv[1:]),
        )
    )
