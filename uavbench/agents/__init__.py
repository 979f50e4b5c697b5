"""Agents: the `Agent` interface, the registry, `evaluate`, the non-learning references, bounds.

    >>> import uavbench.agents as ua
    >>> ua.list_agents()
    ['greedy-max-aoi', 'random', 'tour']
    >>> res = ua.evaluate(ua.make_agent("greedy-max-aoi"), "uavbench/paper-v0", index=0, episodes=1)

docs/agents.md documents the interface and the references; docs/bounds.md the lower bounds.
"""

from .base import Agent, AgentContext, NotPrivilegedError, WorldView
from .bounds import BoundResult, objective_lower_bound
from .discovery import BeliefGreedyAgent, ReplanTourAgent, StaleTourAgent
from .evaluate import METRICS, EvalResult, evaluate, task_bound
from .greedy import GreedyMaxAoIAgent
from .random_agent import RandomAgent
from .registry import AgentSpec, agent_spec, list_agents, make_agent, register_agent
from .tour import TourAgent

__all__ = [
    "Agent", "AgentContext", "WorldView", "NotPrivilegedError",
    "register_agent", "list_agents", "make_agent", "agent_spec", "AgentSpec",
    "evaluate", "EvalResult", "METRICS", "task_bound",
    "objective_lower_bound", "BoundResult",
    "RandomAgent", "GreedyMaxAoIAgent", "TourAgent", "StaleTourAgent", "BeliefGreedyAgent", "ReplanTourAgent",
]


def _register_references() -> None:
    for cls in (RandomAgent, GreedyMaxAoIAgent, TourAgent, StaleTourAgent, BeliefGreedyAgent, ReplanTourAgent):
        if cls.name not in list_agents():
            register_agent(cls.name, cls)


_register_references()

# The learned references register themselves without importing torch (it loads on first use).
from . import mldrl as _mldrl  # noqa: E402,F401
from . import sb3 as _sb3  # noqa: E402,F401
from . import native as _native  # noqa: E402,F401
from . import maskppo as _maskppo  # noqa: E402,F401
