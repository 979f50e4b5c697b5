"""Throughput measurements under one runner: a registry of cases, each measured against its peer in the same run.

    python -m benchmarks.throughput --list
    python -m benchmarks.throughput CASE [CASE ...] [--quick] [--out-dir benchmarks/results]
    python -m benchmarks.throughput CASE [--quick] [the case's own options]      # `CASE --help` lists them

A case is a module of this package with `add_arguments(parser)` (its options, with the defaults the
committed tables were measured with) and `run(args) -> str` (it measures, and returns the markdown table,
which names the peer and the ratio to it). It is registered here with its name, a one-line description,
the module's path (imported only when the case runs), the file `--out-dir` writes, and the arguments of
`--quick` (a small run to check that the case works: its numbers are not the committed ones).
"""

from __future__ import annotations

import benchmarks._common  # noqa: F401  # sets the single-thread env first (before numpy, torch, numba)

import argparse
import importlib
from dataclasses import dataclass
from types import ModuleType

__all__ = ["Case", "CASES", "register", "get_case"]


@dataclass(frozen=True)
class Case:
    """One registered throughput measurement."""

    name: str
    """What the runner is given: `python -m benchmarks.throughput NAME`."""
    description: str
    """One line: what is measured, against which peer."""
    module: str
    """Import path of the module holding `add_arguments(parser)` and `run(args) -> str`."""
    results: str
    """The file written under `--out-dir` (the committed tables sit in benchmarks/results/)."""
    quick: tuple[str, ...] = ()
    """The case's own arguments under `--quick`; options given on the command line come after and win."""

    def load(self) -> ModuleType:
        return importlib.import_module(self.module)

    def parser(self) -> argparse.ArgumentParser:
        """The case's own argument parser (its options and their defaults)."""
        module = self.load()
        parser = argparse.ArgumentParser(prog=f"python -m benchmarks.throughput {self.name}",
                                         description=module.__doc__,
                                         formatter_class=argparse.RawDescriptionHelpFormatter)
        module.add_arguments(parser)
        return parser


CASES: dict[str, Case] = {}


def register(case: Case) -> Case:
    """Add `case` to CASES; a name registered twice is an error."""
    if case.name in CASES:
        raise ValueError(f"throughput case {case.name!r} is already registered")
    CASES[case.name] = case
    return case


def get_case(name: str) -> Case:
    """The case called `name`; an unknown name is a ValueError that lists the registered ones."""
    try:
        return CASES[name]
    except KeyError:
        raise ValueError(f"unknown throughput case {name!r}; the cases are: {', '.join(CASES)}") from None


register(Case("env", "env-steps/s of every uavbench face (PettingZoo, Gymnasium, batched core) against MPE "
              "simple_spread, one core", "benchmarks.throughput.env", "env_throughput.md",
              ("--seconds", "1", "--rounds", "1", "--batch-sizes", "1", "64")))
register(Case("torchrl", "agent-steps/s of the batched TorchRL env against TorchRL's PettingZooWrapper, per-move "
              "and cell actions", "benchmarks.throughput.torchrl_env", "torchrl_throughput.md",
              ("--num-envs", "16", "--seconds", "2", "--rounds", "1")))
register(Case("sb3", "SB3 PPO (env only, rollout, learn) on the batched SB3 VecEnv adaptor against SB3's "
              "DummyVecEnv", "benchmarks.throughput.sb3_vec_env", "sb3_throughput.md",
              ("--steps", "2048", "--seconds", "0.5", "--repeats", "1")))
register(Case("native-trainer", "end-to-end training env steps/s of the native batched PPO trainer against SB3 PPO",
              "benchmarks.throughput.native_trainer", "native_trainer.md",
              ("--iterations", "1", "--repeats", "1", "--sb3-steps", "2048")))
register(Case("cnn", "training env steps/s of the CNN over the grid against the paper's MLP (MLDRL and SB3 PPO)",
              "benchmarks.throughput.cnn", "cnn_throughput.md",
              ("--I", "1", "--W", "1", "--ppo-steps", "2048", "--repeats", "1")))
register(Case("mldrl", "MLDRL's env steps/s per meta-iteration and the share of each part (the simulator's "
              "against the network's)", "benchmarks.throughput.mldrl", "mldrl_throughput.md",
              ("--I", "1", "--W", "1", "--iters", "1", "--warmup", "0", "--horizon", "300",
               "--rollout-probe-steps", "0")))
register(Case("split-overhead", "seconds per evaluation with the agent in a sandboxed process against in the "
              "harness's process (bit-identical episodes)", "benchmarks.throughput.split_overhead",
              "split_overhead.md", ("--repeats", "1")))
