"""Recomputing every standard leaderboard at the current code: the plan, its cost, its coverage, its runs.

    python -m benchmarks.experiments.recompute plan                  # agents per variant, hours of 2 cores per family
    python -m benchmarks.experiments.recompute status                # per variant: agents with 15 runs at the current code
    python -m benchmarks.experiments.recompute status --family paper --detail   # ... and every agent's count
    python -m benchmarks.experiments.recompute run --family disaster # run a family's plan (a clean checkout only)
    python -m benchmarks.experiments.recompute finish --family paper # drop the records the current code does not make

A record counts for a family when its run is `ok` (or `not_applicable`, written as such), at the `standard`
tier, from a clean named commit, and its config hash is the one the current code gives that cell (the
agent's code fingerprint, its configuration, the task, seed and tier: `plan_cells`): a record that
`uavbench recheck` would call "code changed" does not count. A variant is done when the tour, greedy,
random, MLDRL and TLPPO (where they apply) and at least three more agents have every cell of the plan
(3 seeds x 5 test tasks). `run` runs `uavbench run` variant by variant into `runs/recompute/<family>.sqlite`,
resuming from the committed records (`--resume-from leaderboards/<family>`); run it from a clean worktree
(`git worktree add ../run HEAD --detach`) with `--render-into <main checkout>/leaderboards`, which merges what
finished after each variant, so that committing there as variants finish loses one variant at most. The cost is
estimated from the committed records' own timings (one run's share of pre-training counted once per job).
"""

from __future__ import annotations

import argparse
import json
import statistics
import subprocess
import sys
from collections import defaultdict
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Iterable, Sequence

ROOT = Path(__file__).resolve().parents[2]
TIER = "standard"

#: The agents every variant must have in full for its family to be done ("where they apply": the single-UAV
#: mldrl and tlppo are written as not applicable on fleets of K > 1, where tlppo-shared is TLPPO's fleet form).
REQUIRED = ("tour", "greedy-max-aoi", "random", "mldrl", "tlppo")
#: How many agents besides the required ones a done variant has in full.
MORE = 3

_V0 = ("tlppo", "mldrl", "router", "cellpick", "a2c", "tour", "greedy-max-aoi", "random")
_V1 = ("tlppo", "mldrl", "router", "cellpick", "tour-replan", "tour", "tour-stale", "greedy-max-aoi",
       "greedy-belief", "random")
_FLEET_V0 = ("tlppo-shared", "benchmarl-mappo", "benchmarl-ippo", "cellpick-fleet", "ppo-shared", "router", "tour",
             "greedy-max-aoi", "random", "mldrl", "tlppo")
_FLEET_V1 = ("tlppo-shared", "cellpick-fleet", "router", "tour-replan", "tour", "tour-stale", "greedy-max-aoi",
             "greedy-belief", "random", "mldrl", "tlppo")
#: The paper's own baselines (TLDQN, TLA2C and their from-scratch controls) and the project's other learners.
_PAPER_V0 = ("tldqn", "tlppo", "tla2c", "mldrl", "router", "ppo", "dqn", "cellpick", "a2c", "tour",
             "greedy-max-aoi", "random")
_PAPER_V0_LATER = ("sb3-maskppo", "tlppo-shared", "ppo-shared", "ppo-mlp", "mldrl-cell", "cellpick-rl")


def _variants(prefix: str, names: Iterable[str], v0: Sequence[str], v1: Sequence[str]) -> dict[str, tuple[str, ...]]:
    out: dict[str, tuple[str, ...]] = {}
    for version, agents in (("v0", v0), ("v1", v1)):
        for name in names:
            out[f"uavbench/{prefix}-{name}-{version}"] = tuple(agents)
    return out


