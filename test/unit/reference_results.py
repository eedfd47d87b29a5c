"""Reference results that every supported Python / library stack must reproduce.

The same polytope map and the same paths on Python 3.8 with Ubuntu 20.04's numpy 1.17 and
shapely 2.0 (GEOS 3.11) as on Debian 12's Python 3.11 with the pinned requirements: polytope
counts per map within 3 %, path lengths within 0.5 % (test_reference_results.py). The pairs are
drawn from the grid alone (cells far from every obstacle, a seeded PCG64 generator, whose stream
is the same on every numpy since 1.17), so they do not depend on the stack under test.

Regenerate the reference (on the reference stack, Python 3.11 with requirements.txt)::

    build/venv/bin/python test/unit/reference_results.py --write
"""

import json
import os
import sys

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
REFERENCE = os.path.join(HERE, "data", "reference_results.json")
PAIRS_PER_MAP = 5
SEED = 13
#: start and goal keep this much more than the safety offset from every obstacle cell (m)
EXTRA_CLEARANCE = 0.15


def reference_maps():
    """(name, grid) of the demo map and of every shared map present on this machine."""
    from polytope_planner.maps.gridmap import load_map_yaml
    from polytope_planner.maps.mapgen import demo_map
    from polytope_planner.testing.shared_maps import SHARED_MAPS, map_path

    out = [("demo_map", demo_map())]
    for name in sorted(SHARED_MAPS):
        path = map_path(name)
        if os.path.exists(path):
            out.append((name, load_map_yaml(path)))
    return out


def pairs_for(grid, safety_offset, n=PAIRS_PER_MAP, seed=SEED):
    """``n`` start/goal pairs (world, metres) at cell centres with clearance from the grid."""
    dist = grid.distance_field()
    rows, cols = np.nonzero(dist >= safety_offset + EXTRA_CLEARANCE)
    if len(rows) < 2:
        return []
    rng = np.random.default_rng(seed)
    picks = rng.integers(0, len(rows), size=(n, 2))
    rc = np.stack([rows[picks], cols[picks]], axis=-1).reshape(-1, 2)
    xy = grid.cell_to_world(rc).reshape(n, 2, 2)
    return [(tuple(map(float, a)), tuple(map(float, b))) for a, b in xy]


def compute():
    """{map: {"n_polytopes", "pairs": [[sx, sy, gx, gy, length or None], ...]}} here."""
    from polytope_planner.errors import PolytopePlannerError
    from polytope_planner.planner import PolytopePlanner

    out = {}
    for name, grid in reference_maps():
        planner = PolytopePlanner(grid)
        rows = []
        for s, g in pairs_for(grid, planner.config.map.safety_offset):
            try:
                # the QP pipeline itself: the curvature attempts depend on the time left, and
                # so would the solve on a loaded machine (the algebraic point after 1 s)
                path = planner.plan(s, g, max_curvature=float("inf"), time_limit=60.0).path
                length = round(float(path.length), 6)
            except PolytopePlannerError:
                length = None  # e.g. the two cells lie in different regions
            rows.append([round(c, 6) for c in s + g] + [length])
        out[name] = {"n_polytopes": len(planner.pmap.polytopes), "pairs": rows}
    return out


if __name__ == "__main__":
    sys.path.insert(0, os.path.join(os.path.dirname(os.path.dirname(HERE)), "src"))
    results = compute()
    lines = []
    for name in sorted(results):
        rows = ",\n".join("    " + json.dumps(r) for r in results[name]["pairs"])
        lines.append(
            '  "%s": {"n_polytopes": %d, "pairs": [\n%s\n  ]}'
            % (name, results[name]["n_polytopes"], rows)
        )
    text = "{\n" + ",\n".join(lines) + "\n}"
    if "--write" in sys.argv:
        os.makedirs(os.path.dirname(REFERENCE), exist_ok=True)
        with open(REFERENCE, "w") as f:
            f.write(text + "\n")
        print("wrote", REFERENCE)
    else:
        print(text)
