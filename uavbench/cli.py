"""The `uavbench` command: argument parsing and printing only.

Each subcommand is added by one `add_*_command(subparsers)` function listed in `COMMANDS`; it
registers its parser and sets `handler`, a function of the parsed arguments returning the exit
status. A new subcommand (`run`, `submit`, ...) is one more function in that list.

    uavbench tasks                      # the families and their variants
    uavbench tasks --json               # the same, as JSON
    uavbench tasks show uavbench/paper-v0 [--split test] [--index 0] [--out PATH]
    uavbench run [--tier quick] [--agents REF ...] [--tasks ID ... | --family F] [--seeds N ...]
"""

from __future__ import annotations

import argparse
import json
import shutil
import sys
from pathlib import Path
from typing import Any, Callable, Sequence

import numpy as np

__all__ = ["COMMANDS", "build_parser", "main"]


def _seed_text(seeds: Any) -> str:
    return f"[{seeds.start}, {seeds.stop})"


def _print_table(title: str, header: Sequence[str], rows: list[list[str]], sections: list[int]) -> None:
    """A table with rich when it is installed, plain aligned text otherwise."""
    try:
        from rich.console import Console
        from rich.table import Table
    except ImportError:  # pragma: no cover - rich is optional
        widths = [max(len(str(x)) for x in col) for col in zip(header, *rows)]
        print(title)
        for i, row in enumerate([list(header), *rows]):
            if i - 1 in sections or i == 1:
                print("  ".join("-" * w for w in widths))
            print("  ".join(str(x).ljust(w) for x, w in zip(row, widths)).rstrip())
        return
    table = Table(title=title, title_justify="left", header_style="bold")
    for name in header:
        table.add_column(name, justify="right" if name in ("N", "K", "L (m)") else "left", no_wrap=name != "params")
    for i, row in enumerate(rows):
        table.add_row(*row, end_section=(i + 1) in sections)
    Console(width=max(shutil.get_terminal_size((132, 24)).columns, 132)).print(table)


# uavbench tasks ---------------------------------------------------------------------------------
def _tasks_list(args: argparse.Namespace) -> int:
    from .tasks import families

    fams = families()
    if args.json:
        print(json.dumps([spec.to_dict() for fam in fams for spec in fam.variants], indent=1))
        return 0
    header = ["id", "N", "cells", "L (m)", "K", "disaster", "params", "train seeds", "test seeds"]
    rows: list[list[str]] = []
    sections: list[int] = []
    for fam in fams:
        for spec in fam.variants:
            overrides = ", ".join(f"{k}={v:g}" for k, v in spec.param_overrides) or "Table I"
            rows.append([
                spec.task_id, str(spec.n_sensors), f"{spec.cells_per_side}x{spec.cells_per_side}",
                f"{spec.params.area_side_m:g}", str(spec.n_uavs), spec.disaster.describe(), overrides,
                _seed_text(spec.train_seeds), _seed_text(spec.test_seeds),
            ])
        sections.append(len(rows))
    title = f"{len(rows)} tasks in {len(fams)} families; seeds [start, stop); K = UAVs"
    _print_table(title, header, rows, sections)
    print()
    for fam in fams:
        print(f"{fam.family} (v{fam.version}): {fam.description}")
    return 0


def _tasks_show(args: argparse.Namespace) -> int:
    from .tasks import make_task, render_task, task_spec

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
    tasks = subparsers.add_parser("tasks", help="list the task families, or show one task",
                                  description="List the registered task families and variants.")
    tasks.add_argument("--json", action="store_true", help="print the variants' parameters as JSON")
    tasks.set_defaults(handler=_tasks_list)
    sub = tasks.add_subparsers(dest="tasks_command", metavar="SUBCOMMAND")
    show = sub.add_parser("show", help="print one task and render its before/after picture",
                          description="Print one task and save a PNG of its layouts before and after the disaster.")
    show.add_argument("task_id", metavar="ID", help="a task id, e.g. uavbench/paper-v0")
    show.add_argument("--split", choices=("train", "test"), default="test", help="which split (default: test)")
    show.add_argument("--index", type=int, default=0, help="index within the split (default: 0)")
    show.add_argument("--out", type=Path, default=None, help="PNG path (default: ./<id>_<split>_<index>.png)")
    show.add_argument("--no-png", action="store_true", help="print only, do not render")
    show.set_defaults(handler=_tasks_show)