#: family -> variant -> agents, in the order they are run (the longest first, so that two workers end together).
PLAN: dict[str, dict[str, tuple[str, ...]]] = {
    "paper": {"uavbench/paper-v0": _PAPER_V0 + _PAPER_V0_LATER, "uavbench/paper-v1": _V1 + ("mldrl-cell", "ppo")},
    "disaster": _variants("disaster", ("mild", "moderate", "severe"), _V0, _V1),
    "grid": _variants("grid", ("10x10", "20x20", "30x30"), _V0, _V1),
    "density": _variants("density", ("n40", "n80", "n120", "n160", "n200"), _V0, _V1),
    "fleet": {**_variants("fleet", ("k1",), _V0, _V1), **_variants("fleet", ("k2", "k4"), _FLEET_V0, _FLEET_V1)},
}


@dataclass(frozen=True)
class Cell:
    """What the current code gives one (agent, variant) of the plan, and what the committed records have of it."""

    agent: str
    task_id: str
    planned: int
    """Cells of the plan: seeds x test tasks."""
    current: int
    """Committed records of those cells at the current code, from a clean commit (ok or not applicable)."""
    ok: int
    not_applicable: int

    @property
    def full(self) -> bool:
        return self.current >= self.planned


def _family_records(family: str, leaderboards: Path) -> list[dict[str, Any]]:
    out = []
    for path in sorted((leaderboards / family).glob("*.json")):
        data = json.loads(path.read_text(encoding="utf-8"))
        if isinstance(data, dict) and "run_id" in data and data.get("tier") == TIER:
            out.append(data)
    return out


def _clean(record: dict[str, Any]) -> bool:
    commit = str(record.get("git_commit") or "")
    return bool(commit) and not commit.endswith("+dirty")


def current_hashes(agent: str, task_id: str) -> dict[str, tuple[int, int]]:
    """config hash -> (seed, index) of every cell the current code plans for `agent` on `task_id`."""
    from uavbench.bench.protocol.loading import load_agent
    from uavbench.bench.protocol.planning import plan_cells, test_indices
    from uavbench.bench.protocol.tiers import get_tier

    tier = get_tier(TIER)
    cells = plan_cells(load_agent(agent), task_id, tier, list(range(tier.seeds)), test_indices(task_id, tier, None))
    return {sha: (seed, index) for seed, index, _run_id, sha in cells}


def coverage(family: str, leaderboards: Path = ROOT / "leaderboards") -> tuple[list[Cell], list[dict[str, Any]]]:
    """(the plan's cells of `family` with their current records, the family's records the current code does not
    make: stale code, a dirty or unnamed checkout, or an agent or variant outside the plan)."""
    import uavbench.agents  # noqa: F401  (registers the built-in agents)

    records = _family_records(family, leaderboards)
    by_hash: dict[str, list[dict[str, Any]]] = defaultdict(list)
    for r in records:
        by_hash[str(r.get("config_hash"))].append(r)
    cells, counted = [], set()
    for task_id, agents in PLAN[family].items():
        for agent in agents:
            hashes = current_hashes(agent, task_id)
            mine = [r for sha in hashes for r in by_hash.get(sha, []) if _clean(r)]
            counted.update(id(r) for r in mine)
            ok = len({r["config_hash"] for r in mine if r.get("status") == "ok"})
            na = len({r["config_hash"] for r in mine if r.get("status") == "not_applicable"})
            cells.append(Cell(agent, task_id, len(hashes), ok + na, ok, na))
    stale = [r for r in records if id(r) not in counted]
    return cells, stale


def variant_done(cells: Sequence[Cell]) -> tuple[bool, str]:
    """Whether one variant's cells meet the done-when (module doc), and what it lacks."""
    full = {c.agent for c in cells if c.full}
    ok_full = {c.agent for c in cells if c.full and c.ok}
    missing = [a for a in REQUIRED if a not in full]
    more = len(ok_full - set(REQUIRED))
    lacks = [f"{', '.join(missing)} not in full"] if missing else []
    if more < MORE:
        lacks.append(f"{more} of {MORE} more agents in full")
    return not lacks, "; ".join(lacks)


