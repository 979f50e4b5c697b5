"""Third-party submissions: `submit` scores an agent kept in the sandbox and files it; `verify` re-runs it.

    >>> from uavbench.bench.submission.submit import submit
    >>> from uavbench.bench.submission.verify import verify
    >>> sub = submit("examples/nearest_stale_agent.py:NearestStaleAgent", "nearest-stale", tier="smoke")
    >>> # the same: submit(SubmitRequest("examples/...:NearestStaleAgent", "nearest-stale", tier="smoke"))
    >>> sub.status, sub.folder                  # "accepted", leaderboards/submissions/nearest-stale
    >>> verify(sub.folder).ok                   # True: the scores are reproduced, the hash matches

A submission folder `leaderboards/submissions/<NAME>/` holds

    metadata.json   who and what: the agent reference, the sha256 of its source, tier, tasks,
                    seeds, limits, the sandbox that ran it, versions, the run records ("results"),
                    "results_sha256" (the sha256 of their canonical JSON) and, with a maintainer's
                    key, "signature" (integrity.py)
    agent/<file>    a copy of the agent's source file (file references), the one that was run
    logs/           the sandbox's stdout and stderr, as the harness captured them (capped)

Nothing else is published: what the agent leaves in its run folder is not (with bwrap that
folder is a tmpfs gone with its process). The records are also kept in the harness's ledger
(integrity.py, outside the submission folder), which the leaderboard ranks them from.
The agent runs in a sandboxed process; the protocol, every evaluation episode (the curve
points and the final evaluation), the scores and the records are made in this process
(split.py), so the agent's code cannot forge them. What happens to bad submissions (docs/submit.md):

    the agent cannot be loaded (import error, not an Agent, unknown name)  rejected, nothing filed
    it writes outside its run folder (seen by the after-check)              rejected, nothing filed
    act raises, returns a wrong shape or dtype, NaN or out-of-range actions a failed run (reason: the error,
                                                                            found by the harness's own check)
    its process dies (a signal, os._exit) or breaks the channel             a failed run (reason: the crash)
    a phase hangs past the per-phase timeout, or the sandbox past its own   a failed run (reason: the timeout)
    it allocates past the memory limit                                      a failed run (MemoryError)
    it steps past its budget                                                a violation run (reason: the budget)
    the results in metadata.json were edited                                not ranked; `verify` rejects it
                                                                            (hash, ledger or signature mismatch)

A failed or violation run is filed with the submission and counted under "failures" on the
leaderboard. The reference results store is only ever read.
"""

from __future__ import annotations

import json
import shutil
import tempfile
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Mapping, Sequence

from ..results.integrity import Ledger, ledger_beside, load_key, results_sha256, sign
from .logcap import LOG_CAP_BYTES, read_capped
from .request import DEFAULT_TASKS, SubmitRequest
from .sandbox import SandboxResult, harness_dir
from .sources import copy_regular_files, entry_point_file, module_file, sha256_file, split_file_ref
from .split import run_split

__all__ = ["Submission", "SubmitRequest", "submit", "DEFAULT_TASKS", "SUBMISSION_FORMAT", "BUDGET_NOTE",
           "KEEP_RUN_CAP_BYTES"]

SUBMISSION_FORMAT = 1


#: What the leaderboard and metadata.json say of a submission's training budget.
BUDGET_NOTE = ("self-reported: pre-training and adaptation steps are counted in the agent's own process, "
               "which the agent controls")


#: The most `keep_run_dir` copies of the files an agent left in its run folder (regular files only).
KEEP_RUN_CAP_BYTES = 16 * 1024 * 1024


@dataclass
class Submission:
    """What `submit` did."""

    name: str
    status: str
    """"accepted" (filed; some runs may have failed) or "rejected" (nothing filed)."""
    reason: str
    folder: Path
    metadata: dict[str, Any]
    records: list[dict[str, Any]]
    sandbox: SandboxResult | None = None
    rendered: list[Path] = field(default_factory=list)

    @property
    def failures(self) -> list[dict[str, Any]]:
        return [r for r in self.records if r.get("status") != "ok"]


def _repo_relative(path: Path) -> str:
    path = path.resolve()
    for base in (Path.cwd(), Path(__file__).resolve().parents[3]):
        try:
            return str(path.relative_to(base.resolve()))
        except ValueError:
            continue
    return str(path)


def _summary(records: Sequence[Mapping[str, Any]]) -> dict[str, Any]:
    ok = [r for r in records if r.get("status") == "ok"]
    js = [float(r["metrics"]["J"]) for r in ok if (r.get("metrics") or {}).get("J") is not None]
    return {"runs": len(records), "ok": len(ok), "failed": sum(r.get("status") == "failed" for r in records),
            "violation": sum(r.get("status") == "violation" for r in records),
            "mean_J": sum(js) / len(js) if js else None,
            "failures": [f"{r.get('task_id')}[{r.get('index')}] seed {r.get('seed')}: {r.get('status')}: "
                         f"{r.get('reason')}" for r in records if r.get("status") != "ok"]}


