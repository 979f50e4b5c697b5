"""A leaderboard tells the runs the current code makes from those it does not (older code, a dirty checkout)."""

from __future__ import annotations

from uavbench.bench.protocol.loading import load_agent
from uavbench.bench.protocol.planning import plan_cells
from uavbench.bench.protocol.tiers import get_tier
from uavbench.bench.report.currency import is_current, stale_by_agent
from uavbench.bench.report.leaderboard import render_leaderboard

from test_leaderboard import record


def _current(agent: str, seed: int, index: int, **changes) -> dict:
    rec = record(agent, "uavbench/paper-v0", index, seed, 7000.0 + index)
    ((_s, _i, run_id, sha),) = plan_cells(load_agent(agent), "uavbench/paper-v0", get_tier("smoke"), [seed], [index])
    rec.update(config_hash=sha, run_id=run_id, git_commit="0" * 40)
    rec.update(changes)
    return rec


def test_a_record_is_current_only_with_the_planned_hash_and_a_clean_commit():
    assert is_current(_current("tour", 0, 1)) is True
    assert is_current(_current("tour", 0, 1, config_hash="f" * 64)) is False  # older code or configuration
    assert is_current(_current("tour", 0, 1, git_commit="0" * 40 + "+dirty")) is False
    assert is_current(_current("tour", 0, 1, git_commit=None)) is False
    assert is_current(_current("tour", 0, 1, agent_ref="my_agent.py:Mine")) is None  # not known here
    assert is_current(_current("tour", 0, 1, agent_ref="no-such-agent")) is None


def test_the_leaderboard_names_the_agents_with_runs_the_current_code_does_not_make(tmp_path):
    records = [_current("tour", 0, i) for i in range(2)] + [_current("random", 0, i) for i in range(2)]
    records[3] = _current("random", 0, 1, config_hash="f" * 64)
    assert stale_by_agent(records) == {"random": (1, 2)}
    render_leaderboard(records, tmp_path, plots=False, html=False)
    md = (tmp_path / "paper" / "LEADERBOARD.md").read_text()
    line = next(x for x in md.splitlines() if "not made by the current code" in x)
    assert line.endswith("random 1 of 2 runs")
    render_leaderboard(records[:3], tmp_path / "all", plots=False, html=False)
    assert "not made by the current code" not in (tmp_path / "all" / "paper" / "LEADERBOARD.md").read_text()
