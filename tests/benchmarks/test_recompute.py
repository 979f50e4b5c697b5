"""benchmarks/experiments/recompute.py: the plan covers every registered variant, and a record counts only at the
current code, from a clean commit."""

from __future__ import annotations

import importlib
import json
import sys

import pytest


@pytest.fixture()
def recompute(benchmarks_importable):
    module = importlib.import_module("benchmarks.experiments.recompute")
    yield module
    sys.modules.pop("benchmarks.experiments.recompute", None)


def test_the_plan_has_every_registered_variant_and_only_registered_agents(recompute):
    import uavbench.agents as ua
    from uavbench.tasks import families

    registered = {v.task_id: f.family for f in families() for v in f.variants}
    planned = {task_id: family for family, variants in recompute.PLAN.items() for task_id in variants}
    assert planned == registered
    names = set(ua.list_agents())
    for variants in recompute.PLAN.values():
        for task_id, agents in variants.items():
            assert set(agents) <= names, (task_id, set(agents) - names)
            assert len(set(agents)) == len(agents), task_id
            assert set(recompute.REQUIRED) <= set(agents), task_id
            assert len(set(agents) - set(recompute.REQUIRED)) >= recompute.MORE, task_id


def _cell(recompute, agent, current, ok=None, na=0):
    return recompute.Cell(agent, "uavbench/paper-v0", 15, current, current if ok is None else ok, na)


def test_a_variant_is_done_with_the_required_agents_and_three_more_in_full(recompute):
    full = [_cell(recompute, a, 15) for a in (*recompute.REQUIRED, "router", "cellpick", "a2c")]
    assert recompute.variant_done(full) == (True, "")
    short = full[:-1] + [_cell(recompute, "a2c", 14)]
    done, lacks = recompute.variant_done(short)
    assert not done and "2 of 3 more" in lacks
    no_tour = [c for c in full if c.agent != "tour"] + [_cell(recompute, "tour", 0)]
    done, lacks = recompute.variant_done(no_tour)
    assert not done and lacks.startswith("tour not in full")
    # written as not applicable counts for a required agent (mldrl on a fleet), not as one of the three more
    na = [_cell(recompute, a, 15, ok=0, na=15) if a in ("mldrl", "router") else c for a, c in
          zip([c.agent for c in full], full)]
    done, lacks = recompute.variant_done(na)
    assert not done and "2 of 3 more" in lacks and "mldrl" not in lacks


def test_only_records_at_the_current_code_from_a_clean_commit_count(recompute, tmp_path):
    hashes = recompute.current_hashes("tour", "uavbench/paper-v0")
    assert len(hashes) == 15
    (sha, (seed, index)), *_ = sorted(hashes.items(), key=lambda kv: kv[1])
    folder = tmp_path / "paper"
    folder.mkdir()

    def write(run_id, config_hash, commit):
        record = {"run_id": run_id, "config_hash": config_hash, "git_commit": commit, "tier": "standard",
                  "status": "ok", "agent": "tour", "task_id": "uavbench/paper-v0", "seed": seed, "index": index,
                  "metrics": {"J": 1.0}}
        (folder / f"{run_id}.json").write_text(json.dumps(record))

    write("current", sha, "0" * 40)
    write("dirty", sha, "0" * 40 + "+dirty")
    write("older", "f" * 64, "1" * 40)
    cells, stale = recompute.coverage("paper", leaderboards=tmp_path)
    tour = next(c for c in cells if c.agent == "tour" and c.task_id == "uavbench/paper-v0")
    assert (tour.current, tour.planned, tour.ok) == (1, 15, 1)
    assert sorted(r["run_id"] for r in stale) == ["dirty", "older"]
    assert all(c.current == 0 for c in cells if c is not tour)


def test_run_refuses_to_render_into_its_own_checkout(recompute, monkeypatch):
    import uavbench.bench.results.provenance as provenance

    monkeypatch.setattr(provenance, "git_commit", lambda: "0" * 40)
    with pytest.raises(SystemExit, match="inside this checkout"):
        recompute.main(["run", "--family", "paper", "--render-into", str(recompute.ROOT / "leaderboards")])
    monkeypatch.setattr(provenance, "git_commit", lambda: "0" * 40 + "+dirty")
    with pytest.raises(SystemExit, match="clean, committed checkout"):
        recompute.main(["run", "--family", "paper"])
