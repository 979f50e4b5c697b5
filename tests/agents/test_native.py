"""The native batched trainer and its agents: hand cases, learning on a trivial task, masking,
determinism, budgets, save/load and `uavbench evaluate`."""

from __future__ import annotations

import json

import numpy as np
import pytest

torch = pytest.importorskip("torch")

from agent_helpers import sensors_at, tiny_params  # noqa: E402

from uavbench.agents import evaluate, make_agent  # noqa: E402
from uavbench.core.grid import step_toward  # noqa: E402
from uavbench.agents.checkpoint import CheckpointError  # noqa: E402
from uavbench.agents.native.agent import NativeAgent  # noqa: E402
from uavbench.agents.native.controllers import CELL_FEATURES, CellController, MoveController, _path_aoi  # noqa: E402
from uavbench.agents.native.networks import CellScorer, MovePolicy  # noqa: E402
from uavbench.agents.native.ppo import NativeTrainer, PPOConfig, gae  # noqa: E402
from uavbench.agents.native.rollout import DecisionBatch, run_episodes  # noqa: E402
from uavbench.agents.native.teachers import GreedyTeacher, TourTeacher  # noqa: E402
from uavbench.agents.saved import load_saved_agent  # noqa: E402
from uavbench.bench.protocol.budget import StepMeter, metering  # noqa: E402
from uavbench.cli import main as cli_main  # noqa: E402
from uavbench.core.dynamics import BatchedSim  # noqa: E402
from uavbench.core.layout import compile_layout  # noqa: E402
from uavbench.tasks import make_task  # noqa: E402

FEATURE = {name: i for i, name in enumerate(CELL_FEATURES)}


def _batch(reward, moves, env, last, value) -> DecisionBatch:
    n = len(reward)
    return DecisionBatch(inputs={}, choice=np.zeros(n, dtype=np.int64), logp=np.zeros(n, dtype=np.float32),
                         value=np.asarray(value, dtype=np.float32), reward=np.asarray(reward, dtype=float),
                         moves=np.asarray(moves), env=np.asarray(env), last=np.asarray(last), teacher=None,
                         episode_J=np.zeros(1), episode_return=np.zeros(1), env_steps=0)


# ------------------------------------------------------------------------------------------ GAE
def test_gae_by_hand_with_semi_mdp_discounts():
    """Copy 0: decisions of 2 then 1 moves (the last terminal); copy 1: one decision, interleaved."""
    g, lam = 0.9, 0.5
    b = _batch(reward=[1.0, 5.0, 2.0], moves=[2, 3, 1], env=[0, 1, 0], last=[False, True, True],
               value=[0.5, 1.0, 0.25])
    adv, ret = gae(b, g, lam)
    d_last = 2.0 - 0.25                          # terminal: nothing follows
    d_first = 1.0 + g**2 * 0.25 - 0.5            # successor discounted by gamma^moves
    assert adv[2] == pytest.approx(d_last)
    assert adv[0] == pytest.approx(d_first + g**2 * lam * d_last)
    assert adv[1] == pytest.approx(5.0 - 1.0)
    assert ret == pytest.approx(adv + np.array([0.5, 1.0, 0.25]))


# ------------------------------------------------------------------------------------- features
def test_path_aoi_sums_the_cells_the_x_then_y_path_passes():
    rng = np.random.default_rng(1)
    c = 5
    for _ in range(50):
        w = rng.random((1, c * c)).astype(np.float32)
        pos = np.array([rng.integers(c * c)])
        targets = rng.integers(c * c, size=(1, 4))
        got = _path_aoi(w, pos, targets, c)
        for j, target in enumerate(targets[0]):
            if target == pos[0]:
                continue
            cur, total = int(pos[0]), 0.0
            while cur != target:
                a = int(step_toward(cur, target, c))
                col, row = cur % c, cur // c
                row += {0: 1, 1: -1}.get(a, 0)
                col += {2: -1, 3: 1}.get(a, 0)
                cur = row * c + col
                if cur != target:
                    total += float(w[0, cur])
            assert got[0, j] == pytest.approx(total, abs=1e-5)


