"""Agent-steps per second of the batched TorchRL env against TorchRL's `PettingZooWrapper`, same run.

    python -m benchmarks.throughput torchrl [--task uavbench/fleet-k2-v0] [--num-envs 256] [--seconds 12]
        [--rounds 3] [--out-dir benchmarks/results]

Both sides are TorchRL envs stepped the way TorchRL's collectors step them (`rand_action`, then
`step_and_maybe_reset`, which resets finished copies), with random actions within the masks, in one
process pinned to one core on one torch thread. An agent-step is one UAV at one env step: a batched
step of B copies with K UAVs counts B x K, a wrapper step K. With `action_mode="cell"` an env step
is a flight (until a UAV arrives), so it holds several simulator moves; the table gives those too
(a lower bound: read from the episode statistics, which a reset clears).
Rows are measured in `--rounds` interleaved rounds (the wrapper first in each); a rate is the median
over rounds, a ratio the median of the per-round ratios to the wrapper of the same action mode.
"""

from __future__ import annotations

import os

from benchmarks._common import pin_to_one_core  # sets the single-thread env first

import argparse
import platform
import time
from typing import Any, Callable

import numpy as np


def rate(step_once: Callable[[], tuple[int, int]], seconds: float) -> tuple[float, float]:
    """(agent-steps/s, simulator moves/s) of calling `step_once`, which returns what one call did."""
    for _ in range(5):  # warm-up: compile, caches
        step_once()
    agents = moves = 0
    start = time.perf_counter()
    while (elapsed := time.perf_counter() - start) < seconds:
        a, m = step_once()
        agents += a
        moves += m
    return agents / elapsed, moves / elapsed


def torchrl_stepper(env: Any, n_agents: int, moves_of: Callable[[], int]) -> Callable[[], tuple[int, int]]:
    """One `rand_action` + `step_and_maybe_reset` of a TorchRL env; agent-steps and simulator moves."""
    td = env.reset()
    state = {"td": td}

    def step() -> tuple[int, int]:
        before = moves_of()
        td = env.rand_action(state["td"])
        _, state["td"] = env.step_and_maybe_reset(td)
        after = moves_of()
        return env.batch_size.numel() * n_agents, max(after - before, 0)

    return step


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--task", default="uavbench/fleet-k2-v0")
    parser.add_argument("--num-envs", type=int, default=256)
    parser.add_argument("--seconds", type=float, default=12.0, help="per row, over all rounds")
    parser.add_argument("--rounds", type=int, default=3)


def run(args: argparse.Namespace) -> str:
    """The markdown table of this measurement."""
    pinning = pin_to_one_core()

    import torch

    torch.set_num_threads(1)
    import uavbench
    from uavbench.interop import make_torchrl_env

    k = uavbench.task_spec(args.task).n_uavs
    rows: list[tuple[str, str, Callable[[], tuple[int, int]]]] = []
    for mode in ("step", "cell"):
        wrapper = make_torchrl_env(args.task, action_mode=mode)
        batched = make_torchrl_env(args.task, num_envs=args.num_envs, action_mode=mode)
        base = wrapper.base_env if hasattr(wrapper, "base_env") else wrapper
        rows.append((mode, "PettingZooWrapper(parallel_env(...))",
                     torchrl_stepper(wrapper, k, lambda e=base: int(e._env.episode_stats()["moves"]))))
        rows.append((mode, f"make_torchrl_env(num_envs={args.num_envs})",
                     torchrl_stepper(batched, k, lambda e=batched: int(e.episode_stats()["moves"].sum()))))
    rates = np.zeros((args.rounds, len(rows), 2))
    for r in range(args.rounds):
        for i, (_, _, step_once) in enumerate(rows):
            rates[r, i] = rate(step_once, args.seconds / args.rounds)

    import tensordict
    import torchrl

    lines = [
        f"Machine: {platform.processor() or platform.machine()}, {os.cpu_count()} cores ({pinning}), 1 torch thread; "
        f"Python {platform.python_version()}, torch {torch.__version__}, TorchRL {torchrl.__version__}, "
        f"tensordict {tensordict.__version__}, uavbench {uavbench.__version__}. Task {args.task} (K = {k}), "
        "paper observation, random actions within the masks.",
        "",
        f"Medians over {args.rounds} interleaved rounds of {args.seconds / args.rounds:g} s per row; moves/s counts "
        "simulator moves from the episode statistics, a lower bound (a step that ends and resets an episode "
        "adds none of its moves).",
        "",
        "| action_mode | env | agent-steps/s | x wrapper | simulator moves/s |",
        "|---|---|---:|---:|---:|",
    ]
    for i, (mode, name, _) in enumerate(rows):
        base = i - i % 2
        ratio = float(np.median(rates[:, i, 0] / rates[:, base, 0]))
        lines.append(f"| {mode} | {name} | {np.median(rates[:, i, 0]):,.0f} | {ratio:,.1f} | "
                     f"{np.median(rates[:, i, 1]):,.0f} |")
    return "\n".join(lines)
