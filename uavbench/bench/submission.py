"""Third-party submissions: `submit` scores an agent kept in the sandbox and files it; `verify` re-runs it.

    >>> from uavbench.bench.submission import submit, verify
    >>> sub = submit("examples/nearest_stale_agent.py:NearestStaleAgent", name="nearest-stale", tier="smoke")
    >>> sub.status, sub.folder                  # "accepted", leaderboards/submissions/nearest-stale
    >>> verify(sub.folder).ok                   # True: the scores are reproduced, the hash matches

A submission folder `leaderboards/submissions/<NAME>/` holds

    metadata.json   who and what: the agent reference, the sha256 of its source, tier, tasks,
                    seeds, limits, versions, the run records ("results") and "results_sha256",
                    the sha256 of the canonical JSON of the results
    agent/<file>    a copy of the agent's source file (file references), the one that was run
    logs/           the sandbox's stdout and stderr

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
    the results in metadata.json were edited                                `verify` rejects it (hash mismatch)

A failed or violation run is filed with the submission and counted under "failures" on the
leaderboard. The reference results store is only ever read.
"""

from __future__ import annotations

import hashlib
import json
import math
import re
import shutil
import tempfile
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Mapping, Sequence

from .sandbox import Limits, SandboxResult

__all__ = [
    "Submission", "VerifyResult", "submit", "verify", "results_sha256", "canonical_json", "DEFAULT_TASKS",
    "SUBMISSION_FORMAT", "VERIFY_RTOL_LEARNED",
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

    from .loading import ENTRY_POINT_GROUP

    for ep in metadata.entry_points(group=ENTRY_POINT_GROUP):
        if ep.name == ref:
            return _module_file(ep.value, []), ep.value
    return None, ""


# Running ------------------------------------------------------------------------------------
def _run(agent_ref: str, tasks: Sequence[str], tier: str, seeds: Sequence[int] | None, run_dir: Path,
         limits: Limits, run_timeout_s: float, executor: str, watch: Sequence[Path], extra_paths: Sequence[str],
         indices: Sequence[int] | None) -> tuple[SandboxResult, list[dict[str, Any]], dict[str, Any] | None]:
    """Run the protocol on the agent, the agent in the sandbox and the scoring here (split.py):
    (sandbox result, records, load error or None). `executor` is recorded only: every job's
    agent runs in a sandboxed process of its own, with the per-phase timeout kept here."""
    from .split import run_split

    run = run_split(agent_ref, tasks, tier, run_dir=run_dir, limits=limits, run_timeout_s=run_timeout_s,
                    seeds=seeds, indices=indices, extra_paths=extra_paths, watch=watch)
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
) -> Submission:
    """Run `agent_ref` on `tasks` under `tier` in the sandbox and file it as submission `name`.

    `agent_ref`: 'path/to/file.py:Class', 'package.module:Class' or an entry point name.
    `store`: the reference results (a store, its path, or a leaderboard folder) the leaderboard
    is re-rendered from; it is only read (default: `runs/results.sqlite` if it exists, else the
    records already in `out_dir`). `limits`: the sandbox's memory, CPU and wall-clock limits;
    `run_timeout_s` is the harness's per-phase timeout inside it (default: the wall clock).
    A name already filed is an error unless `force`.
    """
    from ..tasks import task_spec
    from .tiers import get_tier

    if not isinstance(name, str) or not _NAME.match(name):
        raise ValueError(f"submission name must be 1-64 letters, digits, '.', '_' or '-' (not first), got {name!r}")
    tier_obj = get_tier(tier)
    tasks = list(tasks) if tasks else list(DEFAULT_TASKS)
    for task_id in tasks:
        task_spec(task_id)  # unknown ids: a ValueError with close matches
    limits = limits or Limits()
    run_timeout_s = float(run_timeout_s if run_timeout_s is not None else limits.timeout_s)
    out = Path(out_dir)
    from .leaderboard import SUBMISSIONS_DIR

    folder = out / SUBMISSIONS_DIR / name
    if (folder / "metadata.json").exists() and not force:
        raise ValueError(f"submission {name!r} already exists at {folder}; choose another name or pass force=True")
    staging = Path(tempfile.mkdtemp(prefix=f".{name}-", dir=_mkdir(out / SUBMISSIONS_DIR)))
    try:
        return _submit(agent_ref, name, tier_obj, tasks, seeds, indices, out, folder, staging, store, limits,
                       run_timeout_s, executor, render, keep_run_dir)
    finally:
        shutil.rmtree(staging, ignore_errors=True)


