"""Third-party submissions: `submit` scores an agent kept in the sandbox and files it; `verify` re-runs it.

    >>> from uavbench.bench.submission.submit import submit, verify
    >>> sub = submit("examples/nearest_stale_agent.py:NearestStaleAgent", name="nearest-stale", tier="smoke")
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

import hashlib
import json
import math
import os
import re
import shutil
import tempfile
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Mapping, Sequence

from ..results.integrity import Ledger, check_signature, ledger_beside, load_key, sign, standing
from .logcap import LOG_CAP_BYTES, read_capped
from .sandbox import Limits, SandboxResult, harness_dir

__all__ = [
    "Submission", "VerifyResult", "submit", "verify", "results_sha256", "canonical_json", "DEFAULT_TASKS",
    "SUBMISSION_FORMAT", "VERIFY_RTOL_LEARNED", "tier_limits", "BUDGET_NOTE", "KEEP_RUN_CAP_BYTES",
]

SUBMISSION_FORMAT = 1
#: The task a submission is scored on when none is given.
DEFAULT_TASKS: tuple[str, ...] = ("uavbench/paper-v0",)
#: Relative tolerance of `verify` on the scores of a learned agent (one that overrides
#: pretrain or adapt) run on the same machine and versions; other agents must match exactly.
VERIFY_RTOL_LEARNED = 1e-6
#: The record fields `verify` compares (besides the metrics and the curve).
_COMPARED = ("status", "privileged", "pretrain_steps_used", "adapt_steps_used")
_NAME = re.compile(r"^[A-Za-z0-9][A-Za-z0-9_.\-]{0,63}$")
#: What the leaderboard and metadata.json say of a submission's training budget.
BUDGET_NOTE = ("self-reported: pre-training and adaptation steps are counted in the agent's own process, "
               "which the agent controls")
#: The most `keep_run_dir` copies of the files an agent left in its run folder (regular files only).
KEEP_RUN_CAP_BYTES = 16 * 1024 * 1024


def tier_limits(tier: str) -> Limits:
    """The sandbox limits of a tier: what `submit` uses by default and `verify` always re-runs under."""
    from ..protocol.tiers import get_tier

    t = get_tier(tier)
    return Limits(memory_mb=t.memory_mb, timeout_s=t.timeout_s)


def canonical_json(value: Any) -> bytes:
    """The canonical JSON bytes of `value`: sorted keys, no spaces, UTF-8, no NaN."""
    return json.dumps(value, sort_keys=True, separators=(",", ":"), ensure_ascii=False, allow_nan=False).encode("utf-8")


def results_sha256(results: Sequence[Mapping[str, Any]]) -> str:
    """sha256 hex of the canonical JSON of a submission's results (its list of run records)."""
    return hashlib.sha256(canonical_json(list(results))).hexdigest()


