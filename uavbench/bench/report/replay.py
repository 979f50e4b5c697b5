"""The replay of one episode of an agent: a GIF of the sensors' AoI and the UAVs' trails (an MP4 too with
ffmpeg) and a PNG of the whole trajectory, drawn while `agents.evaluate` runs the episode (its one loop).

    >>> res = render_episode("tour", "uavbench/paper-v0", "runs/render")
    >>> res.gif, res.png, res.stats["J"]
"""

from __future__ import annotations

import math
import re
import shutil
from contextlib import ExitStack
from pathlib import Path
from typing import Any

from ...agents.base import Agent
from ...agents.evaluate import evaluate
from ...core.dynamics import BatchedSim
from ...envs.render import FrameRenderer, TrajectoryRecorder, draw_frame, save_trajectory_png
from ...envs.session import episode_stats
from ...tasks import make_task
from ..protocol.loading import load_agent
from ..results.records import eval_seed

__all__ = ["render_episode", "EpisodeRender"]


class EpisodeRender:
    """The files and scores of one rendered episode."""

    def __init__(self, gif: Path, png: Path, mp4: Path | None, stats: dict[str, Any]) -> None:
        self.gif, self.png, self.mp4, self.stats = gif, png, mp4, stats

    def __repr__(self) -> str:
        return f"EpisodeRender(gif={str(self.gif)!r}, png={str(self.png)!r}, mp4={self.mp4 and str(self.mp4)!r})"


class _Frames:
    """The `observe` callback of `evaluate`: records the trails, grabs a frame every `every` steps and the last."""

    def __init__(self, writers: list[tuple[Any, Path]], renderer: FrameRenderer, n_uavs: int, every: int,
                 title: str) -> None:
        self.writers, self.renderer, self.every, self.title = writers, renderer, every, title
        self.trail = TrajectoryRecorder(n_uavs, trail_length=40)
        self.whole = TrajectoryRecorder(n_uavs, trail_length=None)
        self.steps = 0
        self.sim: BatchedSim | None = None

    def _frame(self, sim: BatchedSim) -> None:
        draw_frame(self.renderer.ax, sim, self.trail.trails, title=self.title)
        for writer, _ in self.writers:
            writer.grab_frame()

    def __call__(self, sim: BatchedSim) -> None:
        if self.sim is None:  # after the reset
            self.sim = sim
            self.trail.clear(sim)
            self.whole.clear(sim)
            self._frame(sim)
            return
        self.steps += 1
        self.trail.record(sim)
        self.whole.record(sim)
        if sim.terminated[0] or self.steps % self.every == 0:
            self._frame(sim)


def render_episode(
    agent: Any,
    task_id: str,
    out_dir: str | Path,
    *,
    split: str = "test",
    index: int = 0,
    phase: str = "after",
    seed: int = 0,
    fps: int = 10,
    max_frames: int = 100,
    mp4: bool | None = None,
    dpi: int = 80,
) -> EpisodeRender:
    """Run one episode of `agent` (an `Agent` or an agent reference) on a task; write a GIF and a PNG.

    The GIF (matplotlib's Pillow writer) shows the sensors coloured by AoI and the UAVs with
    their recent trail, one frame every few decisions (at most `max_frames` frames); the PNG
    shows the whole trajectory at the end. An MP4 is written too when `mp4` is true, or when
    it is None and `ffmpeg` is on the PATH. The agent acts exactly as in an evaluation (the
    agent's rng is seeded with the protocol's evaluation seed of `seed`); it is not pre-trained
    or adapted here.
    """
    import matplotlib.animation as animation

    if not isinstance(agent, Agent):
        agent = load_agent(str(agent)).make(seed=seed)
    name = getattr(agent, "name", "") or type(agent).__name__
    task = make_task(task_id, split=split, index=index)
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    stem = f"{_safe(name)}_{_safe(task.task_id)}_{split}{index}"
    gif, png = out / f"{stem}.gif", out / f"{stem}.png"
    want_mp4 = (shutil.which("ffmpeg") is not None) if mp4 is None else bool(mp4)
    mp4_path = out / f"{stem}.mp4" if want_mp4 else None
    every = max(1, math.ceil(task.n_uavs * task.params.max_decisions / max(1, max_frames)))
    title = f"{name}, {task.task_id.removeprefix('uavbench/')} {split}[{index}]"
    renderer = FrameRenderer()
    writers: list[tuple[Any, Path]] = [(animation.PillowWriter(fps=fps), gif)]
    if mp4_path is not None:
        writers.append((animation.FFMpegWriter(fps=fps), mp4_path))
    frames = _Frames(writers, renderer, task.n_uavs, every, title)
    try:
        with ExitStack() as stack:
            for writer, path in writers:
                stack.enter_context(writer.saving(renderer.fig, str(path), dpi))
            evaluate(agent, task.task_id, split, index, episodes=1, seed=eval_seed(seed), phase=phase, bound=False,
                     observe=frames)
    finally:
        renderer.close()
    sim = frames.sim
    assert sim is not None
    stats = dict(episode_stats(sim))
    save_trajectory_png(str(png), sim, frames.whole.trails, title=f"{title}, J = {float(sim.objective[0]):.0f}")
    return EpisodeRender(gif, png, mp4_path, stats)


def _safe(text: str) -> str:
    return re.sub(r"[^A-Za-z0-9_.\-]+", "-", text).strip("-")
