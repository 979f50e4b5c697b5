"""What an adapt target holds, read once for every learner: a Task, a uavbench env, anything else refused."""

from __future__ import annotations

import numpy as np
import pytest

from uavbench.agents.training.targets import discover_venv, hides_its_map, resolve_target, single_uav_target
from uavbench.envs import AoIEnv
from uavbench.tasks import make_task


def test_a_task_and_its_env_give_the_same_target():
    task = make_task("uavbench/paper-v0", "test", 0)
    layout, params, k, task_id = resolve_target(task)
    assert layout.dtype == np.float64 and (layout == task.agent_layout).all()
    assert (params, k, task_id) == (task.params, 1, "uavbench/paper-v0")
    env = AoIEnv(sensor_positions=task.after, params=task.params)
    env_layout, env_params, env_k, _ = resolve_target(env)
    assert (env_layout == layout).all() and env_params == params and env_k == 1
    assert not hides_its_map(task) and discover_venv(env) is None


def test_anything_else_is_refused_and_a_fleet_is_not_single_uav():
    with pytest.raises(TypeError, match="uavbench Task or a uavbench env"):
        resolve_target(object())
    with pytest.raises(ValueError, match="mine is single-UAV; the task has K = 2 UAVs"):
        single_uav_target(make_task("uavbench/fleet-k2-v0", "test", 0), "mine")


def test_a_v1_task_hides_its_map():
    assert hides_its_map(make_task("uavbench/paper-v1", "test", 0))