def _sha256_file(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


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


@dataclass
class VerifyResult:
    """What `verify` found."""

    ok: bool
    reasons: list[str]
    """Why it was rejected (empty when ok)."""
    warnings: list[str]
    compared: int
    """Runs whose scores were compared."""
    rtol: float
    records: list[dict[str, Any]] = field(default_factory=list)
    checked: list[str] = field(default_factory=list)
    """What was checked, in words."""
    unchecked: list[str] = field(default_factory=list)
    """What was not checked (e.g. no re-run: the scores' reproduction), in words."""
    limits: Limits | None = None
    """The limits the re-run ran under (the tier's unless given)."""


# The agent ------------------------------------------------------------------------------------
def _split_file_ref(ref: str) -> tuple[Path, str] | None:
    """(path, attribute) of a 'path/to/file.py:Class' reference, None for other forms."""
    if ":" not in ref:
        return None
    left, _, attr = ref.rpartition(":")
    if left.endswith(".py") or "/" in left or "\\" in left:
        return Path(left).expanduser(), attr
    return None


def _module_file(ref: str, extra_paths: Sequence[str]) -> Path | None:
    """The source file of a 'package.module:Class' reference, found on the path without importing
    anything (not even its parent packages: their code is the agent's, and runs only in the sandbox)."""
    import sys
    from importlib.machinery import PathFinder

    module = ref.rpartition(":")[0] if ":" in ref else ""
    if not module:
        return None
    search: list[str] | None = [*extra_paths, *sys.path]
    spec = None
    for depth, part in enumerate(module.split(".")):
        name = ".".join(module.split(".")[: depth + 1])
        if search is None:
            return None
        try:
            spec = PathFinder.find_spec(name, list(search))
        except (ImportError, ValueError):
            return None
        if spec is None:
            return None
        search = list(spec.submodule_search_locations) if spec.submodule_search_locations is not None else None
    return Path(spec.origin) if spec is not None and spec.origin and Path(spec.origin).is_file() else None


def _entry_point_file(ref: str) -> tuple[Path | None, str]:
    from importlib import metadata

    from ..protocol.loading import ENTRY_POINT_GROUP

    for ep in metadata.entry_points(group=ENTRY_POINT_GROUP):
        if ep.name == ref:
            return _module_file(ep.value, []), ep.value
    return None, ""


# Running ------------------------------------------------------------------------------------
def _run(agent_ref: str, tasks: Sequence[str], tier: str, seeds: Sequence[int] | None, run_dir: Path,
         limits: Limits, run_timeout_s: float, executor: str, watch: Sequence[Path], extra_paths: Sequence[str],
         indices: Sequence[int] | None, sandbox: str = "auto"
         ) -> tuple[SandboxResult, list[dict[str, Any]], dict[str, Any] | None]:
    """Run the protocol on the agent, the agent in the sandbox and the scoring here (split.py):
    (sandbox result, records, load error or None). `executor` is recorded only: every job's
    agent runs in a sandboxed process of its own, with the per-phase timeout kept here."""
    from .split import run_split

    run = run_split(agent_ref, tasks, tier, run_dir=run_dir, limits=limits, run_timeout_s=run_timeout_s,
                    seeds=seeds, indices=indices, extra_paths=extra_paths, watch=watch, sandbox=sandbox)
    return run.sandbox, run.records, run.load_error


# submit -------------------------------------------------------------------------------------
def _repo_relative(path: Path) -> str:
    path = path.resolve()
    for base in (Path.cwd(), Path(__file__).resolve().parents[2]):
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


def submit(
    agent_ref: str,
    name: str,
    *,
    tier: str = "quick",
    tasks: Sequence[str] | None = None,
    seeds: Sequence[int] | None = None,
    indices: Sequence[int] | None = None,
    out_dir: str | Path = "leaderboards",
    store: Any = None,
    limits: Limits | None = None,
    run_timeout_s: float | None = None,
    executor: str = "local",
    force: bool = False,
    render: bool = True,
    keep_run_dir: bool = False,
    sandbox: str = "auto",
    ledger: str | Path | None = None,
    key: bytes | None = None,
) -> Submission:
    """Run `agent_ref` on `tasks` under `tier` in the sandbox and file it as submission `name`.

    `agent_ref`: 'path/to/file.py:Class', 'package.module:Class' or an entry point name.
    `store`: the reference results (a store, its path, or a leaderboard folder) the leaderboard
    is re-rendered from; it is only read (default: `runs/results.sqlite` if it exists, else the
    records already in `out_dir`). `limits`: the sandbox's memory, CPU and wall-clock limits
    (default: the tier's, `tier_limits`); `run_timeout_s` is the harness's per-phase timeout inside
    it (default: the wall clock). `sandbox`: "auto" (bwrap where it works, else Landlock, saying
    so in the metadata), "bwrap" or "landlock". The records are kept in the ledger `ledger`
    (default: `submissions.sqlite` beside the store) and, with `key` (default: `load_key()`),
    signed. A name already filed is an error unless `force`.
    """
    from ...tasks import task_spec
    from ..protocol.tiers import get_tier

    if not isinstance(name, str) or not _NAME.match(name):
        raise ValueError(f"submission name must be 1-64 letters, digits, '.', '_' or '-' (not first), got {name!r}")
    tier_obj = get_tier(tier)
    tasks = list(tasks) if tasks else list(DEFAULT_TASKS)
    for task_id in tasks:
        task_spec(task_id)  # unknown ids: a ValueError with close matches
    from .sandbox import choose_sandbox

    choose_sandbox(sandbox)  # "bwrap" where it cannot run: refused before anything is made
    if isinstance(store, (str, Path)) and not Path(store).exists():
        raise ValueError(f"no results store, JSON file or leaderboard folder at {store} (--store is only read)")
    limits = limits or tier_limits(tier_obj.name)
    run_timeout_s = float(run_timeout_s if run_timeout_s is not None else limits.timeout_s)
    out = Path(out_dir)
    from ..report.leaderboard import SUBMISSIONS_DIR

    folder = out / SUBMISSIONS_DIR / name
    if (folder / "metadata.json").exists() and not force:
        raise ValueError(f"submission {name!r} already exists at {folder}; choose another name or pass force=True")
    staging = Path(tempfile.mkdtemp(prefix=f".{name}-", dir=_mkdir(out / SUBMISSIONS_DIR)))
    try:
        return _submit(agent_ref, name, tier_obj, tasks, seeds, indices, out, folder, staging, store, limits,
                       run_timeout_s, executor, render, keep_run_dir, sandbox, ledger,
                       key if key is not None else load_key())
    finally:
        shutil.rmtree(staging, ignore_errors=True)


def _mkdir(path: Path) -> Path:
    path.mkdir(parents=True, exist_ok=True)
    return path


def _resolve_agent(agent_ref: str, staging: Path) -> tuple[str, dict[str, Any], list[str], str | None]:
    """(the ref to run, source info for the metadata, extra PYTHONPATH entries, error)."""
    info: dict[str, Any] = {"agent_ref": agent_ref}
    file_ref = _split_file_ref(agent_ref)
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
        info.update(agent_file=_repo_relative(path), agent_sha256=_sha256_file(path), agent_kind="file",
                    agent_copy=f"agent/{path.name}", agent_attr=attr)
        # run the archived copy, by a path relative to the run folder (machine-independent run ids)
        return f"../agent/{path.name}:{attr}", info, extra, None
    if ":" in agent_ref:
        src = _module_file(agent_ref, extra)
        info.update(agent_kind="module", agent_file=_repo_relative(src) if src else None,
                    agent_sha256=_sha256_file(src) if src else None)
        return agent_ref, info, extra, None
    src, value = _entry_point_file(agent_ref)
    info.update(agent_kind="entry_point" if value else "registered", agent_entry_point=value or None,
                agent_file=_repo_relative(src) if src else None, agent_sha256=_sha256_file(src) if src else None)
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


def _submit(agent_ref: str, name: str, tier_obj: Any, tasks: list[str], seeds: Sequence[int] | None,
            indices: Sequence[int] | None, out: Path, folder: Path, staging: Path, store: Any, limits: Limits,
            run_timeout_s: float, executor: str, render: bool, keep_run_dir: bool, sandbox: str,
            ledger: str | Path | None, key: bytes | None) -> Submission:
    from ..results.provenance import git_commit, manifest_hash, package_versions, utc_now
    from ..results.records import PROTOCOL

    run_ref, info, extra, error = _resolve_agent(agent_ref, staging)
    if error:
        return Submission(name, "rejected", error, folder, {}, [])
    if store is None:
        from ..results.store import DEFAULT_STORE

        store = DEFAULT_STORE if Path(DEFAULT_STORE).exists() else None
    run_dir = _mkdir(staging / "run")
    ledger_path = Path(ledger) if ledger is not None else ledger_beside(store)
    res, records, load_error = _run(run_ref, tasks, tier_obj.name, seeds, run_dir, limits, run_timeout_s, executor,
                                    _watch_list(out, store, info) + [ledger_path], extra, indices, sandbox)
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
                   "max_processes": limits.max_processes, "run_timeout_s": run_timeout_s, "executor": executor},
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
    if keep_run_dir:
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
    if render:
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


