"""Engine units: the run record and the store, agent loading, step meters, the statistics."""

from __future__ import annotations

import json
import sqlite3
from pathlib import Path

import numpy as np
import pytest
import scipy.stats

from uavbench.agents import Agent
from uavbench.bench import (BudgetExceeded, RunRecord, StepMeter, Store, iqm, load_agent, metering,
                            probability_of_improvement, stratified_bootstrap)
from uavbench.bench.protocol.budget import EnvFactory, adaptation_env
from uavbench.bench.protocol.job import Cell, Job, cell_record
from uavbench.bench.protocol.scores import score
from uavbench.bench.protocol.config import config_hash
from uavbench.bench.results.records import METRIC_KEYS
from uavbench.bench.results.stats import mean_of_strata, poi_interval, stratified_bootstrap_ci
from uavbench.core.dynamics import set_step_hook
from uavbench.tasks import make_task

AGENTS = Path(__file__).parent / "engine_agents" / "bad_agents.py"


def _job(**kw) -> Job:
    base = dict(agent_ref="random", load_ref="random", agent_name="random", privileged=False,
                task_id="uavbench/paper-v0", seed=0, tier="smoke", cells=(Cell(0, "abc123", "abc123" * 10),),
                context={"versions": {"uavbench": "0.1.0"}, "git_commit": None, "manifest_hash": "m"})
    base.update(kw)
    return Job(**base)


def _ok_record(**metrics) -> RunRecord:
    job = _job()
    m = {k: 1.0 for k in METRIC_KEYS}
    m.update(metrics)
    return cell_record(job, job.cells[0], "ok", "", metrics=m, curve=[[0, 2.0], [750, 1.5], [1500, 1.0]],
                   curve_used=[0, 700, 700], episodes=[{"J": 1.0, "moves": 3}], wall_s=1.5)


# ------------------------------------------------------------------------------- record and store
def test_record_json_round_trip_is_exact_and_canonical():
    rec = _ok_record(gap=float("nan"))
    text = rec.to_json()
    assert "NaN" not in text and json.loads(text)["metrics"]["gap"] is None
    back = RunRecord.from_json(text)
    assert back.to_json() == text
    assert back.metrics["J"] == 1.0 and back.curve[1] == [750, 1.5] and back.protocol == "uavbench-protocol-v0"


def test_record_from_json_names_missing_and_unknown_fields():
    data = json.loads(_ok_record().to_json())
    del data["seed"]
    data["colour"] = "red"
    with pytest.raises(ValueError, match=r"missing field\(s\) \['seed'\].*unknown field\(s\) \['colour'\]"):
        RunRecord.from_dict(data)
    with pytest.raises(ValueError, match="status"):
        RunRecord.from_dict({**json.loads(_ok_record().to_json()), "status": "great"})


def test_store_round_trip_replace_rules_and_wal(tmp_path):
    path = tmp_path / "sub" / "results.sqlite"
    rec = _ok_record()
    with Store(path) as store:
        assert store.add(rec)
        assert store.get(rec.run_id).to_json() == rec.to_json()
        # a failure seen from outside never replaces the run's own ok record
        failed = cell_record(_job(), _job().cells[0], "failed", "timeout: x")
        assert not store.add(failed, replace="failed")
        assert store.get(rec.run_id).status == "ok"
        assert store.count() == 1
        assert store.finished([rec.run_id, "nope"]) == {rec.run_id}
        assert [r.run_id for r in store.records(task_id="uavbench/paper-v0")] == [rec.run_id]
        store.put_baseline("k", task_id="t", index=0, eval_seed=1, episodes=2, value=3.5, detail={"J": [3.5]})
        assert store.baseline("k") == 3.5 and store.baseline("other") is None
    db = sqlite3.connect(path)
    assert db.execute("PRAGMA journal_mode").fetchone()[0] == "wal"
    row = db.execute("SELECT agent_ref, status, metrics, curve, episodes FROM runs").fetchone()
    assert row[0] == "random" and row[1] == "ok" and json.loads(row[3])[2] == [1500, 1.0]
    assert json.loads(row[2])["J"] == 1.0 and json.loads(row[4])[0]["moves"] == 3


