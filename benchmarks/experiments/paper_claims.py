"""Does MLDRL adapt faster than the transfer baselines? The paper's claim, read off the harness's records.

    python -m benchmarks.experiments.paper_claims [--store runs/results.sqlite] [--family paper]
        [--tier standard] [--protocol uavbench-protocol-v0] [--out benchmarks/results/paper_claims_paper_standard.md]

`--protocol uavbench-protocol-v1` reads the runs on the v1 ("discover") tasks, where a disaster must be
found by flying: the setting in which the paper's Fig. 2 claim (MLDRL adapts fastest) can show.

For every learned agent: J after adaptation, zero-shot J (before it), the gain J_0 - J, the
adaptation AUC (mean J over the curve), each as the mean over the family's variants of the mean
over that variant's runs (test tasks x seeds), with a 95 % stratified-bootstrap CI whose strata
are the variants and whose resampled units are the runs: the CI covers the spread over test
tasks as well as over seeds (the leaderboard's own CIs stratify by test task, so with one seed
per task they have zero width). Then MLDRL against every other learned agent, paired by variant:
P(MLDRL's J is lower) with its CI (rliable's probability of improvement), and the differences
of the gains, AUCs and J with bootstrap CIs.
Nothing here scores anything: every number is computed from the records `uavbench run` wrote; the
agents with runs the current code does not make are named under the table.
"""

from __future__ import annotations

import argparse
from collections import defaultdict
from pathlib import Path

import numpy as np

from uavbench.bench.report.currency import stale_by_agent
from uavbench.bench.results.stats import poi_interval, stratified_bootstrap
from uavbench.bench.results.store import Store

LEARNED = ("router", "cellpick", "mldrl-cell", "cellpick-rl", "ppo-mlp", "mldrl", "tlppo", "tla2c", "tldqn",
           "tlppo-shared", "ppo", "a2c", "dqn", "ppo-shared", "cellpick-fleet", "sb3-maskppo", "benchmarl-mappo",
           "benchmarl-ippo")
#: The meta-learners, each compared with every other learned agent (the paper's claim: MLDRL is best).
META_LEARNERS = ("mldrl", "mldrl-cell")
NON_LEARNING = ("tour", "greedy-max-aoi", "random", "tour-stale", "greedy-belief", "tour-replan")


def _strata(records, agent: str, metric) -> dict[str, list[float]]:
    out: dict[str, list[float]] = defaultdict(list)
    for rec in records:
        if rec.agent == agent and rec.status == "ok":
            value = metric(rec)
            if value is not None and np.isfinite(value):
                out[rec.task_id].append(float(value))
    return out


def _fmt(iv, digits: int = 0) -> str:
    return f"{iv.value:,.{digits}f} [{iv.low:,.{digits}f}, {iv.high:,.{digits}f}]"


