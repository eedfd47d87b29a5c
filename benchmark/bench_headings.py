#!/usr/bin/env python3
"""Benchmark of start / goal headings: how often random headings are honoured, what
they cost in length, and whether the path really leaves along the heading.

Per map: random start/goal pairs (drawn uniformly by area in the primary region, fixed seed, the
same pairs as ``bench_path_planner.py``) with independent uniformly random start and goal
headings; each pair is planned with the headings and as the same request without them (default
:class:`PathOptions` otherwise: ``bezier_guarantee``, degree 3, IPOPT). Reported:

- *both honoured*: fraction of pairs whose start and goal headings were both honoured (the
  others were dropped for lack of room, with the reason in ``fallback_reason``);
- *extra length*: length with headings minus length without (m), per path and its median /
  p90 / max over the pairs; negative values happen because the headed problem has extra
  control points (the departure points);
- *legs*: fraction of honoured headings whose leg had to be shortened (``heading_reason``);
- *departure*: largest angle between the path's direction and the heading over the first
  10 cm of arc (start and goal), median / p90 over honoured headings;
- *min radius*: smallest radius of curvature within 0.5 m of an honoured end (median / p10);
- *time*: ``plan_path`` median with and without headings (ms).

Run::

    build/venv/bin/python benchmark/bench_headings.py [--pairs 20] [--maps a,b] > \\
        benchmark/bench_headings.md
"""

import argparse
import math
import os
import sys
import time

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
REPO = os.path.dirname(HERE)
sys.path.insert(0, os.path.join(REPO, "src"))
sys.path.insert(0, HERE)

from bench_common import machine_line  # noqa: E402
from bench_path_planner import SHARED, convex_sets, draw_queries, load_maps  # noqa: E402

from polytope_planner.path.bspline import bernstein_matrix  # noqa: E402
from polytope_planner.path.plan import PathOptions, plan_path  # noqa: E402
from polytope_planner.sequence import find_sequence  # noqa: E402


def med(v):
    v = [x for x in v if np.isfinite(x)]
    return float(np.median(v)) if v else float("nan")


def pct(v, q):
    v = [x for x in v if np.isfinite(x)]
    return float(np.percentile(v, q)) if v else float("nan")


def departure_error(path, end, s_max=0.1):
    """Largest angle (deg) between the path direction and the heading within ``s_max`` m of
    the start (``end = 0``) or the goal (``end = 1``)."""
    pts, yaw = path.points, path.headings
    s = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(pts, axis=0), axis=1))])
    near = s <= s_max if end == 0 else s >= s[-1] - s_max
    h = yaw[0] if end == 0 else yaw[-1]  # honoured: the end tangent is the heading
    return float(np.degrees(np.max(np.abs(np.angle(np.exp(1j * (yaw[near] - h)))))))


def end_radii(path, D=0.5, per_interval=200):
    """Smallest radius of curvature (m) within ``D`` m of arc of the start and of the goal."""
    d, Pb = path.degree, path.bezier_points
    m = (Pb.shape[0] - 1) // d
    segs = Pb[np.arange(m)[:, None] * d + np.arange(d + 1)[None, :]]
    u = np.linspace(0.0, 1.0, per_interval)
    pts = np.einsum("kr,mrc->mkc", bernstein_matrix(d, u), segs).reshape(-1, 2)
    d1 = d * np.diff(segs, axis=1)
    v = np.einsum("kr,mrc->mkc", bernstein_matrix(d - 1, u), d1).reshape(-1, 2)
    if d >= 2:
        d2 = (d - 1) * np.diff(d1, axis=1)
        a = np.einsum("kr,mrc->mkc", bernstein_matrix(d - 2, u), d2).reshape(-1, 2)
    else:
        a = np.zeros_like(v)
    sp = np.hypot(v[:, 0], v[:, 1])
    ok = sp > 1e-9 * sp.max()
    kap = np.zeros_like(sp)
    kap[ok] = np.abs(v[ok, 0] * a[ok, 1] - v[ok, 1] * a[ok, 0]) / sp[ok] ** 3
    s = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(pts, axis=0), axis=1))])
    L = s[-1]
    lim = min(D, 0.5 * L)
    ks = kap[s <= lim].max()
    kg = kap[s >= L - lim].max()
    return 1.0 / max(ks, 1e-300), 1.0 / max(kg, 1e-300)


def run_map(name, grid, pm, pairs, seed, options):
    rng = np.random.default_rng(seed)
    rows = []
    for s, g in draw_queries(pm, pairs, seed):
        seq = find_sequence(pm, s, g)
        hs, hg = (float(v) for v in rng.uniform(-math.pi, math.pi, 2))
        t0 = time.perf_counter()
        p0 = plan_path(pm, seq, grid, options, sets=convex_sets(pm))
        t1 = time.perf_counter()
        opts = PathOptions(**dict(options.__dict__, start_heading=hs, goal_heading=hg))
        p = plan_path(pm, seq, grid, opts, sets=convex_sets(pm))
        t2 = time.perf_counter()
        rs, rg = end_radii(p)
        honoured = (p.start_heading_honoured, p.goal_heading_honoured)
        rows.append(
            dict(
                q=seq.q,
                hs=hs,
                hg=hg,
                honoured=honoured,
                extra=p.length - p0.length,
                length=p.length,
                base=p0.length,
                legs=(p.start_heading_length, p.goal_heading_length),
                shortened=tuple(
                    bool(h and p.heading_reason and ("%s heading" % e) in p.heading_reason)
                    for h, e in zip(honoured, ("start", "goal"))
                ),
                dep=tuple(
                    departure_error(p, e) if h else float("nan") for e, h in enumerate(honoured)
                ),
                radius=(rs if honoured[0] else float("nan"), rg if honoured[1] else float("nan")),
                ms=(1e3 * (t1 - t0), 1e3 * (t2 - t1)),
                method=p.method,
                reason=p.heading_reason,
            )
        )
    return rows


