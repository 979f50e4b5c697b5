"""The agent's side of the split protocol: a `LocalHost` served to the harness over a `Channel`.

Runs in the sandboxed child (`sandbox.child_main`), the only process that imports the agent's
code. Pre-training and adaptation run here, metered by this process's meters (best effort: the
agent shares this process). Evaluations do not: the harness owns the evaluation simulator and
sends, for every decision epoch, the observations, the ready mask and (privileged agents only)
the live state a `WorldView` reads; this side mirrors them into a `MirrorSim`, calls
`agent.act` and sends the actions back, one round trip per step of the batch. What the agent
does to this process (its meters, its modules) cannot change a score: scores are made there.
"""

from __future__ import annotations

import os
import traceback
from typing import Any, Callable

import numpy as np
from numpy.typing import NDArray

from ...agents.base import Agent, AgentContext
from ...core.belief import KnowledgeView
from ...core.layout import Layout, compile_layout
from ...core.params import SystemParams
from ..protocol.budget import BudgetExceeded
from .channel import Channel, ChannelClosed, Opaque
from ..protocol.host import LocalHost, type_name, safe_message
from ..protocol.loading import load_agent

__all__ = ["serve", "MirrorSim", "describe"]

Arrays = dict[str, "np.ndarray | Opaque"]


class MirrorSim:
    """This process's copy of what an `AgentContext` (its `KnowledgeView`, and a privileged agent's `WorldView`)
    reads of the harness's evaluation simulator; the harness updates it before every `reset` and `act`."""

    def __init__(self, n_envs: int, n_uavs: int, params: SystemParams, arrays: Arrays, information: str,
                 layouts: list[Layout] | None = None) -> None:
        self.n_envs, self.n_uavs = int(n_envs), int(n_uavs)
        self.params = params
        self.information = information
        prior = np.array(arrays["prior"], dtype=np.float64)
        self.n_sensors = int(prior.shape[1])
        self.prior = prior
        self.prior_cell = np.array(arrays["prior_cell"], dtype=np.int64)
        self.ready = np.ones((self.n_envs, self.n_uavs), dtype=bool)
        self.t = np.zeros(self.n_envs)
        self.uav_cell = np.zeros((self.n_envs, self.n_uavs), dtype=np.int64)
        self.gen_time = np.zeros((self.n_envs, self.n_sensors))
        self.sensor_cell = np.zeros((self.n_envs, self.n_sensors), dtype=np.int64)
        self.sensed = np.zeros((self.n_envs, params.n_cells), dtype=bool)
        if layouts is not None:
            self.layouts = layouts
        self.update(arrays)

    def update(self, arrays: Arrays) -> None:
        """Copy the state the harness sent into the mirror's arrays (in place: views the agent kept stay live)."""
        for name in ("ready", "t", "uav_cell", "gen_time", "sensor_cell", "sensed"):
            getattr(self, name)[...] = arrays[name]

    def aoi(self) -> NDArray[np.float64]:
        """(B, N) AoI of every sensor now, s (a new array), as `BatchedSim.aoi`."""
        return self.t[:, None] - self.gen_time[:, : self.n_sensors]

    def knowledge(self) -> KnowledgeView:
        """The `KnowledgeView` of the mirrored arrays, as `BatchedSim.knowledge`."""
        return KnowledgeView(self.params, t=self.t, uav_cell=self.uav_cell, ready=self.ready, gen_time=self.gen_time,
                             prior=self.prior, prior_cell=self.prior_cell, sensor_cell=self.sensor_cell,
                             sensed=self.sensed, information=self.information)


def describe(ref: str) -> dict[str, Any]:
    """Load `ref` and say what it is: name, privileged, kind, source, load_ref, learned."""
    factory = load_agent(ref)
    cls = factory.factory
    learned = None
    if isinstance(cls, type) and issubclass(cls, Agent):
        learned = cls.pretrain is not Agent.pretrain or cls.adapt is not Agent.adapt
        if cls.__abstractmethods__:
            raise TypeError(f"{cls.__name__} does not implement {sorted(cls.__abstractmethods__)}")
    elif isinstance(cls, type):
        raise TypeError(f"{cls.__name__} is not a subclass of uavbench.agents.Agent")
    return {"name": factory.name, "privileged": bool(factory.privileged), "kind": factory.kind,
            "source": factory.source, "load_ref": factory.load_ref, "learned": learned}


def _error(exc: BaseException) -> dict[str, Any]:
    """An exception of the agent's code as the harness receives it; nothing of it may fail to print."""
    try:
        tb = "".join(traceback.format_exception(type(exc), exc, exc.__traceback__))[-4000:]
    except Exception:
        tb = "(the traceback could not be printed)"
    out: dict[str, Any] = {"type": type_name(exc), "message": safe_message(exc), "traceback": tb}
    if isinstance(exc, BudgetExceeded):
        out.update(budget=True, phase=str(exc.phase), limit=int(exc.limit), used=int(exc.used),
                   requested=int(exc.requested))
    return out


