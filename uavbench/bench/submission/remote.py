"""The harness's side of the split protocol: `RemoteHost`, an agent in a sandboxed process, driven from here.

`protocol.run_job` drives a `RemoteHost` like a `LocalHost`; the difference is where things
happen. Building, pre-training and adapting run in the agent's process (`agent_server`),
which reports how they ended and the env steps its meters counted. Every evaluation runs
here: `evaluate` steps this process's simulator and asks the agent's process for each
epoch's actions through a `RemoteAgent` (one round trip per step of the batch), and the
actions are checked here before the simulator takes them. Everything the agent's process
sends is untrusted input: sizes, types and values are checked, and a process that breaks the
channel, dies or passes its deadline is killed and reported as `AgentProcessLost`.
"""

from __future__ import annotations

import time
from typing import TYPE_CHECKING, Any, Mapping

import numpy as np
from numpy.typing import NDArray

from ...agents.base import Agent, AgentContext
from ...agents.evaluate import EvalResult, evaluate
from ..protocol.budget import BudgetExceeded
from .channel import Channel, ChannelClosed, ChannelError, ChannelTimeout, Opaque
from ..protocol.host import AgentHost, Failure, HostLost, Progress
from .sandbox import SandboxedProcess, memory_reason

if TYPE_CHECKING:
    from ..protocol.job import Job

__all__ = ["AgentProcessLost", "AgentError", "RemoteHost", "RemoteAgent", "checked_actions", "MAX_REPLY_BYTES"]

#: The largest reply the harness reads from an agent's process (actions are a few bytes per UAV).
MAX_REPLY_BYTES = 16 * 1024 * 1024
_KINDS = ("registered", "file", "module", "entry_point")


class AgentProcessLost(HostLost):
    """The agent's process died, passed its deadline or broke the channel; it has been killed.

    A `HostLost`: the protocol's handlers of the agent's exceptions let it through to the executor
    (`SplitExecutor`), which records the cell and restarts the job's other cells.
    """

    def __init__(self, reason: str, *, status: str = "error", wall: bool = False) -> None:
        super().__init__(reason)
        self.reason = reason
        self.status = status
        self.wall = wall


class AgentError(Exception):
    """An exception the agent's code raised in its own process, re-raised here under its type's name."""

    def __init__(self, type_name: str, message: str, remote_traceback: str = "") -> None:
        super().__init__(message)
        self.type_name = type_name
        self.remote_traceback = remote_traceback


def _text(value: Any, limit: int) -> str:
    return value[:limit] if isinstance(value, str) else ""


def _count(value: Any) -> int:
    if isinstance(value, bool) or not isinstance(value, int) or not 0 <= value < 2**62:
        raise ChannelError(f"a step count that is not an int >= 0: {str(value)[:40]}")
    return value


def checked_actions(actions: np.ndarray | Opaque | None, shape: tuple[int, int]) -> NDArray[Any]:
    """The actions an agent's process sent, as an array of shape (B, K) = `shape`: what the channel cannot
    carry (no actions, an array of a type it does not decode) is refused here; the simulator's own check
    (`BatchedSim.step`, with validate=True as `evaluate` steps it) refuses the rest: dtype, NaN, range."""
    if actions is None:
        raise ValueError("the agent's process sent no actions")
    if actions.shape != shape:
        raise ValueError(f"actions must have shape (B, K) = {shape}, got {actions.shape}")
    if isinstance(actions, Opaque):
        raise TypeError(f"actions must be integers in 0..3 (an integer array), got dtype {actions.dtype}")
    return actions


