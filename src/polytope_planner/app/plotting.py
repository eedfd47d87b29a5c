"""Figures in the style of the paper's Fig. 3-5: grid, polytope map, sequence, path, control points.

Uses matplotlib's Agg backend (no screen needed).
"""

import numpy as np

__all__ = ["plot_plan", "draw_map"]


def _grid_extent(grid):
    h, w = grid.occupied.shape
    corners = grid.cell_to_world(np.array([[0, 0], [h, w], [0, w], [h, 0]], dtype=float) - 0.5)
    return corners


def draw_map(ax, grid, pmap, alpha=0.35, linewidth=0.5):
    """Draw the grid (in world coordinates) and the polytopes on a matplotlib axis."""
    from matplotlib.collections import PolyCollection

    h, w = grid.occupied.shape
    img = np.full((h, w), 1.0)
    img[grid.occupied] = 0.0
    img[grid.unknown & grid.occupied] = 0.45
    ox, oy, yaw = grid.origin
    r = grid.resolution
    if abs(yaw) < 1e-12:  # an axis-aligned image
        ax.imshow(
            img,
            cmap="gray",
            origin="lower",
            vmin=0,
            vmax=1,
            interpolation="nearest",
            extent=(ox, ox + w * r, oy, oy + h * r),
        )
    else:  # rotated map: draw the occupied cells as points
        xy = grid.cell_to_world(np.argwhere(grid.occupied).astype(float))
        ax.plot(xy[:, 0], xy[:, 1], "s", color="0.2", markersize=1)
    ax.add_collection(
        PolyCollection(
            [p.vertices for p in pmap.polytopes],
            facecolors=(0.55, 0.75, 0.95, alpha),
            edgecolors=(0.2, 0.35, 0.6, 0.9),
            linewidths=linewidth,
        )
    )


def plot_plan(filename, grid, pmap, result=None, hulls=False, title=None, dpi=150):
    """Write a PNG of the grid, the polytopes, and (if given) the sequence and the path."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.collections import PolyCollection

    h, w = grid.occupied.shape
    fig, ax = plt.subplots(figsize=(8, 8 * h / max(w, 1) + 0.5))
    draw_map(ax, grid, pmap)
    polys = [p.vertices for p in pmap.polytopes]
    if result is not None:
        seq, path = result.sequence, result.path
        ax.add_collection(
            PolyCollection(
                [polys[k] for k in seq.indices],
                facecolors=(1.0, 0.8, 0.1, 0.45),
                edgecolors=(0.8, 0.5, 0.0, 1.0),
                linewidths=0.8,
            )
        )
        if hulls:
            d = path.degree
            bp = path.bezier_points
            hull = [bp[j * d : j * d + d + 1] for j in range(len(bp) // d)]
            ax.add_collection(
                PolyCollection(
                    hull,
                    facecolors=(0.6, 0.2, 0.8, 0.12),
                    edgecolors=(0.6, 0.2, 0.8, 0.6),
                    linewidths=0.4,
                )
            )
        cp = path.control_points
        ax.plot(
            cp[:, 0],
            cp[:, 1],
            "--o",
            color="tab:green",
            markersize=3,
            linewidth=0.7,
            label="control points (%d)" % len(cp),
        )
        ax.plot(
            seq.polyline[:, 0],
            seq.polyline[:, 1],
            ":",
            color="0.3",
            linewidth=0.8,
            label="corridor shortest polyline",
        )
        ax.plot(
            path.points[:, 0],
            path.points[:, 1],
            "-",
            color="tab:red",
            linewidth=1.8,
            label="%s, d=%d, %.2f m" % (path.method, path.degree, path.length),
        )
        ax.plot(*seq.start, "o", color="tab:blue", markersize=7, label="start")
        ax.plot(*seq.goal, "*", color="tab:red", markersize=11, label="goal")
        ax.legend(loc="best", fontsize=7)
    corners = _grid_extent(grid)
    ax.set_xlim(corners[:, 0].min(), corners[:, 0].max())
    ax.set_ylim(corners[:, 1].min(), corners[:, 1].max())
    ax.set_aspect("equal")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_title(title or "%d polytopes" % len(pmap))
    fig.tight_layout()
    fig.savefig(filename, dpi=dpi)
    plt.close(fig)
