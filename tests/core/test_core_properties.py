"""Properties of the dynamics on random small layouts and random action sequences (hypothesis).

The expectations come from the independent event-driven reference `aoi_reference.RefSim`
or from invariants of docs/model.md; the code under test only supplies the observed values.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import uavbench
from uavbench import BatchedSim, SystemParams
from uavbench.core.observe import make_observer

from aoi_reference import RefSim, xi_of

SETTINGS = settings(max_examples=100, deadline=None, suppress_health_check=[HealthCheck.too_slow])
CELL = 50.0


@st.composite
def scenarios(draw, max_uavs=3, min_uavs=1):
    """A small area, a layout with some crowded cells, a fleet size, a short horizon, actions."""
    side = draw(st.one_of(st.sampled_from([2 * CELL, 3 * CELL, 4 * CELL]), st.floats(51.0, 200.0)))
    n = draw(st.integers(1, 6))
    # a few "hot" points so that several SNs often share a cell, plus uniform SNs and edges
    hot = draw(st.lists(st.tuples(st.floats(0, side), st.floats(0, side)), min_size=1, max_size=3))
    point = st.one_of(
        st.sampled_from(hot),
        st.tuples(st.floats(0, side), st.floats(0, side)),
        st.tuples(st.sampled_from([0.0, CELL, side]), st.floats(0, side)),
    )
    positions = draw(st.lists(point, min_size=n, max_size=n))
    k = draw(st.integers(min_uavs, max_uavs))
    steps = draw(st.integers(1, 30))
    actions = draw(st.lists(st.lists(st.integers(0, 3), min_size=k, max_size=k), min_size=steps, max_size=steps))
    extra = draw(st.fixed_dictionaries({}, optional={
        "decision_time_s": st.sampled_from([0.0, 0.1, 0.5]),
        "speed_mps": st.sampled_from([20.0, 25.0, 7.0]),
        "weight_avg_aoi": st.sampled_from([0.0, 3.0, 10.0]),
        "weight_max_aoi": st.sampled_from([0.0, 7.0, 10.0]),
        "out_of_area_penalty": st.sampled_from([0.0, 2.0, 5.5]),
    }))
    # T of at least one move (SystemParams rejects a shorter one: no decision epoch would fit)
    move_time = extra.get("decision_time_s", 0.1) + CELL / extra.get("speed_mps", 20.0)
    horizon = draw(st.floats(move_time, move_time + 40.0))
    return dict(side=side, positions=positions, k=k, horizon=horizon, actions=actions, extra=extra)


def _par_env(sc, **kw):
    return uavbench.parallel_env(n_uavs=sc["k"], sensor_positions=sc["positions"], area_side_m=sc["side"],
                                 horizon_s=sc["horizon"], **sc["extra"], **kw)


def _ref(sc):
    return RefSim(sc["positions"], n_uavs=sc["k"], area_side_m=sc["side"], horizon_s=sc["horizon"], **sc["extra"])


@SETTINGS
@given(scenarios())
def test_env_matches_the_reference_model(sc):
    env = _par_env(sc)
    ref = _ref(sc)
    obs, infos = env.reset()
    agents = env.possible_agents
    n = len(sc["positions"])
    for n_steps, acts in enumerate(sc["actions"], start=1):
        action = {a: acts[k] for k, a in enumerate(agents)}
        obs, rew, term, trunc, infos = env.step(action)
        r = ref.step(acts)
        for k, a in enumerate(agents):
            info = infos[a]
            assert info["t"] == pytest.approx(r.t, rel=1e-12, abs=1e-12)
            assert info["dt"] == pytest.approx(r.dt, rel=1e-9, abs=1e-12)
            assert info["ready"] == r.ready[k]
            assert info["out_of_bounds"] == r.oob[k]
            assert info["avg_aoi"] == pytest.approx(r.avg, rel=1e-9, abs=1e-9)
            assert info["max_aoi"] == pytest.approx(r.max, rel=1e-9, abs=1e-9)
            assert rew[a] == pytest.approx(r.reward[k], rel=1e-9, abs=1e-12)
            assert term[a] == r.terminated and trunc[a] is False
            np.testing.assert_allclose(obs[a][:n] * sc["horizon"], r.aoi, rtol=1e-5, atol=1e-5)
        np.testing.assert_allclose(env.sim.aoi()[0], r.aoi, rtol=1e-9, atol=1e-9)
        assert [tuple(divmod(int(c), env.sim.cells_per_side)[::-1]) for c in env.sim.uav_cell[0]] == r.cells
        if r.terminated:
            stats = infos[agents[0]]["episode"]
            if ref.obj_m:  # (with no epoch t_z <= T, J is undefined in docs/model.md; not checked here)
                assert stats["J"] == pytest.approx(ref.objective, rel=1e-9)
            assert stats["decision_epochs"] == n_steps
            assert stats["time_avg_aoi"] == pytest.approx(ref.time_avg, rel=1e-9, abs=1e-12)
            assert stats["time_max_aoi"] == pytest.approx(ref.time_max, rel=1e-9, abs=1e-12)
            assert env.agents == []
            break
    else:
        assert float(env.sim.objective[0]) == pytest.approx(ref.objective, rel=1e-9)
        assert float(env.sim.time_avg_aoi[0]) == pytest.approx(ref.time_avg, rel=1e-9, abs=1e-12)
        assert float(env.sim.time_max_aoi[0]) == pytest.approx(ref.time_max, rel=1e-9, abs=1e-12)


@SETTINGS
@given(scenarios())
def test_aoi_invariants(sc):
    """AoI >= 0; SNs not received in a step age by exactly dt; the clock only grows."""
    env = _par_env(sc)
    ref = _ref(sc)
    env.reset()
    sim = env.sim
    before = sim.aoi()[0].copy()
    t_before = float(sim.t[0])
    assert np.all(before == 0.0)
    for acts in sc["actions"]:
        _, _, term, _, infos = env.step({a: acts[k] for k, a in enumerate(env.possible_agents)})
        r = ref.step(acts)
        after = sim.aoi()[0]
        t_after = float(sim.t[0])
        dt = t_after - t_before
        assert dt > 0 and infos[env.possible_agents[0]]["dt"] == pytest.approx(dt, rel=1e-12)
        assert np.all(after >= 0.0)
        received = {s for _, s, _ in r.receptions}
        for i in range(len(before)):
            if i in received:
                assert after[i] <= before[i] + dt + 1e-9
            else:
                assert after[i] == pytest.approx(before[i] + dt, rel=1e-12, abs=1e-12)
        before, t_before = after.copy(), t_after
        if any(term.values()):
            break


@SETTINGS
@given(scenarios(), st.sampled_from(["paper", "grid"]))
def test_observations_lie_in_the_observation_space(sc, mode):
    env = _par_env(sc, obs_mode=mode)
    obs, _ = env.reset()
    for a in env.possible_agents:
        assert env.observation_space(a).contains(obs[a])
    for acts in sc["actions"]:
        obs, _, term, _, _ = env.step({a: acts[k] for k, a in enumerate(env.possible_agents)})
        for a in obs:
            assert env.observation_space(a).contains(obs[a]), (a, obs[a])
        if any(term.values()):
            break


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.data(), st.integers(1, 3), st.integers(2, 4), st.sampled_from(["paper", "grid"]))
def test_batched_sim_equals_scalar_envs(data, k, b, mode):
    """B copies in one BatchedSim == B scalar AoIParallelEnv runs, step for step."""
    side = 150.0
    n = data.draw(st.integers(1, 5))
    point = st.tuples(st.floats(0, side), st.floats(0, side))
    layouts = [data.draw(st.lists(point, min_size=n, max_size=n)) for _ in range(b)]
    horizon = data.draw(st.floats(2.6, 30.0))  # at least one move (phi + l/v = 2.6 s)
    steps = data.draw(st.integers(1, 25))
    actions = np.array(data.draw(st.lists(st.lists(st.lists(st.integers(0, 3), min_size=k, max_size=k),
                                                   min_size=b, max_size=b), min_size=steps, max_size=steps)))
    params = SystemParams(area_side_m=side, horizon_s=horizon)
    sim = BatchedSim([np.array(l) for l in layouts], params, n_uavs=k)
    observer = make_observer(sim, mode)
    envs = [uavbench.parallel_env(n_uavs=k, sensor_positions=l, params=params, obs_mode=mode) for l in layouts]
    sim.reset()
    o_b = observer()
    for i, e in enumerate(envs):
        o, _ = e.reset()
        for kk, a in enumerate(e.possible_agents):
            np.testing.assert_array_equal(o_b[i, kk], o[a])
    alive = np.ones(b, dtype=bool)
    for step_actions in actions:
        if not alive.all():
            break
        res = sim.step(step_actions)
        o_b = observer()
        for i, e in enumerate(envs):
            o, rew, term, _, infos = e.step({a: int(step_actions[i, kk]) for kk, a in enumerate(e.possible_agents)})
            for kk, a in enumerate(e.possible_agents):
                np.testing.assert_array_equal(o_b[i, kk], o[a])
                assert res.reward[i, kk] == rew[a]
                assert bool(res.out_of_bounds[i, kk]) == infos[a]["out_of_bounds"]
                assert bool(sim.ready[i, kk]) == infos[a]["ready"]
                assert bool(res.terminated[i]) == term[a]
                assert float(sim.t[i]) == infos[a]["t"]
                assert float(res.dt[i]) == infos[a]["dt"]
                assert float(sim.avg_aoi[i]) == infos[a]["avg_aoi"]
                assert float(sim.max_aoi[i]) == infos[a]["max_aoi"]
            if res.terminated[i]:
                alive[i] = False
                stats = infos[e.possible_agents[0]]["episode"]
                # J is NaN when no epoch falls within T (the first move ends after T)
                assert stats["J"] == pytest.approx(float(sim.objective[i]), rel=0, abs=0, nan_ok=True)
                assert stats["time_avg_aoi"] == float(sim.time_avg_aoi[i])
                assert stats["time_max_aoi"] == float(sim.time_max_aoi[i])


@SETTINGS
@given(scenarios(max_uavs=1), st.sampled_from(["paper", "grid"]))
def test_single_uav_parallel_env_equals_gym_env(sc, mode):
    par = _par_env(sc, obs_mode=mode)
    gym_env = uavbench.AoIEnv(sensor_positions=sc["positions"], area_side_m=sc["side"], horizon_s=sc["horizon"],
                              obs_mode=mode, **sc["extra"])
    o_p, i_p = par.reset(seed=3)
    o_g, i_g = gym_env.reset(seed=3)
    np.testing.assert_array_equal(o_p["uav_0"], o_g)
    assert par.observation_space("uav_0") == gym_env.observation_space
    assert par.action_space("uav_0") == gym_env.action_space
    for acts in sc["actions"]:
        o_p, r_p, t_p, tr_p, i_p = par.step({"uav_0": acts[0]})
        o_g, r_g, t_g, tr_g, i_g = gym_env.step(acts[0])
        np.testing.assert_array_equal(o_p["uav_0"], o_g)
        assert r_p["uav_0"] == r_g and t_p["uav_0"] == t_g and tr_p["uav_0"] == tr_g
        info_p = dict(i_p["uav_0"])
        info_g = dict(i_g)
        np.testing.assert_array_equal(info_p.pop("action_mask"), info_g.pop("action_mask"))
        ep_p, ep_g = info_p.pop("episode", None), info_g.pop("episode", None)
        assert info_p == info_g
        if ep_p is not None or ep_g is not None:  # J may be NaN (no epoch within T): compare as arrays
            assert ep_p.keys() == ep_g.keys()
            np.testing.assert_array_equal([ep_p[key] for key in ep_p], [ep_g[key] for key in ep_p])
        if t_g:
            break


@settings(max_examples=30, deadline=None)
@given(st.integers(0, 2**31 - 1), st.lists(st.integers(0, 3), min_size=1, max_size=80),
       st.sampled_from(["paper", "grid"]))
def test_full_episode_determinism_for_a_seed(seed, actions, mode):
    kw = dict(seed=seed, n_sensors=25, horizon_s=60.0, obs_mode=mode)
    e1, e2 = uavbench.AoIEnv(**kw), uavbench.AoIEnv(**kw)
    np.testing.assert_array_equal(e1.scenario.positions, e2.scenario.positions)
    o1, _ = e1.reset(seed=seed)
    o2, _ = e2.reset(seed=seed)
    assert o1.tobytes() == o2.tobytes()
    for a in actions:
        s1, s2 = e1.step(a), e2.step(a)
        assert s1[0].tobytes() == s2[0].tobytes()
        assert s1[1:4] == s2[1:4]
        assert s1[4]["t"] == s2[4]["t"] and s1[4].get("episode") == s2[4].get("episode")
        if s1[2]:
            break
    # a second episode of the same env repeats the first exactly
    o3, _ = e1.reset()
    assert o3.tobytes() == o1.tobytes()


def test_different_seeds_give_different_maps():
    a = uavbench.AoIEnv(seed=1, n_sensors=25).scenario.positions
    b = uavbench.AoIEnv(seed=2, n_sensors=25).scenario.positions
    assert a.shape == b.shape == (25, 2)
    assert not np.array_equal(a, b)
    assert np.all((a >= 0) & (a <= 1000))


@SETTINGS
@given(scenarios(min_uavs=2), st.data())
def test_event_driven_semantics(sc, data):
    """The clock goes to the earliest move end; only ready UAVs act; busy actions are ignored.

    Move ends are predicted here from docs/model.md: a move started at t0 into cell j ends at
    t0 + phi + l/v + hover_j, an off-grid move at t0 + phi + l/v.
    """
    env = _par_env(sc)
    twin = _par_env(sc)  # same ready actions, other (ignored or omitted) actions of busy UAVs
    geo = _ref(sc)       # geometry only: cells, hover times
    env.reset()
    twin.reset()
    agents = env.possible_agents
    c = geo.c
    cell = {a: (0, 0) for a in agents}
    end = {a: 0.0 for a in agents}
    ready = {a: True for a in agents}
    deltas = {0: (0, 1), 1: (0, -1), 2: (-1, 0), 3: (1, 0)}
    for acts in sc["actions"]:
        t0 = float(env.sim.t[0])
        act_env = {a: acts[k] for k, a in enumerate(agents)}
        act_twin = {}
        for k, a in enumerate(agents):
            if ready[a]:
                act_twin[a] = acts[k]
            elif data.draw(st.booleans()):
                act_twin[a] = data.draw(st.integers(0, 3))
        for k, a in enumerate(agents):
            if ready[a]:
                dc, dr = deltas[acts[k]]
                col, row = cell[a][0] + dc, cell[a][1] + dr
                if 0 <= col < c and 0 <= row < c:
                    cell[a] = (col, row)
                    end[a] = t0 + geo.move_time + geo.hover((col, row))
                else:
                    end[a] = t0 + geo.move_time
        obs, rew, term, _, infos = env.step(act_env)
        obs_t, rew_t, term_t, _, infos_t = twin.step(act_twin)
        t1 = infos[agents[0]]["t"]
        assert t1 == pytest.approx(min(end.values()), rel=1e-12)
        for k, a in enumerate(agents):
            if abs(end[a] - t1) > 1e-9:  # near-ties split by rounding: see test_simultaneous_move_ends_*
                assert infos[a]["ready"] == (end[a] < t1)
            elif end[a] == t1:
                assert infos[a]["ready"]
            assert int(env.sim.uav_cell[0, k]) == cell[a][1] * c + cell[a][0]
            assert rew[a] == rew_t[a]
            np.testing.assert_array_equal(obs[a], obs_t[a])
            assert infos[a]["t"] == infos_t[a]["t"] and term[a] == term_t[a]
            if infos[a]["ready"]:
                assert infos[a]["action_mask"].tolist() == [1, 1, 1, 1]
                if infos[a]["out_of_bounds"]:
                    assert rew[a] == -geo.p["out_of_area_penalty"]
                else:
                    assert rew[a] > 0.0 or geo.p["weight_avg_aoi"] + geo.p["weight_max_aoi"] == 0.0
            else:
                assert infos[a]["action_mask"].tolist() == [1, 0, 0, 0]  # the placeholder action only
                assert rew[a] == 0.0
        ready = {a: infos[a]["ready"] for a in agents}
        if any(term.values()):
            break


def test_simultaneous_move_ends_share_one_epoch():
    pos = [(106.8125, 1.0)]  # one SN in cell (2, 0)
    env = uavbench.parallel_env(n_uavs=2, sensor_positions=pos, area_side_m=150.0, horizon_s=100.0)
    env.reset()
    # uav_0: up, right, down, right (collects the SN on its 4th move): ends at 4 * 2.6 + xi
    # uav_1: right, right (collects the SN on its 2nd move), up, up:      ends at 4 * 2.6 + xi
    queue = {"uav_0": [0, 3, 1, 3], "uav_1": [3, 3, 0, 0]}
    infos = {a: {"ready": True} for a in env.possible_agents}
    for _ in range(6):
        act = {a: queue[a].pop(0) for a in env.possible_agents if infos[a]["ready"] and queue[a]}
        _, _, _, _, infos = env.step(act)
        if not queue["uav_0"] and not queue["uav_1"]:
            break
    t_expected = 4 * 2.6 + xi_of(math.hypot(125.0 - 106.8125, 25.0 - 1.0))
    # the model: both 4th moves end at the same epoch, where both UAVs are ready
    assert infos["uav_0"]["t"] == pytest.approx(t_expected, rel=1e-12)
    assert infos["uav_0"]["ready"] and infos["uav_1"]["ready"]
