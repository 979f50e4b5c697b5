"""`SubmitRequest`: one frozen request, checked before anything runs; `--executor` is refused clearly;
`verify` is a list of named checks; a lost agent process is an `Exception` the protocol lets through."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import pytest

from uavbench.bench.protocol.host import HostLost
from uavbench.bench.submission.remote import AgentProcessLost
from uavbench.bench.submission.request import DEFAULT_TASKS, SubmitRequest, tier_limits
from uavbench.bench.submission.verify import CHECKS


def test_a_request_is_frozen_and_checked_fills_its_defaults(tmp_path: Path):
    request = SubmitRequest("x.py:A", "mine", tier="smoke", tasks=["uavbench/paper-v0"], seeds=[0], out_dir=str(tmp_path))
    with pytest.raises(dataclasses.FrozenInstanceError):
        request.tier = "quick"  # type: ignore[misc]
    assert request.tasks == ("uavbench/paper-v0",) and request.seeds == (0,) and request.out_dir == tmp_path
    checked = request.checked()
    assert checked.limits == tier_limits("smoke") and checked.run_timeout_s == tier_limits("smoke").timeout_s
    assert SubmitRequest("x.py:A", "mine", tasks=()).checked().tasks == DEFAULT_TASKS
    assert "key" not in repr(dataclasses.replace(request, key=b"secret"))  # the signing key is never printed


@pytest.mark.parametrize("change, message", [
    ({"name": "-bad"}, "submission name must be"),
    ({"tier": "huge"}, "unknown tier"),
    ({"tasks": ("uavbench/no-such-v0",)}, "no-such"),
    ({"store": "/nonexistent/results.sqlite"}, "no results store"),
])
def test_a_bad_request_is_refused_before_anything_runs(change, message, tmp_path: Path):
    request = dataclasses.replace(SubmitRequest("x.py:A", "mine", out_dir=tmp_path), **change)
    with pytest.raises(ValueError, match=message):
        request.checked()
    assert not any(tmp_path.iterdir())  # nothing made


def test_submit_takes_a_request_or_its_fields_not_both(tmp_path: Path):
    from uavbench.bench.submission.submit import submit

    with pytest.raises(TypeError, match="not both"):
        submit(SubmitRequest("x.py:A", "mine", out_dir=tmp_path), tier="smoke")
    with pytest.raises(TypeError, match="executor"):
        submit("x.py:A", "mine", executor="inline")  # no recorded-only option any more


def test_the_executor_option_of_submit_is_a_clear_error(capsys):
    from uavbench.cli import main

    assert main(["submit", "examples/nearest_stale_agent.py:NearestStaleAgent", "--name", "x", "--executor",
                 "inline"]) == 2
    assert "--executor is not an option of submit" in capsys.readouterr().err


def test_verify_is_a_list_of_named_checks():
    names = [name for name, _ in CHECKS]
    assert names == ["status", "results hash", "ledger", "signature", "agent source", "versions",
                     "vouched without a re-run"]
    assert all(callable(check) for _, check in CHECKS)


def test_a_lost_agent_process_is_an_exception_the_protocol_lets_through():
    from uavbench.bench.protocol.job import Cell, Job
    from uavbench.bench.protocol.phases import run_job
    from uavbench.bench.protocol.host import LocalHost

    assert issubclass(AgentProcessLost, HostLost) and issubclass(AgentProcessLost, Exception)

    class Vanishing(LocalHost):
        def build(self, job, threads):
            raise AgentProcessLost("the agent's process died (signal 9)")

    job = Job("random", "random", "random", False, "uavbench/paper-v0", 0, "smoke", (Cell(0, "r", "c", 1.0, 1.0),),
              {})
    with pytest.raises(AgentProcessLost, match="signal 9"):
        list(run_job(job, host=Vanishing()))  # not a failed record: the executor decides what a lost process means

    class Raising(LocalHost):
        def build(self, job, threads):
            raise RuntimeError("the agent's own bug")

    (record,) = [e["record"] for e in run_job(job, host=Raising()) if e["type"] == "record"]
    assert record.status == "failed" and "the agent's own bug" in record.reason
