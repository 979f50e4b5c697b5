"""benchmarks/throughput: one runner, a registry of cases, each an importable module with its options."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]


@pytest.fixture()
def throughput(benchmarks_importable):
    import benchmarks.throughput

    return benchmarks.throughput


def test_every_case_is_a_module_with_its_options_and_a_results_file(throughput):
    assert set(throughput.CASES) >= {"env", "torchrl", "sb3", "native-trainer", "cnn", "mldrl", "split-overhead"}
    for case in throughput.CASES.values():
        module = case.load()
        assert callable(module.run) and case.description and case.results.endswith(".md")
        case.parser().parse_args(list(case.quick))  # the quick arguments are the case's own options


def test_a_name_registered_twice_and_an_unknown_name_are_errors(throughput):
    with pytest.raises(ValueError, match="already registered"):
        throughput.register(throughput.CASES["env"])
    with pytest.raises(ValueError, match="the cases are: env"):
        throughput.get_case("nope")


def test_the_runner_lists_the_cases_and_refuses_options_for_several():
    run = [sys.executable, "-m", "benchmarks.throughput"]
    out = subprocess.run([*run, "--list"], cwd=ROOT, capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    assert out.stdout.splitlines()[0].startswith("env ") and "split-overhead" in out.stdout
    out = subprocess.run([*run, "env", "sb3", "--seconds", "2"], cwd=ROOT, capture_output=True, text=True, timeout=120)
    assert out.returncode == 2 and "go with exactly one CASE" in out.stderr
