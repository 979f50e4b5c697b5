"""Disasters that must be discovered: zero-shot J, final J and the adaptation gain of every agent, per variant.

    python -m benchmarks.experiments.discovery_table [--store leaderboards] [--protocol uavbench-protocol-v1]
        [--tier standard] [--out benchmarks/results/discovery_standard.md]

For each agent and v1 variant (the "discover" information model, docs/model.md): the mean over
its ok runs (test tasks x seeds) of the zero-shot J (before any adaptation), the final J (after
the whole adaptation budget) and the gain (zero-shot - final), each with a 95 % bootstrap CI
over the runs (it covers the spread over test tasks); then the checks the disaster axis rests on: the severe / mild ratio of
the agents that never adapt, the gain of the best adapter on severe as a share of its zero-shot
J, and the best non-privileged agent against the best non-adaptive one and against the oracle.
Nothing here scores anything: every number is computed from the records `uavbench run` wrote.
"""

from __future__ import annotations

import argparse
from collections import defaultdict
from pathlib import Path

import numpy as np

from uavbench.bench.results.records import RunRecord
from uavbench.bench.results.stats import Interval, stratified_bootstrap

ORACLE = "tour"


def load(store: str, protocol: str, tier: str) -> list[RunRecord]:
    """The ok records of `protocol` and `tier` in a results store or a leaderboard folder."""
    if Path(store).is_dir():
        from uavbench.bench.report.sources import load_records

        records = [RunRecord.from_dict(r) for r in load_records(store)]
    else:
        from uavbench.bench.results.store import Store

        st = Store(store)
        records = list(st.records())
        st.close()
    return [r for r in records if r.protocol == protocol and r.tier == tier and r.status == "ok"]


def interval(records: list[RunRecord], metric) -> Interval:
    """The mean with a 95 % bootstrap CI resampling the runs (test tasks x seeds) as one stratum, so that it
    covers the spread over test tasks (stratifying by task would give a deterministic agent a zero-width CI)."""
    return stratified_bootstrap([[float(metric(rec)) for rec in records]], "mean")


def fmt(iv: Interval) -> str:
    return f"{iv.value:,.0f} [{iv.low:,.0f}, {iv.high:,.0f}]"


METRICS = {
    "zero-shot J": lambda r: r.metrics["zero_shot_J"],
    "final J": lambda r: r.metrics["J"],
    "gain": lambda r: r.metrics["zero_shot_J"] - r.metrics["J"],
}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--store", default="leaderboards", help="a results store or a leaderboard folder")
    ap.add_argument("--protocol", default="uavbench-protocol-v1")
    ap.add_argument("--tier", default="standard")
    ap.add_argument("--out", type=Path, default=None)
    args = ap.parse_args()
    records = load(args.store, args.protocol, args.tier)
    if not records:
        raise SystemExit(f"no ok records of {args.protocol!r}, tier {args.tier!r} in {args.store}")
    cells: dict[tuple[str, str], list[RunRecord]] = defaultdict(list)
    privileged: dict[str, bool] = {}
    for rec in records:
        cells[(rec.agent, rec.task_id)].append(rec)
        privileged[rec.agent] = rec.privileged
    variants = sorted({t for _, t in cells}, key=lambda t: (t.split("-")[0], ["mild", "moderate", "severe"].index(
        t.split("-")[1]) if t.split("-")[1] in ("mild", "moderate", "severe") else 9, t))
    agents = sorted({a for a, _ in cells}, key=lambda a: np.mean([r.metrics["J"] for r in cells.get((a, variants[-1]), [])]
                                                                 or [np.inf]))
    table: dict[tuple[str, str], dict[str, Interval]] = {}
    lines = [f"Protocol `{args.protocol}`, tier `{args.tier}`: mean over ok runs (test tasks x seeds), 95 % bootstrap "
             "CIs over the runs. * privileged (knows the true map).", ""]
    lines.append("| agent | variant | runs | zero-shot J | final J | gain (zero-shot - final) |")
    lines.append("|---|---|---:|---:|---:|---:|")
    for agent in agents:
        for variant in variants:
            recs = cells.get((agent, variant))
            if not recs:
                continue
            row = {name: interval(recs, f) for name, f in METRICS.items()}
            table[(agent, variant)] = row
            star = " *" if privileged[agent] else ""
            lines.append(f"| {agent}{star} | `{variant}` | {len(recs)} | {fmt(row['zero-shot J'])} | "
                         f"{fmt(row['final J'])} | {fmt(row['gain'])} |")
    lines += ["", *checks(table, privileged, variants)]
    text = "\n".join(lines) + "\n"
    print(text)
    if args.out is not None:
        args.out.parent.mkdir(parents=True, exist_ok=True)
        args.out.write_text(text)


def checks(table, privileged, variants) -> list[str]:
    """The numbers issue 21 asks of the disaster axis, from the table."""
    out = ["Checks (non-privileged agents only):"]
    mild = next((v for v in variants if "-mild-" in v), None)
    severe = next((v for v in variants if "-severe-" in v), None)
    if mild is None or severe is None:
        return out + ["- no mild and severe variants among the records"]
    agents = sorted({a for a, _ in table if not privileged[a]})
    adaptive = {a for a in agents if (a, severe) in table and table[(a, severe)]["gain"].low > 0}
    for a in agents:
        if (a, mild) in table and (a, severe) in table and a not in adaptive:
            ratio = table[(a, severe)]["final J"].value / table[(a, mild)]["final J"].value
            out.append(f"- `{a}` (no significant adaptation gain): J severe / J mild = {ratio:.2f}")
    for a in sorted(adaptive):
        row = table[(a, severe)]
        share = row["gain"].value / row["zero-shot J"].value
        out.append(f"- `{a}` on severe: gain {fmt(row['gain'])} = {share:.0%} of its zero-shot J")
    for v in variants:
        present = [a for a in agents if (a, v) in table]
        if not present:
            continue
        best = min(present, key=lambda a: table[(a, v)]["final J"].value)
        static = [a for a in present if a not in adaptive]
        line = f"- `{v}`: best non-privileged `{best}` {table[(best, v)]['final J'].value:,.0f}"
        if static:
            frozen = min(static, key=lambda a: table[(a, v)]["final J"].value)
            line += (f" = {table[(best, v)]['final J'].value / table[(frozen, v)]['final J'].value:.2f} x the best "
                     f"non-adaptive (`{frozen}` {table[(frozen, v)]['final J'].value:,.0f})")
        if (ORACLE, v) in table:
            line += f", {table[(best, v)]['final J'].value / table[(ORACLE, v)]['final J'].value:.2f} x the oracle tour"
        out.append(line)
    return out


if __name__ == "__main__":
    main()
