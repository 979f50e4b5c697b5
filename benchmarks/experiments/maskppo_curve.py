"""Learning curve of sb3-maskppo's learner on paper-v0: J of the deterministic policy vs simulator moves.

    python -m benchmarks.experiments.maskppo_curve --moves 300000 --every 25000 --out benchmarks/results/maskppo_curve

Trains sb3-contrib MaskablePPO with the per-cell pointer policy on the train tasks' pre-disaster
layouts (what `sb3-maskppo` pre-trains on), and every `--every` moves flies the current argmax
policy (cell actions, occupied-cell mask) on `--tests` test tasks' post-disaster layouts; writes
<out>.csv / .json (and <out>.png with --plot).
"""

from __future__ import annotations

import argparse
import json
import time

import numpy as np
import torch
from sb3_contrib import MaskablePPO
from stable_baselines3.common.callbacks import BaseCallback

from uavbench import make_task
from uavbench.agents.maskppo.config import MASKPPO_DEFAULTS, sb3_kwargs
from uavbench.agents.maskppo.policy import CellPointerPolicy
from uavbench.agents.maskppo.venv import CellSB3VecEnv


def evaluate(model, tasks, cfg: dict) -> float:
    """Mean J of the argmax policy on the tasks' post-disaster layouts (one vector env, one copy per task)."""
    env = CellSB3VecEnv([t.agent_layout for t in tasks], tasks[0].params, cell_mask=cfg["cell_mask"],
                        candidates=cfg["candidates"], reward=cfg["reward"])
    obs = env.reset()
    js: dict[int, float] = {}
    while len(js) < len(tasks):
        act, _ = model.predict(obs, deterministic=True, action_masks=env.action_masks())
        obs, _, dones, infos = env.step(act)
        for i in np.flatnonzero(dones):
            js.setdefault(int(i), infos[i]["episode"]["J"])
    env.close()
    return float(np.mean(list(js.values())))


class Curve(BaseCallback):
    def __init__(self, env, every, tests, cfg, t0, rows):
        super().__init__()
        self.env, self.every, self.tests, self.cfg, self.t0, self.rows = env, every, tests, cfg, t0, rows
        self.next, self.train_j = 0, []

    def _on_step(self) -> bool:
        for info in self.locals["infos"]:
            if "episode" in info:
                self.train_j.append(info["episode"]["J"])
        if self.env.moves >= self.next:
            j = evaluate(self.model, self.tests, self.cfg)
            row = {"moves": self.env.moves, "decisions": self.num_timesteps, "J_test": j,
                   "J_train_recent": float(np.mean(self.train_j[-16:])) if self.train_j else None,
                   "wall_s": round(time.time() - self.t0, 1)}
            self.rows.append(row)
            print(json.dumps(row), flush=True)
            self.next += self.every
        return True


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--task", default="uavbench/paper-v0")
    ap.add_argument("--moves", type=int, default=300_000)
    ap.add_argument("--every", type=int, default=25_000)
    ap.add_argument("--tests", type=int, default=5)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--out", default="benchmarks/results/maskppo_curve")
    ap.add_argument("--set", action="append", default=[], help="KEY=VALUE: change one of MASKPPO_DEFAULTS")
    args = ap.parse_args()
    torch.set_num_threads(1)
    cfg = dict(MASKPPO_DEFAULTS)
    for item in args.set:
        key, value = item.split("=", 1)
        cfg[key] = type(MASKPPO_DEFAULTS[key])(value)
    train = [make_task(args.task, "train", i) for i in range(cfg["n_envs"])]
    tests = [make_task(args.task, "test", i) for i in range(args.tests)]
    env = CellSB3VecEnv([t.before for t in train], train[0].params, cell_mask=cfg["cell_mask"],
                        candidates=cfg["candidates"], reward=cfg["reward"])
    model = MaskablePPO(CellPointerPolicy, env, seed=args.seed, policy_kwargs={"hidden": cfg["hidden"]},
                        **sb3_kwargs(cfg))
    rows: list[dict] = []
    t0 = time.time()
    cb = Curve(env, args.every, tests, cfg, t0, rows)

    class Stop(BaseCallback):
        def _on_step(self) -> bool:
            return env.moves + env.max_moves_per_step <= args.moves

    model.learn(total_timesteps=10**9, callback=[cb, Stop()])
    rows.append({"moves": env.moves, "decisions": model.num_timesteps, "J_test": evaluate(model, tests, cfg),
                 "J_train_recent": float(np.mean(cb.train_j[-16:])) if cb.train_j else None,
                 "wall_s": round(time.time() - t0, 1)})
    print(json.dumps(rows[-1]), flush=True)
    meta = {"command": "python -m benchmarks.experiments.maskppo_curve " + " ".join(
        f"--{k} {v}" for k, v in vars(args).items() if k != "set") + "".join(f" --set {x}" for x in args.set), "config": cfg, "task": args.task, "seed": args.seed,
        "tests": [f"{t.task_id}:test:{t.index}" for t in tests], "rows": rows}
    with open(args.out + ".json", "w") as f:
        json.dump(meta, f, indent=1)
    with open(args.out + ".csv", "w") as f:
        f.write("moves,decisions,J_test,J_train_recent,wall_s\n")
        for r in rows:
            f.write(f"{r['moves']},{r['decisions']},{r['J_test']:.1f},{r['J_train_recent'] or ''},{r['wall_s']}\n")


if __name__ == "__main__":
    main()
