"""Learning curves of the native agents on a task family: J on held-out test tasks against env steps.

    PYTHONPATH=. python benchmarks/learning_curves.py --agent cellpick [--task uavbench/paper-v0]
        [--steps 10000000] [--every 250000] [--seed 0] [--threads 1]
        [--csv leaderboards/paper/curves/cellpick.csv]
    PYTHONPATH=. python benchmarks/learning_curves.py --plot leaderboards/paper/curves/*.csv \\
        --png leaderboards/paper/learning_curves.png

Pre-trains the agent as `pretrain` does (its standard-tier preset: copies per iteration; for
`cellpick` the standard tier's imitation steps first) but on a budget of `--steps`, and every
`--every` env steps evaluates the current
policy, without adaptation, on the post-disaster layouts of test tasks 0-4 (one episode each,
the agent's own act mode): the zero-shot J a reader would get from a checkpoint of that budget.
Rows are appended to the CSV as they come, so a run that is stopped keeps its points. The plot
draws every CSV with the greedy heuristic and the tour on the same test tasks as lines.
"""

from __future__ import annotations

from _common import emit_table  # noqa: F401  # sets the single-thread env first

import argparse
import csv
import time
from pathlib import Path

import numpy as np


def _test_layouts(task_id: str, n: int):
    from uavbench.tasks import make_task

    return [make_task(task_id, "test", i) for i in range(n)]


def _evaluate(agent, tests) -> float:
    from uavbench.agents import evaluate

    return float(np.mean([evaluate(agent, t.task_id, "test", t.index, episodes=1, seed=0, bound=False).mean("J")
                          for t in tests]))


def train_curve(args: argparse.Namespace) -> None:
    import torch

    torch.set_num_threads(args.threads)
    from uavbench.agents import make_agent
    from uavbench.tasks import make_task, task_spec

    spec = task_spec(args.task)
    tasks = [make_task(args.task, "train", i) for i in range(spec.train_seeds.count)]
    tests = _test_layouts(args.task, args.test_tasks)
    agent = make_agent(args.agent, tier="standard", seed=args.seed)
    args.csv.parent.mkdir(parents=True, exist_ok=True)
    fresh = not args.csv.exists()
    with args.csv.open("a", newline="") as fh:
        writer = csv.writer(fh)
        if fresh:
            writer.writerow(["agent", "task", "seed", "env_steps", "test_J", "train_J", "wall_s"])
        start = time.perf_counter()
        train_j: list[float] = []

        def on_iteration(log):
            train_j.append(log["mean_J"])

        def point() -> None:
            j = _evaluate(agent, tests)
            writer.writerow([args.agent, args.task, args.seed, agent.total_steps, f"{j:.2f}",
                             f"{np.mean(train_j[-4:]):.2f}" if train_j else "", f"{time.perf_counter() - start:.1f}"])
            fh.flush()
            print(f"{args.agent} {agent.total_steps:,} steps: test J {j:,.0f} ({time.perf_counter() - start:,.0f} s)",
                  flush=True)

        if agent.config.teacher is not None and args.imitation_steps > 0:
            agent.config = agent.config.replace(imitation_fraction=1.0)
            agent.pretrain(tasks, None, args.imitation_steps, on_iteration=on_iteration)
            point()
        agent.config = agent.config.replace(imitation_fraction=0.0)  # the rest is PPO
        while agent.total_steps < args.steps:
            before = agent.total_steps
            agent.pretrain(tasks, None, min(args.every, args.steps - before), on_iteration=on_iteration)
            if agent.total_steps == before:  # less than one iteration of episodes left
                break
            point()


def plot(args: argparse.Namespace) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from uavbench.agents import evaluate

    series: dict[str, list[tuple[int, float]]] = {}
    task = None
    for path in args.plot:
        with open(path) as fh:
            for row in csv.DictReader(fh):
                series.setdefault(row["agent"], []).append((int(row["env_steps"]), float(row["test_J"])))
                task = row["task"]
    fig, ax = plt.subplots(figsize=(8, 5))
    for name, points in sorted(series.items()):
        points.sort()
        ax.plot([p[0] for p in points], [p[1] for p in points], marker="o", ms=3, label=name)
    if task is not None:
        tests = _test_layouts(task, args.test_tasks)
        for ref, style in (("greedy-max-aoi", "--"), ("tour", ":")):
            j = float(np.mean([evaluate(ref, t.task_id, "test", t.index, episodes=1, bound=False).mean("J")
                               for t in tests]))
            ax.axhline(j, ls=style, color="k", lw=1, label=f"{ref} ({j:,.0f})")
    ax.set_xscale("log")
    ax.set_xlabel("pre-training env steps")
    ax.set_ylabel(f"J on test tasks 0-{args.test_tasks - 1} (zero-shot, lower is better)")
    ax.set_title(f"Learning curves on {task}")
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    args.png.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(args.png, dpi=120)
    print(args.png)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--agent", default="cellpick", help="a native agent: cellpick, cellpick-rl or ppo-mlp")
    parser.add_argument("--task", default="uavbench/paper-v0")
    parser.add_argument("--steps", type=int, default=10_000_000, help="pre-training env steps in all")
    parser.add_argument("--every", type=int, default=250_000, help="env steps between evaluations")
    parser.add_argument("--imitation-steps", type=int, default=90_000,
                        help="env steps of imitation first, for agents with a teacher (default: the standard "
                             "tier's share, 30 %% of 300,000)")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--threads", type=int, default=1)
    parser.add_argument("--test-tasks", type=int, default=5)
    parser.add_argument("--csv", type=Path, default=None, help="append the points here")
    parser.add_argument("--plot", nargs="+", default=None, help="draw these CSVs instead of training")
    parser.add_argument("--png", type=Path, default=Path("leaderboards/paper/learning_curves.png"))
    args = parser.parse_args()
    if args.plot:
        plot(args)
        return
    if args.csv is None:
        args.csv = Path(f"leaderboards/paper/curves/{args.agent}.csv")
    train_curve(args)


if __name__ == "__main__":
    main()
