"""The non-learning references against the lower bound, on held-out test tasks.

For every task variant and test index it evaluates `random` (10 seeded episodes), the paper's
`greedy-max-aoi` and the `tour` (deterministic: one episode each), computes the task's
certified lower bound on J (uavbench.tasks.bounds) and reports, averaged over the tasks:
J, the time-averaged average and maximum AoI, and each agent's optimality gap
(J_agent - J_bound) / J_bound (the mean over tasks of the per-task gaps).

    python -m benchmarks.experiments.references --out benchmarks/results/references.md    # the table of docs/results.md
    python -m benchmarks.experiments.references --tasks uavbench/fleet-k2-v0 --n-tasks 3  # any variants

Writes a markdown table to stdout and to --out; --json also keeps every per-task number.
"""

from __future__ import annotations

import argparse
import json
import platform
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[2]))

from uavbench.agents import evaluate, make_agent  # noqa: E402
from uavbench.tasks.tsp import solve_tour  # noqa: E402
from uavbench.core.layout import compile_layout  # noqa: E402

DEFAULT_TASKS = [
    "uavbench/paper-v0",
    "uavbench/density-n40-v0",
    "uavbench/density-n80-v0",
    "uavbench/density-n120-v0",
    "uavbench/density-n160-v0",
    "uavbench/density-n200-v0",
    "uavbench/fleet-k2-v0",   # several UAVs (beyond the paper): paper-v0's maps, K = 2 and 4
    "uavbench/fleet-k4-v0",
]
AGENTS = ("random", "greedy-max-aoi", "tour")
SHORT = {"random": "random", "greedy-max-aoi": "greedy", "tour": "tour"}


def run(task_ids: list[str], n_tasks: int, split: str, random_episodes: int, seed: int) -> list[dict]:
    rows = []
    for task_id in task_ids:
        for index in range(n_tasks):
            row: dict = {"task_id": task_id, "index": index}
            for name in AGENTS:
                episodes = random_episodes if name == "random" else 1
                t0 = time.perf_counter()
                res = evaluate(make_agent(name), task_id, split=split, index=index, episodes=episodes, seed=seed)
                row[name] = {**res.summary(), "seconds": time.perf_counter() - t0}
                row["bound"] = {
                    "J": res.bound.objective,
                    "time_avg_aoi": res.bound.time_avg_aoi,
                    "time_max_aoi": res.bound.time_max_aoi,
                    "tour_moves_lb": res.bound.tour_moves_lb,
                    "n_occupied": res.bound.n_occupied,
                    "n_uavs": res.bound.n_uavs,
                }
            from uavbench.tasks import make_task

            task = make_task(task_id, split=split, index=index)
            layout = compile_layout(task.layout("after"), task.params)
            row["tour_moves"] = solve_tour(layout.occupied_cells, task.params.cells_per_side).moves
            rows.append(row)
            print(
                f"{task_id} #{index}: " + ", ".join(
                    f"{SHORT[a]} J={row[a]['J']:.0f} (gap {row[a]['gap']:.1%})" for a in AGENTS
                ) + f", bound {row['bound']['J']:.0f}",
                file=sys.stderr, flush=True,
            )
    return rows


def _mean(rows: list[dict], *keys: str) -> float:
    vals = []
    for r in rows:
        v = r
        for k in keys:
            v = v[k]
        vals.append(v)
    return float(np.mean(vals))


def table(rows: list[dict], n_tasks: int, split: str, random_episodes: int) -> str:
    lines = [
        f"Mean over {n_tasks} {split} tasks per variant (layout after the disaster); `random`: "
        f"{random_episodes} episodes per task, the others are deterministic. Gap = "
        "(J - J_bound) / J_bound, averaged over the tasks; the bound is certified for every policy.",
        "",
        "| task | K | G | J random (gap) | J greedy (gap) | J tour (gap) | J bound | tour vs greedy |",
        "|---|---:|---:|---:|---:|---:|---:|---:|",
    ]
    by_task: dict[str, list[dict]] = {}
    for r in rows:
        by_task.setdefault(r["task_id"], []).append(r)
    for task_id, rs in by_task.items():
        cells = [f"{_mean(rs, a, 'J'):,.0f} ({_mean(rs, a, 'gap'):+.1%})" for a in AGENTS]
        better = float(np.mean([1 - r["tour"]["J"] / r["greedy-max-aoi"]["J"] for r in rs]))
        lines.append(
            f"| `{task_id}` | {rs[0]['bound']['n_uavs']} | {_mean(rs, 'bound', 'n_occupied'):.0f} | "
            + " | ".join(cells) + f" | {_mean(rs, 'bound', 'J'):,.0f} | {better:.1%} |"
        )
    lines += [
        "",
        "| task | avg AoI random | avg AoI greedy | avg AoI tour | avg AoI bound | max AoI random | "
        "max AoI greedy | max AoI tour | max AoI bound | tour moves / TSP bound |",
        "|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|",
    ]
    for task_id, rs in by_task.items():
        avg = [f"{_mean(rs, a, 'time_avg_aoi'):.0f}" for a in AGENTS] + [f"{_mean(rs, 'bound', 'time_avg_aoi'):.0f}"]
        mx = [f"{_mean(rs, a, 'time_max_aoi'):.0f}" for a in AGENTS] + [f"{_mean(rs, 'bound', 'time_max_aoi'):.0f}"]
        tsp = float(np.mean([r["tour_moves"] / r["bound"]["tour_moves_lb"] for r in rs]))
        lines.append(f"| `{task_id}` | " + " | ".join(avg + mx) + f" | {tsp:.3f} |")
    lines += [
        "",
        "AoI columns: time averages over [0, T] in seconds. G: occupied cells. "
        "tour moves / TSP bound: the tour's length over the Held-Karp bound on the optimal tour.",
    ]
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--tasks", nargs="+", default=DEFAULT_TASKS, help="task variant ids")
    ap.add_argument("--n-tasks", type=int, default=10, help="test tasks per variant (indices 0..n-1)")
    ap.add_argument("--split", default="test", choices=("train", "test"))
    ap.add_argument("--random-episodes", type=int, default=10)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--out", type=Path, default=None, help="write the markdown table here")
    ap.add_argument("--json", type=Path, default=None, help="write every per-task number here")
    args = ap.parse_args(argv)
    t0 = time.perf_counter()
    rows = run(args.tasks, args.n_tasks, args.split, args.random_episodes, args.seed)
    md = table(rows, args.n_tasks, args.split, args.random_episodes)
    footer = (f"\n\n_{platform.python_implementation()} {platform.python_version()}, "
              f"{time.perf_counter() - t0:.0f} s in all._\n")
    print(md + footer)
    if args.out:
        args.out.write_text(md + footer)
    if args.json:
        args.json.write_text(json.dumps(rows, indent=1, default=float))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