def job_minutes(leaderboards: Path = ROOT / "leaderboards") -> dict[str, dict[str, float]]:
    """agent -> family -> mean wall minutes of one job (one seed: its pre-training and its 5 test tasks), from the
    committed standard records' timings (two workers on two cores); the family "*" is the mean over all."""
    jobs: dict[tuple[str, str, str, int], list[float]] = defaultdict(lambda: [0.0, 0.0, 0])
    for family in PLAN:
        for r in _family_records(family, leaderboards):
            if r.get("status") != "ok":
                continue
            t = r.get("timings") or {}
            job = jobs[(r["agent"], family, r["task_id"], int(r["seed"]))]
            job[0] = max(job[0], float(t.get("pretrain_s") or 0.0))
            job[1] += float(t.get("adapt_s") or 0.0) + float(t.get("eval_s") or 0.0)
            job[2] += 1
    per: dict[str, dict[str, list[float]]] = defaultdict(lambda: defaultdict(list))
    for (agent, family, _task, _seed), (pretrain, rest, n) in jobs.items():
        minutes = (pretrain + rest / n * 5) / 60.0
        per[agent][family].append(minutes)
        per[agent]["*"].append(minutes)
    return {a: {f: statistics.mean(v) for f, v in fams.items()} for a, fams in per.items()}


def _not_applicable(agent: str, task_id: str) -> bool:
    from uavbench.agents import agent_spec
    from uavbench.tasks import task_spec

    spec = agent_spec(agent)
    return spec.max_uavs is not None and task_spec(task_id).n_uavs > spec.max_uavs


def plan_hours(family: str, minutes: dict[str, dict[str, float]],
               skip: frozenset[tuple[str, str]] = frozenset()) -> tuple[float, list[str]]:
    """Estimated hours of 2 cores (two workers) of `family`'s plan, less the (agent, variant) pairs in `skip`, and
    the agents with no timing to go by."""
    total, unknown = 0.0, set()
    for task_id, agents in PLAN[family].items():
        for agent in agents:
            if _not_applicable(agent, task_id) or (agent, task_id) in skip:
                continue
            known = minutes.get(agent, {})
            m = known.get(family, known.get("*"))
            if m is None:
                unknown.add(agent)
                continue
            total += 3 * m
    return total / 60.0 / 2.0, sorted(unknown)


def commands(family: str, store: Path) -> list[list[str]]:
    """The `uavbench run` command of each variant of `family`'s plan."""
    return [[sys.executable, "-m", "uavbench.cli", "run", "--tier", TIER, "--tasks", task_id, "--agents", *agents,
             "--store", str(store), "--out", str(store.with_suffix("")), "--workers", "2", "--timeout", "7200",
             "--resume-from", str(ROOT / "leaderboards" / family), "--no-progress", "--allow-failures"]
            for task_id, agents in PLAN[family].items()]


def _render(family: str, store: Path, into: Path) -> None:
    subprocess.run([sys.executable, "-m", "uavbench.cli", "leaderboard", "--store", str(store), "--family", family,
                    "--out", str(into)], cwd=ROOT, check=True)


def _cmd_plan(args: argparse.Namespace) -> None:
    minutes = job_minutes()
    print("| family | variants | agent runs | est. hours of 2 cores | of them left | agents without a timing |\n"
          "|---|---:|---:|---:|---:|---|")
    for family in args.family or PLAN:
        hours, unknown = plan_hours(family, minutes)
        done = frozenset((c.agent, c.task_id) for c in coverage(family)[0] if c.full)
        left, _ = plan_hours(family, minutes, done)
        runs = sum(15 * len(a) for a in PLAN[family].values())
        print(f"| {family} | {len(PLAN[family])} | {runs} | {hours:.1f} | {left:.1f} | {', '.join(unknown) or '-'} |")
    if args.detail:
        for family in args.family or PLAN:
            for task_id, agents in PLAN[family].items():
                print(f"{task_id}: {' '.join(agents)}")


