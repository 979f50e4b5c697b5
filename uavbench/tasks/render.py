"""Picture of a task: the layout before and after the disaster, side by side, on the grid.

matplotlib is imported only when `render_task` is called, and only its Agg canvas is used
(no pyplot, so a user's interactive backend is left alone).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..core.grid import HANGAR_CELL, cell_centres, cell_of
from .types import Task

__all__ = ["render_task"]


def _draw_grid(ax, task: Task, positions: np.ndarray) -> None:  # type: ignore[no-untyped-def]
    from matplotlib.patches import Rectangle

    p = task.params
    side, cell, c = p.area_side_m, p.cell_side_m, p.cells_per_side
    for cell_index in np.unique(cell_of(positions, p)):
        col, row = int(cell_index) % c, int(cell_index) // c
        ax.add_patch(Rectangle((col * cell, row * cell), cell, cell, color="#dbe9f6", zorder=0, lw=0))
    ticks = np.arange(c + 1) * cell
    ax.vlines(ticks, 0, side, colors="#c8c8c8", lw=0.4, zorder=1)
    ax.hlines(ticks, 0, side, colors="#c8c8c8", lw=0.4, zorder=1)
    ax.add_patch(Rectangle((0, 0), side, side, fill=False, ec="black", lw=1.0, zorder=4))
    hx, hy = cell_centres(p)[HANGAR_CELL]
    ax.plot([hx], [hy], marker="s", ms=9, mfc="gold", mec="black", zorder=6, ls="none", label="hangar")
    pad = 0.03 * side
    ax.set_xlim(-pad, side + pad)
    ax.set_ylim(-pad, side + pad)
    ax.set_aspect("equal")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")


def render_task(task: Task, path: str | Path, *, dpi: int = 110) -> Path:
    """Save a PNG of `task` at `path`: left the layout before the disaster, right after it.

    Shaded cells hold at least one sensor (effective cells). On the right, the moved sensors'
    old positions are hollow red circles with arrows to their new positions (filled red).
    Returns the path written.
    """
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    path = Path(path)
    moved = task.moved
    still = np.setdiff1d(np.arange(task.n_sensors), moved)
    fig = Figure(figsize=(12.5, 6.6), layout="constrained")
    fig.get_layout_engine().set(h_pad=0.06)
    FigureCanvasAgg(fig)
    ax_before, ax_after = fig.subplots(1, 2)

    _draw_grid(ax_before, task, task.before)
    ax_before.scatter(*task.before[still].T, s=14, c="#1f4e79", zorder=5, label="sensor")
    if moved.size:
        ax_before.scatter(*task.before[moved].T, s=14, c="#c0392b", zorder=5, label="will move")
    ax_before.set_title(f"before the disaster: {task.n_sensors} sensors")

    _draw_grid(ax_after, task, task.after)
    ax_after.scatter(*task.after[still].T, s=14, c="#1f4e79", zorder=5, label="unmoved sensor")
    if moved.size:
        old, new = task.before[moved], task.after[moved]
        ax_after.scatter(*old.T, s=18, facecolors="none", edgecolors="#c0392b", lw=0.8, zorder=5, label="old position")
        ax_after.quiver(
            old[:, 0], old[:, 1], new[:, 0] - old[:, 0], new[:, 1] - old[:, 1],
            angles="xy", scale_units="xy", scale=1.0, width=0.0025, headwidth=4, headlength=5,
            color="#c0392b", alpha=0.75, zorder=5,
        )
        ax_after.scatter(*new.T, s=16, c="#c0392b", zorder=6, label="moved sensor")
        mean_shift = float(np.linalg.norm(new - old, axis=1).mean())
        detail = f"{moved.size} moved, mean {mean_shift:.0f} m"
    else:
        detail = "nothing moved"
    ax_after.set_title(f"after: {task.disaster}, {detail}")
    for ax in (ax_before, ax_after):
        ax.legend(loc="upper center", bbox_to_anchor=(0.5, -0.09), ncol=4, fontsize=8, frameon=False)
    p = task.params
    fig.suptitle(
        f"{task.task_id}  split={task.split}  index={task.index}  seed={task.seed}\n"
        f"L = {p.area_side_m:g} m, {p.cells_per_side} x {p.cells_per_side} cells of {p.cell_side_m:g} m, "
        f"K = {task.n_uavs} UAV{'s' if task.n_uavs > 1 else ''}",
        fontsize=11,
    )
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=dpi)
    return path