class _Server:
    """The requests the harness makes, one method each; replies are (header, arrays)."""

    def __init__(self, channel: Channel) -> None:
        self.channel = channel
        self.host = LocalHost()
        self.context: AgentContext | None = None
        self.mirror: MirrorSim | None = None
        self.obs: np.ndarray | None = None

    def progress(self, phase: str) -> Callable[[int, int], None]:
        return lambda used, limit: self.channel.send({"type": "progress", "phase": phase, "used": used,
                                                      "limit": limit})

    def describe(self, h: dict[str, Any], a: Arrays) -> tuple[dict[str, Any], Arrays | None]:
        return {"agent": describe(str(h["ref"]))}, None

    def build(self, h: dict[str, Any], a: Arrays) -> tuple[dict[str, Any], Arrays | None]:
        from ..protocol.job import Job

        self.host.build(Job.from_dict(h["job"]), int(h.get("threads", 1)))
        return {"privileged": self.host.privileged, "obs_mode": str(self.host.obs_mode)}, None

    def pretrain(self, h: dict[str, Any], a: Arrays) -> tuple[dict[str, Any], Arrays | None]:
        failure = self.host.pretrain(str(h["task_id"]), int(h["budget"]), self.progress("pretrain"))
        return {"failure": list(failure) if failure is not None else None}, None

    def fork(self, h: dict[str, Any], a: Arrays) -> tuple[dict[str, Any], Arrays | None]:
        self.host.fork(bool(h["last"]))
        return {}, None

    def begin_cell(self, h: dict[str, Any], a: Arrays) -> tuple[dict[str, Any], Arrays | None]:
        self.host.begin_cell(str(h["task_id"]), int(h["index"]), self.progress("adapt"))
        return {}, None

    def adapt(self, h: dict[str, Any], a: Arrays) -> tuple[dict[str, Any], Arrays | None]:
        self.host.adapt(int(h["cap"]))
        return {}, None

    def caught(self, h: dict[str, Any], a: Arrays) -> tuple[dict[str, Any], Arrays | None]:
        return {"violation": self.host.caught()}, None

    def end_cell(self, h: dict[str, Any], a: Arrays) -> tuple[dict[str, Any], Arrays | None]:
        self.host.end_cell()
        return {}, None

    def eval_begin(self, h: dict[str, Any], a: Arrays) -> tuple[dict[str, Any], Arrays | None]:
        mode = getattr(self.host.agent, "obs_mode", "paper")
        return {"obs_mode": mode if isinstance(mode, str) else repr(mode)}, None

    def reset(self, h: dict[str, Any], a: Arrays) -> tuple[dict[str, Any], Arrays | None]:
        from ...tasks import make_task

        privileged = bool(h["privileged"])
        task = make_task(str(h["task_id"]), str(h["split"]), int(h["index"]))
        layouts = None
        if privileged:  # the sensor map a privileged agent may read, built here as the harness builds it
            layouts = [compile_layout(np.asarray(task.layout(str(h["phase"])), dtype=np.float64), task.params)]
            layouts = layouts * int(h["n_envs"])
        self.mirror = MirrorSim(int(h["n_envs"]), int(h["n_uavs"]), task.params, a, str(h["information"]), layouts)
        self.obs = None
        self.context = AgentContext.from_sim(self.mirror, privileged=privileged,  # type: ignore[arg-type]
                                             obs_mode=str(h["obs_mode"]), seed=h["seed"], task_id=h.get("task_id"))
        assert self.host.agent is not None, "fork first"
        self.host.agent.reset(self.context)
        return {}, None

    def act(self, h: dict[str, Any], a: Arrays) -> tuple[dict[str, Any], Arrays | None]:
        assert self.mirror is not None and self.context is not None and self.host.agent is not None, "reset first"
        self.mirror.update(a)
        obs = a["obs"]
        assert isinstance(obs, np.ndarray)
        if self.obs is None or self.obs.shape != obs.shape or self.obs.dtype != obs.dtype:
            self.obs = obs
        else:  # one buffer per batch, rewritten every epoch, as the harness's observer does
            self.obs[...] = obs
        actions = self.host.agent.act(self.obs, self.context)
        return {}, {"actions": np.asarray(actions)}


_OPS = ("describe", "build", "pretrain", "fork", "begin_cell", "adapt", "caught", "end_cell", "eval_begin", "reset",
        "act")


def serve(channel: Channel, enforcement: dict[str, Any]) -> int:
    """Say hello (what the sandbox enforces), then answer the harness's requests until it closes the channel."""
    channel.send({"type": "hello", "enforcement": enforcement, "pid": os.getpid()})
    server = _Server(channel)
    while True:
        try:
            header, arrays = channel.recv()
        except ChannelClosed:
            return 0
        op = header.get("op")
        if op == "close":
            return 0
        reply: dict[str, Any]
        out: Arrays | None = None
        try:
            if op not in _OPS:
                raise ValueError(f"unknown request {op!r}")
            reply, out = getattr(server, str(op))(header, arrays)
        except (Exception, SystemExit) as exc:  # the agent's exceptions go back to the harness by name
            reply, out = {"error": _error(exc)}, None
        reply.update(type="reply", seq=header.get("seq"), pretrain_used=server.host.pretrain_used,
                     adapt_used=server.host.adapt_used)
        channel.send(reply, out)