def _cmd_status(args: argparse.Namespace) -> int:
    done_all = True
    for family in args.family or PLAN:
        cells, stale = coverage(family)
        print(f"## {family}: {sum(c.current for c in cells)} of {sum(c.planned for c in cells)} planned cells at the "
              f"current code; {len(stale)} other record(s) (older code, a dirty checkout, outside the plan)\n")
        print("| variant | done | agents in full | lacks |\n|---|---|---:|---|")
        for task_id in PLAN[family]:
            mine = [c for c in cells if c.task_id == task_id]
            done, lacks = variant_done(mine)
            done_all &= done
            print(f"| {task_id} | {'yes' if done else 'no'} | {sum(c.full for c in mine)} of {len(mine)} | "
                  f"{lacks or '-'} |")
            if args.detail:
                for c in mine:
                    na = f" ({c.not_applicable} not applicable)" if c.not_applicable else ""
                    print(f"|   {c.agent} | | {c.current} / {c.planned}{na} | |")
        print()
    return 0 if done_all else 1


def _cmd_run(args: argparse.Namespace) -> None:
    from uavbench.bench.results.provenance import git_commit

    commit = git_commit()
    if commit is None or commit.endswith("+dirty"):
        raise SystemExit(f"recompute runs from a clean, committed checkout only (this one: {commit or 'not git'}); "
                         f"commit first, or run from `git worktree add <dir> HEAD --detach`")
    into = Path(args.render_into).resolve() if args.render_into else None
    if into is not None and into.is_relative_to(ROOT):
        raise SystemExit(f"--render-into {into} is inside this checkout: rendering there would make it dirty and "
                         f"the next variant's records '+dirty'; run from a worktree and render into the main checkout")
    store = Path(args.store or ROOT / "runs" / "recompute" / f"{args.family}.sqlite")
    store.parent.mkdir(parents=True, exist_ok=True)
    for cmd in commands(args.family, store):
        if args.tasks and cmd[cmd.index("--tasks") + 1] not in args.tasks:
            continue
        print(" ".join(cmd[1:]), flush=True)
        subprocess.run(cmd, cwd=ROOT, check=False)
        if into is not None:  # merge what finished (the newest record of a cell wins), ready to commit
            _render(args.family, store, into)
    print(f"done: render with `uavbench leaderboard --store {store} --family {args.family}`", flush=True)


def _cmd_finish(args: argparse.Namespace) -> None:
    for family in args.family or PLAN:
        _cells, stale = coverage(family)
        for r in stale:
            (ROOT / "leaderboards" / family / f"{r['run_id']}.json").unlink(missing_ok=True)
        print(f"{family}: dropped {len(stale)} record(s) the current code does not make")
        subprocess.run([sys.executable, "-m", "uavbench.cli", "leaderboard", "--store",
                        str(ROOT / "leaderboards" / family), "--family", family, "--out", str(ROOT / "leaderboards")],
                       cwd=ROOT, check=True)


def main(argv: Sequence[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    sub = ap.add_subparsers(dest="command", required=True)
    p = sub.add_parser("plan", help="agents per variant and the estimated hours of 2 cores per family")
    p.add_argument("--family", nargs="+", choices=sorted(PLAN))
    p.add_argument("--detail", action="store_true", help="also list each variant's agents")
    s = sub.add_parser("status", help="per variant: the agents whose every cell has a record at the current code")
    s.add_argument("--family", nargs="+", choices=sorted(PLAN))
    s.add_argument("--detail", action="store_true", help="also every agent's count")
    r = sub.add_parser("run", help="run a family's plan, variant by variant, merging into leaderboards/<family>/")
    r.add_argument("--family", required=True, choices=sorted(PLAN))
    r.add_argument("--tasks", nargs="+", help="only these variants of the plan")
    r.add_argument("--store", help="results store (default: runs/recompute/<family>.sqlite)")
    r.add_argument("--render-into", help="after each variant, merge the store into this leaderboards folder (of "
                                         "another checkout: the one that commits)")
    f = sub.add_parser("finish", help="drop a family's records that the current code does not make, re-render it")
    f.add_argument("--family", nargs="+", choices=sorted(PLAN))
    args = ap.parse_args(argv)
    if args.command == "plan":
        _cmd_plan(args)
    elif args.command == "status":
        return _cmd_status(args)
    elif args.command == "run":
        _cmd_run(args)
    else:
        _cmd_finish(args)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
