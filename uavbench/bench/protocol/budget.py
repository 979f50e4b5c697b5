"""Budgets enforced, not trusted: step meters, the metered envs handed to agents, the env factory.

An env step is one decision of one UAV of one copy: a simulator step costs the number of
ready UAVs over all its copies (B for a vector env of B single-UAV copies, 1 for `AoIEnv`).

Counting happens where every face steps the simulator, `BatchedSim.step`: while a phase runs
under `metering(meter)`, the meter is the simulator's step hook (`core.dynamics.set_step_hook`)
and each call is charged to it *before* the simulator moves, so
a step that would exceed the allowance raises `BudgetExceeded` and never happens. That also
counts simulators an agent builds itself from the tasks' layouts (e.g. its own vector env).
The envs the harness hands out (`EnvFactory`, `adaptation_env`) are thin wrappers that add
the budget's read-outs and refuse to be stepped once their phase is over.

Not covered (docs/protocol.md, "Budgets"): stepping in another process or thread pool that
outlives the phase, or calling the Numba kernel directly. The meters count in the agent's own
process, so they are best effort for third-party code; what a submission's scores cannot
escape is that its evaluations run in the harness (split.py).
"""

from __future__ import annotations

import threading
import time
from contextlib import contextmanager
from typing import Any, Callable, Iterator, Sequence

import gymnasium as gym
import numpy as np
from gymnasium.vector import VectorWrapper
from pettingzoo.utils.wrappers import BaseParallelWrapper

from ...core.dynamics import set_step_hook
from ...envs.parallel import AoIParallelEnv
from ...envs.single import AoIEnv
from ...envs.vector import AoIVectorEnv

__all__ = [
    "BudgetExceeded", "StepMeter", "metering", "EnvFactory", "adaptation_env",
    "MeteredParallelEnv", "MeteredEnv", "MeteredVectorEnv", "ENV_KINDS",
]

#: The env kinds `EnvFactory` builds: PettingZoo parallel (K UAVs), Gymnasium single-UAV, vector env.
ENV_KINDS: tuple[str, ...] = ("parallel", "single", "vector")


class BudgetExceeded(RuntimeError):
    """An agent tried to take more env steps than its budget allows (or stepped a closed env)."""

    def __init__(self, message: str, *, phase: str = "", limit: int = 0, used: int = 0, requested: int = 0) -> None:
        super().__init__(message)
        self.phase = phase
        self.limit = limit
        self.used = used
        self.requested = requested


class StepMeter:
    """Counts the env steps of one phase against an allowance.

    `limit` is the allowance so far (the adaptation raises it chunk by chunk); `charge(n)`
    adds n steps or raises `BudgetExceeded` (and remembers the violation, so an agent that
    swallows the exception is still caught). `on_progress(used, limit)` is called at most
    every `progress_every_s` seconds.
    """

    def __init__(self, phase: str, limit: int, *, on_progress: Callable[[int, int], None] | None = None,
                 progress_every_s: float = 0.5) -> None:
        if isinstance(limit, bool) or not isinstance(limit, (int, np.integer)) or limit < 0:
            raise ValueError(f"a step budget must be an int >= 0, got {limit!r}")
        self.phase = phase
        self.limit = int(limit)
        self.used = 0
        self.violation: str | None = None
        self.closed = False
        self._on_progress = on_progress
        self._every = progress_every_s
        self._last = 0.0
        self._lock = threading.Lock()

    @property
    def left(self) -> int:
        return max(self.limit - self.used, 0)

    def charge(self, n: int) -> None:
        """Count `n` steps, or raise `BudgetExceeded` if the phase is over or the allowance would be passed."""
        with self._lock:
            if self.closed:
                msg = f"an env of phase {self.phase!r} was stepped after the phase ended"
                self.violation = self.violation or msg
                raise BudgetExceeded(msg, phase=self.phase, limit=self.limit, used=self.used, requested=n)
            if self.used + n > self.limit:
                msg = (f"{self.phase}: a step of {n} decision(s) would exceed the budget "
                       f"({self.used} of {self.limit} steps used)")
                self.violation = self.violation or msg
                raise BudgetExceeded(msg, phase=self.phase, limit=self.limit, used=self.used, requested=n)
            self.used += n
        if self._on_progress is not None:
            now = time.monotonic()
            if now - self._last >= self._every:
                self._last = now
                self._on_progress(self.used, self.limit)

    def refuse(self, what: str) -> None:
        """Record a violation `what` and raise `BudgetExceeded` for it."""
        with self._lock:
            self.violation = self.violation or what
        raise BudgetExceeded(what, phase=self.phase, limit=self.limit, used=self.used)

    def close(self) -> None:
        self.closed = True

    def __deepcopy__(self, memo: dict) -> "StepMeter":
        # The meter is the harness's, not the agent's: a copy of an agent (one per test task)
        # that kept a metered env still answers to the one meter of that env's phase.
        return self

    def __reduce__(self):
        raise TypeError("a metered env cannot be pickled: budgets are counted in the job's own process only")