def submit(request: SubmitRequest | str, name: str | None = None, **options: Any) -> Submission:
    """Run the agent of `request` on its tasks under its tier in the sandbox and file it as a submission.

    `request` is a `SubmitRequest`, or its `agent_ref` with `name` and the request's other fields as
    keywords (`submit(ref, "my-agent", tier="smoke")`). The reference store is only read; the records
    are kept in the ledger and, with a key, signed. A name already filed is an error unless `force`.
    """
    if not isinstance(request, SubmitRequest):
        request = SubmitRequest(request, name, **options)  # type: ignore[arg-type]
    elif name is not None or options:
        raise TypeError("give a SubmitRequest or an agent reference with its options, not both")
    request = request.checked()
    from ..report.sources import SUBMISSIONS_DIR

    folder = request.out_dir / SUBMISSIONS_DIR / request.name
    if (folder / "metadata.json").exists() and not request.force:
        raise ValueError(f"submission {request.name!r} already exists at {folder}; choose another name or pass "
                         "force=True")
    staging = Path(tempfile.mkdtemp(prefix=f".{request.name}-", dir=_mkdir(request.out_dir / SUBMISSIONS_DIR)))
    try:
        return _file(request, folder, staging)
    finally:
        shutil.rmtree(staging, ignore_errors=True)


def _mkdir(path: Path) -> Path:
    path.mkdir(parents=True, exist_ok=True)
    return path


def _resolve_agent(agent_ref: str, staging: Path) -> tuple[str, dict[str, Any], list[str], str | None]:
    """(the ref to run, source info for the metadata, extra PYTHONPATH entries, error)."""
    info: dict[str, Any] = {"agent_ref": agent_ref}
    file_ref = split_file_ref(agent_ref)
    extra = [] if file_ref is not None else [str(Path.cwd())]  # a module is importable from here
    if file_ref is not None:
        path, attr = file_ref
        if not path.is_file():
            return agent_ref, info, extra, f"agent file {str(path)!r} does not exist"
        copy = _mkdir(staging / "agent") / path.name
        shutil.copyfile(path, copy)
        copy.chmod(0o644)  # readable by the sandbox's own uid (bwrap under root)
        (staging / "agent").chmod(0o755)
        extra.insert(0, str(path.resolve().parent))  # its sibling modules, read-only
        info.update(agent_file=_repo_relative(path), agent_sha256=sha256_file(path), agent_kind="file",
                    agent_copy=f"agent/{path.name}", agent_attr=attr)
        # run the archived copy, by a path relative to the run folder (machine-independent run ids)
        return f"../agent/{path.name}:{attr}", info, extra, None
    if ":" in agent_ref:
        src = module_file(agent_ref, extra)
        info.update(agent_kind="module", agent_file=_repo_relative(src) if src else None,
                    agent_sha256=sha256_file(src) if src else None)
        return agent_ref, info, extra, None
    src, value = entry_point_file(agent_ref)
    info.update(agent_kind="entry_point" if value else "registered", agent_entry_point=value or None,
                agent_file=_repo_relative(src) if src else None, agent_sha256=sha256_file(src) if src else None)
    return agent_ref, info, extra, None


def _watch_list(out: Path, store: Any, agent_info: Mapping[str, Any]) -> list[Path]:
    watch = [out]
    if isinstance(store, (str, Path)) and Path(store).exists():
        p = Path(store)
        watch += [p] if p.is_dir() else [p, p.with_name(p.name + "-wal")]
    if agent_info.get("agent_file"):
        f = Path(agent_info["agent_file"])
        if f.exists():
            watch.append(f)
    return watch


