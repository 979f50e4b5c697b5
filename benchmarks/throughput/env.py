"""Env-steps per second of every uavbench face, against PettingZoo MPE `simple_spread` (v4, or v3 on older mpe2).

    python -m benchmarks.throughput env [--seconds 5] [--rounds 5] [--out-dir benchmarks/results]

Runs in one process pinned to one core, with random actions, in one run so that the ratios
against the peer are measured under the same conditions. The rows are measured in `--rounds`
interleaved rounds (each row `--seconds / --rounds` per round, the peer first in every round); a
row's rate is its median over the rounds and its ratio the median of its per-round ratios to the
peer, so a slow spell of a shared machine moves both sides of a ratio alike. A step is one env step of one copy:
the batched core at B = 1024 doing one `step` counts 1024 env-steps. The batched rows include
writing the paper observation of every copy. The table's first line names the versions this run
measured with (mpe2's `simple_spread_v4` since mpe2 1.2; older releases ship `simple_spread_v3`).
"""

from __future__ import annotations

import os

from benchmarks._common import pin_to_one_core  # sets the single-thread env first

import argparse
import platform
import time
from typing import Any, Callable

import numpy as np


def rate(step_once: Callable[[], int], seconds: float) -> float:
    """Env-steps per second of calling `step_once` (which returns how many env-steps it did)."""
    for _ in range(50):  # warm-up: compile, caches
        step_once()
    done, start = 0, time.perf_counter()
    while (elapsed := time.perf_counter() - start) < seconds:
        for _ in range(20):
            done += step_once()
    return done / elapsed


def parallel_stepper(env, rng) -> Callable[[], int]:
    env.reset(seed=0)
    agents = list(env.possible_agents)
    choices = rng.integers(0, 4, size=(4096, len(agents)))
    i = 0

    def step() -> int:
        nonlocal i
        row = choices[i & 4095]
        i += 1
        _, _, term, trunc, _ = env.step({a: int(row[k]) for k, a in enumerate(env.agents)})
        if not env.agents or any(term.values()) or any(trunc.values()):
            env.reset()
        return 1

    return step


def mpe_spread() -> tuple[Any, str]:
    """MPE's `simple_spread` module of the installed mpe2 and its name: v4 (mpe2 >= 1.2), else v3."""
    try:
        from mpe2 import simple_spread_v4 as spread

        return spread, "simple_spread_v4"
    except ImportError:
        from mpe2 import simple_spread_v3 as spread

        return spread, "simple_spread_v3"


def mpe_stepper(spread: Any) -> Callable[[], int]:
    env = spread.parallel_env(max_cycles=25)
    env.reset(seed=0)
    spaces = {a: env.action_space(a) for a in env.possible_agents}
    for s in spaces.values():
        s.seed(0)

    def step() -> int:
        env.step({a: spaces[a].sample() for a in env.agents})
        if not env.agents:
            env.reset()
        return 1

    return step


def gym_stepper(rng) -> Callable[[], int]:
    import gymnasium as gym

    import uavbench  # noqa: F401  (registers the ids)

    env = gym.make("uavbench/AoI-v0", disable_env_checker=True).unwrapped
    env.reset(seed=0)
    choices = rng.integers(0, 4, size=4096)
    i = 0

    def step() -> int:
        nonlocal i
        _, _, term, trunc, _ = env.step(int(choices[i & 4095]))
        i += 1
        if term or trunc:
            env.reset()
        return 1

    return step


def batched_stepper(n_envs: int, rng) -> Callable[[], int]:
    from uavbench.core import BatchedSim, SystemParams, make_observer
    from uavbench.core.layout import random_positions

    params = SystemParams()
    sim = BatchedSim([random_positions(120, params, rng) for _ in range(n_envs)], params)
    observe = make_observer(sim, "paper")
    sim.reset()
    choices = rng.integers(0, 4, size=(64, n_envs, 1))
    i = 0

    def step() -> int:
        nonlocal i
        result = sim.step(choices[i & 63], validate=False)
        i += 1
        if result.terminated.any():
            sim.reset(result.terminated)
        observe()
        return n_envs

    return step


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--seconds", type=float, default=5.0, help="measuring time per row, over all rounds")
    parser.add_argument("--rounds", type=int, default=5, help="interleaved measuring rounds (medians are reported)")
    parser.add_argument("--batch-sizes", type=int, nargs="+", default=[1, 64, 1024, 8192])


def run(args: argparse.Namespace) -> str:
    """The markdown table of this measurement."""
    if args.rounds < 1 or not args.seconds > 0:
        raise SystemExit(f"--rounds must be >= 1 and --seconds > 0, got {args.rounds} and {args.seconds}")

    pinning = pin_to_one_core()
    rng = np.random.default_rng(0)
    import uavbench

    spread, peer_name = mpe_spread()
    steppers: list[tuple[str, Callable[[], int]]] = [
        (f"PettingZoo MPE {peer_name} parallel env (peer)", mpe_stepper(spread)),
        ("uavbench.parallel_env, 1 UAV", parallel_stepper(uavbench.parallel_env(), rng)),
        ("uavbench.parallel_env, 4 UAVs", parallel_stepper(uavbench.parallel_env(n_uavs=4), rng)),
        ("gymnasium.make('uavbench/AoI-v0')", gym_stepper(rng)),
    ] + [(f"BatchedSim + paper obs, B = {b}", batched_stepper(b, rng)) for b in args.batch_sizes]
    rates = np.zeros((args.rounds, len(steppers)))
    for r in range(args.rounds):
        for i, (_, step_once) in enumerate(steppers):
            rates[r, i] = rate(step_once, args.seconds / args.rounds)
    ratios = rates / rates[:, :1]
    rows = [(name, float(np.median(rates[:, i])), float(np.median(ratios[:, i])),
             float(ratios[:, i].min()), float(ratios[:, i].max())) for i, (name, _) in enumerate(steppers)]

    import gymnasium
    import numba
    import pettingzoo
    from importlib.metadata import version

    lines = [
        f"Machine: {platform.processor() or platform.machine()}, {os.cpu_count()} cores ({pinning}); "
        f"Python {platform.python_version()}, NumPy {np.__version__}, Numba {numba.__version__}, "
        f"PettingZoo {pettingzoo.__version__}, mpe2 {version('mpe2')}, Gymnasium {gymnasium.__version__}, "
        f"uavbench {uavbench.__version__}. Paper setting: N = 120 sensors, 20 x 20 cells, random actions.",
        "",
        f"Medians over {args.rounds} interleaved rounds of {args.seconds / args.rounds:g} s per row; the range is"
        " the lowest and highest per-round ratio.",
        "",
        f"| env | env-steps/s | x {peer_name} | range |",
        "|---|---:|---:|---:|",
    ]
    for name, value, ratio, low, high in rows:
        lines.append(f"| {name} | {value:,.0f} | {ratio:,.1f} | {low:,.1f} - {high:,.1f} |")
    return "\n".join(lines)