# uavbench run -----------------------------------------------------------------------------------
def _ci_text(iv: Any, digits: int = 0) -> str:
    if iv is None:
        return "-"
    if iv.high - iv.low <= 1e-12 * max(1.0, abs(iv.value)):
        return f"{iv.value:.{digits}f}"
    return f"{iv.value:.{digits}f} [{iv.low:.{digits}f}, {iv.high:.{digits}f}]"


def _num_text(value: Any, digits: int = 0) -> str:
    return "-" if value is None else f"{value:.{digits}f}"


def _run(args: argparse.Namespace) -> int:
    from .agents import list_agents
    from .bench import get_tier, run_protocol, summarize
    from .bench.loading import check_agent_refs
    from .bench.progress import write_curves
    from .tasks import task_spec

    tier = get_tier(args.tier)
    tasks = _task_ids(args)
    for task_id in tasks:
        task_spec(task_id)  # an unknown id: refused before anything runs, with close matches
    agents = args.agents or list_agents()
    check_agent_refs(agents)  # likewise: nothing is written to the store or the leaderboard
    if args.resume_from:
        from .bench.seeding import seed_store

        try:
            added = seed_store(args.store, args.resume_from)
        except FileNotFoundError as exc:
            raise ValueError(str(exc)) from None
        print(f"resume: {added} committed record(s) from {', '.join(map(str, args.resume_from))} added to "
              f"{args.store} (their cells are not run again)", file=sys.stderr)
    records = run_protocol(agents, tasks, tier.name, seeds=args.seeds, store=args.store, executor=args.executor,
                           workers=args.workers, timeout_s=args.timeout, memory_mb=args.memory_mb,
                           progress=not args.no_progress, indices=args.indices, address=args.address,
                           retry_failed=args.retry_failed)
    out = args.out if args.out is not None else Path(args.store).parent
    rows = summarize(records)
    out.mkdir(parents=True, exist_ok=True)
    (out / "summary.json").write_text(json.dumps([r.to_dict() for r in rows], indent=1, allow_nan=False) + "\n")
    curves = write_curves(records, out)
    if args.json:
        print(json.dumps([r.to_dict() for r in rows], indent=1))
    else:
        header = ["agent", "ok/runs", "J [95% CI]", "J IQM", "gap", "normalized [95% CI]", "0-shot J", "adapt AUC",
                  "P(impr.)"]
        seeds = len(args.seeds) if args.seeds else tier.seeds
        notes = {r.agent: r.training_note for r in records if r.training_note}
        for group in dict.fromkeys(r.group for r in rows):
            table = []
            for r in (r for r in rows if r.group == group):
                name = r.agent + (" *" if r.privileged else "") + (" †" if r.agent in notes else "")
                poi = "best" if r.agent_ref == r.best_reference else (_num_text(r.poi.value, 2) if r.poi else "-")
                table.append([name, f"{r.ok}/{r.runs}", _ci_text(r.J), _num_text(r.J_iqm and r.J_iqm.value),
                              _num_text(r.gap and r.gap.value, 3), _ci_text(r.normalized, 3),
                              _num_text(r.zero_shot_J), _num_text(r.adapt_auc), poi])
            _print_table(f"{group}: protocol v0, tier {tier.name}, {seeds} seed(s) (J: lower is better; "
                         "normalized: 0 = random, 1 = the lower bound)", header, table, [])
        print("* privileged: knows the sensor map.  P(impr.): probability of a lower J than the best reference."
              f"  All CIs: {out / 'summary.json'}")
        for agent, note in notes.items():
            print(f"† {agent}: {note}")
        tb = curves["tensorboard"]
        print(f"store: {args.store}   curves: {curves['csv']}"
              + (f"   tensorboard: {tb}" if tb else " (tensorboard is not installed: CSV only)"))
    try:
        from .bench import leaderboard
    except ImportError:
        leaderboard = None
    render = getattr(leaderboard, "render_leaderboard", None) or getattr(leaderboard, "render", None)
    if render is not None and records:
        written = render(records, out_dir=out / "leaderboards")
        if written and not args.json:
            print(f"leaderboards: {out / 'leaderboards'} ({len(written)} files)")
    unfit = sorted({(r.agent, r.task_id, r.reason) for r in records if r.status == "not_applicable"})
    if unfit and not args.json:
        print(f"not applicable (not run, listed on the leaderboards): {len(unfit)} agent-variant pair(s)")
        for agent, task_id, reason in unfit:
            print(f"  {agent} on {task_id}: {reason}")
    bad = [r for r in records if r.status in ("failed", "violation")]
    if bad and not args.json:  # last, where they are seen
        print(f"{len(bad)} of {len(records)} run(s) did not end ok:")
        for r in bad:
            print(f"  {r.status}: {r.agent} {r.task_id} test[{r.index}] seed {r.seed}: {r.reason}")
    if bad and not args.allow_failures:
        if not args.json:
            print("exit status 1: some runs failed or violated their budget (--allow-failures: exit 0 anyway)")
        return 1
    return 0