def test_failed_record_is_replaced_by_a_later_failure_or_success(tmp_path):
    job = _job()
    with Store(tmp_path / "r.sqlite") as store:
        store.add(cell_record(job, job.cells[0], "failed", "first"), replace="failed")
        store.add(cell_record(job, job.cells[0], "failed", "second"), replace="failed")
        assert store.get("abc123").reason == "second"
        store.add(_ok_record())
        assert store.get("abc123").status == "ok" and store.count() == 1


def test_config_hash_is_order_free():
    assert config_hash({"a": 1, "b": [1, 2]}) == config_hash({"b": [1, 2], "a": 1})
    assert config_hash({"a": 1}) != config_hash({"a": 2})


def test_score_auc_gap_and_normalized():
    class Res:
        def mean(self, key):
            return {"J": 10.0, "time_avg_aoi": 1.0, "time_max_aoi": 2.0, "moves": 3.0, "oob_moves": 0.0}[key]

    m = score(Res(), [[0, 30.0], [50, 20.0], [100, 10.0]], 100, j_bound=5.0, j_random=30.0)
    # trapezoid: (50 * (30 + 20) / 2 + 50 * (20 + 10) / 2) / 100 = 20
    assert m["adapt_auc"] == pytest.approx(20.0) and m["zero_shot_J"] == 30.0
    assert m["gap"] == pytest.approx(1.0) and m["normalized"] == pytest.approx(0.8)
    flat = score(Res(), [[0, 10.0]], 0, j_bound=None, j_random=None)
    assert flat["adapt_auc"] == 10.0 and flat["gap"] is None and flat["normalized"] is None


# ------------------------------------------------------------------------------- load_agent
def test_load_agent_registered_name():
    f = load_agent("random")
    assert f.kind == "registered" and f.source.startswith("code:") and f.name == "random" and f.privileged is False
    assert isinstance(f.make(seed=3, tier="smoke"), Agent)


def test_load_agent_file_reference():
    f = load_agent(f"{AGENTS}:NamedAgent")
    assert f.kind == "file" and f.source.startswith("sha256:") and f.name == "named-test-agent"
    assert isinstance(f(), Agent)
    assert load_agent(f.load_ref).factory is f.factory  # loads the same module once
    with pytest.raises(ValueError, match="has no attribute 'NamedAgnet'"):
        load_agent(f"{AGENTS}:NamedAgnet")
    with pytest.raises(ValueError, match="does not exist"):
        load_agent("no/such/file.py:X")


def test_load_agent_module_reference():
    f = load_agent("uavbench.agents.greedy:GreedyMaxAoIAgent")
    assert f.kind == "module" and f.privileged is True and f.name == "greedy-max-aoi"
    with pytest.raises(ValueError, match="no module named"):
        load_agent("uavbench.nosuch:Agent")


