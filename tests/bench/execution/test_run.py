"""The protocol in this process (executor "inline"): phases, the adaptation curve, budgets, resume."""

from __future__ import annotations

from pathlib import Path

import pytest

from uavbench.bench import Store, run_protocol, summarize

AGENTS = Path(__file__).resolve().parents[1] / "engine_agents" / "bad_agents.py"
TASK = "uavbench/paper-v0"


def _run(tmp_path, agents, **kw):
    kw.setdefault("tier", "smoke")
    return run_protocol(agents, [TASK], store=tmp_path / "r.sqlite", executor="inline", progress=False, **kw)


def test_reference_agents_score_and_resume(tmp_path):
    recs = _run(tmp_path, ["random", "greedy-max-aoi"])
    by = {r.agent: r for r in recs}
    assert [r.status for r in recs] == ["ok", "ok"]
    rnd, greedy = by["random"], by["greedy-max-aoi"]
    assert rnd.metrics["normalized"] == 0.0  # J_random is the random agent's own evaluation
    assert rnd.metrics["J"] == rnd.metrics["J_random"] == greedy.metrics["J_random"]
    assert 0 < greedy.metrics["normalized"] < 1 and greedy.metrics["J"] > greedy.metrics["J_bound"] > 0
    assert greedy.metrics["gap"] == pytest.approx((greedy.metrics["J"] - greedy.metrics["J_bound"])
                                                  / greedy.metrics["J_bound"])
    assert greedy.privileged and not rnd.privileged
    assert [p[0] for p in greedy.curve] == [0, 750, 1500]  # smoke: 1500 steps, 3 curve points
    assert greedy.metrics["zero_shot_J"] == greedy.metrics["J"] == greedy.metrics["adapt_auc"]
    assert len(greedy.episodes) == 2 and greedy.eval_seed == 1_000_000
    assert greedy.manifest_hash and greedy.versions["uavbench"] and greedy.split == "test"
    again = _run(tmp_path, ["random", "greedy-max-aoi"])  # resume: nothing recomputed
    assert [r.created_at for r in again] == [r.created_at for r in recs]
    with Store(tmp_path / "r.sqlite") as store:
        assert store.count() == 2
    rows = summarize(recs)
    assert rows[0].agent == "greedy-max-aoi" and rows[0].best_reference == "greedy-max-aoi"
    assert rows[1].poi.value == 0.0  # random never beats greedy


def test_adaptation_curve_chunks_and_one_pretraining_per_job(tmp_path):
    from uavbench.bench.protocol.loading import load_agent

    cls = load_agent(f"{AGENTS}:LearnsOnAdaptAgent").factory
    cls.pretrain_calls, cls.adapt_budgets = 0, []
    recs = _run(tmp_path, [f"{AGENTS}:LearnsOnAdaptAgent"], indices=[0, 1])
    assert [r.status for r in recs] == ["ok", "ok"], [r.reason for r in recs]
    assert cls.pretrain_calls == 1  # once per (agent, variant, seed), shared by both test tasks
    # two test tasks x two chunks; each task's agent is its own copy; unused allowance carries over
    copies = list(dict.fromkeys(i for i, _ in cls.adapt_budgets))
    assert len(copies) == 2 and [b for _, b in cls.adapt_budgets] == [750, 800, 750, 800]
    for r in recs:
        (x0, j0), (x1, j1), (x2, j2) = r.curve
        assert (x0, x1, x2) == (0, 750, 1500) and r.curve_steps_used == [0, 700, 700]
        assert j0 > j1 == j2 == r.metrics["J"]  # random before, greedy after 700 steps
        assert r.metrics["zero_shot_J"] == j0 and r.adapt_steps_used == 700
        assert r.metrics["adapt_auc"] == pytest.approx((750 * (j0 + j1) / 2 + 750 * j1) / 1500)


