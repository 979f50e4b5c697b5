"""`uavbench run` (the benchmark, its leaderboard printed) and `uavbench pretrain` (phase 1 only, checkpoints saved)."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import Any

from .checks import (EXISTING_PATH, INDEX, NON_NEGATIVE_INT, POSITIVE_FLOAT, POSITIVE_INT, SEED, agents_arg, family_arg,
                     indices_arg, tasks_arg, tier_arg)
from .text import ci_text, num_text, print_table

__all__ = ["add_run_command", "add_pretrain_command", "add_selection_args"]


def _run(args: argparse.Namespace) -> int:
    from ..bench.benchmark import run_benchmark, select_tasks
    from ..bench.protocol.tiers import get_tier

    tier = get_tier(args.tier)

    def resumed(added: int) -> None:
        print(f"resume: {added} committed record(s) from {', '.join(map(str, args.resume_from))} added to "
              f"{args.store} (their cells are not run again)", file=sys.stderr)

    run = run_benchmark(args.agents, select_tasks(args.tasks, args.family), tier.name, store=args.store,
                        out=args.out, resume_from=args.resume_from, on_resume=resumed, seeds=args.seeds,
                        executor=args.executor, workers=args.workers, timeout_s=args.timeout,
                        memory_mb=args.memory_mb, progress=not args.no_progress, indices=args.indices,
                        address=args.address, retry_failed=args.retry_failed)
    rows, records, notes = run.rows, run.records, run.training_notes
    if args.json:
        print(json.dumps([r.to_dict() for r in rows], indent=1))
    else:
        header = ["agent", "ok/runs", "J [95% CI]", "J IQM", "gap", "normalized [95% CI]", "0-shot J", "adapt AUC",
                  "P(impr.)"]
        seeds = len(args.seeds) if args.seeds else tier.seeds
        for group in dict.fromkeys(r.group for r in rows):
            table = []
            for r in (r for r in rows if r.group == group):
                name = r.agent + (" *" if r.privileged else "") + (" †" if r.agent in notes else "")
                poi = "best" if r.agent_ref == r.best_reference else (num_text(r.poi.value, 2) if r.poi else "-")
                table.append([name, f"{r.ok}/{r.runs}", ci_text(r.J), num_text(r.J_iqm and r.J_iqm.value),
                              num_text(r.gap and r.gap.value, 3), ci_text(r.normalized, 3),
                              num_text(r.zero_shot_J), num_text(r.adapt_auc), poi])
            protocol = "" if "(protocol-" in group or group == "overall" else "protocol v0, "
            print_table(f"{group}: {protocol}tier {tier.name}, {seeds} seed(s) (J: lower is better; "
                        "normalized: 0 = random, 1 = the lower bound)", header, table, [])
        print("* privileged: knows the sensor map.  P(impr.): probability of a lower J than the best reference."
              f"  All CIs: {run.out / 'summary.json'}")
        for agent, note in notes.items():
            print(f"† {agent}: {note}")
        tb = run.curves["tensorboard"]
        print(f"store: {args.store}   curves: {run.curves['csv']}"
              + (f"   tensorboard: {tb}" if tb else " (tensorboard is not installed: CSV only)"))
        if run.leaderboard_files:
            print(f"leaderboards: {run.out / 'leaderboards'} ({len(run.leaderboard_files)} files)")
    unfit = run.not_applicable
    if unfit and not args.json:
        print(f"not applicable (not run, listed on the leaderboards): {len(unfit)} agent-variant pair(s)")
        for agent, task_id, reason in unfit:
            print(f"  {agent} on {task_id}: {reason}")
    bad = run.bad
    if bad and not args.json:  # last, where they are seen
        print(f"{len(bad)} of {len(records)} run(s) did not end ok:")
        for r in bad:
            print(f"  {r.status}: {r.agent} {r.task_id} test[{r.index}] seed {r.seed}: {r.reason}")
    if bad and not args.allow_failures:
        if not args.json:
            print("exit status 1: some runs failed or violated their budget (--allow-failures: exit 0 anyway)")
        return 1
    return 0


def add_selection_args(p: argparse.ArgumentParser, agents_help: str) -> None:
    """--tier, --agents, --tasks | --family and --seeds: what `run` and `pretrain` select alike."""
    p.add_argument("--tier", default="quick", help="budget tier: smoke, quick, standard, paper (default: quick)")
    p.add_argument("--agents", nargs="+", metavar="REF", default=None, help=agents_help)
    which = p.add_mutually_exclusive_group()
    which.add_argument("--tasks", nargs="+", metavar="ID", default=None,
                       help="task variants (default: uavbench/paper-v0)")
    which.add_argument("--family", default=None, help="every variant of this family")
    p.add_argument("--seeds", nargs="+", type=SEED, default=None, help="training seeds (default: 0..tier.seeds-1)")
    p.set_defaults(checks=[tier_arg("tier"), agents_arg("agents"), tasks_arg("tasks"), family_arg("family")])


def add_run_command(subparsers: Any) -> None:
    """`uavbench run`: the protocol on agents and tasks, the leaderboard printed and written."""
    run = subparsers.add_parser(
        "run", help="run the benchmark protocol on agents and tasks, print the leaderboard",
        description="Pre-train, adapt and evaluate agents on held-out test tasks (protocol v0; v1 for the discover tasks; docs/protocol.md). "
                    "Finished runs are kept in the store and skipped when the command is run again.")
    add_selection_args(run, "agents: registered names, path/file.py:Class, package.module:Class or entry points "
                             "(default: every registered agent)")
    run.add_argument("--indices", nargs="+", type=INDEX, default=None,
                     help="test task indices (default: 0..tier.test_tasks-1)")
    run.add_argument("--store", default=str(Path("runs") / "results.sqlite"),
                     help="results database (default: runs/results.sqlite)")
    run.add_argument("--executor", choices=("local", "ray", "inline"), default="local",
                     help="local: a pool of processes; ray: a Ray cluster; inline: this process (debugging)")
    run.add_argument("--address", default=None, help="Ray cluster address (default: start a local instance)")
    run.add_argument("--workers", type=POSITIVE_INT, default=1, help="jobs run at once (default: 1)")
    run.add_argument("--timeout", type=POSITIVE_FLOAT, default=3600.0,
                     help="seconds one phase of a job may take: building, pre-training, one test task (default: 3600)")
    run.add_argument("--memory-mb", type=NON_NEGATIVE_INT, default=8192,
                     help="address space a job may add, MiB (default: 8192; 0: no limit)")
    run.add_argument("--out", type=Path, default=None,
                     help="folder for summary.json, curves.csv, tensorboard/ and leaderboards/ (default: the store's)")
    run.add_argument("--retry-failed", action="store_true", help="run failed cells again (ok and violations are kept)")
    run.add_argument("--resume-from", nargs="+", type=EXISTING_PATH, default=None, metavar="DIR",
                     help="first copy the finished records committed in these leaderboard folders (e.g. leaderboards "
                          "or leaderboards/density) into the store, so their cells are not run again (same code, "
                          "configuration and seed only)")
    run.add_argument("--no-progress", action="store_true", help="no progress bars")
    run.add_argument("--json", action="store_true", help="print the leaderboard rows as JSON")
    run.add_argument("--allow-failures", action="store_true",
                     help="exit 0 even if some runs failed or violated their budget (default: exit 1)")
    run.add_argument("--strict", action="store_true", help=argparse.SUPPRESS)  # the default now; kept for old scripts
    run.set_defaults(handler=_run, checks=[*run.get_default("checks"), indices_arg("indices", "tasks")])


def _pretrain(args: argparse.Namespace) -> int:
    from tqdm.auto import tqdm

    from ..agents import list_agents
    from ..bench.benchmark import select_tasks
    from ..bench.execution.pretrained import pretrain_and_save
    from ..bench.protocol.tiers import get_tier

    tier = get_tier(args.tier)
    seeds = args.seeds if args.seeds is not None else list(range(tier.seeds))
    bar: dict[str, Any] = {}

    def start(agent: str, task_id: str, seed: int) -> None:
        if bar.get("b") is not None:
            bar["b"].close()
        bar["b"] = tqdm(total=tier.pretrain_steps, desc=f"{agent} {task_id.split('/')[-1]} s{seed} pretrain",
                        unit="step", disable=args.no_progress, leave=False)

    def progress(_phase: str, used: int, _limit: int) -> None:
        if bar.get("b") is not None:
            bar["b"].n = used
            bar["b"].refresh()

    results = pretrain_and_save(args.agents or list_agents(), select_tasks(args.tasks, args.family), tier.name, seeds, args.out,
                                on_progress=progress, on_start=start, overwrite=args.overwrite)
    if bar.get("b") is not None:
        bar["b"].close()
    for r in results:
        where = f" -> {r.path}" if r.path is not None else ""
        print(f"{r.status:<8} {r.agent} {r.task_id} seed {r.seed}: {r.detail}{where}")
    return 1 if any(r.status in ("failed", "violation") for r in results) else 0


def add_pretrain_command(subparsers: Any) -> None:
    """`uavbench pretrain`: phase 1 of the protocol, the learned agents saved as checkpoints."""
    p = subparsers.add_parser(
        "pretrain", help="pre-train agents as a benchmark run does and save their checkpoints",
        description="Phase 1 of protocol v0 only (same seeding, budget and train tasks as `uavbench run`), then "
                    "save each learned agent to OUT/<variant>/<agent>/seed<k>/ with a provenance.json. Agents "
                    "without save() (the non-learning references) are skipped.")
    add_selection_args(p, "agents (default: every registered agent; those with nothing to save are skipped)")
    p.add_argument("--out", type=Path, required=True, help="checkpoint root folder")
    p.add_argument("--overwrite", action="store_true", help="train again where a checkpoint exists")
    p.add_argument("--no-progress", action="store_true", help="no progress bars")
    p.set_defaults(handler=_pretrain)
