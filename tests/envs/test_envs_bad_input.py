"""Bad input fails loudly, with an error that names the agent, field or value at fault."""

from __future__ import annotations

import math

import numpy as np
import pytest

import uavbench
from uavbench import BatchedSim, SystemParams

SMALL = dict(n_sensors=5, horizon_s=20.0)


# ---------------------------------------------------------------------------- actions, Gymnasium
@pytest.fixture
def gym_env():
    env = uavbench.AoIEnv(**SMALL)
    env.reset()
    return env


@pytest.mark.parametrize(
    "action, exc, pattern",
    [
        (4, ValueError, r"the UAV.*0\.\.3.*got 4"),
        (-1, ValueError, r"the UAV.*got -1"),
        (10**30, ValueError, r"the UAV.*got 1000000000000000000000000000000"),
        ("0", TypeError, r"the UAV.*str '0'"),
        (1.5, TypeError, r"the UAV.*1\.5"),
        (math.inf, TypeError, r"the UAV.*inf"),
        (True, TypeError, r"the UAV.*bool True"),
        (np.bool_(False), TypeError, r"the UAV.*bool"),
        (math.nan, ValueError, r"the UAV.*NaN"),
        (None, TypeError, r"the UAV.*None"),
        ([1], TypeError, r"the UAV.*list"),
        (np.array([1, 2]), ValueError, r"the UAV.*shape \(2,\)"),
    ],
)
def test_gym_env_rejects_bad_actions(gym_env, action, exc, pattern):
    with pytest.raises(exc, match=pattern):
        gym_env.step(action)
    # a rejected action leaves the state untouched
    assert float(gym_env.unwrapped.sim.t[0]) == 0.0
    assert int(gym_env.unwrapped.sim.steps[0]) == 0


@pytest.mark.parametrize("action", [2, 2.0, np.int64(2), np.int8(2), np.array(2), np.array([2]), np.float32(2.0)])
def test_gym_env_accepts_integer_like_actions(gym_env, action):
    _, reward, _, _, info = gym_env.step(action)
    assert info["out_of_bounds"] and reward == -2.0  # left from the hangar


def test_gym_env_step_before_reset():
    env = uavbench.AoIEnv(**SMALL)
    with pytest.raises(RuntimeError, match=r"before reset"):
        env.step(0)


def test_gym_env_step_after_the_end(gym_env):
    while not gym_env.step(0)[2]:
        pass
    with pytest.raises(RuntimeError, match=r"terminated.*reset"):
        gym_env.step(0)
    gym_env.reset()
    gym_env.step(0)  # fine again


def test_gym_env_is_single_uav():
    with pytest.raises(ValueError, match="n_uavs"):
        uavbench.AoIEnv(n_uavs=2, **SMALL)


def test_render_before_reset():
    env = uavbench.AoIEnv(render_mode="rgb_array", **SMALL)
    with pytest.raises(RuntimeError, match="reset"):
        env.render()


# ---------------------------------------------------------------------------- actions, PettingZoo
@pytest.fixture
def par_env():
    env = uavbench.parallel_env(n_uavs=2, **SMALL)
    env.reset()
    return env


@pytest.mark.parametrize(
    "action, exc, pattern",
    [
        (9, ValueError, r"uav_1.*got 9"),
        (-2, ValueError, r"uav_1.*got -2"),
        ("up", TypeError, r"uav_1.*str 'up'"),
        (0.5, TypeError, r"uav_1.*0\.5"),
        (True, TypeError, r"uav_1.*bool"),
        (math.nan, ValueError, r"uav_1.*NaN"),
        (None, TypeError, r"uav_1.*None"),
    ],
)
def test_parallel_env_rejects_bad_actions(par_env, action, exc, pattern):
    with pytest.raises(exc, match=pattern):
        par_env.step({"uav_0": 0, "uav_1": action})
    assert float(par_env.sim.t[0]) == 0.0


def test_parallel_env_unknown_agent(par_env):
    with pytest.raises(ValueError, match=r"unknown agent 'uav_7'"):
        par_env.step({"uav_0": 0, "uav_1": 0, "uav_7": 1})


