"""mldrl-cell, MLDRL over the cell picker: the functional policy, task batches by hand, learning on a toy
task, determinism, budgets, adaptation sessions and save/load."""

from __future__ import annotations

import numpy as np
import pytest

torch = pytest.importorskip("torch")

from agent_helpers import sensors_at, tiny_params  # noqa: E402

from uavbench.agents import evaluate, make_agent  # noqa: E402
from uavbench.agents.native.cell_meta import CellMetaConfig, CellMetaTrainer  # noqa: E402
from uavbench.agents.native.meta_agent import MLDRLCellAgent  # noqa: E402
from uavbench.agents.native.rollout import DecisionBatch  # noqa: E402
from uavbench.agents.saved import load_saved_agent  # noqa: E402
from uavbench.bench.protocol.budget import StepMeter, metering  # noqa: E402
from uavbench.tasks import make_task  # noqa: E402


def _trainer(params, seed: int = 0, **meta) -> CellMetaTrainer:
    cfg = CellMetaConfig(**{"I": 2, "W": 4, "value_epochs": 1, **meta})
    return CellMetaTrainer(cfg, params, width=16, max_candidates=8, seed=seed)


def test_the_functional_policy_is_the_network():
    trainer = _trainer(tiny_params(4, moves=20))
    rng = np.random.default_rng(0)
    x = {"cells": torch.from_numpy(rng.normal(size=(5, 3, 12)).astype(np.float32)),
         "valid": torch.tensor([[True, True, False]] * 4 + [[False, True, True]])}
    expected, _ = trainer.template(x)
    assert torch.equal(trainer.logits(trainer.theta, x), expected)
    assert not any(k.startswith("v.") for k in trainer.theta)  # the policy's value head is not meta-trained


def test_task_batches_group_by_task_normalise_and_weight_by_hand():
    """Task 0: copies 0, 1 (2 and 1 decisions); task 1: copies 2, 3 (1 and 1): W = 2."""
    trainer = _trainer(tiny_params(4, moves=20))
    env = np.array([0, 2, 1, 0, 3])
    n = len(env)
    batch = DecisionBatch(inputs={"cells": np.arange(n * 2 * 12, dtype=np.float32).reshape(n, 2, 12),
                                  "valid": np.ones((n, 2), dtype=bool)},
                          choice=np.array([1, 0, 1, 0, 1]), logp=np.zeros(n, np.float32),
                          value=np.zeros(n, np.float32), reward=np.zeros(n), moves=np.ones(n, np.int64), env=env,
                          last=np.zeros(n, bool), teacher=None, episode_J=np.zeros(4), episode_return=np.zeros(4),
                          env_steps=0)
    adv = np.array([1.0, 5.0, 2.0, 3.0, 7.0])
    out = trainer.task_batch(batch, adv, n_tasks=2, w=2)
    assert out["act"].shape == (2, 3)
    a0 = np.array([1.0, 2.0, 3.0])
    assert out["adv"][0].numpy() == pytest.approx((a0 - a0.mean()) / a0.std(), abs=1e-6)
    a1 = np.array([5.0, 7.0])
    assert out["adv"][1, :2].numpy() == pytest.approx((a1 - a1.mean()) / a1.std(), abs=1e-6)
    # weight = mask / (W * decisions of the task's longest episode): task 0's copy 0 has 2, task 1's 1
    assert out["weight"].numpy() == pytest.approx(np.array([[1 / 4] * 3, [1 / 2, 1 / 2, 0.0]]))
    assert out["mask"][1].tolist() == [1.0, 1.0, 0.0]
    assert torch.equal(out["cells"][0, 1], torch.from_numpy(batch.inputs["cells"][2]))


def test_the_meta_gradient_over_the_cell_policy_matches_autograd_through_the_inner_step():
    """The shared MLDRL math (HVPs through the inner step, vmapped over tasks) on the functional cell picker,
    in float64, against plain autograd with create_graph through an explicit inner step per task."""
    from torch.func import vmap

    from uavbench.agents.mldrl.meta import MetaProblem, adapt_tasks, inner_loss, surrogate_one

    trainer = _trainer(tiny_params(4, moves=20))
    trainer.template = trainer.template.double()
    gen = torch.Generator().manual_seed(3)
    theta = {k: v.double() + 0.2 * torch.randn(v.shape, generator=gen, dtype=torch.float64)
             for k, v in trainer.theta.items()}
    n_tasks, n, width, lr = 2, 5, 3, 0.3

    def batch():
        valid = torch.rand(n_tasks, n, width, generator=gen) < 0.7
        valid[..., 0] = True
        mask = torch.ones(n_tasks, n, dtype=torch.float64)
        mask[1, -2:] = 0.0
        return {"cells": torch.randn(n_tasks, n, width, 12, generator=gen, dtype=torch.float64), "valid": valid,
                "act": torch.zeros(n_tasks, n, dtype=torch.int64),
                "adv": torch.randn(n_tasks, n, generator=gen, dtype=torch.float64) * mask,
                "weight": mask / n, "mask": mask}

    tr, val = batch(), batch()
    with torch.no_grad():
        adapted = adapt_tasks(theta, trainer.logits, tr, lr, 1)
        logits = vmap(trainer.logits)(adapted, val)
    val["logits_old"] = logits
    val["logp_old"] = torch.log_softmax(logits, -1)[..., 0]
    val["kl_weight"] = val["mask"] / val["mask"].sum(1, keepdim=True)
    problem = MetaProblem(trainer.logits, tr, val, tr, val, lr, 1)
    g = torch.cat([v.reshape(-1) for v in problem.meta_gradient(theta).values()])

    leaves = {k: v.detach().clone().requires_grad_(True) for k, v in theta.items()}
    total = 0.0
    for i in range(n_tasks):
        tr_i, val_i = {k: v[i] for k, v in tr.items()}, {k: v[i] for k, v in val.items()}
        grads = torch.autograd.grad(inner_loss(leaves, trainer.logits, tr_i), list(leaves.values()), create_graph=True)
        th = {k: v - lr * gk for (k, v), gk in zip(leaves.items(), grads)}
        total = total + surrogate_one(th, trainer.logits, val_i) / n_tasks
    expected = torch.cat([x.reshape(-1) for x in torch.autograd.grad(total, list(leaves.values()))])
    assert float(expected.abs().max()) > 1e-4
    assert torch.allclose(g, expected, atol=1e-10, rtol=1e-8)


