"""The PettingZoo face: `parallel_env`, its AEC view `env`, and `raw_env`."""

from __future__ import annotations

from typing import Any

import numpy as np
from gymnasium import spaces
from pettingzoo import ParallelEnv
from pettingzoo.utils.conversions import parallel_to_aec

from .config import resolve_scenario
from .session import SessionViews, SimSession, check_action

__all__ = ["AoIParallelEnv", "parallel_env", "env", "raw_env", "ENV_NAME"]

ENV_NAME = "uavbench_aoi_v0"


class AoIParallelEnv(SessionViews, ParallelEnv):
    """UAV fresh-data collection: K UAVs fly over a grid of cells and collect sensor packets.

    ## Agents
    `uav_0 .. uav_{K-1}`, all starting at the hangar, the centre of cell (0, 0).

    ## Action space
    `Discrete(4)`: 0 = up (+y), 1 = down (-y), 2 = left (-x), 3 = right (+x), one cell per move.
    A move that would leave the area keeps the UAV in place, lasts phi + l/v, and is penalised.

    With `action_mode="cell"`: `Discrete(C*C)`, a target cell (flat index `row * C + col`). A deciding
    UAV flies there by the x-then-y shortest path, move by move exactly as per-step moves (collecting
    every cell it enters), and decides again on arrival. Its `infos[agent]["action_mask"]` (int8,
    length C*C) allows every cell but its own (`cell_mask="any"`, default) or only the cells believed
    to hold a sensor (`cell_mask="occupied"`; under "discover" the belief, never the truth). A target
    outside the mask is a ValueError naming the agent and the rule. See `uavbench.core.macro`.

    ## Observation space
    `obs_mode="paper"`: `Box` of length N + 2J + 1 (+ 2(K-1)): AoI / T of every sensor, the offset
    (divided by L) from the UAV to every cell centre, the remaining time / T, and with several
    UAVs the offsets to the others. `obs_mode="grid"`: `Box` of shape (6, C, C), see
    `uavbench.core.observe`. float32 throughout.

    ## Steps and several UAVs
    A step advances to the next decision epoch: the end of the earliest move in progress. A UAV
    whose move has ended is *ready* (`infos[agent]["ready"]`, `infos[agent]["action_mask"]` all
    ones); only ready UAVs' actions are applied. A busy UAV's action may be omitted; when given it
    must still be a valid action, and it is ignored (its `action_mask` allows only the placeholder
    action 0, so that masked policies stay defined). Every UAV stays in `agents` until the episode
    ends. Move ends less than 1e-9 s apart are one epoch. With K = 1 every step is one move, exactly the
    paper's semi-Markov model.

    ## Reward
    Each UAV is rewarded once per move, at the epoch its move ends: `-e` if it tried to leave the
    area, else `eps1 / (1 + avg AoI) + eps2 / (1 + max AoI)` read at that epoch (eq. 14); 0 while busy.
    With cell actions: once per flight, at its arrival, the sum of its moves' eq. (14) rewards (at the
    terminating step every UAV gets what its unfinished flight earned). A step of the env then lasts
    until the first arrival of a UAV (or the end); the budget counts simulator moves, as per step.
    `reward=` picks another: a name in `uavbench.REWARDS` (`"aoi_drop"`: the epoch's AoI drop, the same
    for every UAV) or a callable of a `uavbench.core.rewards.RewardStep` returning a scalar, (K,)-per-copy
    or (B, K) values (broadcast). The reward never changes the dynamics or J.

    ## Episode end
    The step whose epoch reaches or passes T terminates the episode for every agent (a true
    terminal: the remaining time is part of the state); there is no truncation. `infos[agent]`
    then holds `"episode"`: J (eq. 9), time-averaged average and maximum AoI, moves, out-of-area moves.
    With `flat_info=True` every info holds the same scalar keys at every step instead, the episode
    statistics so far as `episode_J`, `episode_time_avg_aoi`, ... (the form TorchRL and BenchMARL
    need: they build tensor specs from the first info; docs/interop.md).

    ## Arguments
    `n_uavs=1`, `sensor_positions=None` ((N, 2) metres), `n_sensors=120` and `seed=0` for a
    uniform random map, `params=SystemParams()` or keyword overrides of its fields,
    `obs_mode="paper"`, `render_mode=None`, `flat_info=False`, `action_mode="step"` (or `"cell"`), `reward="paper"`,
    `cell_mask="any"` (or `"occupied"`, cell actions only), or `task=ID, split="test", index=0,
    phase="after"` for a registered task.

    ## Information model
    With a `-v1` task (or `prior_positions=`), the "discover" model of docs/model.md: the grid
    observation's sensor counts and AoI channels show the belief (the pre-disaster deployment map,
    corrected in every cell a UAV has hovered over this episode), `scenario.positions` is that
    deployment map, `sim` is refused, and `knowledge` says what an agent may know. Every
    `reset` starts again from the deployment map. The paper observation holds no positions.

    ## Version history
    v0: initial release. v1 task ids: the "discover" information model on the same tasks.
    """

    metadata = {"name": ENV_NAME, "render_modes": ["rgb_array", "human"], "is_parallelizable": True, "render_fps": 8}

    def __init__(self, *, trail_length: int | None = 60, flat_info: bool = False, **kwargs: Any) -> None:
        if not isinstance(flat_info, bool):
            raise TypeError(f"flat_info must be a bool, got {type(flat_info).__name__} {flat_info!r}")
        self.flat_info = flat_info
        scenario = resolve_scenario(**kwargs)
        self.scenario = scenario.public()
        self.params = scenario.params
        self.render_mode = scenario.render_mode
        self._session = SimSession(scenario, trail_length=trail_length)
        self.possible_agents = [f"uav_{k}" for k in range(scenario.n_uavs)]
        self._index = {name: k for k, name in enumerate(self.possible_agents)}
        low, high = self._session.observer.low_high()
        self._observation_spaces = {a: spaces.Box(low, high, dtype=np.float32) for a in self.possible_agents}
        self._action_spaces = {a: spaces.Discrete(self._session.n_actions) for a in self.possible_agents}
        self.agents: list[str] = []
        self._actions = np.zeros(scenario.n_uavs, dtype=np.int64)

    def observation_space(self, agent: str) -> spaces.Box:
        return self._observation_spaces[agent]

    def action_space(self, agent: str) -> spaces.Discrete:
        return self._action_spaces[agent]

    def reset(self, seed: int | None = None, options: dict | None = None):
        """Start a new episode; the dynamics are deterministic, `seed` only seeds the spaces."""
        if seed is not None:
            for k, agent in enumerate(self.possible_agents):
                self._action_spaces[agent].seed(seed + k)
                self._observation_spaces[agent].seed(seed + k)
        obs = self._session.reset()
        self.agents = list(self.possible_agents)
        observations = {a: obs[k].copy() for k, a in enumerate(self.agents)}
        infos = {a: self._session.info(k, flat=self.flat_info) for k, a in enumerate(self.agents)}
        return observations, infos

    def step(self, actions: dict[str, Any]):
        session = self._session
        if not session.started:
            raise RuntimeError("step() called before reset(): call reset() first")
        if not self.agents:
            raise RuntimeError("step() called after the episode terminated (t >= T): call reset()")
        if not isinstance(actions, dict):
            raise TypeError(f"actions must be a dict agent -> action, got {type(actions).__name__}")
        index = self._index
        if not index.keys() >= actions.keys():
            unknown = next(agent for agent in actions if agent not in index)
            raise ValueError(f"unknown agent {unknown!r} in actions; agents are {self.possible_agents}")
        ready = session.ready
        chosen = self._actions
        n = session.n_actions
        for k, agent in enumerate(self.possible_agents):
            if agent in actions:
                value = check_action(actions[agent], agent, n)
                chosen[k] = value if ready[k] else 0
            elif ready[k]:
                raise ValueError(f"agent {agent!r} is ready to decide but has no action in actions")
            else:
                chosen[k] = 0
        obs = session.step(chosen, self.possible_agents)
        done = session.done
        agents = self.agents
        obs = obs.copy()  # one copy of the reused buffer; the agents' observations are views of it
        observations = dict(zip(agents, obs))
        rewards = dict(zip(agents, session.last_reward))
        terminations = dict.fromkeys(agents, done)
        truncations = dict.fromkeys(agents, False)
        info, flat = session.info, self.flat_info
        infos = {a: info(k, flat) for k, a in enumerate(agents)}
        if done:
            self.agents = []
        return observations, rewards, terminations, truncations, infos

    def render(self):
        return self._session.render(self.render_mode)

    def save_trajectory(self, path: str, title: str | None = None) -> None:
        """Write a PNG of the episode so far: the sensors coloured by AoI and every UAV's path."""
        self._session.save_trajectory(path, title)

    def episode_stats(self) -> dict[str, float | int]:
        from .session import episode_stats

        return episode_stats(self._session.sim)

    def close(self) -> None:
        self._session.close()


def parallel_env(**kwargs: Any) -> AoIParallelEnv:
    """The PettingZoo `ParallelEnv` of the AoI collection problem (see `AoIParallelEnv`)."""
    return AoIParallelEnv(**kwargs)


def raw_env(**kwargs: Any):
    """The AEC view without extra wrappers."""
    return parallel_to_aec(AoIParallelEnv(**kwargs))


def env(**kwargs: Any):
    """The AEC view (`parallel_to_aec`) of the parallel env."""
    return raw_env(**kwargs)
