"""`uavbench leaderboard` (render the leaderboards), `uavbench plot` (their plots only) and `uavbench render`
(one episode of an agent as a GIF and a trajectory PNG)."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Any

from .checks import EXISTING_PATH, POSITIVE_INT, SEED, agents_arg, family_arg
from .submission import add_integrity_args, signing_key
from .tasks import add_layout_arguments

__all__ = ["add_leaderboard_command", "add_plot_command", "add_render_command"]


def _leaderboard(args: argparse.Namespace) -> int:
    from ..bench.report.leaderboard import render_leaderboard
    from ..bench.report.sources import default_source

    written = render_leaderboard(default_source(args.store, args.out), args.out, keep_existing=not args.replace,
                                 plots=not args.no_plots, html=not args.no_html, families=args.family,
                                 ledger=args.ledger, key=signing_key(args))
    for path in written:
        if path.suffix in (".md", ".html", ".png"):
            print(path)
    print(f"{len(written)} files written under {args.out} (raw records included)")
    return 0


def add_leaderboard_command(subparsers: Any) -> None:
    """`uavbench leaderboard`: render leaderboards/<family>/."""
    p = subparsers.add_parser(
        "leaderboard", help="re-render the leaderboards (markdown, plots, HTML) from the results",
        description="Render leaderboards/<family>/: the raw run records, LEADERBOARD.md, PNG plots and index.html, "
                    "with the submissions under leaderboards/submissions/.")
    p.add_argument("--store", type=EXISTING_PATH, default=None,
                   help="results store, JSON file or leaderboard folder (default: runs/results.sqlite if it exists, "
                        "else --out's own records)")
    p.add_argument("--out", type=Path, default=Path("leaderboards"), help="output folder (default: leaderboards)")
    p.add_argument("--family", nargs="+", default=None, help="render only these families")
    p.add_argument("--replace", action="store_true",
                   help="the store is the whole truth: drop records in --out that it does not have")
    p.add_argument("--no-plots", action="store_true", help="no PNG plots")
    p.add_argument("--no-html", action="store_true", help="no HTML pages")
    add_integrity_args(p, sandbox=False)
    p.set_defaults(handler=_leaderboard, checks=[family_arg("family")])


def _plot(args: argparse.Namespace) -> int:
    from ..bench.report.board import build_boards
    from ..bench.report.plots import PLOT_KINDS, plot_boards
    from ..bench.report.sources import default_source, load_records, vouched_submission_records

    source = default_source(args.store, Path("leaderboards"))
    records = load_records(source)
    if args.submissions is not None:
        records += vouched_submission_records(args.submissions)
    boards = build_boards(records)
    if args.family:
        boards = {f: b for f, b in boards.items() if f in set(args.family)}
    if not boards:
        raise ValueError(f"no records to plot in {source}")
    wanted = ["along" if k == "aoi-vs-n" else k for k in args.kind]
    paths, notes = plot_boards(boards, args.out, list(PLOT_KINDS) if wanted == ["all"] else wanted)
    if wanted != ["all"]:
        for note in notes:
            print(note, file=sys.stderr)
    for path in paths:
        print(path)
    return 0


def add_plot_command(subparsers: Any) -> None:
    """`uavbench plot`: the leaderboard's plots only."""
    p = subparsers.add_parser("plot", help="draw the leaderboard's plots only",
                              description="Draw the scores, adaptation-curve, performance-profile and along-the-axis plots of "
                                          "every family.")
    p.add_argument("--store", type=EXISTING_PATH, default=None,
                   help="results store, JSON file or leaderboard folder (default: runs/results.sqlite if it exists, "
                        "else leaderboards/)")
    p.add_argument("--submissions", type=EXISTING_PATH, default=None, help="also plot the submissions in this folder")
    p.add_argument("--out", type=Path, default=Path("plots"), help="output folder (default: plots)")
    p.add_argument("--family", nargs="+", default=None, help="only these families")
    p.add_argument("--kind", nargs="+", choices=("all", "scores", "adaptation", "profile", "along", "aoi-vs-n"),
                   default=["all"], help="which plots (default: all; profile: the fraction of runs with J below "
                                         "tau; along: J and AoI against the family's axis, for families of "
                                         "several variants; aoi-vs-n is its old name)")
    p.set_defaults(handler=_plot, checks=[family_arg("family")])


def _render(args: argparse.Namespace) -> int:
    from ..bench.report.replay import render_episode

    res = render_episode(args.agent, args.task, args.out, split=args.split, index=args.index, phase=args.phase,
                         seed=args.seed, fps=args.fps, max_frames=args.max_frames, mp4=False if args.no_mp4 else None)
    s = res.stats
    print(f"J = {s['J']:.1f}, time-avg AoI {s['time_avg_aoi']:.1f} s, time-max AoI {s['time_max_aoi']:.1f} s, "
          f"{s['moves']} moves ({s['out_of_area_moves']} out of the area)")
    for path in (res.gif, res.mp4, res.png):
        if path is not None:
            print(path)
    if res.mp4 is None and not args.no_mp4:
        print("(no MP4: ffmpeg is not on the PATH)")
    return 0


def add_render_command(subparsers: Any) -> None:
    """`uavbench render AGENT --task ID --out DIR`."""
    p = subparsers.add_parser("render", help="run one episode of an agent and save a GIF and a trajectory PNG",
                              description="Run one episode of AGENT on a task and write an animated GIF (and an MP4 "
                                          "when ffmpeg is installed) and a PNG of the whole trajectory.")
    p.add_argument("agent", metavar="AGENT", help="a registered name, path/file.py:Class, package.module:Class or "
                                                  "an entry point")
    add_layout_arguments(p, task_help="task id, e.g. uavbench/paper-v0", task_required=True)
    p.add_argument("--seed", type=SEED, default=0, help="seed of the agent's randomness (default: 0)")
    p.add_argument("--out", type=Path, required=True, metavar="DIR", help="output folder")
    p.add_argument("--fps", type=POSITIVE_INT, default=10, help="frames per second of the animation (default: 10)")
    p.add_argument("--max-frames", type=POSITIVE_INT, default=100, help="at most this many frames (default: 100)")
    p.add_argument("--no-mp4", action="store_true", help="no MP4 even if ffmpeg is installed")
    p.set_defaults(handler=_render, checks=[agents_arg("agent", "AGENT"), *p.get_default("checks")])