def _grid_sim(cells, params, n=1):
    positions = sensors_at(cells, params)
    sim = BatchedSim([compile_layout(positions, params)] * n, params)
    sim.reset()
    return sim


def test_cell_controller_reads_the_observation_and_flies_to_its_target():
    from uavbench.core.observe import GridObserver

    params = tiny_params(4, moves=40)
    sim = _grid_sim([5, 10, 15], params)
    obs = GridObserver(sim)
    ctrl = CellController(params, 1)
    x = obs()[:, 0]
    ctrl.start(x)
    assert sorted(ctrl.candidates[0][ctrl.cand_valid[0]].tolist()) == [5, 10, 15]
    ctrl.observe(x)
    assert ctrl.needs_decision().tolist() == [True]
    inputs = ctrl.inputs(x, np.array([0]))
    slot = int(np.flatnonzero(ctrl._slot_cells[0] == 15)[0])
    assert inputs["cells"][0, slot, FEATURE["distance"]] == pytest.approx(6 / 4)   # 3 + 3 moves over C
    ctrl.apply(np.array([0]), np.array([slot]))
    for _ in range(6):
        ctrl.observe(obs()[:, 0])
        assert not ctrl.needs_decision()[0] or int(sim.uav_cell[0, 0]) == 15
        sim.step(ctrl.moves()[:, None])
    ctrl.observe(obs()[:, 0])
    assert int(sim.uav_cell[0, 0]) == 15 and ctrl.needs_decision()[0]


def test_greedy_teacher_picks_the_largest_max_aoi_ties_to_the_nearest():
    cells = np.zeros((1, 3, len(CELL_FEATURES)), dtype=np.float32)
    cells[0, :, FEATURE["max_aoi"]] = [0.2, 0.5, 0.5]
    cells[0, :, FEATURE["distance"]] = [0.1, 0.6, 0.3]
    inputs = {"cells": cells, "valid": np.array([[True, True, True]])}
    assert GreedyTeacher().label(inputs).tolist() == [2]
    inputs["valid"] = np.array([[True, True, False]])
    assert GreedyTeacher().label(inputs).tolist() == [1]


def test_tour_teacher_follows_the_cycle_and_enters_it_from_outside():
    params = tiny_params(3, moves=100)
    layout = compile_layout(sensors_at([0, 2, 6, 8], params), params)
    table = TourTeacher().successor(layout, params)
    cycle = [0]
    for _ in range(3):
        cycle.append(int(table[cycle[-1]]))
    assert sorted(cycle) == [0, 2, 6, 8] and int(table[cycle[-1]]) == 0
    assert table[4] in (0, 2, 6, 8)  # the centre is off the tour: go to a tour cell


# -------------------------------------------------------------------------------------- masking
@pytest.mark.parametrize("controller", ["move", "cell"])
def test_masking_never_emits_an_out_of_area_move(controller):
    params = tiny_params(3, moves=60)
    sim = _grid_sim([0, 4, 8], params, n=8)
    torch.manual_seed(0)
    if controller == "move":
        net, ctrl = MovePolicy(3 + 2 * 9 + 1, (16,)), MoveController(params, 8)
    else:
        net, ctrl = CellScorer(len(CELL_FEATURES), 8), CellController(params, 8)
    trainer = NativeTrainer(net, lambda p, n: ctrl, params, PPOConfig(n_envs=8), seed=0)
    for _ in range(3):
        batch = run_episodes(sim, ctrl, trainer.policy(sample=True), gamma=0.99)
        assert int(sim.oob_moves.sum()) == 0, "an out-of-area move was taken"
        assert np.all(np.isfinite(batch.episode_J))


# --------------------------------------------------------------------------- learning, determinism
def _move_trainer(seed: int, params, n_sensors: int = 1, **ppo):
    torch.manual_seed(seed)
    net = MovePolicy(n_sensors + 2 * 16 + 1, (32, 32))
    cfg = PPOConfig(n_envs=16, lr=3e-3, minibatch=128, ent_coef=0.0, **ppo)
    return NativeTrainer(net, MoveController, params, cfg, seed=seed)


