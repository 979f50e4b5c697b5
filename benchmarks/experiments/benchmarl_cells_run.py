"""One BenchMARL run (MAPPO or IPPO) on a fleet task with cell actions over the flattened per-cell table.

    python -m benchmarks.experiments.benchmarl_cells_run --algo mappo --task FLEET_K2 --frames 15000 \\
        --out benchmarks/results/benchmarl_cells_mappo_k2

BenchMARL logs `uavbench/J` of its training episodes per iteration (csv under <out>/logs); this
script then evaluates the saved policy on test tasks 0-4 and writes <out>.json.
"""

from __future__ import annotations

import argparse
import json
import time

import numpy as np

from uavbench.agents import evaluate
from uavbench.interop.benchmarl_task import UavbenchTask, load_policy, make_experiment, save_policy, train


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--algo", default="mappo")
    ap.add_argument("--task", default="FLEET_K2")
    ap.add_argument("--frames", type=int, default=15_000)
    ap.add_argument("--out", required=True)
    ap.add_argument("--reward", default="paper", help="a name in uavbench.REWARDS (the env reward BenchMARL trains on)")
    args = ap.parse_args()
    cfg = {"obs_mode": "cells", "action_mode": "cell", "cell_mask": "occupied", "reward": args.reward}
    t0 = time.time()
    exp = make_experiment(args.algo, UavbenchTask[args.task], task_config=cfg, folder=args.out + "_logs",
                          max_frames=args.frames, frames_per_batch=1_500, n_envs=8, minibatch_size=500,
                          minibatch_iters=4, num_cells=(64, 64))
    train(exp)
    wall = time.time() - t0
    agent = load_policy(save_policy(exp, args.out + "_policy"))
    task_id = UavbenchTask[args.task].get_task(cfg).env_kwargs()["task"]
    js = [float(evaluate(agent, task_id, split="test", index=i, episodes=1, bound=False).mean("J")) for i in range(5)]
    out = {"command": f"python -m benchmarks.experiments.benchmarl_cells_run --algo {args.algo} --task {args.task} "
                      f"--frames {args.frames} --reward {args.reward} --out {args.out}", "task": task_id, "frames": exp.total_frames,
           "wall_s": round(wall, 1), "J_test": js, "J_test_mean": float(np.mean(js))}
    json.dump(out, open(args.out + ".json", "w"), indent=1)
    print(json.dumps(out))


if __name__ == "__main__":
    main()