def _add_selection_args(p: argparse.ArgumentParser, agents_help: str) -> None:
    """--tier, --agents, --tasks | --family and --seeds: what `run` and `pretrain` select alike."""
    p.add_argument("--tier", default="quick", help="budget tier: smoke, quick, standard, paper (default: quick)")
    p.add_argument("--agents", nargs="+", metavar="REF", default=None, help=agents_help)
    which = p.add_mutually_exclusive_group()
    which.add_argument("--tasks", nargs="+", metavar="ID", default=None,
                       help="task variants (default: uavbench/paper-v0)")
    which.add_argument("--family", default=None, help="every variant of this family")
    p.add_argument("--seeds", nargs="+", type=int, default=None, help="training seeds (default: 0..tier.seeds-1)")


def add_run_command(subparsers: Any) -> None:
    run = subparsers.add_parser(
        "run", help="run the benchmark protocol on agents and tasks, print the leaderboard",
        description="Pre-train, adapt and evaluate agents on held-out test tasks (protocol v0, docs/protocol.md). "
                    "Finished runs are kept in the store and skipped when the command is run again.")
    _add_selection_args(run, "agents: registered names, path/file.py:Class, package.module:Class or entry points "
                             "(default: every registered agent)")
    run.add_argument("--indices", nargs="+", type=int, default=None,
                     help="test task indices (default: 0..tier.test_tasks-1)")
    run.add_argument("--store", default=str(Path("runs") / "results.sqlite"),
                     help="results database (default: runs/results.sqlite)")
    run.add_argument("--executor", choices=("local", "ray", "inline"), default="local",
                     help="local: a pool of processes; ray: a Ray cluster; inline: this process (debugging)")
    run.add_argument("--address", default=None, help="Ray cluster address (default: start a local instance)")
    run.add_argument("--workers", type=int, default=1, help="jobs run at once (default: 1)")
    run.add_argument("--timeout", type=float, default=3600.0,
                     help="seconds one phase of a job may take: building, pre-training, one test task (default: 3600)")
    run.add_argument("--memory-mb", type=int, default=8192,
                     help="address space a job may add, MiB (default: 8192; 0: no limit)")
    run.add_argument("--out", type=Path, default=None,
                     help="folder for summary.json, curves.csv, tensorboard/ and leaderboards/ (default: the store's)")
    run.add_argument("--retry-failed", action="store_true", help="run failed cells again (ok and violations are kept)")
    run.add_argument("--resume-from", nargs="+", type=Path, default=None, metavar="DIR",
                     help="first copy the finished records committed in these leaderboard folders (e.g. leaderboards "
                          "or leaderboards/density) into the store, so their cells are not run again (same code, "
                          "configuration and seed only)")
    run.add_argument("--no-progress", action="store_true", help="no progress bars")
    run.add_argument("--json", action="store_true", help="print the leaderboard rows as JSON")
    run.add_argument("--allow-failures", action="store_true",
                     help="exit 0 even if some runs failed or violated their budget (default: exit 1)")
    run.add_argument("--strict", action="store_true", help=argparse.SUPPRESS)  # the default now; kept for old scripts
    run.set_defaults(handler=_run)


# uavbench pretrain --------------------------------------------------------------------------------
def _task_ids(args: argparse.Namespace) -> list[str]:
    """The variants named by --tasks or --family (default: the built-in default task)."""
    from .bench import DEFAULT_TASK
    from .tasks import families

    if args.family:
        fams = {f.family: f for f in families()}
        if args.family not in fams:
            raise ValueError(f"unknown family {args.family!r}; families are {sorted(fams)}")
        return [v.task_id for v in fams[args.family].variants]
    return args.tasks or [DEFAULT_TASK]


def _pretrain(args: argparse.Namespace) -> int:
    from tqdm.auto import tqdm

    from .agents import list_agents
    from .bench.pretrained import pretrain_and_save
    from .bench.tiers import get_tier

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

    results = pretrain_and_save(args.agents or list_agents(), _task_ids(args), tier.name, seeds, args.out,
                                on_progress=progress, on_start=start, overwrite=args.overwrite)
    if bar.get("b") is not None:
        bar["b"].close()
    for r in results:
        where = f" -> {r.path}" if r.path is not None else ""
        print(f"{r.status:<8} {r.agent} {r.task_id} seed {r.seed}: {r.detail}{where}")
    return 1 if any(r.status in ("failed", "violation") for r in results) else 0