def test_meta_training_is_deterministic_and_within_its_budget():
    params = tiny_params(4, moves=20)
    layouts = [sensors_at([15, 3, 5], params), sensors_at([5, 10, 12], params)]
    budget = 3 * 2 * 2 * 4 * params.max_decisions + 7
    thetas = []
    for _ in range(2):
        trainer = _trainer(params, seed=4)
        meter = StepMeter("pretrain", budget)
        with metering(meter):
            trainer.pretrain(layouts, budget)
        assert 0 < meter.used <= budget and meter.used == trainer.total_steps
        thetas.append(trainer.theta)
    assert all(torch.equal(thetas[0][k], thetas[1][k]) for k in thetas[0])


def test_a_small_budget_still_runs_fewer_whole_episodes():
    params = tiny_params(4, moves=20)
    trainer = _trainer(params)
    assert trainer.shape_that_fits(10 * 2 * 4 * params.max_decisions) == (2, 4)
    assert trainer.shape_that_fits(2 * 4 * params.max_decisions) == (1, 4)
    assert trainer.shape_that_fits(2 * 3 * params.max_decisions) == (1, 3)
    assert trainer.shape_that_fits(2 * params.max_decisions - 1)[1] == 0


@pytest.fixture(scope="module")
def smoke_agent():
    agent = make_agent("mldrl-cell", tier="smoke", seed=0)
    tasks = [make_task("uavbench/paper-v0", "train", i) for i in range(2)]
    agent.pretrain(tasks, None, 6_000)
    return agent


def test_the_agent_imitates_then_meta_trains_and_is_labelled(smoke_agent):
    phases = [h["phase"] for h in smoke_agent.history]
    assert phases[0] == "imitation" and phases[-1] == "meta"
    assert "imitation start" in smoke_agent.training_note
    assert smoke_agent.obs_mode == "grid" and not smoke_agent.privileged


def test_adaptation_leaves_the_meta_parameters_and_a_new_task_starts_afresh(smoke_agent):
    agent = smoke_agent
    meta = {k: v.clone() for k, v in agent.trainer.theta.items()}
    task = make_task("uavbench/paper-v0", "test", 0)
    logs = agent.adapt(task, 2 * agent.trainer.params.max_decisions)
    assert logs and all(log["phase"] == "adapt" for log in logs)
    assert all(torch.equal(meta[k], agent.trainer.theta[k]) for k in meta)
    adapted = agent.net.theta
    assert any(not torch.equal(meta[k], adapted[k]) for k in meta)
    agent.adapt(make_task("uavbench/paper-v0", "test", 1), agent.trainer.params.max_decisions)
    assert agent.net.theta is not adapted  # another layout: a new session from the meta-parameters


def test_save_and_load_round_trip(smoke_agent, tmp_path):
    agent = make_agent("mldrl-cell", tier="smoke", seed=1)
    agent.pretrain([make_task("uavbench/paper-v0", "train", 0)], None, 6_000)
    first = evaluate(agent, "uavbench/paper-v0", index=0, episodes=1, seed=5, bound=False)
    agent.save(tmp_path / "ckpt")
    loaded = load_saved_agent(tmp_path / "ckpt")
    assert isinstance(loaded, MLDRLCellAgent) and loaded.meta == agent.meta
    again = evaluate(loaded, "uavbench/paper-v0", index=0, episodes=1, seed=5, bound=False)
    assert again.J.tolist() == first.J.tolist()
    assert again.oob_moves.sum() == 0
    from uavbench.agents.checkpoint import CheckpointError
    from uavbench.agents.native.agent import NativeAgent

    with pytest.raises(CheckpointError, match="MLDRLCellAgent.load"):  # the base class does not build its subclass
        NativeAgent.load(tmp_path / "ckpt")


def test_bad_settings_are_refused_with_their_name():
    with pytest.raises(ValueError, match="CellMetaConfig.W"):
        make_agent("mldrl-cell", tier="smoke", W=0)
    with pytest.raises(ValueError, match="controller"):
        MLDRLCellAgent(controller="move")