# --------------------------------------------------------------------------------- the sim hook
_ACTIVE: StepMeter | None = None
_HOOK_LOCK = threading.Lock()


@contextmanager
def metering(meter: StepMeter) -> Iterator[StepMeter]:
    """Charge every `BatchedSim.step` of this process to `meter` while the block runs (nested: the innermost)."""
    global _ACTIVE
    with _HOOK_LOCK:
        previous = _ACTIVE
        _ACTIVE = meter
        previous_hook = set_step_hook(meter.charge)
    try:
        yield meter
    finally:
        with _HOOK_LOCK:
            _ACTIVE = previous
            set_step_hook(previous_hook)


# --------------------------------------------------------------------------------- wrappers
class _BudgetReadouts:
    """Read-outs of the budget every metered env, and the env factory, has."""

    _meter: StepMeter

    @property
    def budget_steps(self) -> int:
        """The allowance of the phase so far (for an adaptation call: up to the end of this call)."""
        return self._meter.limit

    @property
    def steps_used(self) -> int:
        """Env steps the phase has used, over all its envs."""
        return self._meter.used

    @property
    def steps_left(self) -> int:
        return self._meter.left


class _Budgeted(_BudgetReadouts):
    """A metered env: its steps are refused once the phase is closed or over."""

    def _check_open(self) -> None:
        """Refuse (a violation) unless this env's phase is the one running now."""
        if self._meter.closed:
            self._meter.charge(0)  # raises, and records the violation
        if _ACTIVE is not self._meter:
            self._meter.refuse(f"an env of phase {self._meter.phase!r} was used outside that phase "
                               "(e.g. during an evaluation or another phase)")


class MeteredParallelEnv(_Budgeted, BaseParallelWrapper):
    """A PettingZoo parallel env whose steps count against a phase's budget."""

    def __init__(self, env: AoIParallelEnv, meter: StepMeter, factory: Callable[..., Any] | None = None) -> None:
        BaseParallelWrapper.__init__(self, env)
        self._meter = meter
        self._factory = factory
        self.possible_agents = env.possible_agents
        self.metadata = env.metadata

    @property
    def agents(self) -> list[str]:  # type: ignore[override]
        return self.env.agents

    def reset(self, seed: int | None = None, options: dict | None = None):
        self._check_open()
        return self.env.reset(seed=seed, options=options)

    def step(self, actions):
        self._check_open()
        return self.env.step(actions)

    def make(self, kind: str = "vector", num_envs: int = 1, **kwargs: Any) -> Any:
        """More metered envs of the same layout on the same budget (adaptation env only)."""
        if self._factory is None:
            raise RuntimeError("this env has no factory: use the env_factory given to pretrain")
        return self._factory(kind=kind, num_envs=num_envs, **kwargs)


class MeteredEnv(_Budgeted, gym.Wrapper):
    """A Gymnasium single-UAV env whose steps count against a phase's budget."""

    def __init__(self, env: AoIEnv, meter: StepMeter) -> None:
        gym.Wrapper.__init__(self, env)
        self._meter = meter

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        self._check_open()
        return self.env.reset(seed=seed, options=options)

    def step(self, action):
        self._check_open()
        return self.env.step(action)


class MeteredVectorEnv(_Budgeted, VectorWrapper):
    """A Gymnasium vector env (B single-UAV copies) whose steps count B each against a phase's budget."""

    def __init__(self, env: AoIVectorEnv, meter: StepMeter) -> None:
        VectorWrapper.__init__(self, env)
        self._meter = meter

    def reset(self, *, seed: int | Sequence[int] | None = None, options: dict | None = None):
        self._check_open()
        return self.env.reset(seed=seed, options=options)

    def step(self, actions):
        self._check_open()
        return self.env.step(actions)


