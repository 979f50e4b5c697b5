"""The registry, the Agent interface's guarantees and `evaluate`."""

from __future__ import annotations

import numpy as np
import pytest

import uavbench.agents as ua
from agent_helpers import sensors_at, tiny_params
from uavbench.agents import Agent, AgentSpec, NotPrivilegedError, evaluate, list_agents, make_agent, register_agent
from uavbench.agents.registry import _REGISTRY


def test_references_are_registered():
    assert {"random", "greedy-max-aoi", "tour"} <= set(list_agents())
    assert isinstance(make_agent("random"), ua.RandomAgent)
    assert make_agent("tour", time_limit_s=1.0).solver_options["time_limit_s"] == 1.0
    assert make_agent("greedy-max-aoi").privileged and not make_agent("random").privileged


def test_unknown_name_suggests_close_matches():
    with pytest.raises(ValueError, match="did you mean 'tour'"):
        make_agent("tuor")
    with pytest.raises(ValueError, match="unknown agent"):
        make_agent("nothing-like-it")


def test_unknown_config_key_is_a_type_error_naming_it():
    with pytest.raises(TypeError, match="'time_limit'.*did you mean 'time_limit_s'"):
        make_agent("tour", time_limit=1.0)
    with pytest.raises(TypeError, match="'speed'"):
        make_agent("random", speed=3)


class Still(Agent):
    def act(self, obs, context):
        return np.zeros((context.n_envs, context.n_uavs), dtype=np.int64)


def not_an_agent():
    return object()


def test_registering_twice_is_an_error():
    spec = AgentSpec("test-still", f"{__name__}:Still")
    register_agent(spec)
    try:
        with pytest.raises(ValueError, match="already registered"):
            register_agent(spec)
        with pytest.raises(ValueError, match="lower-case"):
            AgentSpec("Bad Name", f"{__name__}:Still")
        with pytest.raises(TypeError, match="takes an AgentSpec"):
            register_agent(Still)  # the one way to register is a spec
        assert isinstance(make_agent("test-still"), Still)
    finally:
        del _REGISTRY["test-still"]


def test_factory_must_return_an_agent():
    register_agent(AgentSpec("test-not-an-agent", f"{__name__}:not_an_agent"))
    try:
        with pytest.raises(TypeError, match="not a uavbench Agent"):
            make_agent("test-not-an-agent")
    finally:
        del _REGISTRY["test-not-an-agent"]


class _Peeker(Agent):
    """Not privileged, yet tries to read the world."""

    def act(self, obs, context):
        context.world
        return np.zeros((context.n_envs, context.n_uavs), dtype=np.int64)


def test_learned_agents_cannot_read_the_world():
    params = tiny_params(3, moves=10)
    with pytest.raises(NotPrivilegedError):
        evaluate(_Peeker(), sensors_at([4], params), params=params, episodes=1, bound=False)


class _Vandal(Agent):
    privileged = True

    def act(self, obs, context):
        context.world.uav_cell[0, 0] = 5
        return np.zeros((context.n_envs, context.n_uavs), dtype=np.int64)


def test_world_view_is_read_only():
    params = tiny_params(3, moves=10)
    with pytest.raises(ValueError, match="read-only"):
        evaluate(_Vandal(), sensors_at([4], params), params=params, episodes=1, bound=False)


class _Wrong(Agent):
    def act(self, obs, context):
        return np.zeros((context.n_envs + 1, context.n_uavs), dtype=np.int64)


def test_wrong_action_shape_is_an_error():
    params = tiny_params(3, moves=10)
    with pytest.raises(ValueError, match="shape"):
        evaluate(_Wrong(), sensors_at([4], params), params=params, episodes=1, bound=False)


def test_observations_reach_the_agent_in_its_mode():
    seen = []

    class Looker(Agent):
        obs_mode = "grid"

        def act(self, obs, context):
            seen.append(obs.shape)
            return np.full((context.n_envs, context.n_uavs), 3, dtype=np.int64)

    params = tiny_params(3, moves=5)
    evaluate(Looker(), sensors_at([4, 5], params), params=params, episodes=2, bound=False)
    assert seen[0] == (2, 1, 6, 3, 3)


def test_evaluate_raw_layout_metrics_and_gap():
    params = tiny_params(4, moves=120)
    pos = sensors_at([1, 6, 11, 14, 14], params, jitter=10.0)
    res = evaluate("greedy-max-aoi", pos, params=params, episodes=3)
    for name in ua.METRICS:
        assert getattr(res, name).shape == (3,)
    assert np.all(res.J == res.J[0])                               # deterministic agent, identical copies
    assert res.gap == pytest.approx((res.mean("J") - res.bound.objective) / res.bound.objective)
    assert res.bound.objective < res.mean("J")
    assert res.moves[0] == res.epochs[0]                           # one UAV: one move per epoch
    summary = res.summary()
    assert summary["J"] == res.mean("J") and summary["J_bound"] == res.bound.objective


def test_random_agent_is_seeded():
    params = tiny_params(4, moves=80)
    pos = sensors_at([1, 6, 11], params)
    a = evaluate("random", pos, params=params, episodes=4, seed=1, bound=False)
    b = evaluate("random", pos, params=params, episodes=4, seed=1, bound=False)
    c = evaluate("random", pos, params=params, episodes=4, seed=2, bound=False)
    assert np.array_equal(a.J, b.J) and not np.array_equal(a.J, c.J)
    assert len(set(a.J.tolist())) > 1                              # the copies differ
    assert a.oob_moves.sum() > 0


def test_evaluate_a_registered_task():
    res = evaluate("greedy-max-aoi", "uavbench/paper-v0", split="test", index=0, episodes=1)
    assert res.task_id == "uavbench/paper-v0" and res.n_uavs == 1
    assert 0 < res.bound.objective < res.mean("J")
    assert res.oob_moves.sum() == 0
