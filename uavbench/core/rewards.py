"""The rewards an env may hand out, by name: `REWARDS`, eq. 14 by default; a reward never changes J.

    >>> import uavbench
    >>> uavbench.REWARDS.names()
    ('aoi_cost', 'aoi_drop', 'paper')
    >>> env = uavbench.parallel_env(task="uavbench/paper-v0", reward="aoi_drop")
    >>> env = uavbench.parallel_env(task="uavbench/paper-v0", reward=lambda step: -step.avg_aoi)

A reward is a function of one `RewardStep` (what one simulator step did, per copy and per UAV)
returning anything that broadcasts to (B, K): a scalar, a (B,) array per copy (given to every UAV of
the copy, as `[:, None]`), or (B, K). It is computed beside the simulator, from its results, so the
dynamics, the objective J and every score are the same whatever the reward (docs/model.md).

- `"paper"` (the default): the paper's eq. 14, the kernel's own per-UAV reward
  `eps1 / (1 + avg AoI) + eps2 / (1 + max AoI)` for each UAV whose move ends, `-e` for a move that
  tried to leave the area, 0 for a busy UAV.
- `"aoi_drop"`: the weighted AoI the epoch's receptions removed, scaled by the time left
  (`uavbench.agents.training.training_reward` derives it): its undiscounted return is, up to a constant,
  `-J`. The same for every UAV of a copy (a team reward).
- `"aoi_cost"`: minus the J cost (`eps1 avg + eps2 max`) of the step's epochs, scaled: an episode
  sums to minus J times its epoch count (exact; m is nearly constant). Read per flight under cell
  actions its immediate part charges a flight for its duration, where `aoi_drop` pays for what it
  collects (docs/agents.md, "Library learners on cell actions"). A team reward.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Callable, Iterator, Mapping, Union

import numpy as np
from numpy.typing import NDArray

from .params import SystemParams

__all__ = ["RewardStep", "RewardFn", "RewardRegistry", "REWARDS", "DEFAULT_REWARD", "paper_reward",
           "aoi_drop_reward", "AOI_DROP_SCALE_S"]

#: The time scale of the AoI-drop reward: rewards of order 0.1-1 on the paper's tasks.
AOI_DROP_SCALE_S = 10.0


@dataclass(frozen=True)
class RewardStep:
    """What one simulator step did, as a reward reads it: B copies, K UAVs; arrays are read-only views."""

    params: SystemParams
    paper: NDArray[np.float64]
    """(B, K) eq. 14 of each UAV whose move ended at this epoch (`-e` after an out-of-area try, 0 when busy)."""
    ended: NDArray[np.bool_]
    """(B, K) which UAVs' moves ended at this epoch (they decide next)."""
    t: NDArray[np.float64]
    """(B,) the new epoch's time, s."""
    dt: NDArray[np.float64]
    """(B,) the time since the previous epoch, s."""
    avg_aoi: NDArray[np.float64]
    """(B,) the mean AoI over the sensors at the new epoch, s."""
    max_aoi: NDArray[np.float64]
    """(B,) the largest AoI at the new epoch, s."""
    prev_avg_aoi: NDArray[np.float64]
    """(B,) the mean AoI at the previous epoch (0 after a reset)."""
    prev_max_aoi: NDArray[np.float64]
    """(B,) the largest AoI at the previous epoch (0 after a reset)."""
    cost: "NDArray[np.float64] | None" = None
    """(B,) what this step added to J's numerator: `eps1 avg + eps2 max` summed over its epochs within T."""


RewardFn = Callable[[RewardStep], Any]
"""A reward: a `RewardStep` in, anything that broadcasts to (B, K) out."""


def paper_reward(step: RewardStep) -> NDArray[np.float64]:
    """The paper's eq. 14 per UAV (the kernel's own reward)."""
    return step.paper


def aoi_drop_reward(step: RewardStep) -> NDArray[np.float64]:
    """The weighted AoI drop of the epoch, `>= 0`, scaled by the share of the horizon left, per copy (B, 1)."""
    p = step.params
    w1, w2 = float(p.weight_avg_aoi), float(p.weight_max_aoi)
    drop = w1 * (step.prev_avg_aoi + step.dt - step.avg_aoi) + w2 * (step.prev_max_aoi + step.dt - step.max_aoi)
    drop = np.maximum(drop, 0.0)  # rounding: without a reception the bracket is zero
    horizon = p.horizon_s
    left = np.clip(horizon - step.t, 0.0, None) / horizon
    return (drop / (w1 + w2) * left / AOI_DROP_SCALE_S)[:, None]


def aoi_cost_reward(step: RewardStep) -> NDArray[np.float64]:
    """Minus the J cost of the step's epochs, per copy (B, 1), scaled so that an episode sums to
    `-10 m J / ((eps1 + eps2) T max_decisions)`: exactly -J times the epoch count m, up to the scale."""
    p = step.params
    scale = 10.0 / ((p.weight_avg_aoi + p.weight_max_aoi) * p.horizon_s * p.max_decisions)
    return (-np.asarray(step.cost) * scale)[:, None]