def copy_regular_files(src: Path, dst: Path, cap_bytes: int) -> list[str]:
    """Copy the regular files under `src` into `dst` up to `cap_bytes` in all, never following a link;
    returns what was left out. For `keep_run_dir`: what an agent left is copied as data, nothing more."""
    import stat

    left_out: list[str] = []
    room = int(cap_bytes)
    for dirpath, dirnames, filenames in os.walk(src, followlinks=False):
        left_out += [str((Path(dirpath) / d).relative_to(src)) for d in dirnames if os.path.islink(Path(dirpath) / d)]
        for fname in sorted(filenames):
            path = Path(dirpath) / fname
            try:
                st = os.lstat(path)
            except OSError:
                continue
            if not stat.S_ISREG(st.st_mode) or st.st_size > room:
                left_out.append(str(path.relative_to(src)))
                continue
            data = read_capped(path, room)
            if data is None:
                left_out.append(str(path.relative_to(src)))
                continue
            target = dst / path.relative_to(src)
            target.parent.mkdir(parents=True, exist_ok=True)
            target.write_bytes(data)
            room -= len(data)
    return left_out


# verify -------------------------------------------------------------------------------------
def _close(a: Any, b: Any, rtol: float, atol: float) -> bool:
    if a is None or b is None:
        return a is None and b is None
    if isinstance(a, (int, float)) and isinstance(b, (int, float)):
        fa, fb = float(a), float(b)
        if math.isnan(fa) or math.isnan(fb):
            return math.isnan(fa) and math.isnan(fb)
        return abs(fa - fb) <= atol + rtol * max(abs(fa), abs(fb))
    return a == b