def add_pretrain_command(subparsers: Any) -> None:
    p = subparsers.add_parser(
        "pretrain", help="pre-train agents as a benchmark run does and save their checkpoints",
        description="Phase 1 of protocol v0 only (same seeding, budget and train tasks as `uavbench run`), then "
                    "save each learned agent to OUT/<variant>/<agent>/seed<k>/ with a provenance.json. Agents "
                    "without save() (the non-learning references) are skipped.")
    _add_selection_args(p, "agents (default: every registered agent; those with nothing to save are skipped)")
    p.add_argument("--out", type=Path, required=True, help="checkpoint root folder")
    p.add_argument("--overwrite", action="store_true", help="train again where a checkpoint exists")
    p.add_argument("--no-progress", action="store_true", help="no progress bars")
    p.set_defaults(handler=_pretrain)


# uavbench submit / verify / leaderboard / plot / render ------------------------------------------
def _default_source(store: str | None, out: Path) -> Any:
    """The records to render: --store if given, else runs/results.sqlite if it exists, else `out`'s own."""
    if store:
        return store
    default = Path("runs") / "results.sqlite"
    return str(default) if default.exists() else out


def _limits(args: argparse.Namespace) -> Any:
    """The sandbox limits `submit` was given, the tier's where an option is left out."""
    from .bench.sandbox import Limits
    from .bench.submission import tier_limits

    tier = tier_limits(args.tier)
    return Limits(memory_mb=args.memory_mb if args.memory_mb is not None else tier.memory_mb,
                  timeout_s=args.timeout if args.timeout is not None else tier.timeout_s, cpu_s=args.cpu_s,
                  disk_mb=args.disk_mb if args.disk_mb is not None else Limits.disk_mb)


def _key(args: argparse.Namespace) -> bytes | None:
    from .bench.integrity import load_key

    return load_key(args.key_file)


def _submit(args: argparse.Namespace) -> int:
    from .bench.submission import submit

    sub = submit(args.agent, args.name, tier=args.tier, tasks=args.tasks, seeds=args.seeds, indices=args.indices,
                 out_dir=args.out, store=args.store, limits=_limits(args), run_timeout_s=args.run_timeout,
                 executor=args.executor, force=args.force, render=not args.no_render, keep_run_dir=args.keep_run,
                 sandbox=args.sandbox, ledger=args.ledger, key=_key(args))
    if sub.status != "accepted":
        print(f"REJECTED {sub.name}: {sub.reason}")
        return 2
    meta = sub.metadata
    enf = (meta.get("sandbox") or {}).get("enforcement") or {}
    print(f"submission {sub.name}: {sub.folder}")
    print(f"  agent    {meta['agent_ref']} (sha256 {str(meta.get('agent_sha256'))[:16]}..., "
          f"{'privileged' if meta['agent'].get('privileged') else 'not privileged'})")
    print(f"  tier     {meta['tier']}, tasks {', '.join(meta['tasks'])}, seeds {meta['seeds']}")
    if meta["sandbox"].get("kind") == "bwrap":
        confined = (f"bubblewrap: own pid and network namespaces, read-only host, run folder a "
                    f"{meta['limits']['disk_mb']} MiB tmpfs, at most {meta['limits']['max_processes']} processes")
    else:
        landlock = (f"writes confined to its run folder (Landlock ABI {enf['landlock_abi']})"
                    if enf.get("landlock_abi") else "writes not confined (no Landlock), checked afterwards")
        confined = f"Landlock ({enf.get('fallback') or 'chosen'}): {landlock}; no pid or network namespace"
    print(f"  sandbox  {meta['sandbox']['wall_s']:.1f} s; {confined}; memory {meta['limits']['memory_mb']} MiB, "
          f"wall clock {meta['limits']['timeout_s']:g} s")
    print(f"  budget   {meta['training_budget']}")
    for over in meta.get("wall_time_over_allowance") or []:
        print(f"  VIOLATION wall time over the tier's allowance: {over}")
    for rec in sub.records:
        j = (rec.get("metrics") or {}).get("J")
        what = f"J = {j:.1f}" if rec.get("status") == "ok" and j is not None else rec.get("reason")
        print(f"  {rec['status']:<9} {rec['task_id']} test[{rec['index']}] seed {rec['seed']}: {what}")
    print(f"  results sha256 {meta['results_sha256']}"
          + (f", signed (key {meta['signature']['key_id']})" if meta.get("signature") else ", not signed (no key)"))
    if sub.rendered:
        print(f"  leaderboard re-rendered: {len(sub.rendered)} files under {args.out}")
    print(f"check it with: uavbench verify {sub.folder}")
    return 1 if sub.failures else 0


