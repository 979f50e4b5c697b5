"""Where a job's agent lives: the calls protocol v0 makes on it (`AgentHost`), and `LocalHost`, the agent here.

`protocol.run_job` drives the phases through an `AgentHost` and never touches the agent
itself, so the same protocol code runs a trusted reference in the harness's process
(`LocalHost`) and a third-party agent in a sandboxed process of its own
(`remote.RemoteHost`, served there by a `LocalHost`): the evaluations, the scores and the
records are always made by the caller of `run_job`.
"""

from __future__ import annotations

import copy
import importlib
import random
import sys
import traceback
from abc import ABC, abstractmethod
from collections.abc import Sequence
from typing import TYPE_CHECKING, Any, Callable, Optional

import numpy as np

from ...agents.base import Agent
from ...agents.evaluate import EvalResult, evaluate
from .budget import BudgetExceeded, EnvFactory, MeteredParallelEnv, StepMeter, adaptation_env, metering
from .loading import load_agent

if TYPE_CHECKING:
    from .job import Job

__all__ = ["AgentHost", "HostLost", "LocalHost", "TrainTasks", "Failure", "Progress", "one_line", "tb_tail", "safe_message", "type_name"]

#: How a phase of the agent's own code ended badly: (status, reason, traceback or None).
Failure = tuple[str, str, Optional[str]]
#: `on_progress(used, limit)` of a phase's meter.
Progress = Callable[[int, int], None]


def type_name(exc: BaseException) -> str:
    """The name of an exception's type (at most 100 characters), "Exception" when it has none."""
    name = getattr(type(exc), "__name__", None)
    return name[:100] if isinstance(name, str) else "Exception"


def safe_message(exc: BaseException, limit: int = 2000) -> str:
    """`str(exc)`, at most `limit` characters, or a sentence saying it could not be printed: an agent's
    exception may have a `__str__` that raises, or returns something that is not a string."""
    try:
        text = str(exc)
        if not isinstance(text, str):
            raise TypeError("__str__ returned a non-string")
        return text[:limit]
    except Exception:
        return f"exception of type {type_name(exc)} (its message could not be printed)"


def one_line(exc: BaseException) -> str:
    """`Type: first line of the message` of an exception (the name the agent's process gave, if remote)."""
    remote = getattr(exc, "type_name", None)
    name = remote if isinstance(remote, str) and remote else type_name(exc)
    text = safe_message(exc).strip().splitlines()
    return f"{name}: {text[0] if text else ''}".rstrip(": ")[:500]


def tb_tail(exc: BaseException | None = None, limit: int = 4000) -> str:
    """The end of the traceback being handled (the agent's process's own, for a remote exception)."""
    remote = getattr(exc, "remote_traceback", None)
    if isinstance(remote, str) and remote:
        return remote[-limit:]
    try:
        return traceback.format_exc()[-limit:]
    except Exception:  # a frame or an exception that cannot be printed
        return "(the traceback could not be printed)"


def seed_everything(seed: int) -> None:
    """Seed Python's `random`, NumPy's global generator and, when imported, torch."""
    random.seed(seed)
    np.random.seed(seed % 2**32)
    torch = sys.modules.get("torch")
    if torch is not None:
        torch.manual_seed(seed)


def limit_threads(threads: int) -> None:
    """One torch thread pool of `threads` per job, when torch is imported."""
    torch = sys.modules.get("torch")
    if torch is not None:
        try:
            torch.set_num_threads(threads)
        except RuntimeError:  # pragma: no cover - torch refuses after its pool started
            pass


class TrainTasks(Sequence):
    """The train tasks of a variant, built on first access (there may be hundreds)."""

    def __init__(self, task_id: str) -> None:
        from ...tasks import n_tasks

        self.task_id = task_id
        self._n = n_tasks(task_id, "train")
        self._cache: dict[int, Any] = {}

    def __len__(self) -> int:
        return self._n

    def __getitem__(self, i):  # type: ignore[override]
        if isinstance(i, slice):
            return [self[j] for j in range(*i.indices(self._n))]
        if isinstance(i, bool) or not isinstance(i, (int, np.integer)):
            raise TypeError(f"train task index must be an int, got {type(i).__name__}")
        j = int(i) + self._n if i < 0 else int(i)
        if not 0 <= j < self._n:
            raise IndexError(f"train task {i} out of range (there are {self._n})")
        if j not in self._cache:
            from ...tasks import make_task

            self._cache[j] = make_task(self.task_id, "train", j)
        return self._cache[j]

    def __repr__(self) -> str:
        return f"TrainTasks({self.task_id!r}, n={self._n})"


class HostLost(Exception):
    """The process that hosts the agent is gone (it died, passed its deadline or broke the channel).

    Not something the agent's code raised: `run_job` lets it through (its handlers of the agent's
    exceptions re-raise it first) to the executor, which records the cell and restarts the job's
    other cells (`submission.remote.AgentProcessLost` is the one the sandbox raises).
    """


