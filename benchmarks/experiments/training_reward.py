"""Which training reward lets PPO learn: the paper's eq. 14 against the J-aligned AoI-drop reward.

    python -m benchmarks.experiments.training_reward [--task uavbench/paper-v0] [--index 0]
        [--steps 300000] [--chunks 6] [--episodes 4] [--out benchmarks/results/training_reward.md]

PPO from scratch (the `ppo` control: uavbench/agents/configs/ppo.toml, standard tier) on the
post-disaster layout of one test task, once per training reward. After every chunk of
`--steps / --chunks` env steps the policy is scored by the harness's `evaluate` (J, lower is
better; `--episodes` seeded episodes) twice: acting greedily (argmax) and by sampling (the
seeded draws of act_mode "sample"). The random agent and the tour are scored on the same task
for scale. One process, one torch thread, pinned to one core. This is the measurement behind
the choice of the learned references' default training reward (docs/baselines.md).
"""

from __future__ import annotations

from benchmarks._common import emit_table, pin_to_one_core  # sets the single-thread env first

import argparse
import time
from pathlib import Path

import torch

from uavbench import make_task
from uavbench.agents import evaluate, make_agent
from uavbench.agents.sb3 import SB3Agent

VARIANTS = {
    "paper (eq. 14)": {"train_reward": "paper", "normalize_reward": False},
    "paper, VecNormalize": {"train_reward": "paper", "normalize_reward": True},
    "aoi_drop, VecNormalize": {"train_reward": "aoi_drop", "normalize_reward": True},
}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--task", default="uavbench/paper-v0")
    ap.add_argument("--index", type=int, default=0)
    ap.add_argument("--steps", type=int, default=300_000)
    ap.add_argument("--chunks", type=int, default=6)
    ap.add_argument("--episodes", type=int, default=4)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--out", type=Path, default=None)
    args = ap.parse_args()
    where = pin_to_one_core()
    torch.set_num_threads(1)
    task = make_task(args.task, "test", args.index)

    def score(agent, mode: str | None = None) -> float:
        if mode is not None:
            agent.act_mode = mode
        return evaluate(agent, args.task, "test", args.index, episodes=args.episodes, seed=1, bound=False).mean("J")

    refs = {name: score(make_agent(name)) for name in ("random", "tour")}
    chunk = args.steps // args.chunks
    rows = []
    for label, overrides in VARIANTS.items():
        agent = SB3Agent(algo="ppo", transfer=False, tier="standard", seed=args.seed, overrides=overrides)
        start = time.perf_counter()
        for k in range(1, args.chunks + 1):
            agent.adapt(task, budget_steps=chunk, curve_points=0)
            greedy, sampled = score(agent, "greedy"), score(agent, "sample")
            rows.append((label, k * chunk, greedy, sampled))
            print(f"{label:24s} {k * chunk:>8d} steps  greedy J {greedy:8.0f}  sampled J {sampled:8.0f}  "
                  f"({time.perf_counter() - start:.0f} s)", flush=True)
    lines = [
        f"PPO from scratch on `{args.task}` test task {args.index} (post-disaster layout), standard-tier "
        f"hyperparameters, seed {args.seed}; J over {args.episodes} seeded evaluation episodes (lower is better). "
        f"Same task: random J {refs['random']:.0f}, tour J {refs['tour']:.0f}. {where}.",
        "",
        "| training reward | env steps | J, greedy (argmax) | J, sampled |",
        "|---|---:|---:|---:|",
    ]
    lines += [f"| {label} | {steps:,} | {g:,.0f} | {s:,.0f} |" for label, steps, g, s in rows]
    emit_table("\n".join(lines), args.out)


if __name__ == "__main__":
    main()
