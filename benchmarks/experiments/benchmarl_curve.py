"""Learning curve of `benchmarl-mappo` / `benchmarl-ippo` (BenchMARL on cell actions, per-cell model).

    python -m benchmarks.experiments.benchmarl_curve --algo mappo --task uavbench/fleet-k2-v0 --moves 300000 \\
        --every 50000 --out benchmarks/results/benchmarl_mappo_k2

Runs the agent's own `pretrain` (what the harness runs, one BenchMARL experiment on the train tasks'
pre-disaster layouts) and, every `--every` simulator moves, flies the live policy (argmax cells) on test
tasks 0..tests-1 (post-disaster layouts, one episode each; argmax cells and sampled ones) from a BenchMARL callback: the probe's episodes
are outside the training budget, as a harness evaluation is. Writes <out>.json (rows, command, config).
"""

from __future__ import annotations

import argparse
import json
import sys
import time

import numpy as np
from benchmarl.experiment.callback import Callback

from uavbench import make_task
from uavbench.agents import evaluate
from uavbench.interop.benchmarl_agent import BenchMARLAgent
from uavbench.interop.torchrl_agent import TorchRLPolicyAgent


class Probe(Callback):
    """Every `every` moves of the agent's budget, J of the live policy on the test tasks."""

    def __init__(self, agent: BenchMARLAgent, task_id: str, tests: int, every: int, rows: list, t0: float) -> None:
        super().__init__()
        self.agent, self.task_id, self.tests, self.every, self.rows, self.t0 = agent, task_id, tests, every, rows, t0
        self.next = 0

    def probe(self, moves: int) -> None:
        row: dict = {"moves": moves}
        for label, deterministic in (("", True), ("_sampled", False)):
            actor = TorchRLPolicyAgent(self.experiment.policy, obs_mode="cells", action_mode="cell",
                                       cell_mask=self.agent.config["cell_mask"], flatten_cells=False,
                                       deterministic=deterministic)
            js = [float(evaluate(actor, self.task_id, split="test", index=i, episodes=1, bound=False).mean("J"))
                  for i in range(self.tests)]
            row.update({f"J_test{label}": js, f"J_test{label}_mean": float(np.mean(js))})
        row["wall_s"] = round(time.time() - self.t0, 1)
        self.rows.append(row)
        print(json.dumps(self.rows[-1]), flush=True)

    def on_batch_collected(self, batch) -> None:
        budget = self.experiment.task.move_budget
        if budget is not None and budget.used >= self.next and not budget.exhausted:
            self.probe(int(budget.used))
            self.next += self.every


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--algo", default="mappo", choices=("mappo", "ippo"))
    ap.add_argument("--task", default="uavbench/fleet-k2-v0")
    ap.add_argument("--moves", type=int, default=300_000)
    ap.add_argument("--every", type=int, default=50_000)
    ap.add_argument("--tests", type=int, default=5)
    ap.add_argument("--train-tasks", type=int, default=16)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--set", action="append", default=[], metavar="KEY=VALUE", help="a BENCHMARL_DEFAULTS override")
    ap.add_argument("--out", required=True)
    args = ap.parse_args()
    overrides = {}
    for item in args.set:
        key, _, value = item.partition("=")
        overrides[key] = json.loads(value) if value[:1].isdigit() or value[:1] in "-[{" else value
    agent = BenchMARLAgent(algo=args.algo, tier="standard", seed=args.seed, overrides=overrides)
    rows: list = []
    t0 = time.time()
    probe = Probe(agent, args.task, args.tests, args.every, rows, t0)
    agent.callbacks = [probe]
    summary = agent.pretrain([make_task(args.task, "train", i) for i in range(args.train_tasks)], budget_steps=args.moves)
    final = [float(evaluate(agent, args.task, split="test", index=i, episodes=1, bound=False).mean("J"))
             for i in range(args.tests)]
    rows.append({"moves": summary["moves"], "J_test": final, "J_test_mean": float(np.mean(final)),
                 "wall_s": round(time.time() - t0, 1), "final": True,
                 "acting": "sampled" if agent.config.get("sample") else "argmax"})
    out = {"command": "python -m benchmarks.experiments.benchmarl_curve " + " ".join(sys.argv[1:]),
           "algo": args.algo, "task": args.task, "seed": args.seed, "config": agent.config, "rows": rows,
           "train_curve": summary["curve"]}
    with open(args.out + ".json", "w") as fh:
        json.dump(out, fh, indent=1)
    print(json.dumps(rows[-1]))


if __name__ == "__main__":
    main()
