"""What the benchmarl agents' prior scores alone: the untrained per-cell model (pre-training budget 0), sampled and argmax.

    python -m benchmarks.experiments.benchmarl_prior [--tasks uavbench/fleet-k2-v0 ...] [--episodes 8]

The untrained network is nearly uniform over its candidates (the 8 occupied cells of largest max-AoI), so
"sampled" is what the candidate cut gives without any learning; "argmax" is what a shared network's argmax
does to a fleet (every UAV the same cell). Test tasks 0-4, `--episodes` each; prints one line per row.
"""

from __future__ import annotations

import argparse

import numpy as np

from uavbench import make_task
from uavbench.agents import evaluate, make_agent


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--tasks", nargs="+", default=["uavbench/paper-v0", "uavbench/fleet-k2-v0", "uavbench/fleet-k4-v0"])
    ap.add_argument("--episodes", type=int, default=8)
    ap.add_argument("--tests", type=int, default=5)
    args = ap.parse_args()
    for task_id in args.tasks:
        for sample in (True, False):
            agent = make_agent("benchmarl-mappo", tier="standard", overrides={"sample": sample})
            agent.pretrain([make_task(task_id, "train", i) for i in range(16)], budget_steps=0)
            js = [float(evaluate(agent, task_id, split="test", index=i, episodes=args.episodes, bound=False).mean("J"))
                  for i in range(args.tests)]
            print(f"{task_id} {'sampled' if sample else 'argmax'} J {np.mean(js):,.0f} per task {[round(j) for j in js]}",
                  flush=True)


if __name__ == "__main__":
    main()