def _mkdir(path: Path) -> Path:
    path.mkdir(parents=True, exist_ok=True)
    return path


def _resolve_agent(agent_ref: str, staging: Path) -> tuple[str, dict[str, Any], list[str], str | None]:
    """(the ref to run, source info for the metadata, extra PYTHONPATH entries, error)."""
    extra = [str(Path.cwd())]
    info: dict[str, Any] = {"agent_ref": agent_ref}
    file_ref = _split_file_ref(agent_ref)
    if file_ref is not None:
        path, attr = file_ref
        if not path.is_file():
            return agent_ref, info, extra, f"agent file {str(path)!r} does not exist"
        copy = _mkdir(staging / "agent") / path.name
        shutil.copy2(path, copy)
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
            run_timeout_s: float, executor: str, render: bool, keep_run_dir: bool) -> Submission:
    from .records import PROTOCOL, git_commit, manifest_hash, package_versions, utc_now

    run_ref, info, extra, error = _resolve_agent(agent_ref, staging)
    if error:
        return Submission(name, "rejected", error, folder, {}, [])
    if store is None:
        from .store import DEFAULT_STORE

        store = DEFAULT_STORE if Path(DEFAULT_STORE).exists() else None
    run_dir = _mkdir(staging / "run")
    res, records, load_error = _run(run_ref, tasks, tier_obj.name, seeds, run_dir, limits, run_timeout_s, executor,
                                    _watch_list(out, store, info), extra, indices)
    _keep_logs(run_dir, staging / "logs")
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
                   "file_size_mb": limits.file_size_mb, "run_timeout_s": run_timeout_s, "executor": executor},
        "sandbox": {"status": res.status, "reason": res.reason, "wall_s": round(res.wall_s, 3),
                    "enforcement": res.enforcement},
        "versions": package_versions(),
        "git_commit": git_commit(),
        "manifest_hash": manifest_hash(),
        "summary": _summary(records),
        "results": records,
        "results_sha256": results_sha256(records),
    }
    (staging / "metadata.json").write_text(json.dumps(meta, indent=1, sort_keys=True, allow_nan=False) + "\n",
                                           encoding="utf-8")
    if not keep_run_dir:
        shutil.rmtree(run_dir, ignore_errors=True)
    if folder.exists():
        shutil.rmtree(folder)
    shutil.move(str(staging), str(folder))
    folder.chmod(0o755)  # mkdtemp made it private
    staging.mkdir()  # for the caller's cleanup
    sub = Submission(name, "accepted", "", folder, meta, records, res)
    if render:
        from .leaderboard import render_leaderboard

        sub.rendered = render_leaderboard(store if store is not None else out, out)
    return sub


