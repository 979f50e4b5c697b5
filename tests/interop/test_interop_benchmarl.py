"""BenchMARL on the fleet family: MAPPO and IPPO runs finish, and a trained policy is a uavbench Agent."""

from __future__ import annotations

import json

import numpy as np
import pytest
from interop_helpers import INSTALL_HINT

torch = pytest.importorskip("torch", reason=INSTALL_HINT)
pytest.importorskip("benchmarl", reason=INSTALL_HINT)

from tensordict import TensorDict  # noqa: E402
from torchrl.envs.utils import ExplorationType, check_env_specs, set_exploration_type  # noqa: E402

import uavbench  # noqa: E402
from uavbench.agents import evaluate  # noqa: E402
from uavbench.agents.checkpoint import CheckpointError  # noqa: E402
from uavbench.agents.saved import load_saved_agent, saved_agent_kind  # noqa: E402
from uavbench.interop.benchmarl_task import (  # noqa: E402
    META_FILE, WEIGHTS_FILE, UavbenchTask, load_policy, make_experiment, save_policy, train)
from uavbench.interop.torchrl_agent import TorchRLPolicyAgent, action_mask_from_ready  # noqa: E402

pytestmark = pytest.mark.xdist_group("benchmarl")

SHORT = {"overrides": {"horizon_s": 200.0}}  # ~150 epochs an episode with K = 2
BUDGET = dict(max_frames=600, frames_per_batch=300, minibatch_size=150, minibatch_iters=2, num_cells=(32,))


@pytest.fixture(scope="module")
def mappo(tmp_path_factory):
    """A short MAPPO run on uavbench/fleet-k2-v0 (train task 0, T = 200 s): 2 iterations, saved."""
    folder = tmp_path_factory.mktemp("mappo")
    experiment = make_experiment("mappo", UavbenchTask.FLEET_K2, task_config=SHORT, folder=str(folder / "logs"),
                                 **BUDGET)
    initial = {k: v.clone() for k, v in experiment.policy.state_dict().items() if torch.is_tensor(v)}
    train(experiment)
    save_policy(experiment, folder / "policy")
    return experiment, folder, initial


def test_the_tasks_build_torchrl_envs_that_pass_check_env_specs():
    for member, k in ((UavbenchTask.FLEET_K2, 2), (UavbenchTask.FLEET_K4, 4)):
        task = member.get_task(SHORT)
        env = task.get_env_fun(num_envs=1, continuous_actions=False, seed=0, device="cpu")()
        check_env_specs(env, seed=0)
        assert task.group_map(env) == {"uav": [f"uav_{i}" for i in range(k)]}
        assert task.action_mask_spec(env)["uav", "action_mask"].shape == (k, 4)
        assert task.max_steps(env) == k * uavbench.task_spec(task.env_kwargs()["task"]).params.with_overrides(
            {"horizon_s": 200.0}).max_decisions


def test_unknown_task_config_keys_are_refused():
    with pytest.raises(ValueError, match="unknown uavbench task config keys"):
        UavbenchTask.FLEET_K2.get_task({"horizon": 10}).env_kwargs()


def test_mappo_run_finishes_and_learns_something(mappo):
    experiment, folder, initial = mappo
    assert experiment.total_frames == BUDGET["max_frames"] and experiment.n_iters_performed == 2
    after = experiment.policy.state_dict()
    assert any(not torch.equal(initial[k], after[k]) for k in initial)  # the updates changed the weights
    logged = list((folder / "logs").rglob("uavbench_J.csv"))
    assert logged, "the task's log_info (J of the finished episodes) was not logged"


def test_the_policy_applies_the_action_mask(mappo):
    """BenchMARL's policy reads ("uav", "action_mask"): with only one action allowed it takes it."""
    experiment, _, _ = mappo
    obs = torch.rand(8, 2, experiment.observation_spec["uav", "observation"].shape[-1])
    for allowed in range(4):
        mask = torch.zeros(8, 2, 4, dtype=torch.bool)
        mask[..., allowed] = True
        td = TensorDict({"uav": TensorDict({"observation": obs, "action_mask": mask}, batch_size=[8, 2])},
                        batch_size=[8])
        with torch.no_grad(), set_exploration_type(ExplorationType.RANDOM):
            actions = experiment.policy(td)["uav", "action"]
        assert (actions == allowed).all()


def test_saved_policy_acts_as_the_trained_one(mappo):
    experiment, folder, _ = mappo
    agent = load_policy(folder / "policy")
    assert isinstance(agent, TorchRLPolicyAgent)
    loaded = agent.policy.state_dict()
    for key, value in experiment.policy.state_dict().items():
        assert torch.equal(loaded[key], value) if torch.is_tensor(value) else loaded[key] == value, key
    rng = np.random.default_rng(0)
    obs = rng.random((16, 2, experiment.observation_spec["uav", "observation"].shape[-1]), dtype=np.float32)
    ready = rng.random((16, 2)) < 0.7
    td = TensorDict({"uav": TensorDict({"observation": torch.as_tensor(obs),
                                        "action_mask": torch.as_tensor(action_mask_from_ready(ready))},
                                       batch_size=[16, 2])}, batch_size=[16])
    with torch.no_grad(), set_exploration_type(ExplorationType.DETERMINISTIC):
        expected = experiment.policy(td)["uav", "action"].numpy()
    context = uavbench.agents.AgentContext(n_envs=16, n_uavs=2, obs_mode="paper", rng=np.random.default_rng(0))
    context_ready = type(context).ready
    try:
        type(context).ready = property(lambda self: ready)  # the harness's ready mask, stood in
        actions = agent.act(obs, context)
    finally:
        type(context).ready = context_ready
    np.testing.assert_array_equal(actions[ready], expected[ready])
    assert (actions[~ready] == 0).all()