def add_submit_command(subparsers: Any) -> None:
    p = subparsers.add_parser(
        "submit", help="run a third-party agent in the sandbox and file it on the leaderboard",
        description="Run the protocol on AGENT, the agent in a sandboxed process (bubblewrap: own pid and network "
                    "namespaces, a read-only host, a size-capped run folder, a process cap; Landlock where bubblewrap "
                    "cannot run, said so; memory, CPU and wall-clock limits) and its evaluations and scores in this "
                    "one, write leaderboards/submissions/NAME/, record the scores in the ledger and "
                    "re-render the leaderboard. Exit status: 0 all runs ok, 1 filed with failed runs, 2 rejected. "
                    "See docs/submit.md.")
    p.add_argument("agent", metavar="AGENT", help="path/to/file.py:Class, package.module:Class or an entry point name")
    p.add_argument("--name", required=True, help="the submission's name (letters, digits, '.', '_', '-')")
    p.add_argument("--tier", default="quick", help="budget tier: smoke, quick, standard, paper (default: quick)")
    p.add_argument("--tasks", nargs="+", metavar="ID", default=None, help="task variants (default: uavbench/paper-v0)")
    p.add_argument("--seeds", nargs="+", type=int, default=None, help="training seeds (default: the tier's)")
    p.add_argument("--indices", nargs="+", type=int, default=None, help="test task indices (default: the tier's)")
    p.add_argument("--out", type=Path, default=Path("leaderboards"), help="leaderboard folder (default: leaderboards)")
    p.add_argument("--store", default=None, help="reference results to render with (default: runs/results.sqlite "
                                                 "if it exists, else the leaderboard folder's records); only read")
    p.add_argument("--memory-mb", type=int, default=None,
                   help="address-space limit of the sandbox, MiB (default: the tier's, 4096 for smoke and quick)")
    p.add_argument("--timeout", type=float, default=None,
                   help="wall-clock limit of the sandbox, s (default: the tier's, 3600 for quick)")
    p.add_argument("--disk-mb", type=int, default=None, help="size of the run folder (a tmpfs with bwrap), MiB "
                                                             "(default: 512)")
    p.add_argument("--cpu-s", type=int, default=None, help="CPU-time limit, s (default: twice --timeout)")
    p.add_argument("--run-timeout", type=float, default=None,
                   help="seconds one phase of the agent may take (default: --timeout)")
    p.add_argument("--executor", choices=("local", "inline"), default="local",
                   help="recorded only: every job's agent runs in a sandboxed process of its own")
    p.add_argument("--force", action="store_true", help="replace a submission of the same name")
    p.add_argument("--no-render", action="store_true", help="do not re-render the leaderboard")
    p.add_argument("--keep-run", action="store_true",
                   help="keep the regular files of the sandbox's run folder (capped, no links) in run-files/")
    _add_integrity_args(p)
    p.set_defaults(handler=_submit)


def _add_integrity_args(p: argparse.ArgumentParser, *, sandbox: bool = True) -> None:
    """--ledger and --key-file (what vouches for a submission's scores) and --sandbox."""
    if sandbox:
        p.add_argument("--sandbox", choices=("auto", "bwrap", "landlock"), default="auto",
                       help="auto: bubblewrap where it works, else Landlock (said in the metadata); bwrap: refuse "
                            "to run without it")
    p.add_argument("--ledger", default=None,
                   help="the harness's record of submissions (default: submissions.sqlite beside the store, "
                        "runs/submissions.sqlite)")
    p.add_argument("--key-file", default=None,
                   help="the maintainer's signing key (default: $UAVBENCH_SIGNING_KEY_FILE or $UAVBENCH_SIGNING_KEY); "
                        "keep it outside every submission")


def _verify(args: argparse.Namespace) -> int:
    from .bench.submission import verify

    res = verify(args.folder, rtol=args.rtol, rerun=not args.no_rerun, keep_run_dir=args.keep_run,
                 ledger=args.ledger, key=_key(args), sandbox=args.sandbox)
    for w in res.warnings:
        print(f"warning: {w}")
    for c in res.checked:
        print(f"checked: {c}")
    for u in res.unchecked:
        print(f"NOT checked: {u}")
    if res.ok:
        what = (f"{res.compared} run(s) reproduced (rtol {res.rtol:g}) under the tier's limits" if not args.no_rerun
                else "integrity vouched for by the ledger or the signature; the scores were NOT re-run")
        print(f"OK {args.folder}: {what}")
        return 0
    print(f"REJECTED {args.folder}:")
    for reason in res.reasons:
        print(f"  {reason}")
    return 1