class RemoteHost(AgentHost):
    """A job's agent in a sandboxed process; every call is a request with a deadline.

    `phase_deadline` (monotonic; the executor moves it at every phase with a timeout) and
    `wall_deadline` (the sandbox's wall clock) bound every wait; past either, the process is
    killed and `AgentProcessLost` raised with the reason.
    """

    def __init__(self, child: SandboxedProcess, *, timeout_s: float, wall_deadline: float, wall_s: float,
                 max_reply_bytes: int = MAX_REPLY_BYTES) -> None:
        self.child = child
        self.channel = Channel(child.sock, max_payload_bytes=max_reply_bytes)
        self.timeout_s = float(timeout_s)
        self.phase_deadline = time.monotonic() + self.timeout_s
        self.wall_deadline = float(wall_deadline)
        self.wall_s = float(wall_s)
        self.enforcement: dict[str, Any] = {}
        self._seq = 0
        self._lost: AgentProcessLost | None = None
        self._progress: Progress | None = None
        self._pretrain_used = self._adapt_used = 0
        self._pretrain_budget = self._cap = 0

    # ------------------------------------------------------------------------- the channel
    def _deadline(self) -> tuple[float, str, bool]:
        if self.wall_deadline <= self.phase_deadline:
            return (self.wall_deadline, f"sandbox: wall-clock limit of {self.wall_s:g} s exceeded: the sandbox was "
                    "killed", True)
        return self.phase_deadline, f"timeout: no end within {self.timeout_s:g} s", False

    def _lose(self, reason: str, status: str = "error", wall: bool = False) -> AgentProcessLost:
        self.child.kill()
        self._lost = AgentProcessLost(reason, status=status, wall=wall)
        return self._lost

    def check_memory(self) -> None:
        """Raise `AgentProcessLost` (status "memory", the process killed) if the sandbox's cgroup reached its
        memory cap: the kernel then killed one of its processes, perhaps not the one that answers here."""
        if self._lost is None and self.child.memory_exceeded():
            raise self._lose(f"crash: {memory_reason(self.child.limits.memory_mb)}", "memory")

    def _crashed(self) -> AgentProcessLost:
        status, text = self.child.exit_reason()
        return self._lose(f"crash: {text}", status)

    def _receive(self, seq: int | None) -> tuple[dict[str, Any], dict[str, np.ndarray | Opaque]]:
        deadline, why, wall = self._deadline()
        while True:
            try:
                header, arrays = self.channel.recv(deadline=deadline)
            except ChannelTimeout:
                raise self._lose(why, "timeout" if wall else "error", wall) from None
            except ChannelClosed:
                raise self._crashed() from None
            except ChannelError as exc:
                raise self._lose(f"protocol: the agent's process sent a bad message: {exc}") from None
            kind = header.get("type")
            if kind == "progress":
                if self._progress is not None:
                    try:
                        self._progress(_count(header.get("used")), _count(header.get("limit")))
                    except ChannelError:
                        pass
                continue
            if (seq is None and kind == "hello") or (kind == "reply" and header.get("seq") == seq):
                return header, arrays
            raise self._lose(f"protocol: the agent's process sent an unexpected message ({str(kind)[:40]})")

    def call(self, op: str, arrays: Mapping[str, Any] | None = None,
             **fields: Any) -> tuple[dict[str, Any], dict[str, np.ndarray | Opaque]]:
        """One request and its reply; an error of the agent's code is raised here (`AgentError`, `BudgetExceeded`)."""
        if self._lost is not None:
            raise self._lost
        self._seq += 1
        deadline, why, wall = self._deadline()
        try:
            self.channel.send({"op": op, "seq": self._seq, **fields}, arrays, deadline=deadline)
        except ChannelTimeout:
            raise self._lose(why, "timeout" if wall else "error", wall) from None
        except ChannelClosed:
            raise self._crashed() from None
        header, out = self._receive(self._seq)
        try:
            self._pretrain_used = _count(header.get("pretrain_used"))
            self._adapt_used = _count(header.get("adapt_used"))
        except ChannelError as exc:
            raise self._lose(f"protocol: the agent's process sent a bad message: {exc}") from None
        error = header.get("error")
        if error is not None:
            raise self._error(error)
        return header, out

    @staticmethod
    def _error(error: Any) -> Exception:
        error = error if isinstance(error, dict) else {}
        message = _text(error.get("message"), 2000)
        if error.get("budget"):
            ints = {k: error.get(k) if isinstance(error.get(k), int) else 0 for k in ("limit", "used", "requested")}
            return BudgetExceeded(message, phase=_text(error.get("phase"), 40), **ints)
        return AgentError(_text(error.get("type"), 100) or "Error", message, _text(error.get("traceback"), 4000))

    # ------------------------------------------------------------------------- start-up
    def start(self) -> dict[str, Any]:
        """Wait for the process's hello; returns what its sandbox enforces."""
        header, _ = self._receive(None)
        self.enforcement = header.get("enforcement") if isinstance(header.get("enforcement"), dict) else {}
        return self.enforcement

    def describe(self, ref: str) -> dict[str, Any]:
        """Have the process load `ref` and say what it is (an `AgentError` if it cannot be loaded)."""
        header, _ = self.call("describe", ref=ref)
        info = header.get("agent") if isinstance(header.get("agent"), dict) else {}
        learned = info.get("learned")
        return {"name": _text(info.get("name"), 100), "privileged": info.get("privileged") is True,
                "kind": info.get("kind") if info.get("kind") in _KINDS else "file",
                "source": _text(info.get("source"), 200), "load_ref": _text(info.get("load_ref"), 4096) or ref,
                "learned": learned if isinstance(learned, bool) else None}

    # ------------------------------------------------------------------------- AgentHost
    def build(self, job: "Job", threads: int) -> None:
        header, _ = self.call("build", job=job.to_dict(), threads=int(threads))
        self.privileged = header.get("privileged") is True
        self.obs_mode = _text(header.get("obs_mode"), 40) or "paper"

    def pretrain(self, task_id: str, budget: int, on_progress: Progress | None) -> Failure | None:
        self._progress, self._pretrain_budget = on_progress, int(budget)
        header, _ = self.call("pretrain", task_id=task_id, budget=int(budget))
        failure = header.get("failure")
        if isinstance(failure, list) and len(failure) == 3 and failure[0] in ("failed", "violation"):
            return failure[0], _text(failure[1], 2000) or "pretrain: failed", _text(failure[2], 4000) or None
        if self._pretrain_used > self._pretrain_budget:
            return ("violation", f"pretrain: the agent's process reported {self._pretrain_used} steps used of a "
                    f"budget of {self._pretrain_budget}", None)
        return None

    @property
    def pretrain_used(self) -> int:
        return self._pretrain_used

    def fork(self, last: bool) -> None:
        self.call("fork", last=bool(last))

    def begin_cell(self, task_id: str, index: int, on_progress: Progress | None) -> None:
        self._progress, self._cap = on_progress, 0
        self.call("begin_cell", task_id=task_id, index=int(index))

    def adapt(self, cap: int) -> None:
        self._cap = int(cap)
        self.call("adapt", cap=int(cap))

    @property
    def adapt_used(self) -> int:
        return self._adapt_used

    def caught(self) -> str | None:
        header, _ = self.call("caught")
        violation = _text(header.get("violation"), 500) or None
        if violation is None and self._adapt_used > self._cap:
            violation = (f"the agent's process reported {self._adapt_used} adaptation steps of an allowance of "
                         f"{self._cap}")
        return violation

    def evaluate(self, task_id: str, index: int, episodes: int, seed: int) -> EvalResult:
        header, _ = self.call("eval_begin")
        agent = RemoteAgent(self, index, seed, _text(header.get("obs_mode"), 40))
        return evaluate(agent, task_id, "test", index, episodes=episodes, seed=seed, phase="after", bound=False)

    def end_cell(self) -> None:
        if self._lost is None:
            self.call("end_cell")

    def close(self) -> None:
        if self._lost is None:
            try:
                self.channel.send({"op": "close"}, deadline=time.monotonic() + 1.0)
            except ChannelError:
                pass
        self.child.kill()