def _compare(old: Mapping[str, Any], new: Mapping[str, Any], rtol: float, atol: float) -> list[str]:
    where = f"{old.get('task_id')}[{old.get('index')}] seed {old.get('seed')}"
    problems = []
    for key in _COMPARED:
        if not _close(old.get(key), new.get(key), 0.0, 0.0):
            problems.append(f"{where}: {key} {old.get(key)!r} != {new.get(key)!r} (re-run)")
    if old.get("status") == new.get("status") == "ok":
        om, nm = old.get("metrics") or {}, new.get("metrics") or {}
        for key in sorted(set(om) | set(nm)):
            if not _close(om.get(key), nm.get(key), rtol, atol):
                problems.append(f"{where}: metrics.{key} {om.get(key)!r} != {nm.get(key)!r} (re-run)")
        oc, nc = old.get("curve") or [], new.get("curve") or []
        if len(oc) != len(nc) or any(not (_close(a[0], b[0], 0, 0) and _close(a[1], b[1], rtol, atol))
                                     for a, b in zip(oc, nc)):
            problems.append(f"{where}: the adaptation curve differs from the re-run")
    return problems


def verify(
    folder: str | Path,
    *,
    rtol: float | None = None,
    atol: float = 1e-9,
    limits: Limits | None = None,
    rerun: bool = True,
    keep_run_dir: bool = False,
    ledger: str | Path | None = None,
    key: bytes | None = None,
    sandbox: str = "auto",
) -> VerifyResult:
    """Check a submission folder: its results hash, the ledger's record of it or its signature, its
    agent's source, and (with `rerun`) that re-running it reproduces its scores.

    The re-run uses `limits`, default the tier's (`tier_limits`): never the limits metadata.json
    claims. `ledger`: the harness's ledger (default `DEFAULT_LEDGER` where it exists); `key`: the
    maintainer's signing key (default `load_key()`). Without a re-run, a submission that neither
    the ledger nor a valid signature vouches for is rejected: its hash alone proves nothing.
    Scores must match within `rtol` (default: 0 for an agent that overrides neither pretrain
    nor adapt, `VERIFY_RTOL_LEARNED` for a learned one) plus `atol`. Statuses, budget steps used
    and curve steps must match exactly; the reason of a failed run is not compared. A successful
    re-run is recorded in the ledger (the leaderboard may then rank it).
    """
    from ..results.integrity import DEFAULT_LEDGER

    folder = Path(folder)
    meta_path = folder / "metadata.json"
    reasons: list[str] = []
    warnings: list[str] = []
    checked: list[str] = []
    unchecked: list[str] = []
    try:
        meta = json.loads(meta_path.read_text(encoding="utf-8"))
    except (OSError, ValueError, RecursionError) as exc:
        return VerifyResult(False, [f"cannot read {meta_path}: {str(exc)[:300]}"], [], 0, rtol or 0.0)
    results = meta.get("results") if isinstance(meta, dict) else None
    if not isinstance(results, list) or "results_sha256" not in meta:
        return VerifyResult(False, [f"{meta_path} has no results or no results_sha256"], [], 0, rtol or 0.0)
    if meta.get("status") != "accepted":
        reasons.append(f"the submission's status is {meta.get('status')!r}, not 'accepted'")
    try:
        digest = results_sha256(results)
    except (TypeError, ValueError) as exc:
        digest = f"(not computable: {exc})"
    if digest != meta["results_sha256"]:
        reasons.append(f"results hash mismatch: sha256 of the results is {digest}, metadata.json says "
                       f"{meta['results_sha256']} (the results were edited after submission)")
    else:
        checked.append("the results match their results_sha256 (metadata.json is consistent with itself)")
    ledger_path = Path(ledger) if ledger is not None else (DEFAULT_LEDGER if DEFAULT_LEDGER.exists() else None)
    key = key if key is not None else load_key()
    book = Ledger(ledger_path) if ledger_path is not None else None
    try:
        entry = book.get(str(meta.get("name"))) if book is not None else None
        vouched = standing(meta, ledger=book, key=key)
    finally:
        if book is not None:
            book.close()
    sig_ok, sig_why = check_signature(meta, key)
    if entry is not None:
        if entry[0] == digest:
            checked.append(f"the ledger {ledger_path}: the results are the ones it recorded")
        else:
            reasons.append(f"the ledger {ledger_path}: its record of {meta.get('name')!r} has other results (sha256 "
                           f"{entry[0]}): edited after the harness recorded them")
    else:
        unchecked.append("the ledger: " + (f"{ledger_path} has no record of {meta.get('name')!r}" if ledger_path
                                           else "none given (--ledger) and runs/submissions.sqlite does not exist"))
    if sig_ok is True:
        checked.append(f"the maintainer's signature: {sig_why}")
    elif sig_ok is False:
        reasons.append(f"the maintainer's signature: {sig_why}")
    else:
        unchecked.append(f"the maintainer's signature: {sig_why}")
    learned = (meta.get("agent") or {}).get("learned") if isinstance(meta.get("agent"), dict) else None
    tol = float(rtol) if rtol is not None else (0.0 if learned is False else VERIFY_RTOL_LEARNED)
    run_ref = meta.get("agent_run_ref") or meta.get("agent_ref")
    extra: list[str] = [] if meta.get("agent_kind") == "file" else [str(Path.cwd())]
    if meta.get("agent_kind") == "file":
        copy = folder / str(meta.get("agent_copy", ""))
        if not copy.is_file():
            reasons.append(f"the archived agent source {copy} is missing")
        elif _sha256_file(copy) != meta.get("agent_sha256"):
            reasons.append(f"the archived agent source {copy} does not match agent_sha256 (it was edited)")
        else:
            checked.append("the archived agent source matches agent_sha256")
        original = Path(str(meta.get("agent_file") or ""))
        if original.is_file():
            extra.insert(0, str(original.resolve().parent))
            if _sha256_file(original) != meta.get("agent_sha256"):
                warnings.append(f"{original} changed since the submission; the archived copy is re-run")
    elif meta.get("agent_sha256"):
        src = (_module_file(str(run_ref), extra) if meta.get("agent_kind") == "module"
               else _entry_point_file(str(run_ref))[0])
        if src is None or _sha256_file(src) != meta["agent_sha256"]:
            reasons.append(f"the agent's source ({src or meta.get('agent_file')}) is missing or no longer "
                           "matches agent_sha256")
    from ..results.provenance import package_versions

    if meta.get("versions") != package_versions():
        warnings.append(f"versions differ from the submission's ({meta.get('versions')} vs {package_versions()}): "
                        "scores may legitimately differ")
    if not rerun:
        unchecked.append("that the scores are reproduced (no re-run)")
        if not reasons and not vouched.verified:
            reasons.append(f"not verified without a re-run: {vouched.how}; the results hash alone cannot show an "
                           "edited score (it can be recomputed)")
        return VerifyResult(not reasons, reasons, warnings, 0, tol, checked=checked, unchecked=unchecked)
    if reasons:
        return VerifyResult(False, reasons, warnings, 0, tol, checked=checked, unchecked=unchecked)
    try:
        limits = limits or tier_limits(str(meta.get("tier")))
    except ValueError as exc:
        return VerifyResult(False, [str(exc)], warnings, 0, tol, checked=checked, unchecked=unchecked)
    lim = meta.get("limits") if isinstance(meta.get("limits"), dict) else {}
    if lim and (lim.get("memory_mb"), lim.get("timeout_s")) != (limits.memory_mb, limits.timeout_s):
        warnings.append(f"the submission ran under memory {lim.get('memory_mb')} MiB, wall clock "
                        f"{lim.get('timeout_s')} s; the re-run uses the tier's: {limits.memory_mb} MiB, "
                        f"{limits.timeout_s:g} s")
    work = Path(tempfile.mkdtemp(prefix="verify-", dir=folder))
    try:
        if meta.get("agent_kind") == "file":  # the archived copy, at the same place relative to the run folder
            shutil.copytree(folder / "agent", work / "agent")
            (work / "agent").chmod(0o755)
            for f in (work / "agent").iterdir():
                f.chmod(0o644)
        _, records, load_error = _run(
            str(run_ref), meta["tasks"], meta["tier"], meta.get("seeds"), work / "run", limits,
            float(limits.timeout_s), "local", [], extra, meta.get("indices"), sandbox)
    finally:
        if not keep_run_dir:
            shutil.rmtree(work, ignore_errors=True)
    if load_error is not None:
        return VerifyResult(False, [f"the agent could not be loaded: {load_error['type']}: {load_error['message']}"],
                            warnings, 0, tol, checked=checked, unchecked=unchecked, limits=limits)
    old = {(r["task_id"], int(r["index"]), int(r["seed"])): r for r in results}
    new = {(r["task_id"], int(r["index"]), int(r["seed"])): r for r in records}
    for key_ in sorted(set(old) ^ set(new)):
        reasons.append(f"{key_[0]}[{key_[1]}] seed {key_[2]}: in {'the submission' if key_ in old else 'the re-run'} "
                       "only")
    for key_ in sorted(set(old) & set(new)):
        reasons += _compare(old[key_], new[key_], tol, atol)
    if not reasons:
        checked.append(f"{len(set(old) & set(new))} run(s) re-run under the tier's limits and reproduced")
        if ledger_path is not None:
            with Ledger(ledger_path) as book:
                book.record(str(meta.get("name")), records, "verify")
    return VerifyResult(not reasons, reasons, warnings, len(set(old) & set(new)), tol, records, checked=checked,
                        unchecked=unchecked, limits=limits)