def add_verify_command(subparsers: Any) -> None:
    p = subparsers.add_parser(
        "verify", help="re-run a submission and check its scores and results hash",
        description="Check a submission folder: the sha256 of its results and of its agent's source, the ledger's "
                    "record of it or the maintainer's signature, then re-run it in the sandbox under the tier's limits "
                    "(never the ones metadata.json claims) and compare the scores (exactly; within --rtol, default "
                    "1e-6, for agents that learn). Exit status 0 when it is reproduced, 1 when rejected.")
    p.add_argument("folder", metavar="FOLDER", type=Path, help="leaderboards/submissions/NAME")
    p.add_argument("--rtol", type=float, default=None, help="relative tolerance on the scores (default: see above)")
    p.add_argument("--no-rerun", action="store_true",
                   help="no re-run: check the results against the ledger or the maintainer's signature (and say "
                        "what was not checked)")
    p.add_argument("--keep-run", action="store_true", help="keep the re-run's folder (inside FOLDER)")
    _add_integrity_args(p)
    p.set_defaults(handler=_verify)


def _leaderboard(args: argparse.Namespace) -> int:
    from .bench.leaderboard import render_leaderboard

    written = render_leaderboard(_default_source(args.store, args.out), args.out, keep_existing=not args.replace,
                                 plots=not args.no_plots, html=not args.no_html, families=args.family,
                                 ledger=args.ledger, key=_key(args))
    for path in written:
        if path.suffix in (".md", ".html", ".png"):
            print(path)
    print(f"{len(written)} files written under {args.out} (raw records included)")
    return 0


def add_leaderboard_command(subparsers: Any) -> None:
    p = subparsers.add_parser(
        "leaderboard", help="re-render the leaderboards (markdown, plots, HTML) from the results",
        description="Render leaderboards/<family>/: the raw run records, LEADERBOARD.md, PNG plots and index.html, "
                    "with the submissions under leaderboards/submissions/.")
    p.add_argument("--store", default=None, help="results store, JSON file or leaderboard folder (default: "
                                                 "runs/results.sqlite if it exists, else --out's own records)")
    p.add_argument("--out", type=Path, default=Path("leaderboards"), help="output folder (default: leaderboards)")
    p.add_argument("--family", nargs="+", default=None, help="render only these families")
    p.add_argument("--replace", action="store_true",
                   help="the store is the whole truth: drop records in --out that it does not have")
    p.add_argument("--no-plots", action="store_true", help="no PNG plots")
    p.add_argument("--no-html", action="store_true", help="no HTML pages")
    _add_integrity_args(p, sandbox=False)
    p.set_defaults(handler=_leaderboard)


def _plot(args: argparse.Namespace) -> int:
    from .bench.leaderboard import build_boards, load_records, load_submission_records
    from .bench.plots import plot_adaptation, plot_along_axis, plot_scores
    from .tasks.axis import family_axis

    source = _default_source(args.store, Path("leaderboards"))
    records = load_records(source)
    if args.submissions is not None:
        from .bench.integrity import DEFAULT_LEDGER, load_key

        records += load_submission_records(args.submissions, key=load_key(),  # the vouched-for ones only
                                           ledger=DEFAULT_LEDGER if DEFAULT_LEDGER.exists() else None)
    boards = build_boards(records)
    if args.family:
        boards = {f: b for f, b in boards.items() if f in set(args.family)}
    if not boards:
        raise ValueError(f"no records to plot in {source}")
    kinds = {"scores": plot_scores, "adaptation": plot_adaptation, "along": plot_along_axis}
    wanted = ["along" if k == "aoi-vs-n" else k for k in args.kind]
    for family, sections in boards.items():
        for board in sections:
            for kind in (wanted if wanted != ["all"] else list(kinds)):
                if kind == "along" and family_axis(family) is None:
                    if wanted != ["all"]:
                        print(f"{family}: a single variant, no axis to plot along", file=sys.stderr)
                    continue
                path = kinds[kind](board, args.out / family / f"{kind}_{board.slug}.png")
                print(path)
    return 0


