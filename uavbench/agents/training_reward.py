"""Training rewards of the learned references: the paper's eq. 14, or the AoI-drop reward aligned with J.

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
"""

from __future__ import annotations

from typing import Any, Mapping

import numpy as np
from numpy.typing import NDArray

from ..core.params import SystemParams

__all__ = ["TRAIN_REWARDS", "TrainingReward", "check_train_reward"]

#: The training rewards an agent may choose.
TRAIN_REWARDS: tuple[str, ...] = ("paper", "aoi_drop")
_SCALE_S = 10.0


def check_train_reward(mode: Any, where: str = "train_reward") -> str:
    """`mode` if it names a training reward, else a ValueError naming `where` and the choices."""
    if mode not in TRAIN_REWARDS:
        raise ValueError(f"{where} must be one of {TRAIN_REWARDS}, got {mode!r}")
    return str(mode)


class TrainingReward:
    """Turns the env's per-copy step results into the agent's training reward (see module doc).

    Stateful per copy (the previous epoch's AoI statistics): call `reset()` when the env is
    reset; copies that terminate are reset by `__call__` itself (the next episode starts at
    AoI zero, docs/model.md), so it follows a vector env with autoreset.
    """

    def __init__(self, mode: str, params: SystemParams, n_envs: int) -> None:
        self.mode = check_train_reward(mode)
        self.params = params
        self._w1, self._w2 = float(params.weight_avg_aoi), float(params.weight_max_aoi)
        self._prev_avg = np.zeros(n_envs)
        self._prev_max = np.zeros(n_envs)

    def reset(self, mask: NDArray[np.bool_] | None = None) -> None:
        """Forget the previous epoch of every copy (or of the copies in `mask`): AoI zero at t = 0."""
        if mask is None:
            self._prev_avg[:] = 0.0
            self._prev_max[:] = 0.0
        else:
            self._prev_avg[mask] = 0.0
            self._prev_max[mask] = 0.0

    def __call__(self, env_reward: NDArray[np.floating], info: Mapping[str, Any],
                 terminated: NDArray[np.bool_]) -> NDArray[np.float32]:
        """The training reward of one vector-env step; `info` is the step's info (t, dt, avg_aoi, max_aoi)."""
        if self.mode == "paper":
            return np.asarray(env_reward, dtype=np.float32)
        avg = np.asarray(info["avg_aoi"], dtype=np.float64)
        mx = np.asarray(info["max_aoi"], dtype=np.float64)
        dt = np.asarray(info["dt"], dtype=np.float64)
        t = np.asarray(info["t"], dtype=np.float64)
        w1, w2 = self._w1, self._w2
        drop = w1 * (self._prev_avg + dt - avg) + w2 * (self._prev_max + dt - mx)
        drop = np.maximum(drop, 0.0)  # rounding: without a reception the bracket is zero
        horizon = self.params.horizon_s
        left = np.clip(horizon - t, 0.0, None) / horizon
        reward = drop / (w1 + w2) * left / _SCALE_S
        self._prev_avg[:] = avg
        self._prev_max[:] = mx
        self.reset(np.asarray(terminated, dtype=bool))
        return reward.astype(np.float32)
