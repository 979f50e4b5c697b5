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
from ..core.grid import N_MOVES
from ..core.macro import MacroFlight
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

_READY_MASK = np.ones(N_MOVES, dtype=np.int8)
_BUSY_MASK = np.zeros(N_MOVES, dtype=np.int8)
_BUSY_MASK[PLACEHOLDER_ACTION] = 1


def check_action(action: Any, who: str, n: int = N_MOVES) -> int:
    """Return `action` as an int in 0..n-1, or raise a TypeError/ValueError naming `who`.

    `n` is the number of actions: 4 moves (step mode) or the C*C cells (cell mode)."""
    if type(action) is int and 0 <= action < n:  # the common case, first
        return action
    top = f"0..{n - 1}"
    if isinstance(action, np.ndarray):
        if action.shape not in ((), (1,)):
            raise ValueError(f"action of {who} must be a single integer in {top}, got an array of shape {action.shape}")
        action = action.reshape(()).item()
    if isinstance(action, (bool, np.bool_)):
        raise TypeError(f"action of {who} must be an integer in {top}, got bool {action!r}")
    if isinstance(action, (float, np.floating)):
        if math.isnan(action):
            raise ValueError(f"action of {who} is NaN; expected an integer in {top}")
        if not float(action).is_integer():
            raise TypeError(f"action of {who} must be an integer in {top}, got {action!r}")
        action = int(action)
    if not isinstance(action, (int, np.integer)):
        raise TypeError(f"action of {who} must be an integer in {top}, got {type(action).__name__} {action!r}")
    if not 0 <= int(action) < n:
        what = "(up, down, left, right)" if n == N_MOVES else "(a target cell, row * C + col; action_mode='cell')"
        raise ValueError(f"action of {who} must be in {top} {what}, got {int(action)}")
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
    """A single-copy simulator with its observer, trail recorder and renderer.

    With `scenario.action_mode == "cell"` its actions are target cells, flown by a `MacroFlight`
    over the same simulator; `ready` then means "deciding" (the UAV's flight has ended)."""

    def __init__(self, scenario: Scenario, *, trail_length: int | None = 60) -> None:
        self.scenario = scenario
        priors = None if scenario.prior is None else [scenario.prior]
        self.sim = BatchedSim([scenario.positions], scenario.params, n_uavs=scenario.n_uavs, priors=priors)
        self.macro = MacroFlight(self.sim, scenario.cell_mask) if scenario.action_mode == "cell" else None
        self.n_actions = N_MOVES if self.macro is None else self.macro.n_actions
        self._masks: NDArray[np.int8] | None = None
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
        if self.macro is not None:
            self.macro.reset()
            self._masks = self.macro.action_masks()[0].astype(np.int8)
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

    def step(self, actions: NDArray[np.int64], names: list[str] | None = None) -> NDArray[np.float32]:
        """Advance by one decision epoch with actions (K,) checked for range; cell actions are checked
        against the deciding UAVs' masks here (errors name `names[k]`)."""
        if self._done:
            raise RuntimeError("step() called after the episode terminated (t >= T): call reset()")
        if not self.started:
            raise RuntimeError("step() called before reset(): call reset() first")
        self._actions[0] = actions
        sim = self.sim
        if self.macro is None:
            result = sim.step(self._actions, validate=False)
            reward, oob, ready = result.reward, result.out_of_bounds, sim.ready
            t0 = None
        else:
            t0 = sim.t.item(0)
            macro = self.macro.step(self._actions, names=names, after_move=self._record_path)
            reward, oob, ready = macro.reward, np.zeros_like(sim.ready), self.macro.deciding
        # Python scalars and lists read once per step (B = 1: `tolist()[0]` is one call, not a view and a call);
        # the snapshot is shared by every agent's info.
        t = sim.t.item(0)
        dt = sim.dt.item(0) if t0 is None else t - t0
        self._shared = {"t": t, "dt": dt, "avg_aoi": t - sim.sum_gen_time.item(0) / sim.n_sensors,
                        "max_aoi": t - sim.min_gen_time.item(0)}
        self._done = sim.terminated.item(0)
        self.last_dt = dt
        if self.macro is None:
            self.last_reward = self.reward(sim, reward).tolist()[0]
        else:
            self.last_reward = self.reward(sim, reward, ended=ready, dt=np.array([dt])).tolist()[0]
        self.last_oob = oob.tolist()[0]
        self._ready = ready.tolist()[0]
        if self.macro is None:
            self._record_path()
        else:
            self._masks = self.macro.action_masks()[0].astype(np.int8)
        return self.observer()[0]

    def _record_path(self) -> None:
        for path, cell in zip(self.full_path, self.sim.uav_cell.tolist()[0]):
            if path[-1] != cell:
                path.append(cell)

    def info(self, k: int, flat: bool = False) -> dict[str, Any]:
        """UAV `k`'s info. `flat`: the same scalar keys at every step, the episode statistics so far
        as `episode_<name>` (what tensor-based libraries need), instead of `"episode"` at the end."""
        ready = self._ready[k]
        if self._masks is not None:
            mask = self._masks[k].copy()
        else:
            mask = _READY_MASK.copy() if ready else _BUSY_MASK.copy()
        info: dict[str, Any] = {**self._shared, "out_of_bounds": self.last_oob[k], "ready": ready, "action_mask": mask}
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