# --------------------------------------------------------------------------------- factories
def _tasks_of(task: Any) -> list[Any]:
    from ...tasks import Task

    if isinstance(task, Task):
        return [task]
    tasks = list(task)
    if not tasks or not all(isinstance(t, Task) for t in tasks):
        raise TypeError("env_factory takes a uavbench Task or a non-empty sequence of Tasks")
    return tasks


class EnvFactory(_BudgetReadouts):
    """`env_factory(task, phase="before", *, kind="parallel", num_envs=None, obs_mode=None)`: a metered env.

    `task` is one of the train tasks handed to `pretrain` (any `uavbench.tasks.Task`) or, for
    `kind="vector"`, a sequence of them (one copy per task, cycling when `num_envs` is larger).
    `kind`: "parallel" (`AoIParallelEnv`, the task's K UAVs), "single" (`AoIEnv`, K = 1 only)
    or "vector" (`AoIVectorEnv`, K = 1 only; `autoreset_mode` may be passed). `obs_mode`
    defaults to the agent's; other keywords go to the env (e.g. `reward=`, a name in
    `uavbench.REWARDS` or a callable: what the agent trains on; J is the same). Every env it makes
    shares one budget.
    """

    def __init__(self, meter: StepMeter, obs_mode: str = "paper") -> None:
        self._meter = meter
        self._obs_mode = obs_mode

    def __call__(self, task: Any, phase: str = "before", *, kind: str = "parallel", num_envs: int | None = None,
                 obs_mode: str | None = None, **kwargs: Any) -> Any:
        if kind not in ENV_KINDS:
            raise ValueError(f"kind must be one of {ENV_KINDS}, got {kind!r}")
        if self._meter.closed:
            self._meter.charge(0)  # raises: the phase is over
        tasks = _tasks_of(task)
        mode = self._obs_mode if obs_mode is None else obs_mode
        first = tasks[0]
        if kind == "parallel":
            if len(tasks) != 1 or (num_envs not in (None, 1)):
                raise ValueError("kind='parallel' makes an env of one task (num_envs=1); use kind='vector' for batches")
            env = AoIParallelEnv(task=first, phase=phase, obs_mode=mode, **kwargs)
            return MeteredParallelEnv(env, self._meter)
        if any(t.n_uavs != 1 for t in tasks):
            raise ValueError(f"kind={kind!r} is single-UAV; task {first.task_id} has K = {first.n_uavs}: "
                             "use kind='parallel'")
        if kind == "single":
            if len(tasks) != 1 or (num_envs not in (None, 1)):
                raise ValueError("kind='single' makes an env of one task; use kind='vector' for batches")
            return MeteredEnv(AoIEnv(task=first, phase=phase, obs_mode=mode, **kwargs), self._meter)
        n = len(tasks) if num_envs is None else int(num_envs)
        if any(t.params != first.params for t in tasks):
            raise ValueError("the tasks of one vector env must share their SystemParams (one variant)")
        chosen = [tasks[i % len(tasks)] for i in range(n)]
        layouts = [t.layout(phase) for t in chosen]
        # the information model of the tasks: under "discover" every copy starts from its deployment map
        priors = [t.before for t in chosen] if any(t.information == "discover" for t in chosen) else None
        env = AoIVectorEnv(n, layouts=layouts, priors=priors, params=first.params, obs_mode=mode, **kwargs)
        return MeteredVectorEnv(env, self._meter)


def adaptation_env(task: Any, meter: StepMeter, obs_mode: str = "paper") -> MeteredParallelEnv:
    """The env handed to `adapt`: a metered PettingZoo parallel env of `task`'s post-disaster layout, under the
    task's information model (a v1 task's env shows its pre-disaster map and the belief, never the truth).

    `env.make(kind="vector", num_envs=B)` (or "single", "parallel") makes more envs of the same
    layout on the same budget, for agents that adapt on batches.
    """
    factory = EnvFactory(meter, obs_mode)

    def more(kind: str = "vector", num_envs: int = 1, **kwargs: Any) -> Any:
        tasks = [task] * int(num_envs) if kind == "vector" else [task]
        return factory(tasks, "after", kind=kind, num_envs=int(num_envs) if kind == "vector" else None, **kwargs)

    base = AoIParallelEnv(task=task, phase="after", obs_mode=obs_mode)  # the task's information model holds
    return MeteredParallelEnv(base, meter, more)
