"""One copy of the simulator as the scalar envs see it: action checks, infos, episode statistics.

The PettingZoo and Gymnasium faces both drive a `SimSession`, which drives a `BatchedSim`
with B = 1; there is no second implementation of the dynamics.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ..core.belief import KnowledgeView
from ..core.dynamics import BatchedSim
from ..core.observe import make_observer
from ..core.rewards import RewardTracker
from .config import Scenario
from .render import FrameRenderer, save_trajectory_png

__all__ = ["SimSession", "SessionViews", "episode_stats", "check_action", "hidden_sim", "HiddenMapError",
           "PLACEHOLDER_ACTION",
           "EPISODE_PREFIX"]

#: The one action a busy UAV's `action_mask` allows. The env ignores a busy UAV's action whatever it
#: is; a mask with one allowed entry (not all zeros) keeps masked policies (TorchRL, BenchMARL,
#: RLlib) well defined: they draw it with probability 1, so a busy step carries no policy gradient.
PLACEHOLDER_ACTION = 0

#: With `flat_info=True` the episode statistics so far are in the info as `episode_<name>`.
EPISODE_PREFIX = "episode_"

_READY_MASK = np.ones(4, dtype=np.int8)
_BUSY_MASK = np.zeros(4, dtype=np.int8)
_BUSY_MASK[PLACEHOLDER_ACTION] = 1


def check_action(action: Any, who: str) -> int:
    """Return `action` as an int in 0..3, or raise a TypeError/ValueError naming `who`."""
    if type(action) is int and 0 <= action <= 3:  # the common case, first
        return action
    if isinstance(action, np.ndarray):
        if action.shape not in ((), (1,)):
            raise ValueError(f"action of {who} must be a single integer in 0..3, got an array of shape {action.shape}")
        action = action.reshape(()).item()
    if isinstance(action, (bool, np.bool_)):
        raise TypeError(f"action of {who} must be an integer in 0..3, got bool {action!r}")
    if isinstance(action, (float, np.floating)):
        if math.isnan(action):
            raise ValueError(f"action of {who} is NaN; expected an integer in 0..3")
        if not float(action).is_integer():
            raise TypeError(f"action of {who} must be an integer in 0..3, got {action!r}")
        action = int(action)
    if not isinstance(action, (int, np.integer)):
        raise TypeError(f"action of {who} must be an integer in 0..3, got {type(action).__name__} {action!r}")
    if not 0 <= int(action) <= 3:
        raise ValueError(f"action of {who} must be in 0..3 (up, down, left, right), got {int(action)}")
    return int(action)


class HiddenMapError(PermissionError):
    """Raised when code asks an env of the "discover" information model for its simulator (the true map)."""


def hidden_sim(sim: BatchedSim, scenario: Scenario) -> BatchedSim:
    """`sim`, unless the scenario hides its true map ("discover"): then a `HiddenMapError` saying what to read."""
    if scenario.prior is not None:
        raise HiddenMapError(
            "this env runs the 'discover' information model: its simulator holds the true post-disaster map, "
            "which agents learn only by sensing; read env.knowledge (deployment map, belief, UAVs, generation "
            "times) or env.episode_stats() instead"
        )
    return sim


class SessionViews:
    """The `sim` and `knowledge` properties of the scalar envs (PettingZoo and Gymnasium), over `self._session`."""

    _session: "SimSession"

    @property
    def sim(self) -> BatchedSim:
        """The underlying `BatchedSim` (B = 1); read it, never write it. Under the "discover" information
        model it holds the true map, so it is not handed out: read `knowledge` instead."""
        return hidden_sim(self._session.sim, self._session.scenario)

    @property
    def knowledge(self) -> KnowledgeView:
        """What an agent may know now (`uavbench.core.belief.KnowledgeView`, B = 1): the clock, the UAVs,
        the sensors' generation times, the deployment map and the belief."""
        return self._session.sim.knowledge()


def episode_stats(sim: BatchedSim, b: int = 0) -> dict[str, float | int]:
    """The statistics of copy `b`'s episode so far: objective J, time-averaged AoI, moves."""
    return {
        "J": float(sim.objective[b]),
        "time_avg_aoi": float(sim.time_avg_aoi[b]),
        "time_max_aoi": float(sim.time_max_aoi[b]),
        "moves": int(sim.moves[b].sum()),
        "out_of_area_moves": int(sim.oob_moves[b].sum()),
        "decision_epochs": int(sim.steps[b]),
        "t_end": float(sim.t[b]),
    }


