"""`uavbench evaluate` (a saved agent on one task, no training) and `uavbench recheck` (committed records re-run)."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import Any

from .checks import EXISTING_PATH, NON_NEGATIVE_FLOAT, POSITIVE_INT, SEED, tier_arg
from .tasks import add_layout_arguments

__all__ = ["add_evaluate_command", "add_recheck_command"]


def _evaluate(args: argparse.Namespace) -> int:
    from ..bench.execution.checkpoints import evaluate_checkpoint

    summary = evaluate_checkpoint(args.checkpoint, args.task, args.split, args.index, episodes=args.episodes,
                                  seed=args.seed, phase=args.phase)
    if args.json:
        print(json.dumps(summary, indent=1))
    else:
        print(f"{summary['agent']} on {summary['task']} {args.split} #{args.index} ({args.phase}), "
              f"{args.episodes} episode(s), seed {summary['seed']}: J = {summary['J']:.1f}, "
              f"time-avg AoI {summary['time_avg_aoi']:.1f} s, time-max AoI {summary['time_max_aoi']:.1f} s")
    return 0


def add_evaluate_command(subparsers: Any) -> None:
    """`uavbench evaluate CHECKPOINT_DIR`."""
    p = subparsers.add_parser(
        "evaluate", help="evaluate a saved agent (a checkpoint folder) on one task, without training",
        description="Load CHECKPOINT_DIR (written by `uavbench pretrain` or an agent's save) and print its J and AoI "
                    "metrics on one task. The seed defaults to the harness's evaluation seed of the checkpoint's "
                    "training seed, so a zero-shot record is reproduced.")
    p.add_argument("checkpoint", metavar="CHECKPOINT_DIR", type=EXISTING_PATH, help="a checkpoint folder")
    add_layout_arguments(p, task_help="task id (default: the one in provenance.json)", task_required=False)
    p.add_argument("--episodes", type=POSITIVE_INT, default=8, help="evaluation episodes (default: 8)")
    p.add_argument("--seed", type=SEED, default=None, help="seed of the agent's randomness (default: the harness's)")
    p.add_argument("--json", action="store_true", help="print JSON (key \"J\": the mean J)")
    p.set_defaults(handler=_evaluate)


def _recheck(args: argparse.Namespace) -> int:
    from ..bench.execution.recheck import recheck, summarize

    results = recheck(args.paths, agents=args.agents, per_agent=args.per_agent, tier=args.tier,
                      rtol_learned=args.rtol, workers=args.workers, progress=not args.no_progress,
                      on_start=lambda n: print(f"re-running {n} record(s) into a scratch store ...", file=sys.stderr))
    _table(["agent", "task", "seed", "tier", "J recorded", "J re-run", "|diff|", "tolerance", "verdict"],
           [r.row() for r in results])
    for r in results:
        for line in r.problems + r.beyond:
            note = " (its code or configuration changed since the record)" if not r.same_code else ""
            print(f"- {line}{note}")
    verdicts = summarize(results)
    print("\nPer agent (a learned agent is judged by its mean over the re-runs; docs/protocol.md, Reproducibility):\n")
    _table(["agent", "task", "tier", "runs", "mean J recorded", "mean J re-run", "|diff|", "tolerance", "verdict"],
           [v.row() for v in verdicts])
    for v in verdicts:
        if v.learned:
            for problem in v.problems:
                print(f"- {problem}")
    failed = [v for v in verdicts if not v.ok and v.same_code]
    print(f"{len(verdicts) - len(failed)} of {len(verdicts)} agent-task group(s) reproduced (or changed code, said so)",
          file=sys.stderr)
    return 1 if failed else 0


def _table(head: list[str], rows: list[list[str]]) -> None:
    print("| " + " | ".join(head) + " |\n|" + "---|" * len(head))
    for row in rows:
        print("| " + " | ".join(row) + " |")


def add_recheck_command(subparsers: Any) -> None:
    """`uavbench recheck [PATHS]`."""
    p = subparsers.add_parser(
        "recheck", help="re-run committed records (same agent, task, seed, tier) and compare their scores",
        description="Re-compute records of a leaderboard through the harness, into a scratch store, and compare "
                    "J and the AoI metrics: every record exactly for agents that do not learn; for a learned agent, "
                    "its mean over the re-run records of a task and tier within --rtol (one learned run is chaotic "
                    "in float rounding; docs/protocol.md, Reproducibility). Exit status 1 if an agent whose code is "
                    "unchanged does not reproduce.")
    p.add_argument("paths", nargs="*", type=EXISTING_PATH, default=[Path("leaderboards/paper")],
                   help="record files or folders of them (default: leaderboards/paper)")
    p.add_argument("--agents", nargs="+", default=None, metavar="NAME", help="only these agents")
    p.add_argument("--tier", default=None, help="only records of this tier")
    p.add_argument("--per-agent", type=POSITIVE_INT, default=5,
                   help="records re-run per agent, lowest seed and test task first (default: 5, a seed's test tasks)")
    p.add_argument("--rtol", type=NON_NEGATIVE_FLOAT, default=0.05,
                   help="relative tolerance on a learned agent's mean metrics (default: 0.05)")
    p.add_argument("--workers", type=POSITIVE_INT, default=1, help="worker processes (default: 1)")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.set_defaults(handler=_recheck, checks=[tier_arg("tier")])