class RemoteAgent(Agent):
    """The agent of a `RemoteHost` as `evaluate` sees it: `reset` and `act` are round trips, actions checked here.

    The agent's process gets the batch shape, the evaluation seed (its `context.rng` is
    seeded there as here), the ready mask and, for a privileged agent only, the state its
    `WorldView` reads; never the simulator.
    """

    def __init__(self, host: RemoteHost, index: int, seed: int, obs_mode: str) -> None:
        self._host, self._index, self._seed = host, int(index), int(seed)
        self.obs_mode = obs_mode
        self.privileged = host.privileged  # type: ignore[misc]

    def _state(self, context: AgentContext, first: bool = False) -> dict[str, np.ndarray]:
        """What the agent's `KnowledgeView` reads (the deployment map too at a reset): never the true map."""
        know = context.knowledge
        state = {"ready": know.ready, "t": know.t, "uav_cell": know.uav_cell, "gen_time": know.gen_time,
                 "sensor_cell": know.sensor_cell, "sensed": know.sensed}
        if first:
            state.update(prior=know.prior, prior_cell=know.prior_cell)
        return state

    def reset(self, context: AgentContext) -> None:
        self._host.call("reset", self._state(context, first=True), n_envs=context.n_envs, n_uavs=context.n_uavs,
                        obs_mode=context.obs_mode, seed=self._seed, task_id=context.task_id, split="test",
                        index=self._index, phase="after", privileged=self.privileged,
                        information=context.knowledge.information)

    def act(self, obs: NDArray[np.float32], context: AgentContext) -> NDArray[np.int64]:
        _, arrays = self._host.call("act", {"obs": obs, **self._state(context)})
        return checked_actions(arrays.get("actions"), (context.n_envs, context.n_uavs))