def test_parallel_env_missing_action_of_a_ready_agent(par_env):
    with pytest.raises(ValueError, match=r"'uav_1' is ready.*no action"):
        par_env.step({"uav_0": 0})


def test_parallel_env_busy_agent_may_be_omitted():
    env = uavbench.parallel_env(n_uavs=2, sensor_positions=[[75.0, 25.0]], area_side_m=150.0, horizon_s=50.0)
    env.reset()
    _, _, _, _, infos = env.step({"uav_0": 3, "uav_1": 0})  # uav_0 hovers over (1, 0)
    assert not infos["uav_0"]["ready"] and infos["uav_1"]["ready"]
    env.step({"uav_1": 0})  # no error


def test_parallel_env_actions_must_be_a_dict(par_env):
    with pytest.raises(TypeError, match="dict"):
        par_env.step([0, 0])


def test_parallel_env_step_before_reset():
    env = uavbench.parallel_env(n_uavs=2, **SMALL)
    with pytest.raises(RuntimeError, match="before reset"):
        env.step({"uav_0": 0, "uav_1": 0})


def test_parallel_env_step_after_the_end(par_env):
    while par_env.agents:
        par_env.step({a: 0 for a in par_env.agents})
    with pytest.raises(RuntimeError, match=r"terminated.*reset"):
        par_env.step({"uav_0": 0, "uav_1": 0})


# ---------------------------------------------------------------------------- BatchedSim and vector env
def _sim(b=2, k=2):
    return BatchedSim([np.array([[10.0, 10.0], [500.0, 500.0]])] * b, SystemParams(horizon_s=10.0), n_uavs=k)


def test_batched_sim_step_before_reset():
    with pytest.raises(RuntimeError, match=r"reset"):
        _sim().step(np.zeros((2, 2), dtype=np.int64))


@pytest.mark.parametrize(
    "actions, exc, pattern",
    [
        (np.zeros((2, 3), dtype=np.int64), ValueError, r"shape.*\(2, 2\).*\(2, 3\)"),
        (np.full((2, 2), 1.5), TypeError, r"integers"),
        (np.full((2, 2), np.nan), ValueError, r"NaN.*integers"),
        (np.ones((2, 2), dtype=bool), TypeError, r"bool"),
        (np.array([[0, 0], [0, 5]]), ValueError, r"UAV 1 in env 1.*got 5"),
        (np.array([[-1, 0], [0, 0]]), ValueError, r"UAV 0 in env 0.*got -1"),
    ],
)
def test_batched_sim_rejects_bad_actions(actions, exc, pattern):
    sim = _sim()
    sim.reset()
    with pytest.raises(exc, match=pattern):
        sim.step(actions)


def test_batched_sim_step_after_the_end():
    sim = _sim()
    sim.reset()
    while not sim.step(np.zeros((2, 2), dtype=np.int64)).terminated.all():
        pass
    with pytest.raises(RuntimeError, match=r"env\(s\) \[0, 1\].*reset"):
        sim.step(np.zeros((2, 2), dtype=np.int64))
    sim.reset(np.array([True, False]))
    with pytest.raises(RuntimeError, match=r"env\(s\) \[1\]"):
        sim.step(np.zeros((2, 2), dtype=np.int64))


def test_batched_sim_bad_construction():
    with pytest.raises(ValueError, match="same number of sensors"):
        BatchedSim([np.array([[1.0, 1.0]]), np.array([[1.0, 1.0], [2.0, 2.0]])], SystemParams())
    with pytest.raises(ValueError, match="at least one layout"):
        BatchedSim([], SystemParams())
    with pytest.raises(ValueError, match="n_uavs"):
        BatchedSim([np.array([[1.0, 1.0]])], SystemParams(), n_uavs=0)
    with pytest.raises(TypeError, match="n_uavs"):
        BatchedSim([np.array([[1.0, 1.0]])], SystemParams(), n_uavs=1.0)
    with pytest.raises(TypeError, match="params"):
        BatchedSim([np.array([[1.0, 1.0]])], {"horizon_s": 3.0})