def add_plot_command(subparsers: Any) -> None:
    p = subparsers.add_parser("plot", help="draw the leaderboard's plots only",
                              description="Draw the scores, adaptation-curve and along-the-axis plots of every family.")
    p.add_argument("--store", default=None, help="results store, JSON file or leaderboard folder (default: "
                                                 "runs/results.sqlite if it exists, else leaderboards/)")
    p.add_argument("--submissions", type=Path, default=None, help="also plot the submissions in this folder")
    p.add_argument("--out", type=Path, default=Path("plots"), help="output folder (default: plots)")
    p.add_argument("--family", nargs="+", default=None, help="only these families")
    p.add_argument("--kind", nargs="+", choices=("all", "scores", "adaptation", "along", "aoi-vs-n"),
                   default=["all"], help="which plots (default: all; along: J and AoI against the family's axis, "
                                         "for families of several variants; aoi-vs-n is its old name)")
    p.set_defaults(handler=_plot)


def _render(args: argparse.Namespace) -> int:
    from .bench.plots import render_episode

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
    p = subparsers.add_parser("render", help="run one episode of an agent and save a GIF and a trajectory PNG",
                              description="Run one episode of AGENT on a task and write an animated GIF (and an MP4 "
                                          "when ffmpeg is installed) and a PNG of the whole trajectory.")
    p.add_argument("agent", metavar="AGENT", help="a registered name, path/file.py:Class, package.module:Class or "
                                                  "an entry point")
    _add_layout_arguments(p, task_help="task id, e.g. uavbench/paper-v0", task_required=True)
    p.add_argument("--seed", type=int, default=0, help="seed of the agent's randomness (default: 0)")
    p.add_argument("--out", type=Path, required=True, metavar="DIR", help="output folder")
    p.add_argument("--fps", type=int, default=10, help="frames per second of the animation (default: 10)")
    p.add_argument("--max-frames", type=int, default=100, help="at most this many frames (default: 100)")
    p.add_argument("--no-mp4", action="store_true", help="no MP4 even if ffmpeg is installed")
    p.set_defaults(handler=_render)


def _add_layout_arguments(p: Any, *, task_help: str, task_required: bool) -> None:
    """--task, --split, --index, --phase: which layout of which task an episode runs on."""
    p.add_argument("--task", required=task_required, default=None, metavar="ID", help=task_help)
    p.add_argument("--split", choices=("train", "test"), default="test", help="which split (default: test)")
    p.add_argument("--index", type=int, default=0, help="index within the split (default: 0)")
    p.add_argument("--phase", choices=("before", "after"), default="after", help="layout (default: after the disaster)")


# uavbench evaluate -------------------------------------------------------------------------------
def _evaluate(args: argparse.Namespace) -> int:
    from .agents import evaluate
    from .agents.checkpoint import CheckpointError
    from .agents.saved import load_saved_agent
    from .bench.records import eval_seed

    try:
        agent = load_saved_agent(args.checkpoint)
    except CheckpointError as exc:
        raise ValueError(str(exc)) from None
    provenance = args.checkpoint / "provenance.json"
    meta = json.loads(provenance.read_text()) if provenance.is_file() else {}
    task = args.task or meta.get("task_id")
    if not task:
        raise ValueError(f"{args.checkpoint} has no provenance.json naming its task: give --task ID")
    train_seed = int(meta.get("seed", 0))
    seed = args.seed if args.seed is not None else eval_seed(train_seed)
    if args.episodes < 1:
        raise ValueError(f"--episodes must be >= 1, got {args.episodes}")
    res = evaluate(agent, task, args.split, args.index, episodes=args.episodes, seed=seed, phase=args.phase,
                   bound=False)
    name = meta.get("agent") or getattr(agent, "name", "") or type(agent).__name__
    summary = {"checkpoint": str(args.checkpoint), "agent": name, "task": task,
               "split": args.split, "index": args.index, "phase": args.phase, "episodes": args.episodes,
               "seed": seed, **{metric: res.mean(metric) for metric in ("J", "time_avg_aoi", "time_max_aoi")},
               "J_per_episode": [float(x) for x in res.J]}
    if args.json:
        print(json.dumps(summary, indent=1))
    else:
        print(f"{summary['agent']} on {task} {args.split} #{args.index} ({args.phase}), {args.episodes} episode(s), "
              f"seed {seed}: J = {summary['J']:.1f}, time-avg AoI {summary['time_avg_aoi']:.1f} s, "
              f"time-max AoI {summary['time_max_aoi']:.1f} s")
    return 0