def test_a_tiny_run_learns_a_trivial_task():
    """One sensor in the far corner of a 4 x 4 grid: PPO must learn to fly there and hover around it."""
    params = tiny_params(4, moves=30)
    layouts = [sensors_at([15], params)]
    trainer = _move_trainer(0, params)
    before = trainer.collect(layouts, 16, sample=False).episode_J.mean()
    trainer.train(layouts, 40_000)
    after = trainer.collect(layouts, 16, sample=False).episode_J.mean()
    assert after < 0.6 * before, (before, after)


def test_training_is_deterministic_under_a_seed():
    params = tiny_params(4, moves=30)
    layouts = [sensors_at([15, 3], params), sensors_at([5, 10], params)]
    runs = []
    for _ in range(2):
        trainer = _move_trainer(3, params, n_sensors=2)
        trainer.train(layouts, 3_000)
        runs.append((trainer.history, [p.detach().clone() for p in trainer.net.parameters()]))
    (h1, w1), (h2, w2) = runs
    assert [h["mean_J"] for h in h1] == [h["mean_J"] for h in h2]
    assert all(torch.equal(a, b) for a, b in zip(w1, w2, strict=True))


def test_training_never_exceeds_its_budget_under_the_harness_meter():
    params = tiny_params(4, moves=30)
    layouts = [sensors_at([15], params)]
    trainer = _move_trainer(0, params)
    meter = StepMeter("pretrain", 2_000)
    with metering(meter):
        trainer.train(layouts, 2_000)
    assert 0 < meter.used <= 2_000
    assert meter.violation is None
    assert meter.used == trainer.total_steps


# ------------------------------------------------------------------------ the agents, checkpoints
@pytest.fixture(scope="module")
def smoke_cellpick():
    agent = make_agent("cellpick", tier="smoke", seed=0)
    tasks = [make_task("uavbench/paper-v0", "train", i) for i in range(2)]
    agent.pretrain(tasks, None, 3_000)
    return agent


def test_cellpick_acts_on_a_registered_task_and_round_trips_through_save(smoke_cellpick, tmp_path):
    agent = smoke_cellpick
    assert agent.obs_mode == "grid" and not agent.privileged
    first = evaluate(agent, "uavbench/paper-v0", index=0, episodes=1, seed=5, bound=False)
    agent.save(tmp_path / "ckpt")
    loaded = load_saved_agent(tmp_path / "ckpt")
    assert isinstance(loaded, NativeAgent) and loaded.name == "cellpick"
    again = evaluate(loaded, "uavbench/paper-v0", index=0, episodes=1, seed=5, bound=False)
    assert again.J.tolist() == first.J.tolist()
    assert again.oob_moves.sum() == 0


def test_a_folder_that_is_not_a_checkpoint_is_a_clear_error(tmp_path):
    with pytest.raises(CheckpointError, match="not a uavbench checkpoint"):
        load_saved_agent(tmp_path)
    (tmp_path / "native.json").write_text("{not json")
    with pytest.raises(CheckpointError, match="not valid JSON"):
        load_saved_agent(tmp_path)
    with pytest.raises(CheckpointError, match="does not exist"):
        load_saved_agent(tmp_path / "missing")


def test_uavbench_evaluate_prints_the_checkpoints_J(smoke_cellpick, tmp_path, capsys):
    folder = tmp_path / "ckpt"
    smoke_cellpick.save(folder)
    (folder / "provenance.json").write_text(json.dumps({"agent": "cellpick", "task_id": "uavbench/paper-v0",
                                                        "seed": 0}))
    assert cli_main(["evaluate", str(folder), "--index", "0", "--episodes", "2", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    expected = evaluate(load_saved_agent(folder), "uavbench/paper-v0", index=0, episodes=2, seed=out["seed"],
                        bound=False)
    assert out["J"] == pytest.approx(expected.mean("J"))
    assert out["agent"] == "cellpick" and out["task"] == "uavbench/paper-v0"
    assert cli_main(["evaluate", str(tmp_path)]) == 2
    assert "not a uavbench checkpoint" in capsys.readouterr().err


def test_unknown_settings_are_refused_with_their_name():
    with pytest.raises(TypeError, match="n_env"):
        make_agent("cellpick", tier="smoke", n_env=3)
    with pytest.raises(ValueError, match="teacher"):
        make_agent("cellpick", tier="smoke", teacher="oracle")