def summary_row(name, rows):
    n = len(rows)
    both = sum(r["honoured"][0] and r["honoured"][1] for r in rows)
    st = sum(r["honoured"][0] for r in rows)
    go = sum(r["honoured"][1] for r in rows)
    extra = [r["extra"] for r in rows]
    hon = [(r, e) for r in rows for e in (0, 1) if r["honoured"][e]]
    short = sum(r["shortened"][e] for r, e in hon)
    dep = [r["dep"][e] for r, e in hon]
    rad = [r["radius"][e] for r, e in hon]
    return (
        "| %s | %d | %.2f | %.2f | %.2f | %.3f | %.3f | %.3f | %.2f | %.1f / %.1f | %.3f / %.3f "
        "| %.1f / %.1f |"
        % (
            name, n, both / n, st / n, go / n, med(extra), pct(extra, 90), max(extra),
            short / max(1, len(hon)), med(dep), pct(dep, 90), med(rad), pct(rad, 10),
            med([r["ms"][0] for r in rows]), med([r["ms"][1] for r in rows]),
        )
    )  # fmt: skip


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--pairs", type=int, default=20)
    ap.add_argument("--maps", default=",".join(list(SHARED) + ["demo_map"]))
    ap.add_argument("--seed", type=int, default=0, help="added to the per-map query seed")
    ap.add_argument("--heading-min-length", type=float, default=None)
    ap.add_argument("--smoothing", type=float, default=None)
    ap.add_argument("--no-per-path", action="store_true", help="summary table only")
    args = ap.parse_args(argv)
    kw = {}
    if args.heading_min_length is not None:
        kw["heading_min_length"] = args.heading_min_length
    if args.smoothing is not None:
        kw["smoothing"] = args.smoothing
    options = PathOptions(**kw)
    print("# bench_headings\n")
    print(machine_line("bench_headings.py", argv))
    print(
        "Options: `bezier_guarantee`, degree %d, solver %s, heading_min_length %.3g m, "
        "smoothing %.3g m. Random start/goal pairs per map with independent uniform random "
        "headings in [-pi, pi); the same pairs without headings give the extra length.\n"
        % (options.degree, options.solver, options.heading_min_length, options.smoothing)
    )
    maps = load_maps([m for m in args.maps.split(",") if m])
    name0, grid0, pm0 = maps[0]  # warm-up (imports, the first IPOPT call)
    s0, g0 = draw_queries(pm0, 1, 0)[0]
    plan_path(
        pm0, find_sequence(pm0, s0, g0), grid0, PathOptions(start_heading=0.0),
        sets=convex_sets(pm0),
    )  # fmt: skip
    results = []
    for mi, (name, grid, pm) in enumerate(maps):
        results.append((name, run_map(name, grid, pm, args.pairs, 1000 + mi + args.seed, options)))
    print("## Summary per map\n")
    print(
        "*both / start / goal*: fraction of pairs with the headings honoured; *extra*: length "
        "with headings - without (m); *shortened*: honoured headings with a shortened leg; "
        "*departure*: max angle (deg) between the path and the heading over the first 10 cm "
        "(median / p90); *min radius*: within 0.5 m of an honoured end (m, median / p10); "
        "*ms*: `plan_path` without / with headings (median).\n"
    )
    print(
        "| map | pairs | both | start | goal | extra median | extra p90 | extra max | shortened "
        "| departure deg | min radius m | ms |"
    )
    print("|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|")
    allrows = []
    for name, rows in results:
        print(summary_row(name, rows))
        allrows += rows
    print(summary_row("**all**", allrows))
    print()
    if args.no_per_path:
        return
    print("## Per path\n")
    print(
        "Headings in degrees (`*`: honoured), legs in m (the honoured `|P_2 - P_1|`, "
        "`|P_n - P_{n-1}|`), lengths in m.\n"
    )
    print(
        "| map | # | q | start heading | goal heading | leg start | leg goal | length | "
        "without | extra | note |"
    )
    print("|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---|")
    for name, rows in results:
        for i, r in enumerate(rows):
            note = ""
            if r["reason"]:
                note = ", ".join(
                    x.split(" ")[0] + (" dropped" if "dropped" in x else " shortened")
                    for x in r["reason"].split("; ")
                    if " heading " in x
                )
            print(
                "| %s | %d | %d | %.0f%s | %.0f%s | %.3f | %.3f | %.3f | %.3f | %+.3f | %s |"
                % (
                    name, i, r["q"], math.degrees(r["hs"]), "*" if r["honoured"][0] else "",
                    math.degrees(r["hg"]), "*" if r["honoured"][1] else "", r["legs"][0],
                    r["legs"][1], r["length"], r["base"], r["extra"], note,
                )
            )  # fmt: skip
    print()


if __name__ == "__main__":
    main()