class RewardRegistry(Mapping[str, RewardFn]):
    """Rewards by name; registering a name twice is an error, an unknown name a ValueError listing the names."""

    def __init__(self, default: str) -> None:
        self._fns: dict[str, RewardFn] = {}
        self.default = default
        """The name an env uses when given no `reward`."""

    def register(self, name: str, fn: RewardFn) -> None:
        """Add the reward `fn` under `name`."""
        if not isinstance(name, str) or not name:
            raise ValueError(f"a reward name must be a non-empty string, got {name!r}")
        if name in self._fns:
            raise ValueError(f"reward {name!r} is already registered")
        if not callable(fn):
            raise TypeError(f"reward {name!r} must be callable, got {type(fn).__name__}")
        self._fns[name] = fn

    def names(self) -> tuple[str, ...]:
        """The registered names, sorted."""
        return tuple(sorted(self._fns))

    def __getitem__(self, name: str) -> RewardFn:
        try:
            return self._fns[name]
        except (KeyError, TypeError):
            raise ValueError(f"unknown reward {name!r}; registered rewards: {', '.join(self.names())} "
                             "(or pass a callable of a RewardStep)") from None

    def __iter__(self) -> Iterator[str]:
        return iter(self.names())

    def __len__(self) -> int:
        return len(self._fns)

    def __contains__(self, name: object) -> bool:
        return name in self._fns

    def resolve(self, reward: "Union[str, RewardFn, None]") -> tuple[str, RewardFn]:
        """(name, function) of `reward`: a registered name, a callable (named by its `__name__`), or None (the default)."""
        if reward is None:
            reward = self.default
        if isinstance(reward, str):
            return reward, self[reward]
        if callable(reward):
            return getattr(reward, "__name__", type(reward).__name__), reward
        raise TypeError(f"reward must be a registered name ({', '.join(self.names())}) or a callable, "
                        f"got {type(reward).__name__}")


def evaluate_reward(fn: RewardFn, step: RewardStep) -> NDArray[np.float64]:
    """`fn(step)` broadcast to a new (B, K) float64 array (a scalar or a (B,) array per copy is spread out)."""
    b, k = step.paper.shape
    value = np.asarray(fn(step), dtype=np.float64)
    if value.ndim == 1 and value.shape == (b,):
        value = value[:, None]
    try:
        return np.array(np.broadcast_to(value, (b, k)), dtype=np.float64)
    except ValueError:
        raise ValueError(f"a reward must broadcast to (B, K) = ({b}, {k}) (a scalar, (B,) or (B, K)), "
                         f"got shape {value.shape}") from None


class RewardTracker:
    """An env's reward after each step of its simulator, with the previous epoch's AoI the reward may read.

    With the default eq. 14 it hands out the kernel's own reward unchanged (no copy is computed).
    Call `reset(mask)` whenever the env resets copies of its simulator (the AoI starts at zero).
    """

    def __init__(self, reward: "Union[str, RewardFn, None]", params: SystemParams, n_envs: int) -> None:
        self.name, self.fn = REWARDS.resolve(reward)
        self.params = params
        self.native = self.fn is paper_reward
        """True when the reward is the kernel's own (eq. 14): `__call__` returns the step's reward as is."""
        self._prev_avg = np.zeros(n_envs)
        self._prev_max = np.zeros(n_envs)
        self._prev_cost = np.zeros(n_envs)

    def reset(self, mask: "NDArray[np.bool_] | None" = None) -> None:
        """Forget the previous epoch of every copy (or of those in `mask`)."""
        if mask is None:
            self._prev_avg[:] = 0.0
            self._prev_max[:] = 0.0
            self._prev_cost[:] = 0.0
        else:
            self._prev_avg[mask] = 0.0
            self._prev_max[mask] = 0.0
            self._prev_cost[mask] = 0.0

    def __call__(self, sim: Any, step_reward: NDArray[np.float64], *, ended: NDArray[np.bool_] | None = None,
                 dt: NDArray[np.float64] | None = None) -> NDArray[np.float64]:
        """The (B, K) reward of the step `sim` just took (`step_reward`: its `StepResult.reward`). A step of
        cell actions (a flight, `core.macro`) passes its arrivals as `ended` and its duration as `dt`: the
        reward then reads the whole flight as one step (`paper`: the sum of its moves' eq. 14)."""
        if self.native:
            return step_reward
        avg, mx = sim.avg_aoi, sim.max_aoi

        def frozen(a: NDArray[Any]) -> NDArray[Any]:
            a = np.array(a)
            a.flags.writeable = False
            return a

        step = RewardStep(self.params, frozen(step_reward), frozen(sim.ready if ended is None else ended),
                          frozen(sim.t), frozen(sim.dt if dt is None else dt),
                          frozen(avg), frozen(mx), frozen(self._prev_avg), frozen(self._prev_max),
                          frozen(sim.objective_sum - self._prev_cost))
        out = evaluate_reward(self.fn, step)
        self._prev_avg[:] = avg
        self._prev_max[:] = mx
        self._prev_cost[:] = sim.objective_sum
        return out


DEFAULT_REWARD = "paper"
#: The registry every env face reads its `reward=` from (also `uavbench.REWARDS`).
REWARDS = RewardRegistry(DEFAULT_REWARD)
REWARDS.register("paper", paper_reward)
REWARDS.register("aoi_drop", aoi_drop_reward)
REWARDS.register("aoi_cost", aoi_cost_reward)

__all__ += ["evaluate_reward", "RewardTracker"]
