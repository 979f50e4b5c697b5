"""Pictures of an episode: the grid, sensors coloured by AoI, the UAVs and their recent trail.

matplotlib is imported lazily, on the first frame, with a headless backend unless a window
is asked for.
"""

from __future__ import annotations

import weakref
from collections import deque
from typing import Any, Sequence

import numpy as np
from numpy.typing import NDArray

from ..core.dynamics import BatchedSim
from ..core.grid import cell_centres

__all__ = ["FrameRenderer", "TrajectoryRecorder", "draw_frame", "save_trajectory_png"]

#: The AoI colour bar of each axes drawn on, kept here rather than on the axes object (matplotlib's).
_COLORBARS: "weakref.WeakKeyDictionary[Any, Any]" = weakref.WeakKeyDictionary()

UAV_COLOURS = ("tab:red", "tab:blue", "tab:green", "tab:purple", "tab:orange", "tab:brown", "tab:pink", "tab:olive")


class TrajectoryRecorder:
    """Keeps the last `trail_length` cells of every UAV of copy 0 of a simulator."""

    def __init__(self, n_uavs: int, trail_length: int | None = 60) -> None:
        self.trails = [deque(maxlen=trail_length) for _ in range(n_uavs)]

    def clear(self, sim: BatchedSim) -> None:
        for k, trail in enumerate(self.trails):
            trail.clear()
            trail.append(int(sim.uav_cell[0, k]))

    def record(self, sim: BatchedSim) -> None:
        for k, trail in enumerate(self.trails):
            cell = int(sim.uav_cell[0, k])
            if not trail or trail[-1] != cell:
                trail.append(cell)


def draw_frame(ax, sim: BatchedSim, trails: Sequence[Sequence[int]], *, env_index: int = 0, title: str | None = None) -> None:
    """Draw one copy of `sim` on matplotlib axes `ax`."""
    p = sim.params
    c = sim.cells_per_side
    side = c * p.cell_side_m
    centres = cell_centres(p)
    layout = sim.layouts[env_index]
    ax.clear()
    ax.set_xlim(0, side)
    ax.set_ylim(0, side)
    ax.set_aspect("equal")
    ticks = np.arange(c + 1) * p.cell_side_m
    ax.vlines(ticks, 0, side, colors="0.85", linewidth=0.5)
    ax.hlines(ticks, 0, side, colors="0.85", linewidth=0.5)
    occupied = layout.occupied_cells
    ax.scatter(centres[occupied, 0], centres[occupied, 1], marker="s", s=6, c="0.7", zorder=1)
    aoi = sim.t[env_index] - sim.gen_time[env_index, : sim.n_sensors]
    pts = ax.scatter(
        layout.positions[:, 0], layout.positions[:, 1], c=aoi, cmap="viridis_r", vmin=0.0,
        vmax=max(float(aoi.max()), 1.0), s=14, zorder=2, edgecolors="none",
    )
    for k, trail in enumerate(trails):
        colour = UAV_COLOURS[k % len(UAV_COLOURS)]
        xy = centres[np.asarray(list(trail), dtype=np.int64)]
        if len(xy) > 1:
            ax.plot(xy[:, 0], xy[:, 1], "-", color=colour, alpha=0.6, linewidth=1.5, zorder=3)
        cell = int(sim.uav_cell[env_index, k])
        ax.plot(*centres[cell], marker="^", markersize=10, color=colour, markeredgecolor="k", zorder=4)
    ax.plot(*centres[0], marker="h", markersize=12, markerfacecolor="none", markeredgecolor="k", zorder=4)
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    text = title or ""
    text += f"  t = {sim.t[env_index]:.1f} s, avg AoI {sim.avg_aoi[env_index]:.1f} s, max AoI {sim.max_aoi[env_index]:.1f} s"
    ax.set_title(text.strip(), fontsize=9)
    colorbar = _COLORBARS.get(ax)
    if colorbar is None:
        _COLORBARS[ax] = ax.figure.colorbar(pts, ax=ax, label="AoI (s)", fraction=0.046, pad=0.04)
    else:
        colorbar.update_normal(pts)


class FrameRenderer:
    """Owns one matplotlib figure and turns the simulator into RGB frames or a window."""

    def __init__(self, human: bool = False) -> None:
        import matplotlib

        if not human:
            matplotlib.use("Agg", force=False)
        import matplotlib.pyplot as plt

        self._plt = plt
        self.human = human
        self.fig, self.ax = plt.subplots(figsize=(6, 5.2), dpi=100)

    def rgb(self, sim: BatchedSim, trails, title: str | None = None) -> NDArray[np.uint8]:
        draw_frame(self.ax, sim, trails, title=title)
        self.fig.canvas.draw()
        buf = np.asarray(self.fig.canvas.buffer_rgba())
        return np.array(buf[..., :3])

    def show(self, sim: BatchedSim, trails, title: str | None = None) -> None:
        draw_frame(self.ax, sim, trails, title=title)
        self._plt.pause(0.001)

    def close(self) -> None:
        self._plt.close(self.fig)


def save_trajectory_png(path: str, sim: BatchedSim, trails, title: str | None = None) -> None:
    """Write the current state and the given trails of copy 0 to a PNG file."""
    renderer = FrameRenderer()
    try:
        draw_frame(renderer.ax, sim, trails, title=title)
        renderer.fig.tight_layout()
        renderer.fig.savefig(path)
    finally:
        renderer.close()