class AgentHost(ABC):
    """The agent of one job, as protocol v0 sees it: build, pre-train, copy per test task, adapt, evaluate.

    Exceptions of the agent's code propagate (`BudgetExceeded` for a refused step); `pretrain`
    returns how it failed instead, since its meter decides between failed and violation.
    """

    privileged: bool = False
    obs_mode: str = "paper"

    @abstractmethod
    def build(self, job: "Job", threads: int) -> None:
        """Seed, load and construct the agent of `job`; sets `privileged` and `obs_mode`."""

    @abstractmethod
    def pretrain(self, task_id: str, budget: int, on_progress: Progress | None) -> Failure | None:
        """Pre-train on the variant's train tasks within `budget` env steps; None when it ended cleanly."""

    @property
    @abstractmethod
    def pretrain_used(self) -> int:
        """Env steps the pre-training used."""

    @abstractmethod
    def fork(self, last: bool) -> None:
        """Take the agent for the next test task: a deep copy of the pre-trained one (the original if `last`)."""

    @abstractmethod
    def begin_cell(self, task_id: str, index: int, on_progress: Progress | None) -> None:
        """Make the adaptation env of test task `index` and its meter (allowance 0 until `adapt`)."""

    @abstractmethod
    def adapt(self, cap: int) -> None:
        """Adapt up to a cumulative allowance of `cap` env steps on the test task."""

    @property
    @abstractmethod
    def adapt_used(self) -> int:
        """Env steps the adaptation of the current test task used so far."""

    @abstractmethod
    def caught(self) -> str | None:
        """A refused step the agent swallowed (over the allowance, or an env used outside its phase)."""

    @abstractmethod
    def evaluate(self, task_id: str, index: int, episodes: int, seed: int) -> EvalResult:
        """E episodes of test task `index` after the disaster, no learning, the agent's rng seeded by `seed`."""

    @abstractmethod
    def end_cell(self) -> None:
        """Close the test task's adaptation env: stepping it later is a violation."""

    def close(self) -> None:
        """Release what the host holds (a process, for a remote host)."""


class LocalHost(AgentHost):
    """The agent in this process: every simulator step it takes in a phase is charged to that phase's meter."""

    def __init__(self) -> None:
        self._base: Agent | None = None
        self.agent: Agent | None = None
        self._pre: StepMeter | None = None
        self._meter: StepMeter | None = None
        self._env: MeteredParallelEnv | None = None

    def build(self, job: "Job", threads: int) -> None:
        seed_everything(job.seed)
        for module in job.preload:
            importlib.import_module(module)
        factory = load_agent(job.load_ref)
        self._base = factory.make(seed=job.seed, tier=job.tier)
        limit_threads(threads)
        seed_everything(job.seed)
        self.privileged = bool(factory.privileged)  # the spec's: what the leaderboards label it
        self.obs_mode = getattr(self._base, "obs_mode", "paper")

    def pretrain(self, task_id: str, budget: int, on_progress: Progress | None) -> Failure | None:
        assert self._base is not None, "build first"
        meter = self._pre = StepMeter("pretrain", budget, on_progress=on_progress)
        failure: Failure | None = None
        try:
            with metering(meter):
                self._base.pretrain(TrainTasks(task_id), EnvFactory(meter, self.obs_mode), budget)
        except BudgetExceeded as exc:
            failure = ("violation", f"pretrain: {exc}", None)
        except (Exception, SystemExit) as exc:
            failure = ("failed", f"pretrain: {one_line(exc)}", tb_tail(exc))
        finally:
            meter.close()
        if failure is None and meter.violation:
            failure = ("violation", f"pretrain: {meter.violation} (the agent caught BudgetExceeded and went on)", None)
        return failure

    @property
    def pretrain_used(self) -> int:
        return self._pre.used if self._pre is not None else 0

    def fork(self, last: bool) -> None:
        self.agent = self._base if last else copy.deepcopy(self._base)
        if self._pre is not None:
            self._pre.violation = None  # the pre-training itself was clean; a later misuse counts against this cell

    def begin_cell(self, task_id: str, index: int, on_progress: Progress | None) -> None:
        from ...tasks import make_task

        self._meter = StepMeter("adapt", 0, on_progress=on_progress)
        self._env = adaptation_env(make_task(task_id, "test", index), self._meter, self.obs_mode)

    def adapt(self, cap: int) -> None:
        assert self.agent is not None and self._meter is not None, "begin_cell first"
        self._meter.limit = cap
        with metering(self._meter):
            self.agent.adapt(self._env, cap - self._meter.used)

    @property
    def adapt_used(self) -> int:
        return self._meter.used if self._meter is not None else 0

    def caught(self) -> str | None:
        return ((self._meter.violation if self._meter is not None else None)
                or (self._pre.violation if self._pre is not None else None))

    def evaluate(self, task_id: str, index: int, episodes: int, seed: int) -> EvalResult:
        assert self.agent is not None, "fork first"
        return evaluate(self.agent, task_id, "test", index, episodes=episodes, seed=seed, phase="after", bound=False)

    def end_cell(self) -> None:
        if self._meter is not None:
            self._meter.close()