def _keep_logs(run_dir: Path, logs: Path) -> None:
    logs.mkdir(parents=True, exist_ok=True)
    for name in ("stdout.log", "stderr.log"):
        if (run_dir / name).exists():
            shutil.copy2(run_dir / name, logs / name)
    for log in (run_dir / "logs").glob("*") if (run_dir / "logs").is_dir() else []:
        if log.is_file():
            shutil.copy2(log, logs / log.name)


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
) -> VerifyResult:
    """Check a submission folder: its results hash, its agent's source, and (with `rerun`) that
    re-running it from its metadata reproduces its scores.

    Scores must match within `rtol` (default: 0 for an agent that overrides neither pretrain
    nor adapt, `VERIFY_RTOL_LEARNED` for a learned one) plus `atol`. Statuses, budget steps used
    and curve steps must match exactly; the reason of a failed run is not compared.
    """
    folder = Path(folder)
    meta_path = folder / "metadata.json"
    reasons: list[str] = []
    warnings: list[str] = []
    try:
        meta = json.loads(meta_path.read_text(encoding="utf-8"))
    except (OSError, json.JSONDecodeError) as exc:
        return VerifyResult(False, [f"cannot read {meta_path}: {exc}"], [], 0, rtol or 0.0)
    results = meta.get("results")
    if not isinstance(results, list) or "results_sha256" not in meta:
        return VerifyResult(False, [f"{meta_path} has no results or no results_sha256"], [], 0, rtol or 0.0)
    if meta.get("status") != "accepted":
        reasons.append(f"the submission's status is {meta.get('status')!r}, not 'accepted'")
    digest = results_sha256(results)
    if digest != meta["results_sha256"]:
        reasons.append(f"results hash mismatch: sha256 of the results is {digest}, metadata.json says "
                       f"{meta['results_sha256']} (the results were edited after submission)")
    learned = (meta.get("agent") or {}).get("learned")
    tol = float(rtol) if rtol is not None else (0.0 if learned is False else VERIFY_RTOL_LEARNED)
    run_ref = meta.get("agent_run_ref") or meta.get("agent_ref")
    extra = [str(Path.cwd())]
    if meta.get("agent_kind") == "file":
        copy = folder / str(meta.get("agent_copy", ""))
        if not copy.is_file():
            reasons.append(f"the archived agent source {copy} is missing")
        elif _sha256_file(copy) != meta.get("agent_sha256"):
            reasons.append(f"the archived agent source {copy} does not match agent_sha256 (it was edited)")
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
    from .records import package_versions

    if meta.get("versions") != package_versions():
        warnings.append(f"versions differ from the submission's ({meta.get('versions')} vs {package_versions()}): "
                        "scores may legitimately differ")
    if reasons or not rerun:
        return VerifyResult(not reasons, reasons, warnings, 0, tol)
    lim = meta.get("limits") or {}
    limits = limits or Limits(memory_mb=int(lim.get("memory_mb", Limits.memory_mb)),
                              timeout_s=float(lim.get("timeout_s", Limits.timeout_s)),
                              cpu_s=lim.get("cpu_s"), file_size_mb=int(lim.get("file_size_mb", Limits.file_size_mb)))
    work = Path(tempfile.mkdtemp(prefix="verify-", dir=folder))
    try:
        if meta.get("agent_kind") == "file":  # the archived copy, at the same place relative to the run folder
            shutil.copytree(folder / "agent", work / "agent")
        _, records, load_error = _run(
            str(run_ref), meta["tasks"], meta["tier"], meta.get("seeds"), work / "run", limits,
            float(lim.get("run_timeout_s", limits.timeout_s)), str(lim.get("executor", "local")), [], extra,
            meta.get("indices"))
    finally:
        if not keep_run_dir:
            shutil.rmtree(work, ignore_errors=True)
    if load_error is not None:
        return VerifyResult(False, [f"the agent could not be loaded: {load_error['type']}: {load_error['message']}"],
                            warnings, 0, tol)
    old = {(r["task_id"], int(r["index"]), int(r["seed"])): r for r in results}
    new = {(r["task_id"], int(r["index"]), int(r["seed"])): r for r in records}
    for key in sorted(set(old) ^ set(new)):
        reasons.append(f"{key[0]}[{key[1]}] seed {key[2]}: in {'the submission' if key in old else 'the re-run'} only")
    for key in sorted(set(old) & set(new)):
        reasons += _compare(old[key], new[key], tol, atol)
    return VerifyResult(not reasons, reasons, warnings, len(set(old) & set(new)), tol, records)
