"""The benchmark's figures (matplotlib, Agg): time per stage, length ratios, optimisation time
per method and degree, and one example query with every planner's path.

:func:`make_figures` writes the PNG files and returns ``[(file name, caption), ...]`` for
RESULTS.md.
"""

import os

import numpy as np
from bench_common import CONFIGS, DEFAULT, DEFAULT_KEY, label, load_map, med, ours, peer

from polytope_planner.app.plotting import draw_map
from polytope_planner.maps.builder import build_polytope_map
from polytope_planner.options import MapBuildOptions

__all__ = ["make_figures"]


def _time_per_stage(plt, maps, labels, x, out_dir):
    """Median time per stage and per planner, one group of bars per map."""
    fig, ax = plt.subplots(figsize=(11, 5))
    series = [
        ("polytope map (once per map)", [med(r["map_ms"]) for r in maps], "#4c72b0"),
        ("sequence", [med(ours(r, DEFAULT_KEY, "seq_ms")) for r in maps], "#55a868"),
        ("optimisation", [med(ours(r, DEFAULT_KEY, "opt_ms")) for r in maps], "#8fbc8f"),
        ("our query total", [med(ours(r, DEFAULT_KEY, "total_ms")) for r in maps], "#2d6a4f"),
        ("grid A*", [med(peer(r, "astar", "time_ms")) for r in maps], "#dd8452"),
        ("grid Dijkstra", [med(peer(r, "mcp", "time_ms")) for r in maps], "#c44e52"),
        ("Drake GCS", [med(peer(r, "gcs", "time_ms")) for r in maps], "#8172b3"),
        (
            "ROS global_planner",
            [med(peer(r, "global_planner", "time_ms")) for r in maps],
            "#937860",
        ),
    ]
    series = [s for s in series if np.any(np.isfinite(s[1]))]
    bw = 0.8 / len(series)
    for k, (lab, vals, col) in enumerate(series):
        ax.bar(x - 0.4 + (k + 0.5) * bw, vals, bw, label=lab, color=col)
    ax.set_yscale("log")
    ax.set_ylabel("median time per map / per query (ms, log)")
    ax.set_xticks(x)
    ax.set_xticklabels(labels, rotation=20, ha="right")
    ax.grid(axis="y", which="both", alpha=0.3)
    ax.legend(fontsize=8, ncol=4)
    ax.set_title(
        "Time per stage (ours: %s, degree %d) and peers" % (DEFAULT.method, DEFAULT.degree)
    )
    fig.tight_layout()
    fig.savefig(os.path.join(out_dir, "time_per_stage.png"), dpi=110)
    plt.close(fig)
    return ("time_per_stage.png", "Median time per stage and per planner (log scale).")


def _length_ratio(plt, maps, labels, x, out_dir):
    """Box plots of the length ratio per map and planner."""
    fig, ax = plt.subplots(figsize=(11, 5))
    groups = [
        ("ours (%s)" % DEFAULT.method, lambda r: ours(r, DEFAULT_KEY, "ratio"), "#2d6a4f"),
        (
            "ours (bezier_min)",
            lambda r: ours(r, "bezier_min/%d" % DEFAULT.degree, "ratio"),
            "#95d5b2",
        ),
        ("grid A*", lambda r: peer(r, "astar", "ratio"), "#dd8452"),
        ("grid A* in the polytopes", lambda r: peer(r, "astar_poly", "ratio"), "#f2b880"),
        ("grid Dijkstra", lambda r: peer(r, "mcp", "ratio"), "#c44e52"),
        ("Drake GCS", lambda r: peer(r, "gcs", "ratio"), "#8172b3"),
        ("ROS global_planner", lambda r: peer(r, "global_planner", "ratio"), "#937860"),
    ]
    groups = [g for g in groups if any(g[1](r) for r in maps)]
    bw = 0.8 / len(groups)
    for k, (lab, fn, col) in enumerate(groups):
        data = [fn(r) or [np.nan] for r in maps]
        pos = x - 0.4 + (k + 0.5) * bw
        bp = ax.boxplot(
            data,
            positions=pos,
            widths=bw * 0.9,
            patch_artist=True,
            showfliers=True,
            flierprops=dict(markersize=2),
        )
        for b in bp["boxes"]:
            b.set_facecolor(col)
        ax.plot([], [], "s", color=col, label=lab)
    ax.axhline(1.0, color="k", lw=0.6)
    allv = [v for _, fn, _ in groups for r in maps for v in fn(r)]
    lo = min(allv) if allv else 1.0
    if lo < 0.85:
        ax.set_ylim(0.85, None)
        ax.text(
            0.01,
            0.02,
            "y axis cut at 0.85 (lowest value %.2f: a grid path through a passage that the"
            " polytope map closes)" % lo,
            transform=ax.transAxes,
            fontsize=8,
        )
    ax.set_ylabel("path length / exact shortest length")
    ax.set_xticks(x)
    ax.set_xticklabels(labels, rotation=20, ha="right")
    ax.grid(axis="y", alpha=0.3)
    ax.legend(fontsize=8, ncol=5)
    ax.set_title("Length ratio over the exact shortest path with the same clearance")
    fig.tight_layout()
    fig.savefig(os.path.join(out_dir, "length_ratio.png"), dpi=110)
    plt.close(fig)
    return ("length_ratio.png", "Length ratio distributions per map and planner.")


