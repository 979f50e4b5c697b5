"""Training within an exact env-step budget, and the learning curve recorded along the way.

SB3's `learn(total_timesteps)` overshoots: an on-policy algorithm always finishes its rollout
(up to `n_envs * n_steps - 1` steps too many), an off-policy one its `train_freq` chunk. Here:

* on-policy (PPO, A2C): `fit_rollout` picks `n_steps <= configured` so that whole rollouts tile
  the budget (waste < one step per copy per rollout), and `train_on_policy` runs one rollout per
  `learn` call, checking before each that its worst case (every slot a decision) still fits;
  the last rollout is shortened when it would not (only the fleet, whose decisions per step
  vary, needs this), or skipped when shorter than a quarter of the configured one;
* off-policy (DQN): `BudgetCallback` stops `learn` the moment one more vector step could exceed
  the budget (the callback runs after each step, before the next).

Every call continues the model where the previous one stopped (`reset_num_timesteps=False`), so
an adaptation given in chunks (the harness measures its learning curve between chunks) trains
as one run; DQN's exploration is a function of the model's env steps (`StepsExploration`).

The counter is the env's `decisions` (env steps as the protocol counts them: one per ready
UAV per epoch), not SB3's `num_timesteps` (slots), so the fleet is budgeted correctly too.
Evaluation episodes of the learning curve do not count: they never train.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass
from typing import Any, Callable

import numpy as np
from stable_baselines3.common.base_class import BaseAlgorithm
from stable_baselines3.common.callbacks import BaseCallback

__all__ = ["CurvePoint", "CurveRecorder", "BudgetCallback", "fit_rollout", "curve_steps", "train_on_policy",
           "train_off_policy", "StepsExploration", "BudgetExceededError"]


class BudgetExceededError(RuntimeError):
    """Raised if training ever takes more env steps than its budget (a bug, never expected)."""


@dataclass(frozen=True)
class CurvePoint:
    """One point of the adaptation learning curve."""

    steps: int
    """Env steps of adaptation taken when the point was measured (0: zero-shot)."""
    eval_return: float
    """Return of one deterministic evaluation episode on the adaptation layout (sum over UAVs)."""
    eval_J: float
    """Paper objective J (eq. 9) of that episode, lower is better."""
    train_episodes: int
    """Training episodes completed since the previous point."""
    train_return: float | None
    """Mean return of those training episodes (per UAV for a fleet); None when there were none."""
    train_J: float | None
    """Mean J of those training episodes; None when there were none."""

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)


def curve_steps(budget: int, points: int) -> list[int]:
    """`points` evenly spaced step counts from 0 to `budget` (both included when points >= 2)."""
    if points < 1:
        raise ValueError(f"curve_points must be >= 1, got {points}")
    if points == 1:
        return [0]
    return [round(i * budget / (points - 1)) for i in range(points)]


class CurveRecorder:
    """Measures the policy at the planned step counts; collects finished training episodes."""

    def __init__(self, steps: list[int], evaluate: Callable[[], tuple[float, float]]) -> None:
        self.planned = list(steps)
        self.evaluate = evaluate
        self.points: list[CurvePoint] = []
        self._next = 0
        self._episodes: list[dict[str, Any]] = []
        self._recorded_episodes: list[dict[str, Any]] = []

    def add_episode(self, episode: dict[str, Any]) -> None:
        self._episodes.append(episode)

    def _record(self, steps: int) -> None:
        ret, j = self.evaluate()
        eps = self._episodes
        self.points.append(CurvePoint(
            steps=int(steps), eval_return=float(ret), eval_J=float(j), train_episodes=len(eps),
            train_return=float(np.mean([e["r"] for e in eps])) if eps else None,
            train_J=float(np.mean([e["J"] for e in eps])) if eps else None,
        ))
        self._recorded_episodes = eps
        self._episodes = []

    def start(self, steps: int) -> None:
        """Record the first planned point (before any training of this call)."""
        self._record(steps)
        self._next = 1

    def maybe_record(self, steps: int) -> None:
        """During training: record an intermediate point when `steps` reaches it.

        The last planned point is left to `finish`: measured during training it would come
        before the last update (SB3 updates after the rollout's last step).
        """
        last = len(self.planned) - 1
        if self._next < last and steps >= self.planned[self._next]:
            self._record(steps)
            while self._next < last and steps >= self.planned[self._next]:
                self._next += 1

    def finish(self, steps: int) -> list[CurvePoint]:
        """Record the final point at `steps` (the steps actually used), after the last update."""
        if len(self.planned) > 1:
            if len(self.points) > 1 and self.points[-1].steps == steps:
                self.points.pop()  # an intermediate point at the very end: measure it again, updated
                self._episodes = self._recorded_episodes + self._episodes
            if self.points[-1].steps != steps:
                self._record(steps)
        self._next = len(self.planned)
        return list(self.points)


class BudgetCallback(BaseCallback):
    """Counts this call's env steps through `env.decisions`; records the curve; stops off-policy learning.

    `stop_early=True` (off-policy) returns False as soon as one more vector step could exceed
    the budget. For on-policy learning `train_on_policy` guarantees the budget, and stopping
    inside a rollout would discard it; the callback then only checks.
    """

    def __init__(self, env: Any, budget: int, recorder: CurveRecorder | None, *, stop_early: bool) -> None:
        super().__init__()
        self.venv = env
        self.start = int(env.decisions)
        self.budget = int(budget)
        self.recorder = recorder
        self.stop_early = stop_early
        self.stopped = False
        self.episodes: list[dict[str, Any]] = []

    @property
    def used(self) -> int:
        """Env steps taken since this callback was made (this call's share of the budget)."""
        return int(self.venv.decisions) - self.start

    def _on_step(self) -> bool:
        used = self.used
        for info in self.locals.get("infos", ()):
            episode = info.get("episode")
            if episode is not None:
                self.episodes.append(episode)
                if self.recorder is not None:
                    self.recorder.add_episode(episode)
        if used > self.budget:
            raise BudgetExceededError(f"training took {used} env steps, over its budget of {self.budget}")
        if self.recorder is not None:
            self.recorder.maybe_record(int(self.venv.decisions))
        if self.stop_early and used + self.venv.max_decisions_per_step > self.budget:
            self.stopped = True
            return False
        return True


def fit_rollout(budget: int, n_envs: int, n_steps: int) -> int:
    """The rollout length <= `n_steps` whose whole rollouts best tile `budget` env steps (0: none fits).

    With R = ceil(budget / (n_envs * n_steps)) rollouts, n = budget // (n_envs * R): R rollouts
    of n steps use budget - (budget mod n_envs R) steps, i.e. waste fewer than n_envs * R.
    """
    if budget < n_envs:
        return 0
    rollouts = math.ceil(budget / (n_envs * n_steps))
    return max(1, budget // (n_envs * rollouts))


def _resize_rollout(model: BaseAlgorithm, n_steps: int) -> None:
    """Give an on-policy model a new rollout length (a fresh buffer; nothing else changes)."""
    if n_steps == model.n_steps:
        return
    buf = model.rollout_buffer
    model.n_steps = n_steps
    model.rollout_buffer = type(buf)(
        n_steps, model.observation_space, model.action_space, device=model.device,
        gamma=model.gamma, gae_lambda=model.gae_lambda, n_envs=model.n_envs,
    )


def train_on_policy(model: BaseAlgorithm, env: Any, budget: int, recorder: CurveRecorder | None, *,
                    n_steps: int) -> BudgetCallback:
    """Run PPO/A2C rollouts + updates for at most `budget` more env steps (continuing any earlier call).

    The rollout length is refitted to this call's budget (`fit_rollout` with the configured
    `n_steps`); each `learn` call runs exactly one rollout and one update, and runs only if the
    rollout's worst case (every slot a decision) still fits.
    """
    callback = BudgetCallback(env, budget, recorder, stop_early=False)
    fitted = fit_rollout(budget, env.max_decisions_per_step, n_steps)
    if fitted < 1:
        return callback
    _resize_rollout(model, fitted)
    shortest = max(1, fitted // 4)  # a shortened last rollout below this is not worth an update
    while True:
        remaining = budget - callback.used
        if env.max_decisions_per_step * model.n_steps > remaining:
            short = remaining // env.max_decisions_per_step
            if short < shortest:
                break
            _resize_rollout(model, short)
        # total_timesteps=1 (on top of the steps so far): exactly one rollout and one update per
        # call; the env is reset only on the model's first call (SB3 keeps its last observation).
        # Our configs use constant schedules, so SB3's progress bookkeeping does not matter.
        model.learn(total_timesteps=1, callback=callback, reset_num_timesteps=False, log_interval=None)
    return callback


def train_off_policy(model: BaseAlgorithm, env: Any, budget: int, recorder: CurveRecorder | None) -> BudgetCallback:
    """Run DQN for at most `budget` more env steps (continuing any earlier call on the same model)."""
    callback = BudgetCallback(env, budget, recorder, stop_early=True)
    if budget >= env.max_decisions_per_step:
        total = budget - budget % env.max_decisions_per_step
        model.learn(total_timesteps=total, callback=callback, reset_num_timesteps=False, log_interval=None)
    return callback


class StepsExploration:
    """DQN's epsilon as a linear function of the env steps the model has taken (not of SB3's progress).

    SB3's own schedule is relative to each `learn` call's `total_timesteps`, so it would restart
    whenever adaptation comes in chunks; this one goes from `start` to `end` over the first
    `steps` transitions of the model and stays at `end`.
    """

    def __init__(self, model: BaseAlgorithm, start: float, end: float, steps: int) -> None:
        self.model, self.start, self.end, self.steps = model, float(start), float(end), max(1, int(steps))

    def __call__(self, _progress_remaining: float) -> float:
        fraction = min(1.0, self.model.num_timesteps / self.steps)
        return self.start + fraction * (self.end - self.start)
