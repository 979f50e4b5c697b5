"""The `uavbench` command: argument parsing and printing only.

Each subcommand is added by one `add_*_command(subparsers)` function listed in `COMMANDS`; it
registers its parser and sets `handler`, a function of the parsed arguments returning the exit
status. A new subcommand (`run`, `submit`, ...) is one more function in that list. The work is
the harness's (uavbench.bench); the handlers here call it and print what it returns.

    tasks.py       uavbench tasks [show]          run.py         uavbench run, pretrain
    submission.py  uavbench submit, verify        report.py      uavbench leaderboard, plot, render
    evaluate.py    uavbench evaluate, recheck     text.py        tables and intervals as text

    uavbench tasks                      # the families and their variants
    uavbench tasks --json               # the same, as JSON
    uavbench tasks show uavbench/paper-v0 [--split test] [--index 0] [--out PATH]
    uavbench run [--tier quick] [--agents REF ...] [--tasks ID ... | --family F] [--seeds N ...]

Every argument is checked before anything is written (checks.py): a bad one exits 2 with one line.
"""

from __future__ import annotations

import argparse
import sys
from typing import Any, Callable, Sequence

from .checks import BadArgument, OneLineParser, run_checks
from .evaluate import add_evaluate_command, add_recheck_command
from .report import add_leaderboard_command, add_plot_command, add_render_command
from .run import add_pretrain_command, add_run_command
from .submission import add_submit_command, add_verify_command
from .tasks import add_tasks_command

__all__ = ["COMMANDS", "build_parser", "main"]


#: Subcommand builders, in the order `uavbench --help` lists them.
COMMANDS: list[Callable[[Any], None]] = [
    add_tasks_command, add_run_command, add_pretrain_command,
    add_submit_command, add_verify_command, add_leaderboard_command, add_plot_command, add_render_command,
    add_evaluate_command, add_recheck_command,
]


def build_parser() -> argparse.ArgumentParser:
    parser = OneLineParser(prog="uavbench", description="UAV fresh-data-collection (AoI) benchmark.")
    subparsers = parser.add_subparsers(dest="command", metavar="COMMAND")
    for add in COMMANDS:
        add(subparsers)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Run the `uavbench` command with `argv` (default: sys.argv[1:]); returns the exit status."""
    parser = build_parser()
    try:
        args = parser.parse_args(argv)
    except SystemExit as exc:  # a bad argument (2, its line already printed) or --help (0)
        return exc.code if isinstance(exc.code, int) else 2
    handler = getattr(args, "handler", None)
    if handler is None:
        parser.print_help()
        return 2
    try:
        run_checks(args)  # every argument checked before the handler writes anything
    except BadArgument as exc:
        print(f"uavbench {args.command}: error: {exc}", file=sys.stderr)
        return 2
    try:
        return int(handler(args) or 0)
    except ValueError as exc:
        print(f"uavbench: error: {exc}", file=sys.stderr)
        return 2
