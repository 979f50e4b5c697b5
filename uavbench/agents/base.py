"""The `Agent` interface: what every reference solution and every third-party submission implements.

An agent drives a *batch* of B copies of one task, each with K UAVs. The harness calls

    agent.pretrain(train_tasks, env_factory, budget_steps)   # optional, once (learned agents)
    agent.adapt(env, budget_steps)                           # optional, in chunks, per new task
    agent.reset(context)                                     # at the start of every batch of episodes
    while not done:
        actions = agent.act(obs, context)                    # (B, K) ints in 0..3
        ... the simulator advances to the next decision epoch ...

`obs` is the observation of every UAV of every copy, shape `(B, K, *obs_shape)` float32, in
the agent's `obs_mode` ("paper": the paper's state vector; "grid": a (6, C, C) image; see
`uavbench.core.observe`). Decisions are event-driven: at an epoch only the *ready* UAVs
(`context.ready`, (B, K) bool) decide; the actions of busy UAVs are ignored, so an agent may
fill them with anything in 0..3.

Every agent may read `context.knowledge` (`uavbench.core.belief.KnowledgeView`): what the
operator knows besides the observations: the clock, the UAVs' cells, the sensors' generation
times, the deployment map and the belief built from it by sensing (under the v1 tasks' "discover"
information model it is the pre-disaster map corrected where the UAVs hovered; under v0 the true
map). Privileged agents (`privileged = True`, the oracle references) may also read the world
through `context.world`: the true sensor map, the parameters, and read-only views of the
simulator's state. They are labelled "privileged: knows the sensor map" on every leaderboard.
`context.world` raises for every other agent, and a non-privileged agent's context holds no
reference to the simulator. No agent can change the simulator: it acts through its actions alone.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from dataclasses import dataclass, field
from typing import Any, Callable, ClassVar, Sequence

import numpy as np
from numpy.typing import NDArray

from ..core.belief import KnowledgeView
from ..core.dynamics import BatchedSim
from ..core.layout import Layout
from ..core.params import SystemParams

__all__ = ["Agent", "AgentContext", "WorldView", "NotPrivilegedError"]


class NotPrivilegedError(PermissionError):
    """Raised when an agent that is not privileged reads `context.world`."""


def _read_only(arr: NDArray[Any]) -> NDArray[Any]:
    view = arr.view()
    view.flags.writeable = False
    return view


class WorldView:
    """Read-only view of the world for privileged agents: the sensor maps and the live state.

    Every array property is a fresh read-only view of the simulator's current state (read it
    again after every step; do not keep it). Shapes: B copies, K UAVs, N sensors, J cells.
    """

    def __init__(self, sim: BatchedSim) -> None:
        self._sim = sim

    @property
    def params(self) -> SystemParams:
        """The system parameters of the task (frozen)."""
        return self._sim.params

    @property
    def layouts(self) -> tuple[Layout, ...]:
        """The compiled sensor layout of every copy (frozen, read-only arrays)."""
        return tuple(self._sim.layouts)

    @property
    def n_envs(self) -> int:
        return self._sim.n_envs

    @property
    def n_uavs(self) -> int:
        return self._sim.n_uavs

    @property
    def n_sensors(self) -> int:
        return self._sim.n_sensors

    @property
    def cells_per_side(self) -> int:
        return self._sim.params.cells_per_side

    @property
    def t(self) -> NDArray[np.float64]:
        """(B,) clock at the current decision epoch, s."""
        return _read_only(self._sim.t)

    @property
    def uav_cell(self) -> NDArray[np.int64]:
        """(B, K) flat cell of each UAV (for a busy UAV: the cell it is flying to)."""
        return _read_only(self._sim.uav_cell)

    @property
    def ready(self) -> NDArray[np.bool_]:
        """(B, K) the UAVs that decide at this epoch."""
        return _read_only(self._sim.ready)

    @property
    def gen_time(self) -> NDArray[np.float64]:
        """(B, N) generation time of the freshest packet received from each sensor, s."""
        return _read_only(self._sim.gen_time[:, : self._sim.n_sensors])

    def aoi(self) -> NDArray[np.float64]:
        """(B, N) AoI of every sensor now, s (a new array)."""
        return self._sim.aoi()


@dataclass
class AgentContext:
    """What an agent may know besides its observations, passed to `reset` and `act`.

    Every agent gets the batch shape, its random generator (seeded by the harness: draw all
    randomness from it, so that an evaluation is reproducible) and the ready mask. Privileged
    agents also get `world`.
    """

    n_envs: int
    """B: copies in the batch."""
    n_uavs: int
    """K: UAVs per copy."""
    obs_mode: str
    """The observation mode the observations are in ("paper" or "grid")."""
    rng: np.random.Generator
    """The agent's random generator, seeded from the evaluation seed."""
    task_id: str | None = None
    """The task's registered id, when the batch runs one (None for a raw layout)."""
    _sim: BatchedSim | None = field(default=None, repr=False)
    """The simulator, held for privileged agents only."""
    _privileged: bool = field(default=False, repr=False)
    _knowledge: KnowledgeView | None = field(default=None, repr=False)

    @classmethod
    def from_sim(cls, sim: Any, *, privileged: bool, obs_mode: str = "paper", seed: int | None = 0,
                 task_id: str | None = None) -> "AgentContext":
        """The context of an agent driving `sim` (what a harness builds; `seed` seeds `rng`).

        `sim` is a `BatchedSim` or anything with its `n_envs`, `n_uavs` and `knowledge()`; only a
        privileged agent's context keeps a reference to it.
        """
        return cls(n_envs=sim.n_envs, n_uavs=sim.n_uavs, obs_mode=obs_mode, rng=np.random.default_rng(seed),
                   task_id=task_id, _sim=sim if privileged else None, _privileged=bool(privileged),
                   _knowledge=sim.knowledge())

    @classmethod
    def from_env(cls, env: Any, *, obs_mode: str | None = None, seed: int | None = 0) -> "AgentContext":
        """A non-privileged context over an env of uavbench (parallel, single or vector; metered ones too),
        for agents that drive an env themselves in `pretrain` or `adapt` with their own `act`."""
        base = getattr(env, "unwrapped", env)
        knowledge = base.knowledge
        scenario = base.scenario
        return cls(n_envs=knowledge.n_envs, n_uavs=knowledge.n_uavs,
                   obs_mode=scenario.obs_mode if obs_mode is None else obs_mode, rng=np.random.default_rng(seed),
                   task_id=scenario.task_id, _knowledge=knowledge)

    @property
    def ready(self) -> NDArray[np.bool_]:
        """(B, K) the UAVs that decide at this epoch (the others' actions are ignored)."""
        if self._knowledge is None:
            return np.ones((self.n_envs, self.n_uavs), dtype=bool)
        return self._knowledge.ready

    @property
    def knowledge(self) -> KnowledgeView:
        """What every agent may know besides its observations (see the module doc); raises without a simulator."""
        if self._knowledge is None:
            raise RuntimeError("this context was built without a simulator: it has no knowledge view")
        return self._knowledge

    @property
    def world(self) -> WorldView:
        """The privileged view of the world; raises `NotPrivilegedError` for other agents."""
        if not self._privileged or self._sim is None:
            raise NotPrivilegedError(
                "context.world is only given to agents with `privileged = True` (they are labelled "
                "'privileged: knows the sensor map'); learned agents act on observations only"
            )
        return WorldView(self._sim)