def _difference(pairs) -> str:
    """Mean over variants of (mean of a - mean of b), with a CI resampling the runs of each side per variant."""
    rng = np.random.default_rng(0)
    reps = np.zeros(2000)
    point = np.mean([np.mean(a) - np.mean(b) for a, b in pairs])
    for a, b in pairs:
        a, b = np.asarray(a), np.asarray(b)
        reps += (a[rng.integers(0, a.size, (2000, a.size))].mean(1)
                 - b[rng.integers(0, b.size, (2000, b.size))].mean(1))
    reps /= len(pairs)
    low, high = np.percentile(reps, [2.5, 97.5])
    return f"{point:+,.0f} [{low:+,.0f}, {high:+,.0f}]"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--store", default="runs/results.sqlite", help="a results store or a leaderboard folder "
                                                                   "(e.g. leaderboards)")
    ap.add_argument("--family", default="paper")
    ap.add_argument("--tier", default="standard")
    ap.add_argument("--protocol", default="uavbench-protocol-v0",
                    help="uavbench-protocol-v0 (the v0 tasks) or uavbench-protocol-v1 (the v1 'discover' tasks)")
    ap.add_argument("--out", type=Path, default=None)
    args = ap.parse_args()
    if Path(args.store).is_dir():  # a leaderboard folder: its committed records
        from uavbench.bench.report.sources import load_records
        from uavbench.bench.results.records import RunRecord

        records = [RunRecord.from_dict(r) for r in load_records(args.store)
                   if r.get("family") == args.family and r.get("tier") == args.tier]
    else:
        store = Store(args.store)
        records = [r for r in store.records(family=args.family, tier=args.tier)]
        store.close()
    records = [r for r in records if r.protocol == args.protocol]
    metrics = {
        "J": lambda r: r.metrics.get("J"),
        "J0": lambda r: r.metrics.get("zero_shot_J"),
        "gain": lambda r: (None if r.metrics.get("zero_shot_J") is None or r.metrics.get("J") is None
                           else r.metrics["zero_shot_J"] - r.metrics["J"]),
        "auc": lambda r: r.metrics.get("adapt_auc"),
    }
    agents = [a for a in LEARNED + NON_LEARNING if any(r.agent == a and r.status == "ok" for r in records)]
    if "mldrl" not in agents:
        raise SystemExit(f"no ok mldrl records of family {args.family!r}, tier {args.tier!r} in {args.store}")
    strata = {a: {m: _strata(records, a, f) for m, f in metrics.items()} for a in agents}
    keys = sorted(strata["mldrl"]["J"])
    runs = {a: sum(len(v) for v in strata[a]["J"].values()) for a in agents}
    lines = [f"Family `{args.family}`, protocol `{args.protocol}`, tier `{args.tier}`, {len(keys)} variant(s): means over variants of the mean "
             "over their runs (test tasks x seeds), 95 % stratified-bootstrap CIs (strata: variants; resampled: "
             "runs). J lower is better; "
             "gain = zero-shot J - J (higher: more learnt during adaptation); AUC = mean J over the adaptation "
             "curve (lower: better while adapting).", "",
             "| agent | runs | J | zero-shot J | gain | adaptation AUC |", "|---|---:|---:|---:|---:|---:|"]
    for a in agents:
        cells = []
        for m in ("J", "J0", "gain", "auc"):
            groups = [strata[a][m][k] for k in keys if strata[a][m].get(k)]
            cells.append(_fmt(stratified_bootstrap(groups, "mean")) if groups else "-")
        lines.append(f"| {a} | {runs[a]} | " + " | ".join(cells) + " |")
    stale = stale_by_agent([r.to_dict() for r in records if r.agent in agents])
    if stale:
        lines += ["", "Not made by the current code (older agent code or configuration, or a dirty checkout: "
                  "`uavbench recheck` calls them \"code changed\"): "
                  + ", ".join(f"{a} {n} of {total} runs" for a, (n, total) in stale.items()) + "."]
    lines += ["", "Each learned agent against the paper's greedy heuristic, paired by variant (P: probability that "
              "a run of the agent has a lower J than a run of greedy-max-aoi on the same variant):", "",
              "| agent | P(J lower than greedy's) | J - greedy's J |", "|---|---:|---:|"]
    if "greedy-max-aoi" in agents:
        for other in agents:
            if other in NON_LEARNING:
                continue
            shared = [k for k in keys if strata[other]["J"].get(k) and strata["greedy-max-aoi"]["J"].get(k)]
            if not shared:
                continue
            poi = poi_interval([[-v for v in strata[other]["J"][k]] for k in shared],
                               [[-v for v in strata["greedy-max-aoi"]["J"][k]] for k in shared])
            lines.append(f"| {other} | {poi.value:.2f} [{poi.low:.2f}, {poi.high:.2f}] | "
                         + _difference([(strata[other]["J"][k], strata["greedy-max-aoi"]["J"][k]) for k in shared])
                         + " |")
    for meta in (m for m in META_LEARNERS if m in agents):
        lines += ["", f"{meta} against each learned agent, paired by variant (P: probability that a run of {meta} "
                  "has the lower J; differences: it minus the other, with CIs):", "",
                  f"| {meta} vs | P({meta}'s J lower) | gain difference | AUC difference | J difference |",
                  "|---|---:|---:|---:|---:|"]
        for other in agents:
            if other == meta or other in NON_LEARNING:
                continue
            shared = [k for k in keys if strata[other]["J"].get(k) and strata[meta]["J"].get(k)]
            if not shared:
                continue
            # higher is better for the probability of improvement: negate J
            poi = poi_interval([[-v for v in strata[meta]["J"][k]] for k in shared],
                               [[-v for v in strata[other]["J"][k]] for k in shared])
            diffs = [_difference([(strata[meta][m][k], strata[other][m][k]) for k in shared])
                     for m in ("gain", "auc", "J")]
            lines.append(f"| {other} | {poi.value:.2f} [{poi.low:.2f}, {poi.high:.2f}] | " + " | ".join(diffs) + " |")
    text = "\n".join(lines)
    print(text)
    if args.out is not None:
        args.out.parent.mkdir(parents=True, exist_ok=True)
        args.out.write_text(text + "\n")


if __name__ == "__main__":
    main()