class SimSession:
    """A single-copy simulator with its observer, trail recorder and renderer."""

    def __init__(self, scenario: Scenario, *, trail_length: int | None = 60) -> None:
        self.scenario = scenario
        priors = None if scenario.prior is None else [scenario.prior]
        self.sim = BatchedSim([scenario.positions], scenario.params, n_uavs=scenario.n_uavs, priors=priors)
        self.observer = make_observer(self.sim, scenario.obs_mode)
        self.reward = RewardTracker(scenario.reward, scenario.params, 1)
        self.trail_length = trail_length
        self.full_path: list[list[int]] = [[] for _ in range(scenario.n_uavs)]
        self._renderer: FrameRenderer | None = None
        self._actions = np.zeros((1, scenario.n_uavs), dtype=np.int64)
        self.started = False
        self._done = False
        self.last_dt = 0.0
        self.last_reward: list[float] = [0.0] * scenario.n_uavs
        self.last_oob: list[bool] = [False] * scenario.n_uavs
        self._ready: list[bool] = [True] * scenario.n_uavs
        self._shared: dict[str, float] = {}

    @property
    def done(self) -> bool:
        """Whether the episode has terminated (the last epoch reached or passed T)."""
        return self._done

    def reset(self) -> NDArray[np.float32]:
        self.sim.reset()
        self.reward.reset()
        self.started = True
        self._done = False
        k = self.scenario.n_uavs
        self._shared = {"t": 0.0, "dt": 0.0, "avg_aoi": 0.0, "max_aoi": 0.0}
        self.last_dt = 0.0
        self.last_reward = [0.0] * k
        self.last_oob = [False] * k
        self._ready = [True] * k
        self.full_path = [[int(c)] for c in self.sim.uav_cell[0]]
        return self.observer()[0]

    @property
    def ready(self) -> list[bool]:
        """Which UAVs decide at the current epoch."""
        return self._ready

    @property
    def trails(self) -> list[list[int]]:
        """The last `trail_length` cells of every UAV's path (the whole path when None)."""
        n = self.trail_length
        return [path if n is None else path[-n:] for path in self.full_path]

    def step(self, actions: NDArray[np.int64]) -> NDArray[np.float32]:
        """Advance by one decision epoch with already checked actions (K,)."""
        if self._done:
            raise RuntimeError("step() called after the episode terminated (t >= T): call reset()")
        if not self.started:
            raise RuntimeError("step() called before reset(): call reset() first")
        self._actions[0] = actions
        sim = self.sim
        result = sim.step(self._actions, validate=False)
        # Python scalars and lists read once per step (B = 1: `tolist()[0]` is one call, not a view and a call);
        # the snapshot is shared by every agent's info.
        t = sim.t.item(0)
        dt = sim.dt.item(0)
        self._shared = {"t": t, "dt": dt, "avg_aoi": t - sim.sum_gen_time.item(0) / sim.n_sensors,
                        "max_aoi": t - sim.min_gen_time.item(0)}
        self._done = sim.terminated.item(0)
        self.last_dt = dt
        self.last_reward = self.reward(sim, result.reward).tolist()[0]
        self.last_oob = result.out_of_bounds.tolist()[0]
        self._ready = sim.ready.tolist()[0]
        for path, cell in zip(self.full_path, sim.uav_cell.tolist()[0]):
            if path[-1] != cell:
                path.append(cell)
        return self.observer()[0]

    def info(self, k: int, flat: bool = False) -> dict[str, Any]:
        """UAV `k`'s info. `flat`: the same scalar keys at every step, the episode statistics so far
        as `episode_<name>` (what tensor-based libraries need), instead of `"episode"` at the end."""
        ready = self._ready[k]
        info: dict[str, Any] = {**self._shared, "out_of_bounds": self.last_oob[k], "ready": ready,
                                "action_mask": _READY_MASK.copy() if ready else _BUSY_MASK.copy()}
        if flat:
            for name, value in episode_stats(self.sim).items():
                info[EPISODE_PREFIX + name] = value
        elif self._done:
            info["episode"] = episode_stats(self.sim)
        return info

    # ------------------------------------------------------------------ pictures
    def render(self, render_mode: str | None, title: str | None = None) -> NDArray[np.uint8] | None:
        if render_mode is None:
            import warnings

            warnings.warn("render() called with render_mode=None: pass render_mode='rgb_array' or 'human'", stacklevel=3)
            return None
        if not self.started:
            raise RuntimeError("render() called before reset()")
        if self._renderer is None:
            self._renderer = FrameRenderer(human=render_mode == "human")
        if render_mode == "human":
            self._renderer.show(self.sim, self.trails, title)
            return None
        return self._renderer.rgb(self.sim, self.trails, title)

    def save_trajectory(self, path: str, title: str | None = None, *, full: bool = True) -> None:
        """Save a PNG of the current state with the whole path flown (or the recent trail)."""
        if not self.started:
            raise RuntimeError("save_trajectory() called before reset()")
        trails = self.full_path if full else self.trails
        save_trajectory_png(path, self.sim, trails, title)

    def close(self) -> None:
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None