def _file(request: SubmitRequest, folder: Path, staging: Path) -> Submission:
    """Run a checked request in the sandbox and file what it made (or say why it was rejected)."""
    from ..protocol.tiers import get_tier
    from ..results.provenance import git_commit, manifest_hash, package_versions, utc_now
    from ..results.records import PROTOCOL

    name, tasks, indices, seeds, out = request.name, list(request.tasks), request.indices, request.seeds, request.out_dir
    tier_obj, limits = get_tier(request.tier), request.limits
    assert limits is not None and request.run_timeout_s is not None, "checked() fills them"
    key = request.key if request.key is not None else load_key()
    store = request.store
    run_ref, info, extra, error = _resolve_agent(request.agent_ref, staging)
    if error:
        return Submission(name, "rejected", error, folder, {}, [])
    if store is None:
        from ..results.store import DEFAULT_STORE

        store = DEFAULT_STORE if Path(DEFAULT_STORE).exists() else None
    run_dir = _mkdir(staging / "run")
    ledger_path = request.ledger if request.ledger is not None else ledger_beside(store)
    run = run_split(run_ref, tasks, tier_obj.name, run_dir=run_dir, limits=limits, run_timeout_s=request.run_timeout_s,
                    seeds=seeds, indices=indices, extra_paths=extra, watch=_watch_list(out, store, info) + [ledger_path],
                    sandbox=request.sandbox)
    res, records, load_error = run.sandbox, run.records, run.load_error
    _keep_logs(harness_dir(run_dir), staging / "logs")
    if load_error is not None:
        reason = f"the agent could not be loaded: {load_error['type']}: {load_error['message']}"
        return Submission(name, "rejected", reason, folder, {}, [], res)
    if res.outside_writes:
        reason = (f"the agent wrote outside its run folder ({len(res.outside_writes)} path(s)): "
                  + "; ".join(res.outside_writes[:5]))
        return Submission(name, "rejected", reason, folder, {}, records, res)
    agent = (res.output or {}).get("agent") or {}
    # the copy was run under a path relative to the run folder; show the given reference
    meta = {
        "format": SUBMISSION_FORMAT,
        "name": name,
        "status": "accepted",
        "submitted_at": utc_now(),
        **info,
        "agent_run_ref": run_ref,
        "agent": {"name": agent.get("name"), "privileged": agent.get("privileged"), "learned": agent.get("learned")},
        "protocol": PROTOCOL,
        "tier": tier_obj.name,
        "budgets": {"pretrain_steps": tier_obj.pretrain_steps, "adapt_steps": tier_obj.adapt_steps,
                    "eval_episodes": tier_obj.eval_episodes, "test_tasks": tier_obj.test_tasks,
                    "curve_points": tier_obj.curve_points},
        "tasks": list(tasks),
        "indices": None if indices is None else list(indices),
        "seeds": sorted({int(r["seed"]) for r in records}) if seeds is None else [int(s) for s in seeds],
        "limits": {"memory_mb": limits.memory_mb, "timeout_s": limits.timeout_s, "cpu_s": limits.cpu_limit_s,
                   "file_size_mb": limits.file_size_mb, "disk_mb": limits.disk_mb,
                   "max_processes": limits.max_processes, "run_timeout_s": request.run_timeout_s},
        "sandbox": {"kind": res.enforcement.get("sandbox", "landlock"), "status": res.status, "reason": res.reason,
                    "wall_s": round(res.wall_s, 3), "enforcement": res.enforcement},
        "training_budget": BUDGET_NOTE,
        "wall_time_over_allowance": _over_allowance(records, tier_obj),
        "versions": package_versions(),
        "git_commit": git_commit(),
        "manifest_hash": manifest_hash(),
        "summary": _summary(records),
        "results": records,
        "results_sha256": results_sha256(records),
    }
    if key is not None:
        meta["signature"] = sign(meta, key)
    (staging / "metadata.json").write_text(json.dumps(meta, indent=1, sort_keys=True, allow_nan=False) + "\n",
                                           encoding="utf-8")
    if request.keep_run_dir:
        copy_regular_files(run_dir, staging / "run-files", KEEP_RUN_CAP_BYTES)
    shutil.rmtree(run_dir, ignore_errors=True)
    shutil.rmtree(harness_dir(run_dir), ignore_errors=True)
    if folder.exists():
        shutil.rmtree(folder)
    shutil.move(str(staging), str(folder))
    folder.chmod(0o755)  # mkdtemp made it private
    staging.mkdir()  # for the caller's cleanup
    with Ledger(ledger_path) as book:
        book.record(name, records, "submit")
    sub = Submission(name, "accepted", "", folder, meta, records, res)
    if request.render:
        from ..report.leaderboard import render_leaderboard

        sub.rendered = render_leaderboard(store if store is not None else out, out, ledger=ledger_path, key=key)
    return sub


def _over_allowance(records: Sequence[Mapping[str, Any]], tier_obj: Any) -> list[str]:
    """The runs whose wall time passed the tier's allowance (`Tier.run_wall_s`), in words."""
    return [f"{r.get('task_id')}[{r.get('index')}] seed {r.get('seed')}: {float(r['wall_s']):.0f} s > "
            f"{tier_obj.run_wall_s:g} s" for r in records
            if isinstance(r.get("wall_s"), (int, float)) and float(r["wall_s"]) > tier_obj.run_wall_s]


def _keep_logs(own: Path, logs: Path) -> None:
    """Publish the harness's own captures of the agent's stdout and stderr: regular files, capped, no links."""
    logs.mkdir(parents=True, exist_ok=True)
    for name in ("stdout.log", "stderr.log"):
        data = read_capped(own / name, LOG_CAP_BYTES + 4096)
        if data is not None:
            (logs / name).write_bytes(data)
