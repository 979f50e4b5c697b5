"""`uavbench tasks`: list the task families and variants, or show one task and render its picture."""

from __future__ import annotations

import argparse
import json
from pathlib import Path
from typing import Any

import numpy as np

from .checks import INDEX, index_arg, tasks_arg
from .text import print_table

__all__ = ["add_tasks_command", "add_layout_arguments"]


def _seed_text(seeds: Any) -> str:
    return f"[{seeds.start}, {seeds.stop})"


def _tasks_list(args: argparse.Namespace) -> int:
    from ..tasks import families

    fams = families()
    if args.json:
        print(json.dumps([spec.to_dict() for fam in fams for spec in fam.variants], indent=1))
        return 0
    header = ["id", "N", "cells", "L (m)", "K", "disaster", "map", "params", "train seeds", "test seeds"]
    rows: list[list[str]] = []
    sections: list[int] = []
    for fam in fams:
        for spec in fam.variants:
            overrides = ", ".join(f"{k}={v:g}" for k, v in spec.param_overrides) or "Table I"
            rows.append([
                spec.task_id, str(spec.n_sensors), f"{spec.cells_per_side}x{spec.cells_per_side}",
                f"{spec.params.area_side_m:g}", str(spec.n_uavs), spec.disaster.describe(), spec.information, overrides,
                _seed_text(spec.train_seeds), _seed_text(spec.test_seeds),
            ])
        sections.append(len(rows))
    title = (f"{len(rows)} tasks in {len(fams)} families; seeds [start, stop); K = UAVs; map: what agents are given "
             "(full: the true map, v0; discover: the pre-disaster map, v1)")
    print_table(title, header, rows, sections)
    print()
    for fam in fams:
        print(f"{fam.family} (v{fam.version}): {fam.description}")
    return 0


def _tasks_show(args: argparse.Namespace) -> int:
    from ..tasks import make_task, render_task, task_spec

    spec = task_spec(args.task_id)
    task = make_task(args.task_id, split=args.split, index=args.index)
    shift = np.linalg.norm(task.after[task.moved] - task.before[task.moved], axis=1)
    p = task.params
    lines = [
        ("id", task.task_id),
        ("family / variant", f"{task.family} / {task.variant} (version {spec.version})"),
        ("description", spec.description or "-"),
        ("split / index / seed", f"{task.split} / {task.index} of {spec.seeds(task.split).count} / {task.seed}"),
        ("sensors", str(task.n_sensors)),
        ("grid", f"{p.cells_per_side} x {p.cells_per_side} cells of {p.cell_side_m:g} m, L = {p.area_side_m:g} m"),
        ("UAVs", str(task.n_uavs)),
        ("information", "discover: agents get the pre-disaster map, find the new one by flying (docs/model.md)"
         if spec.information == "discover" else "full: agents get the map they fly"),
        ("disaster", spec.disaster.describe()),
        ("moved", f"{task.moved.size} sensors"
         + (f", {shift.min():.0f}..{shift.max():.0f} m (mean {shift.mean():.0f} m)" if shift.size else "")),
        ("params", ", ".join(f"{k}={v:g}" for k, v in spec.param_overrides) or "Table I defaults"),
        ("sha256 before", task.layout_hash("before")),
        ("sha256 after", task.layout_hash("after")),
    ]
    width = max(len(k) for k, _ in lines)
    for key, value in lines:
        print(f"{key.ljust(width)}  {value}")
    if not args.no_png:
        out = args.out or Path(f"{task.task_id.replace('/', '_')}_{task.split}_{task.index}.png")
        print(f"{'picture'.ljust(width)}  {render_task(task, out)}")
    return 0


def add_tasks_command(subparsers: Any) -> None:
    """`uavbench tasks [--json]` and `uavbench tasks show ID`."""
    tasks = subparsers.add_parser("tasks", help="list the task families, or show one task",
                                  description="List the registered task families and variants.")
    tasks.add_argument("--json", action="store_true", help="print the variants' parameters as JSON")
    tasks.set_defaults(handler=_tasks_list)
    sub = tasks.add_subparsers(dest="tasks_command", metavar="SUBCOMMAND")
    show = sub.add_parser("show", help="print one task and render its before/after picture",
                          description="Print one task and save a PNG of its layouts before and after the disaster.")
    show.add_argument("task_id", metavar="ID", help="a task id, e.g. uavbench/paper-v0")
    show.add_argument("--split", choices=("train", "test"), default="test", help="which split (default: test)")
    show.add_argument("--index", type=INDEX, default=0, help="index within the split (default: 0)")
    show.add_argument("--out", type=Path, default=None, help="PNG path (default: ./<id>_<split>_<index>.png)")
    show.add_argument("--no-png", action="store_true", help="print only, do not render")
    show.set_defaults(handler=_tasks_show, checks=[tasks_arg("task_id", "ID"), index_arg("index", "task_id", "split")])


def add_layout_arguments(p: Any, *, task_help: str, task_required: bool) -> None:
    """--task, --split, --index and --phase: which layout of which task an episode runs on (render, evaluate);
    the task and the index inside its split are checked before the command runs."""
    p.add_argument("--task", required=task_required, default=None, metavar="ID", help=task_help)
    p.add_argument("--split", choices=("train", "test"), default="test", help="which split (default: test)")
    p.add_argument("--index", type=INDEX, default=0, help="index within the split (default: 0)")
    p.set_defaults(checks=[tasks_arg("task"), index_arg("index", "task", "split")])
    p.add_argument("--phase", choices=("before", "after"), default="after", help="layout (default: after the disaster)")