@pytest.fixture
def vec_env():
    v = uavbench.AoIVectorEnv(3, **SMALL)
    return v


def test_vector_env_step_before_reset(vec_env):
    with pytest.raises(RuntimeError, match="before reset"):
        vec_env.step(np.zeros(3, dtype=np.int64))


@pytest.mark.parametrize(
    "actions, exc, pattern",
    [
        (np.zeros(2, dtype=np.int64), ValueError, r"shape \(3,\)"),
        (np.zeros(3), TypeError, r"integers"),
        (np.array([0, 4, 0]), ValueError, r"actions\[1\].*got 4"),
        (np.array(["a", "b", "c"]), TypeError, r"integers"),
    ],
)
def test_vector_env_rejects_bad_actions(vec_env, actions, exc, pattern):
    vec_env.reset()
    with pytest.raises(exc, match=pattern):
        vec_env.step(actions)


def test_vector_env_bad_construction():
    with pytest.raises(ValueError, match="num_envs"):
        uavbench.AoIVectorEnv(0)
    with pytest.raises(ValueError, match=r"layouts holds 2 maps.*3"):
        uavbench.AoIVectorEnv(3, layouts=[[[1.0, 1.0]], [[2.0, 2.0]]])
    with pytest.raises(ValueError, match=r"layouts\[1\]\[0\].*outside"):
        uavbench.AoIVectorEnv(2, layouts=[[[1.0, 1.0]], [[1.0, 1e4]]])
    with pytest.raises(ValueError, match="n_uavs"):
        uavbench.AoIVectorEnv(2, n_uavs=2)
    with pytest.raises(ValueError, match="render"):
        uavbench.AoIVectorEnv(2, render_mode="rgb_array")


def test_vector_env_first_reset_must_reset_all(vec_env):
    with pytest.raises(ValueError, match="first reset"):
        vec_env.reset(options={"reset_mask": [True, False, True]})
    with pytest.raises(ValueError, match=r"reset_mask.*\(3,\)"):
        vec_env.reset(options={"reset_mask": [True, False]})


# ---------------------------------------------------------------------------- parameters
@pytest.mark.parametrize(
    "kwargs, exc, pattern",
    [
        (dict(cell_side_m=51.0), ValueError, r"cell_side_m.*sqrt\(2\)"),
        (dict(cell_side_m=50.0, coverage_radius_m=35.0), ValueError, r"cell_side_m.*50\.0.*35\.0"),
        (dict(horizon_s=0.0), ValueError, r"horizon_s.*> 0.*0\.0"),
        (dict(horizon_s=-5.0), ValueError, r"horizon_s.*-5\.0"),
        (dict(horizon_s=math.nan), ValueError, r"horizon_s.*finite.*nan"),
        (dict(horizon_s=math.inf), ValueError, r"horizon_s.*finite.*inf"),
        (dict(horizon_s="10"), TypeError, r"horizon_s.*str"),
        (dict(horizon_s=True), TypeError, r"horizon_s.*bool"),
        (dict(speed_mps=0.0), ValueError, r"speed_mps"),
        (dict(altitude_m=-1.0), ValueError, r"altitude_m"),
        (dict(decision_time_s=-0.1), ValueError, r"decision_time_s"),
        (dict(out_of_area_penalty=-2.0), ValueError, r"out_of_area_penalty"),
        (dict(area_side_m=40.0), ValueError, r"cell_side_m.*area_side_m"),
    ],
)
def test_invalid_parameters(kwargs, exc, pattern):
    with pytest.raises(exc, match=pattern):
        SystemParams(**kwargs)
    with pytest.raises(exc, match=pattern):  # the same through an env's keyword overrides
        uavbench.AoIEnv(n_sensors=3, **kwargs)
    with pytest.raises(exc, match=pattern):
        uavbench.parallel_env(n_uavs=2, n_sensors=3, **kwargs)


def test_cell_side_at_the_coverage_limit_is_allowed():
    p = SystemParams(cell_side_m=math.sqrt(2.0) * 36.0)
    assert p.cells_per_side == math.ceil(1000.0 / (math.sqrt(2.0) * 36.0))