def test_load_agent_entry_point(tmp_path, monkeypatch):
    dist = tmp_path / "uavbench_test_plugin-0.1.dist-info"
    dist.mkdir()
    (dist / "METADATA").write_text("Metadata-Version: 2.1\nName: uavbench-test-plugin\nVersion: 0.1\n")
    (dist / "entry_points.txt").write_text("[uavbench.agents]\nplugin-tour = uavbench.agents.tour:TourAgent\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    f = load_agent("plugin-tour")
    assert f.kind == "entry_point" and f.source == "uavbench-test-plugin==0.1" and f.privileged is True
    with pytest.raises(ValueError, match="did you mean 'plugin-tour'"):
        load_agent("plugin-tuor")


def test_load_agent_rejects_non_agents():
    f = load_agent("uavbench.tasks:make_task")
    with pytest.raises(TypeError):
        f()


# ------------------------------------------------------------------------------- budgets
def test_metering_counts_ready_decisions_and_stops_at_the_budget():
    task = make_task("uavbench/paper-v0", "train", 0)
    meter = StepMeter("pretrain", 20)
    factory = EnvFactory(meter)
    with metering(meter):
        venv = factory([task] * 4, kind="vector")
        venv.reset()
        for _ in range(5):
            venv.step(np.zeros(4, dtype=np.int64))
        assert meter.used == 20 and venv.steps_used == 20 and venv.steps_left == 0
        with pytest.raises(BudgetExceeded, match="would exceed the budget"):
            venv.step(np.zeros(4, dtype=np.int64))
        assert meter.used == 20 and venv.unwrapped.sim.steps[0] == 5  # the refused step never happened
    assert set_step_hook(None) is None  # the hook is gone after the phase
    meter.close()
    with pytest.raises(BudgetExceeded, match="after the phase ended"):
        venv.reset()


def test_parallel_env_with_two_uavs_counts_only_ready_uavs():
    task = make_task("uavbench/fleet-k2-v0", "test", 0)
    meter = StepMeter("adapt", 10_000)
    env = adaptation_env(task, meter)
    with metering(meter):
        obs, infos = env.reset()
        expected = 0
        while env.agents and expected < 40:
            ready = [a for a in env.agents if infos[a]["ready"]]
            expected += len(ready)
            obs, _, _, _, infos = env.step({a: 0 for a in ready})
    assert meter.used == expected and expected > 0


def test_env_stepped_outside_its_phase_is_a_violation():
    task = make_task("uavbench/paper-v0", "test", 0)
    meter = StepMeter("adapt", 100)
    env = adaptation_env(task, meter)
    with pytest.raises(BudgetExceeded):
        env.reset()  # the phase is not running
    assert meter.violation


# ------------------------------------------------------------------------------- statistics
def test_iqm_matches_rliable_definition():
    assert iqm(np.arange(1, 9)) == pytest.approx(4.5)  # mean of 3, 4, 5, 6
    x = np.random.default_rng(0).normal(size=(7, 5))  # rliable: (runs x tasks), trimmed over all
    assert iqm(x, axis=None) == pytest.approx(scipy.stats.trim_mean(x.ravel(), 0.25))
    assert iqm([x[:, j] for j in range(5)]) == pytest.approx(scipy.stats.trim_mean(x.ravel(), 0.25))
    # rliable's aggregate_mean: the mean of the task means
    assert mean_of_strata([[1, 2, 3], [10]]) == pytest.approx((2 + 10) / 2)


def test_probability_of_improvement_is_mann_whitney_u_over_n_x_n_y():
    rng = np.random.default_rng(1)
    xs = [rng.integers(0, 5, size=4).astype(float) for _ in range(3)]
    ys = [rng.integers(0, 5, size=6).astype(float) for _ in range(3)]
    expected = np.mean([scipy.stats.mannwhitneyu(x, y, alternative="greater").statistic / (x.size * y.size)
                        for x, y in zip(xs, ys)])
    assert probability_of_improvement(xs, ys) == pytest.approx(expected)
    assert probability_of_improvement([[1.0, 2.0]], [[1.0, 2.0]]) == 0.5
    ci = poi_interval(xs, ys, reps=500)
    assert ci.low <= ci.value <= ci.high


def test_bootstrap_is_stratified_and_reproducible():
    const = stratified_bootstrap([[0.0, 0.0, 0.0], [10.0, 10.0, 10.0]], "mean", reps=500)
    assert (const.value, const.low, const.high) == (5.0, 5.0, 5.0)  # strata never mix
    data = [np.random.default_rng(s).normal(size=5) for s in range(4)]
    a = stratified_bootstrap(data, "iqm", reps=300, seed=7)
    assert a == stratified_bootstrap(data, "iqm", reps=300, seed=7) and a.low < a.value < a.high
    lo, hi = stratified_bootstrap_ci(np.concatenate(data), np.repeat(np.arange(4), 5), "iqm", reps=300, seed=7)
    assert (lo, hi) == (a.low, a.high)


def test_bootstrap_ci_covers_the_true_mean_about_95_percent():
    """Repeat a simulated experiment (8 tasks x 10 seeds, task effects + noise); count coverage."""
    rng = np.random.default_rng(2024)
    task_means = rng.normal(0.0, 1.0, size=8)
    experiments, covered = 400, 0
    for e in range(experiments):
        strata = [mu + rng.normal(0.0, 1.0, size=10) for mu in task_means]
        ci = stratified_bootstrap(strata, "mean", reps=1000, seed=e)
        covered += ci.low <= task_means.mean() <= ci.high
    coverage = covered / experiments
    assert 0.90 <= coverage <= 0.985, coverage