def test_trained_policy_is_evaluated_by_uavbench(mappo):
    """The BenchMARL policy through the harness's own evaluate(), on a held-out test task (whole T)."""
    _, folder, _ = mappo
    assert saved_agent_kind(folder / "policy") == "benchmarl"
    agent = load_saved_agent(folder / "policy")
    res = evaluate(agent, "uavbench/fleet-k2-v0", split="test", index=0, episodes=2, seed=0, bound=False)
    assert res.n_uavs == 2 and res.episodes == 2
    assert np.isfinite(res.J).all() and (res.J > 0).all()


def test_the_evaluation_is_reproducible(mappo):
    _, folder, _ = mappo
    params = uavbench.task_spec("uavbench/fleet-k2-v0").params.with_overrides({"horizon_s": 200.0})
    runs = [evaluate(load_policy(folder / "policy"), "uavbench/fleet-k2-v0", index=1, episodes=1, params=params,
                     bound=False).J for _ in range(2)]
    np.testing.assert_array_equal(*runs)


def test_uavbench_evaluate_command_reads_the_folder(mappo, capsys):
    """`uavbench evaluate FOLDER` finds the task in provenance.json and loads the policy."""
    from uavbench.cli import main

    _, folder, _ = mappo
    assert main(["evaluate", str(folder / "policy"), "--episodes", "1", "--json"]) == 0
    summary = json.loads(capsys.readouterr().out)
    assert summary["task"] == "uavbench/fleet-k2-v0" and summary["agent"] == "benchmarl-mappo"
    assert np.isfinite(summary["J"])


def test_damaged_or_foreign_checkpoints_are_refused(mappo, tmp_path):
    _, folder, _ = mappo
    meta = json.loads((folder / "policy" / META_FILE).read_text())
    bad = tmp_path / "bad"
    bad.mkdir()
    (bad / WEIGHTS_FILE).write_bytes((folder / "policy" / WEIGHTS_FILE).read_bytes())
    meta_bad = dict(meta, format="something-else")
    (bad / META_FILE).write_text(json.dumps(meta_bad))
    with pytest.raises(CheckpointError, match="is not a"):
        load_policy(bad)
    evil = json.loads(json.dumps(meta))
    evil["model_config"]["activation_class"] = {"class": "os.system"}
    (bad / META_FILE).write_text(json.dumps(evil))
    with pytest.raises(ValueError, match="only torch.nn classes"):
        load_policy(bad)
    (bad / META_FILE).write_text(json.dumps(meta))
    (bad / WEIGHTS_FILE).write_bytes(b"not a torch file")
    with pytest.raises(CheckpointError):
        load_policy(bad)


def test_ippo_run_finishes_on_the_k4_task(tmp_path):
    experiment = make_experiment("ippo", UavbenchTask.FLEET_K4, task_config=SHORT, folder=None,
                                 max_frames=200, frames_per_batch=200, minibatch_size=100, minibatch_iters=1,
                                 num_cells=(32,), n_envs=1)
    train(experiment)
    assert experiment.total_frames == 200
    agent = load_policy(save_policy(experiment, tmp_path / "ippo"))
    params = uavbench.task_spec("uavbench/fleet-k4-v0").params.with_overrides({"horizon_s": 200.0})
    res = evaluate(agent, "uavbench/fleet-k4-v0", split="test", index=0, episodes=1, params=params, bound=False)
    assert res.n_uavs == 4 and np.isfinite(res.J).all()


def test_mappo_runs_on_cell_actions_over_the_cell_table(tmp_path):
    """BenchMARL's MLP reads the flattened (C*C, F) table; the saved policy flies cells in the harness."""
    cfg = {**SHORT, "obs_mode": "cells", "action_mode": "cell", "cell_mask": "occupied"}
    experiment = make_experiment("mappo", UavbenchTask.FLEET_K2, task_config=cfg, folder=None, max_frames=100,
                                 frames_per_batch=100, minibatch_size=50, minibatch_iters=1, num_cells=(16,), n_envs=1)
    train(experiment)
    assert experiment.total_frames == 100
    agent = load_policy(save_policy(experiment, tmp_path / "mappo-cells"))
    assert agent.obs_mode == "cells" and agent.action_mode == "cell"
    params = uavbench.task_spec("uavbench/fleet-k2-v0").params.with_overrides({"horizon_s": 200.0})
    res = evaluate(agent, "uavbench/fleet-k2-v0", split="test", index=0, episodes=1, params=params, bound=False)
    assert np.isfinite(res.J).all()