def _optimisation_methods(plt, maps, labels, x, out_dir):
    """Median optimisation time per method and degree."""
    fig, ax = plt.subplots(figsize=(11, 4.5))
    keys = ["%s/%d" % c for c in CONFIGS]
    cols = plt.cm.viridis(np.linspace(0.05, 0.95, len(keys)))
    bw = 0.8 / len(keys)
    for k, key in enumerate(keys):
        vals = [med(ours(r, key, "opt_ms")) for r in maps]
        ax.bar(x - 0.4 + (k + 0.5) * bw, vals, bw, label=key.replace("/", " d="), color=cols[k])
    ax.set_yscale("log")
    ax.set_ylabel("median optimisation time (ms, log)")
    ax.set_xticks(x)
    ax.set_xticklabels(labels, rotation=20, ha="right")
    ax.grid(axis="y", which="both", alpha=0.3)
    ax.legend(fontsize=8, ncol=3)
    ax.set_title("Optimisation time per method and degree")
    fig.tight_layout()
    fig.savefig(os.path.join(out_dir, "optimisation_methods.png"), dpi=110)
    plt.close(fig)
    return ("optimisation_methods.png", "Optimisation time per method and degree.")


def _example(plt, maps, out_dir):
    """One query (tb3_world's if there is one) with our path and the peers' paths."""
    ex_rec = next((r for r in maps if r["name"] == "tb3_world" and r.get("example")), None)
    ex_rec = ex_rec or next((r for r in maps if r.get("example")), None)
    if ex_rec is None:
        return None
    grid = load_map(ex_rec["name"])
    if grid is None:
        return None
    ex = ex_rec["example"]
    pmap = build_polytope_map(grid, MapBuildOptions(safety_offset=ex_rec["safety_offset"]))

    h, w_ = grid.occupied.shape
    fig, ax = plt.subplots(figsize=(7, 7 * h / w_))
    draw_map(ax, grid, pmap, alpha=0.3, linewidth=0.4)
    style = {
        "ours": ("#2d6a4f", "ours (%s d=%d)" % (DEFAULT.method, DEFAULT.degree), 2.0),
        "astar": ("#dd8452", "grid A*", 1.0),
        "mcp": ("#c44e52", "grid Dijkstra", 1.0),
        "gcs": ("#8172b3", "Drake GCS", 1.2),
        "global_planner": ("#937860", "ROS global_planner", 1.0),
    }
    for k in ("astar", "mcp", "gcs", "global_planner", "ours"):
        if k in ex:
            P = np.asarray(ex[k])
            col, lab, lw = style[k]
            ax.plot(P[:, 0], P[:, 1], color=col, lw=lw, label=lab)
    pr = ex_rec["pairs"][ex["pair"]]
    ax.plot(*pr["start"], "go", ms=6)
    ax.plot(*pr["goal"], "r*", ms=9)
    ax.set_aspect("equal")
    P = np.vstack([np.asarray(ex[k]) for k in style if k in ex])
    pad = 0.5
    ax.set_xlim(min(P[:, 0].min(), pr["start"][0]) - pad, max(P[:, 0].max(), pr["goal"][0]) + pad)
    ax.set_ylim(min(P[:, 1].min(), pr["start"][1]) - pad, max(P[:, 1].max(), pr["goal"][1]) + pad)
    ax.legend(fontsize=8, loc="best")
    ax.set_title("%s, pair %d" % (label(ex_rec["name"]), ex["pair"]))
    fig.tight_layout()
    fig.savefig(os.path.join(out_dir, "example_paths.png"), dpi=110)
    plt.close(fig)
    caption = "One query on %s: our path and the peers' paths." % label(ex_rec["name"])
    return ("example_paths.png", caption)


def make_figures(results, out_dir):
    """Write the PNG figures of ``results`` into ``out_dir``; returns [(file, caption), ...]."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    maps = results["maps"]
    labels = [label(r["name"]) for r in maps]
    x = np.arange(len(maps))
    figs = [
        _time_per_stage(plt, maps, labels, x, out_dir),
        _length_ratio(plt, maps, labels, x, out_dir),
        _optimisation_methods(plt, maps, labels, x, out_dir),
        _example(plt, maps, out_dir),
    ]
    return [f for f in figs if f is not None]