def test_unknown_parameter_keyword():
    with pytest.raises(TypeError, match="horizn_s"):
        SystemParams(horizn_s=5.0)
    with pytest.raises(TypeError, match=r"horizn_s.*did you mean 'horizon_s'"):
        uavbench.AoIEnv(n_sensors=3, horizn_s=5.0)
    with pytest.raises(TypeError, match="horizn_s"):
        SystemParams().replace(horizn_s=5.0)
    with pytest.raises(TypeError, match="horizn_s"):
        uavbench.parallel_env(n_uavs=2, n_sensors=3, horizn_s=5.0)


def test_params_must_be_system_params():
    with pytest.raises(TypeError, match="SystemParams"):
        uavbench.AoIEnv(params={"horizon_s": 3.0})


@pytest.mark.parametrize("value", [np.int64(100), np.float32(100.0)])
def test_numpy_scalar_parameters_are_accepted(value):
    assert SystemParams(horizon_s=value).horizon_s == 100.0


# ---------------------------------------------------------------------------- sensors
@pytest.mark.parametrize(
    "positions, exc, pattern",
    [
        (np.zeros((0, 2)), ValueError, r"no sensors"),
        ([[10.0, 10.0], [1001.0, 5.0]], ValueError, r"sensor_positions\[1\].*1001\.0.*outside"),
        ([[10.0, 10.0], [-0.5, 5.0]], ValueError, r"sensor_positions\[1\].*-0\.5.*outside"),
        ([[10.0, math.nan]], ValueError, r"sensor_positions\[0\].*nan.*not finite"),
        ([[10.0, 10.0], [math.inf, 1.0]], ValueError, r"sensor_positions\[1\].*inf.*not finite"),
        ([[1.0, 2.0, 3.0]], ValueError, r"sensor_positions.*shape \(N, 2\).*\(1, 3\)"),
        ([1.0, 2.0], ValueError, r"sensor_positions.*shape"),
        ([["a", "b"]], TypeError, r"sensor_positions.*'a'"),
    ],
)
def test_invalid_sensor_positions(positions, exc, pattern):
    with pytest.raises(exc, match=pattern):
        uavbench.AoIEnv(sensor_positions=positions)
    with pytest.raises(exc, match=pattern):
        uavbench.parallel_env(n_uavs=2, sensor_positions=positions)


def test_sensors_on_the_border_are_inside():
    env = uavbench.AoIEnv(sensor_positions=[[0.0, 0.0], [1000.0, 1000.0], [1000.0, 0.0]])
    env.reset()


def test_sensor_outside_a_smaller_area():
    with pytest.raises(ValueError, match=r"sensor_positions\[0\].*\[0, 150\.0\]"):
        uavbench.AoIEnv(sensor_positions=[[200.0, 10.0]], area_side_m=150.0)


@pytest.mark.parametrize(
    "kwargs, exc, pattern",
    [
        (dict(n_sensors=0), ValueError, r"n_sensors.*0"),
        (dict(n_sensors=-3), ValueError, r"n_sensors.*-3"),
        (dict(n_sensors=2.5), TypeError, r"n_sensors.*2\.5"),
        (dict(n_sensors=3, sensor_positions=[[1.0, 1.0]]), ValueError, r"n_sensors=3.*1"),
        (dict(seed="x"), TypeError, r"seed.*'x'"),
        (dict(obs_mode="pixels"), ValueError, r"obs_mode.*'pixels'"),
        (dict(render_mode="ansi"), ValueError, r"render_mode.*'ansi'"),
    ],
)
def test_invalid_env_arguments(kwargs, exc, pattern):
    with pytest.raises(exc, match=pattern):
        uavbench.AoIEnv(**kwargs)


@pytest.mark.parametrize("n_uavs", [0, -1, 1.5, True, "2"])
def test_invalid_fleet_size(n_uavs):
    with pytest.raises((ValueError, TypeError), match=r"n_uavs.*" + repr(n_uavs).replace(".", r"\.")):
        uavbench.parallel_env(n_uavs=n_uavs, n_sensors=3)