def add_evaluate_command(subparsers: Any) -> None:
    p = subparsers.add_parser(
        "evaluate", help="evaluate a saved agent (a checkpoint folder) on one task, without training",
        description="Load CHECKPOINT_DIR (written by `uavbench pretrain` or an agent's save) and print its J and AoI "
                    "metrics on one task. The seed defaults to the harness's evaluation seed of the checkpoint's "
                    "training seed, so a zero-shot record is reproduced.")
    p.add_argument("checkpoint", metavar="CHECKPOINT_DIR", type=Path, help="a checkpoint folder")
    _add_layout_arguments(p, task_help="task id (default: the one in provenance.json)", task_required=False)
    p.add_argument("--episodes", type=int, default=8, help="evaluation episodes (default: 8)")
    p.add_argument("--seed", type=int, default=None, help="seed of the agent's randomness (default: the harness's)")
    p.add_argument("--json", action="store_true", help="print JSON (key \"J\": the mean J)")
    p.set_defaults(handler=_evaluate)


# uavbench recheck --------------------------------------------------------------------------------
def _recheck(args: argparse.Namespace) -> int:
    from .bench.recheck import recheck_records, select_records

    if not 0 <= args.rtol < 1:
        raise ValueError(f"--rtol must be in [0, 1), got {args.rtol}")
    try:
        records = select_records(args.paths, agents=args.agents, per_agent=args.per_agent, tier=args.tier)
    except FileNotFoundError as exc:
        raise ValueError(str(exc)) from None
    if not records:
        raise ValueError(f"no finished records to re-check under {', '.join(map(str, args.paths))}"
                         + (f" for {', '.join(args.agents)}" if args.agents else ""))
    print(f"re-running {len(records)} record(s) into a scratch store ...", file=sys.stderr)
    results = recheck_records(records, rtol_learned=args.rtol, workers=args.workers, progress=not args.no_progress)
    head = ["agent", "task", "seed", "tier", "J recorded", "J re-run", "|diff|", "tolerance", "verdict"]
    rows = [r.row() for r in results]
    print("| " + " | ".join(head) + " |\n|" + "---|" * len(head))
    for row in rows:
        print("| " + " | ".join(row) + " |")
    for r in results:
        for problem in r.problems:
            note = " (its code or configuration changed since the record)" if not r.same_code else ""
            print(f"- {problem}{note}")
    failed = [r for r in results if not r.ok and r.same_code]
    print(f"{len(results) - len(failed)} of {len(results)} reproduced (or changed code, said so)", file=sys.stderr)
    return 1 if failed else 0


def add_recheck_command(subparsers: Any) -> None:
    p = subparsers.add_parser(
        "recheck", help="re-run committed records (same agent, task, seed, tier) and compare their scores",
        description="Re-compute records of a leaderboard through the harness, into a scratch store, and compare "
                    "J and the AoI metrics: exactly for agents that do not learn, within --rtol for learned ones "
                    "(docs/protocol.md, Reproducibility). Exit status 1 if a record whose agent code is unchanged "
                    "does not reproduce.")
    p.add_argument("paths", nargs="*", type=Path, default=[Path("leaderboards/paper")],
                   help="record files or folders of them (default: leaderboards/paper)")
    p.add_argument("--agents", nargs="+", default=None, metavar="NAME", help="only these agents")
    p.add_argument("--tier", default=None, help="only records of this tier")
    p.add_argument("--per-agent", type=int, default=1, help="records re-run per agent (default: 1)")
    p.add_argument("--rtol", type=float, default=0.05, help="relative tolerance for learned agents (default: 0.05)")
    p.add_argument("--workers", type=int, default=1, help="worker processes (default: 1)")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.set_defaults(handler=_recheck)


#: Subcommand builders, in the order `uavbench --help` lists them.
COMMANDS: list[Callable[[Any], None]] = [
    add_tasks_command, add_run_command, add_pretrain_command,
    add_submit_command, add_verify_command, add_leaderboard_command, add_plot_command, add_render_command,
    add_evaluate_command, add_recheck_command,
]


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="uavbench", description="UAV fresh-data-collection (AoI) benchmark.")
    subparsers = parser.add_subparsers(dest="command", metavar="COMMAND")
    for add in COMMANDS:
        add(subparsers)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Run the `uavbench` command with `argv` (default: sys.argv[1:]); returns the exit status."""
    parser = build_parser()
    args = parser.parse_args(argv)
    handler = getattr(args, "handler", None)
    if handler is None:
        parser.print_help()
        return 2
    try:
        return int(handler(args) or 0)
    except ValueError as exc:
        print(f"uavbench: error: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
