"""Agents: the `Agent` interface, the registry, `evaluate`, the non-learning references, bounds.

    >>> import uavbench.agents as ua
    >>> ua.list_agents()
    ['a2c', 'cellpick', ..., 'tour', 'tour-replan', 'tour-stale']
    >>> res = ua.evaluate(ua.make_agent("greedy-max-aoi"), "uavbench/paper-v0", index=0, episodes=1)

Every registered agent is an `AgentSpec` (`spec.py`), the built-in ones one declarative file each in
`specs/`: the harness reads the spec, the class is imported when an agent is made. The rooms: the
non-learning references in `references/`, the plumbing the learners share in `training/`, one
sub-package per training stack (`native/`, `mldrl/`, `sb3/`, `maskppo/`); the lower bound is a task's
(`uavbench.tasks.bounds`, re-exported here). docs/agents.md documents the interface and the references;
docs/bounds.md the lower bounds; docs/architecture.md the rooms.
"""

from ..tasks.bounds import BoundResult, objective_lower_bound
from .base import Agent, AgentContext, NotPrivilegedError, WorldView
from .evaluate import METRICS, EvalResult, evaluate, task_bound
from .references import BeliefGreedyAgent, GreedyMaxAoIAgent, RandomAgent, ReplanTourAgent, StaleTourAgent, TourAgent
from .registry import agent_spec, list_agents, make_agent, register_agent, register_spec_files
from .spec import AgentSpec

__all__ = [
    "Agent", "AgentContext", "WorldView", "NotPrivilegedError",
    "register_agent", "register_spec_files", "list_agents", "make_agent", "agent_spec", "AgentSpec",
    "evaluate", "EvalResult", "METRICS", "task_bound",
    "objective_lower_bound", "BoundResult",
    "RandomAgent", "GreedyMaxAoIAgent", "TourAgent", "StaleTourAgent", "BeliefGreedyAgent", "ReplanTourAgent",
]


register_spec_files()  # every built-in agent, from its declarative file in specs/ (nothing is imported yet)
