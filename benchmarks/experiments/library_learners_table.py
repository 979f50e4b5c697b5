"""A learners' table: agent x variant, J with its CI, J over each reference's, simulator moves, wall time.

    python -m benchmarks.experiments.library_learners_table --store leaderboards --tier standard \\
        --out benchmarks/results/library_learners_standard.md          # issue 22: the library learners
    python -m benchmarks.experiments.library_learners_table --store leaderboards --tier standard \\
        --agents router cellpick cellpick-fleet --references tour greedy-max-aoi --title "The learned router" \\
        --tasks uavbench/paper-v0 uavbench/fleet-k1-v0 uavbench/fleet-k2-v0 uavbench/fleet-k4-v0 \\
        --out benchmarks/results/router_standard.md                    # issue 25: the router

Read from the harness's records only (ok runs; mean over test tasks x seeds, a 95 % bootstrap CI over
runs); the references are taken from the same store, variant and tier. `moves` is the
pre-training plus adaptation moves one run used (its share of pre-training counted whole), `wall` the
mean wall time of one run (its pre-training included, on whatever machine ran it).
"""

from __future__ import annotations

import argparse
from collections import defaultdict

import numpy as np

from pathlib import Path

from uavbench.bench.report.sources import load_records
from uavbench.bench.results.store import Store

LEARNERS = ("sb3-maskppo", "benchmarl-mappo", "benchmarl-ippo")
REFERENCES = ("random", "greedy-max-aoi")


def _ci(values: list[float], rng: np.random.Generator, n: int = 10_000) -> tuple[float, float, float]:
    x = np.asarray(values, dtype=float)
    boot = rng.choice(x, size=(n, x.size)).mean(axis=1)
    return float(x.mean()), float(np.percentile(boot, 2.5)), float(np.percentile(boot, 97.5))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--store", default="leaderboards")
    ap.add_argument("--tier", default="standard")
    ap.add_argument("--out", default=None)
    ap.add_argument("--agents", nargs="+", default=list(LEARNERS), help="the rows' agents")
    ap.add_argument("--references", nargs="+", default=list(REFERENCES), help="the agents J is divided by")
    ap.add_argument("--title", default="Library learners on cell actions")
    ap.add_argument("--tasks", nargs="+", default=None, help="only these variants (default: every one with a row)")
    args = ap.parse_args()
    learners, references = tuple(args.agents), tuple(args.references)
    if Path(args.store).is_dir():  # a leaderboard folder: its committed records
        records = list(load_records(args.store))
    else:
        store = Store(args.store)
        records = [r.to_dict() for r in store.records()]
        store.close()
    runs: dict[tuple[str, str], list[dict]] = defaultdict(list)
    for r in records:
        if r.get("tier") == args.tier and r.get("status") == "ok" and r.get("agent") in learners + references:
            runs[(r["agent"], r["task_id"])].append(r)
    rng = np.random.default_rng(0)
    lines = [f"{args.title}, tier `{args.tier}` (from `{args.store}`; mean J over ok runs, 95 % bootstrap CI over "
             f"runs; x {' / x '.join(references)}: ratio of mean J to that agent's on the same variant; moves: "
             "simulator moves of pre-training and adaptation, its share of pre-training counted whole).", "",
             f"| agent | variant | runs | J [95 % CI] | {' | '.join('x ' + a for a in references)} | moves per run "
             "| wall per run |", "|---|---|---:|---|" + "---:|" * len(references) + "---:|---:|"]
    for (agent, task), recs in sorted(runs.items(), key=lambda kv: (kv[0][1], kv[0][0])):
        if agent not in learners or (args.tasks and task not in args.tasks):
            continue
        mean, low, high = _ci([r["metrics"]["J"] for r in recs], rng)
        ref = {a: np.mean([r["metrics"]["J"] for r in runs.get((a, task), [])]) if runs.get((a, task)) else None
               for a in references}
        ratio = {a: f"{mean / v:.2f}" if v else "n/a" for a, v in ref.items()}
        moves = np.mean([r["pretrain_steps_used"] + r["adapt_steps_used"] for r in recs])
        wall = np.mean([r["wall_s"] for r in recs])
        cells = " | ".join(ratio[a] for a in references)
        lines.append(f"| {agent} | {task.split('/')[-1]} | {len(recs)} | {mean:,.0f} [{low:,.0f}, {high:,.0f}] | "
                     f"{cells} | {moves:,.0f} | {wall / 60:.1f} min |")
    text = "\n".join(lines) + "\n"
    print(text)
    if args.out:
        with open(args.out, "w") as fh:
            fh.write(text)


if __name__ == "__main__":
    main()
