"""The batched Gymnasium face: one policy on many single-UAV copies, stepped by one `BatchedSim`."""

from __future__ import annotations

import dataclasses
from typing import Any, Sequence

import numpy as np
from gymnasium import spaces
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space
from numpy.typing import ArrayLike

from ..core.dynamics import BatchedSim
from ..core.grid import N_MOVES, validate_positions
from ..core.macro import MacroFlight
from ..core.observe import make_observer
from ..core.rewards import RewardTracker
from .config import resolve_scenario
from .session import hidden_sim

__all__ = ["AoIVectorEnv"]

_AUTORESET_NAMES = {"next_step": AutoresetMode.NEXT_STEP, "same_step": AutoresetMode.SAME_STEP}


class AoIVectorEnv(VectorEnv):
    """`num_envs` single-UAV copies of the AoI problem, vectorised over the NumPy core.

    Every copy has the observation, reward (`reward=`, a name in `uavbench.REWARDS` or a callable) and
    episode end of `AoIEnv`. The copies may share
    one sensor map (the keyword arguments of `AoIEnv`) or each have their own (`layouts`: a
    sequence of `num_envs` (N, 2) arrays with the same N, e.g. several tasks of one family).

    Autoreset follows Gymnasium's modes (`autoreset_mode`): `"next_step"` (Gymnasium's default:
    the step after a termination resets that copy, ignoring its action, and returns reward 0) or
    `"same_step"` (the copy is reset in the step that terminates it; the final observation and
    info are in `infos["final_obs"]` and `infos["final_info"]`, masked by `infos["_final_obs"]`).
    Episode statistics of a terminated copy are in `infos["episode"]` (arrays masked by
    `infos["_episode"]`). The dynamics are deterministic; `seed` only seeds the action space.

    Information model: a `-v1` task (or `priors`, one deployment map per copy beside `layouts`)
    runs the "discover" model of docs/model.md, as the scalar envs do: `sim` is refused and
    `knowledge` shows what agents may know.
    """

    metadata = {"render_modes": [], "autoreset_mode": AutoresetMode.NEXT_STEP}

    def __init__(
        self,
        num_envs: int = 1,
        *,
        layouts: Sequence[ArrayLike] | None = None,
        priors: Sequence[ArrayLike] | None = None,
        autoreset_mode: str | AutoresetMode = AutoresetMode.NEXT_STEP,
        **kwargs: Any,
    ) -> None:
        if isinstance(num_envs, bool) or not isinstance(num_envs, (int, np.integer)) or num_envs < 1:
            raise ValueError(f"num_envs must be an int >= 1, got {num_envs!r}")
        if kwargs.get("n_uavs", 1) != 1:
            raise ValueError("AoIVectorEnv is single-UAV: use uavbench.parallel_env(n_uavs=...) for a fleet")
        kwargs.pop("n_uavs", None)
        if kwargs.get("render_mode") is not None:
            raise ValueError("AoIVectorEnv does not render; render a single uavbench env instead")
        mode = _AUTORESET_NAMES.get(autoreset_mode, autoreset_mode) if isinstance(autoreset_mode, str) else autoreset_mode
        try:
            mode = AutoresetMode(mode)
        except ValueError:
            mode = None
        if mode not in (AutoresetMode.NEXT_STEP, AutoresetMode.SAME_STEP):
            raise ValueError(f"autoreset_mode must be 'next_step' or 'same_step' (or an AutoresetMode), got {autoreset_mode!r}")
        self.metadata = {**self.metadata, "autoreset_mode": mode}
        if layouts is not None:
            if "sensor_positions" in kwargs or "task" in kwargs or "n_sensors" in kwargs:
                raise TypeError("give either layouts=... or sensor_positions/task/n_sensors, not both")
            scenario = resolve_scenario(n_uavs=1, sensor_positions=layouts[0], **kwargs)
            if len(layouts) != num_envs:
                raise ValueError(f"layouts holds {len(layouts)} maps, expected num_envs = {num_envs}")
            maps = [validate_positions(lay, scenario.params, name=f"layouts[{i}]") for i, lay in enumerate(layouts)]
            if priors is not None and len(priors) != num_envs:
                raise ValueError(f"priors holds {len(priors)} maps, expected num_envs = {num_envs}")
            prior_maps = None if priors is None else list(priors)
        else:
            if priors is not None:
                raise TypeError("priors=... goes with layouts=...; a task brings its own prior")
            scenario = resolve_scenario(n_uavs=1, **kwargs)
            maps = [scenario.positions] * int(num_envs)
            prior_maps = None if scenario.prior is None else [scenario.prior] * int(num_envs)
        self._truth = scenario if prior_maps is None else dataclasses.replace(scenario, prior=np.asarray(prior_maps[0]))
        self.scenario = self._truth.public()
        self.params = scenario.params
        self.num_envs = int(num_envs)
        self._sim = BatchedSim(maps, scenario.params, n_uavs=1, priors=prior_maps)
        self._observer = make_observer(self._sim, scenario.obs_mode)
        self._macro = MacroFlight(self._sim, scenario.cell_mask) if scenario.action_mode == "cell" else None
        self._n_actions = N_MOVES if self._macro is None else self._macro.n_actions
        self._reward = RewardTracker(scenario.reward, scenario.params, self.num_envs)
        low, high = self._observer.low_high()
        self.single_observation_space = spaces.Box(low, high, dtype=np.float32)
        self.single_action_space = spaces.Discrete(self._n_actions)
        self.observation_space = batch_space(self.single_observation_space, self.num_envs)
        self.action_space = batch_space(self.single_action_space, self.num_envs)
        self.render_mode = None
        self._actions = np.zeros((self.num_envs, 1), dtype=np.int64)
        self._pending_reset = np.zeros(self.num_envs, dtype=bool)
        self._started = False

    @property
    def sim(self) -> BatchedSim:
        """The underlying `BatchedSim`; read it, never write it. Refused under the "discover" model."""
        return hidden_sim(self._sim, self._truth)

    @property
    def knowledge(self):
        """What an agent may know now of every copy (`uavbench.core.belief.KnowledgeView`)."""
        return self._sim.knowledge()

    def reset(self, *, seed: int | Sequence[int] | None = None, options: dict | None = None):
        if seed is not None:
            first = seed if isinstance(seed, (int, np.integer)) else seed[0]
            self.action_space.seed(int(first))
            self._np_random_seed = int(first)
        mask = None
        if options is not None and "reset_mask" in options:
            mask = np.asarray(options["reset_mask"], dtype=bool)
            if mask.shape != (self.num_envs,):
                raise ValueError(f"options['reset_mask'] must have shape ({self.num_envs},), got {mask.shape}")
            if not self._started and not mask.all():
                raise ValueError("the first reset must reset every copy")
        self._sim.reset(mask)
        self._reward.reset(mask)
        if self._macro is not None:
            self._macro.reset(mask)
        self._pending_reset[:] = False if mask is None else self._pending_reset & ~mask
        self._started = True
        return self._observer()[:, 0].copy(), self._mask_infos()

    def _mask_infos(self) -> dict[str, Any]:
        """`{"action_mask": (B, C*C) int8, "_action_mask": all True}` with cell actions, else `{}`."""
        if self._macro is None:
            return {}
        return {"action_mask": self._macro.action_masks()[:, 0].astype(np.int8),
                "_action_mask": np.ones(self.num_envs, dtype=bool)}

    def step(self, actions: ArrayLike):
        if not self._started:
            raise RuntimeError("step() called before reset(): call reset() first")
        a = np.asarray(actions)
        if a.shape != (self.num_envs,):
            raise ValueError(f"actions must have shape ({self.num_envs},), got {a.shape}")
        top = self._n_actions - 1
        if a.dtype.kind not in "iu":
            raise TypeError(f"actions must be integers in 0..{top}, got dtype {a.dtype}")
        if ((a < 0) | (a > top)).any():
            i = int(np.flatnonzero((a < 0) | (a > top))[0])
            raise ValueError(f"actions[{i}] must be in 0..{top}, got {a[i]}")
        sim = self._sim
        next_step = self.metadata["autoreset_mode"] == AutoresetMode.NEXT_STEP
        resetting = self._pending_reset.copy() if next_step else None
        if self._macro is not None:
            return self._step_cells(a, resetting)
        if next_step and resetting.any():
            sim.reset(resetting)
            self._reward.reset(resetting)
        self._actions[:, 0] = a
        result = sim.step(self._actions, validate=False)
        rewards = self._reward(sim, result.reward)[:, 0].copy()
        terminated = result.terminated.copy()
        if next_step and resetting.any():
            # Copies reset at this step ran their first move from t = 0; Gymnasium's next-step
            # convention returns the reset observation instead, so undo that move.
            sim.reset(resetting)
            self._reward.reset(resetting)
            rewards[resetting] = 0.0
            terminated[resetting] = False
        return self._finish(rewards, terminated, result.out_of_bounds[:, 0])

    def _step_cells(self, a: np.ndarray, resetting: np.ndarray | None):
        """One flight of every copy (cell actions); copies to reset (next-step mode) only reset."""
        sim, macro = self._sim, self._macro
        active = np.ones(self.num_envs, dtype=bool) if resetting is None else ~resetting
        if resetting is not None and resetting.any():
            sim.reset(resetting)
            macro.reset(resetting)
            self._reward.reset(resetting)
        self._actions[:, 0] = a
        result = macro.step(self._actions, active=active)
        paid = self._reward(sim, result.reward, ended=macro.deciding, dt=result.dt)
        rewards = np.where(active, paid[:, 0], 0.0)
        terminated = result.terminated & active
        return self._finish(rewards, terminated, np.zeros(self.num_envs, dtype=bool))

    def _finish(self, rewards: np.ndarray, terminated: np.ndarray, out_of_bounds: np.ndarray):
        """Infos, episode statistics and the autoreset of the step's terminated copies."""
        sim = self._sim
        next_step = self.metadata["autoreset_mode"] == AutoresetMode.NEXT_STEP
        infos = self._infos(out_of_bounds)
        if terminated.any():
            infos["episode"] = self._episode_stats()
            infos["_episode"] = terminated.copy()
        obs = self._observer()[:, 0].copy()
        if next_step:
            self._pending_reset = terminated.copy()
        elif terminated.any():
            infos["final_obs"] = obs
            infos["_final_obs"] = terminated.copy()
            infos["final_info"] = {**self._infos(out_of_bounds), "episode": infos["episode"],
                                   "_episode": terminated.copy()}
            infos["_final_info"] = terminated.copy()
            sim.reset(terminated)
            self._reward.reset(terminated)
            if self._macro is not None:
                self._macro.reset(terminated)
            obs = self._observer()[:, 0].copy()
        infos.update(self._mask_infos())
        truncated = np.zeros(self.num_envs, dtype=bool)
        return obs, rewards, terminated, truncated, infos

    def _infos(self, out_of_bounds) -> dict[str, Any]:
        """Per-copy step information as batched arrays (as `AoIEnv`'s info, one entry per copy)."""
        sim = self._sim
        every = np.ones(self.num_envs, dtype=bool)
        infos: dict[str, Any] = {
            "t": sim.t.copy(), "dt": sim.dt.copy(), "avg_aoi": sim.avg_aoi, "max_aoi": sim.max_aoi,
            "objective_sum": sim.objective_sum.copy(),
            "out_of_bounds": np.array(out_of_bounds, dtype=bool),
        }
        infos.update({f"_{key}": every for key in list(infos)})
        return infos

    def _episode_stats(self) -> dict[str, Any]:
        sim = self._sim
        return {
            "J": sim.objective.copy(),
            "time_avg_aoi": sim.time_avg_aoi.copy(),
            "time_max_aoi": sim.time_max_aoi.copy(),
            "moves": sim.moves[:, 0].copy(),
            "out_of_area_moves": sim.oob_moves[:, 0].copy(),
            "decision_epochs": sim.steps.copy(),
        }

    def close_extras(self, **kwargs: Any) -> None:
        pass
