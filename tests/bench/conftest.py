"""Fixtures of the harness's tests: a job of one cell and an ok record of it, built as the protocol builds them."""

from __future__ import annotations

from typing import Callable

import pytest

from uavbench.bench import RunRecord
from uavbench.bench.protocol.job import Cell, Job, cell_record
from uavbench.bench.results.records import METRIC_KEYS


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


@pytest.fixture
def make_job() -> Callable[..., Job]:
    """`make_job(**fields)`: a smoke-tier job of the random agent with one cell (run id "abc123")."""
    return _job


@pytest.fixture
def make_ok_record() -> Callable[..., RunRecord]:
    """`make_ok_record(**metrics)`: an ok record of that cell, every metric 1.0 unless given."""
    return _ok_record
