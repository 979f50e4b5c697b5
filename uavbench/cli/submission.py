"""`uavbench submit` (a third-party agent scored in the sandbox and filed) and `uavbench verify` (re-run, checked)."""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

from .checks import (EXISTING_PATH, INDEX, NAME, NON_NEGATIVE_FLOAT, POSITIVE_FLOAT, POSITIVE_INT, SEED, agents_arg,
                     indices_arg, tasks_arg, tier_arg)

__all__ = ["add_submit_command", "add_verify_command", "add_integrity_args", "signing_key"]


def signing_key(args: argparse.Namespace) -> bytes | None:
    """The maintainer's signing key: --key-file, else the environment's (results/integrity.py)."""
    from ..bench.results.integrity import load_key

    return load_key(args.key_file)


def _submit(args: argparse.Namespace) -> int:
    from ..bench.submission.request import SubmitRequest, limits_for
    from ..bench.submission.submit import submit

    request = SubmitRequest(
        args.agent, args.name, tier=args.tier, tasks=tuple(args.tasks or ()), seeds=args.seeds, indices=args.indices,
        out_dir=args.out, store=args.store, run_timeout_s=args.run_timeout, force=args.force,
        render=not args.no_render, keep_run_dir=args.keep_run, sandbox=args.sandbox, ledger=args.ledger,
        key=signing_key(args),
        limits=limits_for(args.tier, memory_mb=args.memory_mb, timeout_s=args.timeout, cpu_s=args.cpu_s,
                          disk_mb=args.disk_mb))
    sub = submit(request)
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
    whole = str(enf.get("memory") or "")
    memory = "for the whole sandbox (cgroup)" if whole.startswith("cgroup") else "per process only (no cgroup)"
    print(f"  sandbox  {meta['sandbox']['wall_s']:.1f} s; {confined}; "
          f"memory {meta['limits']['memory_mb']} MiB {memory}, "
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


class _NoExecutor(argparse.Action):
    """`--executor` is not an option of submit: a clear error instead of one that is recorded and ignored."""

    def __call__(self, parser: argparse.ArgumentParser, namespace: argparse.Namespace, values: Any,
                 option_string: str | None = None) -> None:
        parser.error("--executor is not an option of submit: every job's agent runs in a sandboxed process of its "
                     "own, with the per-phase timeout (--run-timeout) kept by the harness (docs/submit.md); "
                     "`uavbench run --executor` chooses where reference agents run")


def add_submit_command(subparsers: Any) -> None:
    """`uavbench submit AGENT --name NAME`."""
    p = subparsers.add_parser(
        "submit", help="run a third-party agent in the sandbox and file it on the leaderboard",
        description="Run the protocol on AGENT, the agent in a sandboxed process (bubblewrap: own pid and network "
                    "namespaces, a read-only host, a size-capped run folder, a process cap; Landlock where bubblewrap "
                    "cannot run, said so; memory, CPU and wall-clock limits) and its evaluations and scores in this "
                    "one, write leaderboards/submissions/NAME/, record the scores in the ledger and "
                    "re-render the leaderboard. Exit status: 0 all runs ok, 1 filed with failed runs, 2 rejected. "
                    "See docs/submit.md.")
    p.add_argument("agent", metavar="AGENT", help="path/to/file.py:Class, package.module:Class or an entry point name")
    p.add_argument("--name", required=True, type=NAME, help="the submission's name (letters, digits, '.', '_', '-')")
    p.add_argument("--tier", default="quick", help="budget tier: smoke, quick, standard, paper (default: quick)")
    p.add_argument("--tasks", nargs="+", metavar="ID", default=None, help="task variants (default: uavbench/paper-v0)")
    p.add_argument("--seeds", nargs="+", type=SEED, default=None, help="training seeds (default: the tier's)")
    p.add_argument("--indices", nargs="+", type=INDEX, default=None, help="test task indices (default: the tier's)")
    p.add_argument("--out", type=Path, default=Path("leaderboards"), help="leaderboard folder (default: leaderboards)")
    p.add_argument("--store", type=EXISTING_PATH, default=None,
                   help="reference results to render with (default: runs/results.sqlite if it exists, else the "
                        "leaderboard folder's records); only read")
    p.add_argument("--memory-mb", type=POSITIVE_INT, default=None,
                   help="address-space limit of the sandbox, MiB (default: the tier's, 4096 for smoke and quick)")
    p.add_argument("--timeout", type=POSITIVE_FLOAT, default=None,
                   help="wall-clock limit of the sandbox, s (default: the tier's, 3600 for quick)")
    p.add_argument("--disk-mb", type=POSITIVE_INT, default=None, help="size of the run folder (a tmpfs with bwrap), MiB "
                                                             "(default: 512)")
    p.add_argument("--cpu-s", type=POSITIVE_INT, default=None, help="CPU-time limit, s (default: twice --timeout)")
    p.add_argument("--run-timeout", type=POSITIVE_FLOAT, default=None,
                   help="seconds one phase of the agent may take (default: --timeout)")
    p.add_argument("--executor", action=_NoExecutor, nargs="?", help=argparse.SUPPRESS)
    p.add_argument("--force", action="store_true", help="replace a submission of the same name")
    p.add_argument("--no-render", action="store_true", help="do not re-render the leaderboard")
    p.add_argument("--keep-run", action="store_true",
                   help="keep the regular files of the sandbox's run folder (capped, no links) in run-files/")
    add_integrity_args(p)
    p.set_defaults(handler=_submit, checks=[agents_arg("agent", "AGENT"), tier_arg("tier"), tasks_arg("tasks"),
                                            indices_arg("indices", "tasks")])


def add_integrity_args(p: argparse.ArgumentParser, *, sandbox: bool = True) -> None:
    """--sandbox (unless `sandbox` is false), --ledger and --key-file."""
    """--ledger and --key-file (what vouches for a submission's scores) and --sandbox."""
    if sandbox:
        p.add_argument("--sandbox", choices=("auto", "bwrap", "landlock"), default="auto",
                       help="auto: bubblewrap where it works, else Landlock (said in the metadata); bwrap: refuse "
                            "to run without it")
    p.add_argument("--ledger", default=None,
                   help="the harness's record of submissions (default: submissions.sqlite beside the store, "
                        "runs/submissions.sqlite)")
    p.add_argument("--key-file", type=EXISTING_PATH, default=None,
                   help="the maintainer's signing key (default: $UAVBENCH_SIGNING_KEY_FILE or $UAVBENCH_SIGNING_KEY); "
                        "keep it outside every submission")


def _verify(args: argparse.Namespace) -> int:
    from ..bench.submission.verify import verify

    res = verify(args.folder, rtol=args.rtol, rerun=not args.no_rerun, keep_run_dir=args.keep_run,
                 ledger=args.ledger, key=signing_key(args), sandbox=args.sandbox)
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
    """`uavbench verify FOLDER`."""
    p = subparsers.add_parser(
        "verify", help="re-run a submission and check its scores and results hash",
        description="Check a submission folder: the sha256 of its results and of its agent's source, the ledger's "
                    "record of it or the maintainer's signature, then re-run it in the sandbox under the tier's limits "
                    "(never the ones metadata.json claims) and compare the scores (exactly; within --rtol, default "
                    "1e-6, for agents that learn). Exit status 0 when it is reproduced, 1 when rejected.")
    p.add_argument("folder", metavar="FOLDER", type=EXISTING_PATH, help="leaderboards/submissions/NAME")
    p.add_argument("--rtol", type=NON_NEGATIVE_FLOAT, default=None, help="relative tolerance on the scores (default: see above)")
    p.add_argument("--no-rerun", action="store_true",
                   help="no re-run: check the results against the ledger or the maintainer's signature (and say "
                        "what was not checked)")
    p.add_argument("--keep-run", action="store_true", help="keep the re-run's folder (inside FOLDER)")
    add_integrity_args(p)
    p.set_defaults(handler=_verify)
