"""Training rewards of the learned references: any entry of `uavbench.REWARDS`, the AoI-drop one by default.

The env's reward is always the paper's eq. 14 and the leaderboard always ranks by J (eq. 9);
what an agent *trains on* is its own choice. Measured on paper-v0 (docs/baselines.md, "Training
reward"), eq. 14 gives PPO no usable signal: once the AoI is large, `eps/(1+AoI)` is nearly
flat, and a policy that collects scores within noise of one that does not. The learned
references therefore train on `"aoi_drop"` by default:

    drop_z = eps1 * (avg_{z-1} + dt_z - avg_z) + eps2 * (max_{z-1} + dt_z - max_z)   (>= 0)
    r_z    = drop_z / (eps1 + eps2) * (T - t_z) / T / 10 s

`drop_z` is the weighted AoI that the packets received during move z removed (without a
reception every AoI grows by exactly `dt_z`, so the bracket is zero). Because each epoch's
cost `eps1 avg + eps2 max` enters J once per later epoch, a drop at time `t_z` lowers J in
proportion to the time left, `T - t_z`: the undiscounted return is, up to a constant and
the near-constant number of epochs, `-J`. The 10 s scale keeps rewards of order 0.1-1.

The rewards themselves live in `uavbench.core.rewards` (the registry `REWARDS`, which every env face
reads its `reward=` from); a learner's config names one (`train_reward`), `DEFAULT_TRAIN_REWARD`
when it does not say. The wrappers that hand an env's reward to a learner default to the env's own
reward (`REWARDS.default`, eq. 14).
"""

from __future__ import annotations

from typing import Any, Mapping

import numpy as np
from numpy.typing import NDArray

from ...core.params import SystemParams
from ...core.rewards import REWARDS, RewardStep, evaluate_reward

__all__ = ["TRAIN_REWARDS", "DEFAULT_TRAIN_REWARD", "TrainingReward", "check_train_reward"]

#: The training rewards an agent may choose: the names of `uavbench.REWARDS`.
TRAIN_REWARDS: tuple[str, ...] = REWARDS.names()
#: What every learned reference trains on unless its config says otherwise (docs/baselines.md, "Training reward").
DEFAULT_TRAIN_REWARD = "aoi_drop"


def check_train_reward(mode: Any, where: str = "train_reward") -> str:
    """`mode` if it names a reward of `uavbench.REWARDS` (None: the env's own), else a ValueError naming `where`."""
    if mode is None:
        return REWARDS.default
    if not isinstance(mode, str) or mode not in REWARDS:
        raise ValueError(f"{where} must be one of {REWARDS.names()}, got {mode!r}")
    return mode


class TrainingReward:
    """Turns the env's per-copy step results into the agent's training reward (see module doc).

    Stateful per copy (the previous epoch's AoI statistics): call `reset()` when the env is
    reset; copies that terminate are reset by `__call__` itself (the next episode starts at
    AoI zero, docs/model.md), so it follows a vector env with autoreset.
    """

    def __init__(self, mode: str | None, params: SystemParams, n_envs: int) -> None:
        self.mode = check_train_reward(mode)
        self.params = params
        self._fn = REWARDS[self.mode]
        self._prev_avg = np.zeros(n_envs)
        self._prev_max = np.zeros(n_envs)
        self._prev_cost = np.zeros(n_envs)

    def reset(self, mask: NDArray[np.bool_] | None = None) -> None:
        """Forget the previous epoch of every copy (or of the copies in `mask`): AoI zero at t = 0."""
        m = slice(None) if mask is None else mask
        self._prev_avg[m] = 0.0
        self._prev_max[m] = 0.0
        self._prev_cost[m] = 0.0

    def __call__(self, env_reward: NDArray[np.floating], info: Mapping[str, Any],
                 terminated: NDArray[np.bool_]) -> NDArray[np.float32]:
        """The training reward of one vector-env step; `info` is the step's info (t, dt, avg_aoi, max_aoi)."""
        if self.mode == REWARDS.default:  # the env's own reward, handed through
            return np.asarray(env_reward, dtype=np.float32)
        paper = np.asarray(env_reward, dtype=np.float64).reshape(-1, 1)
        avg = np.asarray(info["avg_aoi"], dtype=np.float64)
        mx = np.asarray(info["max_aoi"], dtype=np.float64)
        total = np.asarray(info["objective_sum"], dtype=np.float64) if "objective_sum" in info else None
        step = RewardStep(self.params, paper, np.ones(paper.shape, dtype=bool), np.asarray(info["t"], dtype=np.float64),
                          np.asarray(info["dt"], dtype=np.float64), avg, mx, self._prev_avg.copy(),
                          self._prev_max.copy(), None if total is None else total - self._prev_cost)
        reward = evaluate_reward(self._fn, step)[:, 0]
        self._prev_avg[:] = avg
        self._prev_max[:] = mx
        if total is not None:
            self._prev_cost[:] = total
        self.reset(np.asarray(terminated, dtype=bool))
        return reward.astype(np.float32)