class Agent(ABC):
    """Base class of every agent. Subclasses implement `act`; everything else is optional.

    Class attributes:
      name:        the registry name (informational; `make_agent` sets nothing).
      privileged:  True if the agent reads `context.world` (knows the sensor map).
      obs_mode:    the observation mode the agent wants: "paper" (default) or "grid".
      training_note: a note the leaderboards show beside the name (e.g. "imitation start").
      max_uavs:    the largest fleet (K) the agent can fly, None for any; the harness lists the
                   variants of more UAVs as "not applicable" instead of running them.

    The harness owns the environments and the budgets; an agent must never step an env
    beyond the budget it is given, and never mutate anything it is handed.
    """

    name: ClassVar[str] = ""
    privileged: ClassVar[bool] = False
    training_note: ClassVar[str] = ""
    """How the agent learns besides RL on its own reward, when it matters to a reader (e.g. an
    imitation start); shown beside its name on the leaderboards. Empty for most agents."""
    max_uavs: ClassVar[int | None] = None
    """The most UAVs the agent can fly (1 for single-UAV agents); None: any K."""
    obs_mode: str = "paper"

    def pretrain(self, train_tasks: Sequence[Any], env_factory: Callable[..., Any] | None = None,
                 budget_steps: int = 0) -> Any:
        """Optional: learn from the training tasks before any evaluation. Default: nothing.

        `train_tasks`: a sequence of `uavbench.tasks.Task` (layouts before and after their
        disasters). `env_factory(task, phase=..., kind="parallel"|"single"|"vector", ...)`, when
        given, returns a fresh env of one of them; an agent may instead build its own envs from
        the tasks. `budget_steps`: the env steps the agent may take in total, an env step being
        one decision of one UAV in one env copy (protocol tiers: `uavbench.bench.protocol.tiers`). The
        harness counts every simulator step taken in the phase, whoever built the env. After
        `pretrain` the agent must be deep-copyable: the harness adapts a fresh copy per test
        task. The return value (e.g. a training history) is recorded, not interpreted.
        """
        return None

    def adapt(self, env: Any, budget_steps: int) -> Any:
        """Optional: adapt to a new task within `budget_steps` env steps. Default: nothing.

        Protocol v0 calls it `curve_points - 1` times per evaluated task, always with the same
        `env`, with evaluations (`reset`/`act`) in between: each call continues where the
        previous one stopped, and `budget_steps` is this call's allowance (including steps left
        unused by earlier calls). `env` is a metered PettingZoo parallel env of the task's
        post-disaster layout (`env.unwrapped.scenario` holds the map the agent is given, the true map
        under v0 and the pre-disaster deployment map under the v1 "discover" model, and its parameters;
        `env.unwrapped.knowledge` the belief as the UAVs sense; `AgentContext.from_env(env)` a context);
        `env.make(kind="vector", num_envs=B)` makes more envs of it on the same budget. Outside
        the harness `env` may also be a `uavbench.tasks.Task`. `act` must not learn.
        """
        return None

    def reset(self, context: AgentContext) -> None:
        """Called at the start of every batch of episodes (all copies at t = 0). Default: nothing."""
        return None

    @abstractmethod
    def act(self, obs: NDArray[np.float32], context: AgentContext) -> NDArray[np.int64]:
        """Return the (B, K) actions (0 up, 1 down, 2 left, 3 right) for the observations `obs`."""

    def __repr__(self) -> str:
        return f"{type(self).__name__}()"