@pytest.mark.parametrize("cls, status, words", [
    ("OverBudgetAgent", "violation", "pretrain: a step of 8 decision(s) would exceed the budget"),
    ("OwnSimAgent", "violation", "pretrain: a step of 16 decision(s) would exceed the budget"),
    ("SwallowingAgent", "violation", "the agent caught BudgetExceeded"),
    ("CheatingEvalAgent", "violation", "used outside that phase"),
    ("RaisingAgent", "failed", "adapt (chunk 1 of 2): RuntimeError: boom in adapt"),
])
def test_misbehaving_agents_are_recorded_with_a_reason(tmp_path, cls, status, words):
    recs = _run(tmp_path, [f"{AGENTS}:{cls}", "random"])
    bad = next(r for r in recs if r.agent_ref.endswith(cls))
    assert bad.status == status and words in bad.reason, bad.reason
    assert bad.metrics["J"] is None
    assert next(r for r in recs if r.agent == "random").status == "ok"  # the others go on
    if status == "failed":
        assert "boom in adapt" in bad.traceback


def test_copies_of_an_agent_holding_envs_share_the_phase_meter(tmp_path):
    recs = _run(tmp_path, [f"{AGENTS}:HoardingAgent"], indices=[0, 1])  # two cells: one is a deep copy
    assert [r.status for r in recs] == ["violation", "violation"], [r.reason for r in recs]
    for r in recs:
        assert r.reason.startswith("adapt (chunk 1 of 2): an env of phase 'pretrain' was stepped after the phase ended")
        assert r.pretrain_steps_used == 20


def test_unknown_agent_is_a_failed_cell_not_an_error(tmp_path):
    recs = _run(tmp_path, ["no-such-agent", "random"])
    bad = next(r for r in recs if r.agent_ref == "no-such-agent")
    assert bad.status == "failed" and bad.reason.startswith("load: ValueError: unknown agent 'no-such-agent'")


def test_bad_arguments_are_value_errors(tmp_path):
    with pytest.raises(ValueError, match="unknown tier"):
        _run(tmp_path, ["random"], tier="smokey")
    with pytest.raises(ValueError, match="out of range"):
        _run(tmp_path, ["random"], indices=[999])
    with pytest.raises(ValueError, match="unknown task id"):
        run_protocol(["random"], ["uavbench/paper-v9"], tier="smoke", store=tmp_path / "r.sqlite")


def test_single_uav_agent_is_not_applicable_on_fleets(tmp_path):
    solo = f"{AGENTS}:SoloAgent"
    tasks = ["uavbench/fleet-k1-v0", "uavbench/fleet-k2-v0"]
    recs = run_protocol([solo, "random"], tasks, "smoke", store=tmp_path / "r.sqlite", executor="inline",
                        progress=False)
    status = {(r.agent, r.task_id): r.status for r in recs}
    assert status == {("SoloAgent", tasks[0]): "ok", ("SoloAgent", tasks[1]): "not_applicable",
                      ("random", tasks[0]): "ok", ("random", tasks[1]): "ok"}
    unfit = next(r for r in recs if r.status == "not_applicable")
    assert unfit.reason == "SoloAgent is a single-UAV agent; uavbench/fleet-k2-v0 has K = 2 UAVs"
    assert unfit.metrics["J"] is None and unfit.wall_s == 0.0
    again = run_protocol([solo], tasks, "smoke", store=tmp_path / "r.sqlite", executor="inline", progress=False,
                         retry_failed=True)  # a not-applicable pair is settled: not retried
    assert [r.created_at for r in again] == [r.created_at for r in recs if r.agent == "SoloAgent"]
    rows = summarize([r for r in recs if r.ok])
    assert {r.agent for r in rows} == {"SoloAgent", "random"}


def test_registered_single_uav_agents_declare_it():
    from uavbench.bench.protocol.loading import load_agent

    for ref in ("mldrl", "tlppo", "ppo", "dqn", "cellpick", "mldrl-cell", "ppo-mlp"):
        assert load_agent(ref).max_uavs == 1, ref
    for ref in ("cellpick-fleet", "ppo-shared", "tlppo-shared", "random", "greedy-max-aoi", "tour"):
        assert load_agent(ref).max_uavs is None, ref
