"""`verify`: check a submission folder (its results hash, the ledger or signature, its agent's source) and
re-run it under the tier's limits to see that its scores are reproduced (docs/submit.md)."""

from __future__ import annotations

import json
import math
import shutil
import tempfile
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, Mapping

from ..results.integrity import DEFAULT_LEDGER, Ledger, check_signature, load_key, results_sha256, standing
from ..results.provenance import package_versions
from .request import tier_limits
from .sandbox import Limits
from .sources import entry_point_file, module_file, sha256_file
from .split import run_split

__all__ = ["VerifyResult", "verify", "CHECKS", "VERIFY_RTOL_LEARNED"]

#: Relative tolerance of `verify` on the scores of a learned agent (one that overrides
#: pretrain or adapt) run on the same machine and versions; other agents must match exactly.
VERIFY_RTOL_LEARNED = 1e-6


#: The record fields `verify` compares (besides the metrics and the curve).
_COMPARED = ("status", "privileged", "pretrain_steps_used", "adapt_steps_used")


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


@dataclass
class _Case:
    """What the checks of one `verify` share: the submission, the ledger and key, and what they found."""

    folder: Path
    meta: dict[str, Any]
    digest: str
    ledger_path: Path | None
    key: bytes | None
    rerun: bool
    reasons: list[str] = field(default_factory=list)
    warnings: list[str] = field(default_factory=list)
    checked: list[str] = field(default_factory=list)
    unchecked: list[str] = field(default_factory=list)
    extra: list[str] = field(default_factory=list)
    """PYTHONPATH entries of the re-run (the agent file's folder, or the working directory for a module)."""
    vouched: Any = None
    """What vouches for the results without a re-run (`integrity.standing`)."""


def _check_status(case: _Case) -> None:
    if case.meta.get("status") != "accepted":
        case.reasons.append(f"the submission's status is {case.meta.get('status')!r}, not 'accepted'")


def _check_results_hash(case: _Case) -> None:
    if case.digest != case.meta["results_sha256"]:
        case.reasons.append(f"results hash mismatch: sha256 of the results is {case.digest}, metadata.json says "
                            f"{case.meta['results_sha256']} (the results were edited after submission)")
    else:
        case.checked.append("the results match their results_sha256 (metadata.json is consistent with itself)")


def _check_ledger(case: _Case) -> None:
    name = case.meta.get("name")
    book = Ledger(case.ledger_path) if case.ledger_path is not None else None
    try:
        entry = book.get(str(name)) if book is not None else None
        vouched = standing(case.meta, ledger=book, key=case.key)
    finally:
        if book is not None:
            book.close()
    if entry is not None and entry[0] == case.digest:
        case.checked.append(f"the ledger {case.ledger_path}: the results are the ones it recorded")
    elif entry is not None:
        case.reasons.append(f"the ledger {case.ledger_path}: its record of {name!r} has other results (sha256 "
                            f"{entry[0]}): edited after the harness recorded them")
    else:
        case.unchecked.append("the ledger: " + (f"{case.ledger_path} has no record of {name!r}" if case.ledger_path
                                                else "none given (--ledger) and runs/submissions.sqlite does not exist"))
    case.vouched = vouched


def _check_signature(case: _Case) -> None:
    sig_ok, sig_why = check_signature(case.meta, case.key)
    if sig_ok is True:
        case.checked.append(f"the maintainer's signature: {sig_why}")
    elif sig_ok is False:
        case.reasons.append(f"the maintainer's signature: {sig_why}")
    else:
        case.unchecked.append(f"the maintainer's signature: {sig_why}")


def _check_agent_source(case: _Case) -> None:
    meta = case.meta
    run_ref = meta.get("agent_run_ref") or meta.get("agent_ref")
    case.extra = [] if meta.get("agent_kind") == "file" else [str(Path.cwd())]
    if meta.get("agent_kind") == "file":
        copy = case.folder / str(meta.get("agent_copy", ""))
        if not copy.is_file():
            case.reasons.append(f"the archived agent source {copy} is missing")
        elif sha256_file(copy) != meta.get("agent_sha256"):
            case.reasons.append(f"the archived agent source {copy} does not match agent_sha256 (it was edited)")
        else:
            case.checked.append("the archived agent source matches agent_sha256")
        original = Path(str(meta.get("agent_file") or ""))
        if original.is_file():
            case.extra.insert(0, str(original.resolve().parent))
            if sha256_file(original) != meta.get("agent_sha256"):
                case.warnings.append(f"{original} changed since the submission; the archived copy is re-run")
    elif meta.get("agent_sha256"):
        src = (module_file(str(run_ref), case.extra) if meta.get("agent_kind") == "module"
               else entry_point_file(str(run_ref))[0])
        if src is None or sha256_file(src) != meta["agent_sha256"]:
            case.reasons.append(f"the agent's source ({src or meta.get('agent_file')}) is missing or no longer "
                                "matches agent_sha256")


def _check_versions(case: _Case) -> None:
    if case.meta.get("versions") != package_versions():
        case.warnings.append(f"versions differ from the submission's ({case.meta.get('versions')} vs "
                             f"{package_versions()}): scores may legitimately differ")


def _check_vouched(case: _Case) -> None:
    """Without a re-run, only the ledger or a valid signature vouches for the scores."""
    if case.rerun:
        return
    case.unchecked.append("that the scores are reproduced (no re-run)")
    if not case.reasons and not case.vouched.verified:
        case.reasons.append(f"not verified without a re-run: {case.vouched.how}; the results hash alone cannot "
                            "show an edited score (it can be recomputed)")


#: The checks `verify` makes before any re-run, by name, in order; each adds what it found to the case.
CHECKS: tuple[tuple[str, Callable[[_Case], None]], ...] = (
    ("status", _check_status),
    ("results hash", _check_results_hash),
    ("ledger", _check_ledger),
    ("signature", _check_signature),
    ("agent source", _check_agent_source),
    ("versions", _check_versions),
    ("vouched without a re-run", _check_vouched),
)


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
    agent's source (`CHECKS`), and (with `rerun`) that re-running it reproduces its scores.

    The re-run uses `limits`, default the tier's (`tier_limits`): never the limits metadata.json
    claims. `ledger`: the harness's ledger (default `DEFAULT_LEDGER` where it exists); `key`: the
    maintainer's signing key (default `load_key()`). Without a re-run, a submission that neither
    the ledger nor a valid signature vouches for is rejected: its hash alone proves nothing.
    Scores must match within `rtol` (default: 0 for an agent that overrides neither pretrain
    nor adapt, `VERIFY_RTOL_LEARNED` for a learned one) plus `atol`. Statuses, budget steps used
    and curve steps must match exactly; the reason of a failed run is not compared. A successful
    re-run is recorded in the ledger (the leaderboard may then rank it).
    """
    folder = Path(folder)
    meta_path = folder / "metadata.json"
    try:
        meta = json.loads(meta_path.read_text(encoding="utf-8"))
    except (OSError, ValueError, RecursionError) as exc:
        return VerifyResult(False, [f"cannot read {meta_path}: {str(exc)[:300]}"], [], 0, rtol or 0.0)
    results = meta.get("results") if isinstance(meta, dict) else None
    if not isinstance(results, list) or "results_sha256" not in meta:
        return VerifyResult(False, [f"{meta_path} has no results or no results_sha256"], [], 0, rtol or 0.0)
    try:
        digest = results_sha256(results)
    except (TypeError, ValueError) as exc:
        digest = f"(not computable: {exc})"
    ledger_path = Path(ledger) if ledger is not None else (DEFAULT_LEDGER if DEFAULT_LEDGER.exists() else None)
    case = _Case(folder, meta, digest, ledger_path, key if key is not None else load_key(), rerun)
    for _name, check in CHECKS:
        check(case)
    learned = (meta.get("agent") or {}).get("learned") if isinstance(meta.get("agent"), dict) else None
    tol = float(rtol) if rtol is not None else (0.0 if learned is False else VERIFY_RTOL_LEARNED)

    def result(ok: bool, compared: int = 0, records: list[dict[str, Any]] | None = None,
               used: Limits | None = None) -> VerifyResult:
        return VerifyResult(ok, case.reasons, case.warnings, compared, tol, records or [], checked=case.checked,
                            unchecked=case.unchecked, limits=used)

    if not rerun or case.reasons:
        return result(not case.reasons)
    try:
        limits = limits or tier_limits(str(meta.get("tier")))
    except ValueError as exc:
        case.reasons.append(str(exc))
        return result(False)
    records, load_error = _rerun(case, limits, keep_run_dir, sandbox)
    if load_error is not None:
        case.reasons.append(f"the agent could not be loaded: {load_error['type']}: {load_error['message']}")
        return result(False, used=limits)
    compared = _compare_runs(case, results, records, tol, atol)
    return result(not case.reasons, compared, records, limits)


def _rerun(case: _Case, limits: Limits, keep_run_dir: bool, sandbox: str
           ) -> tuple[list[dict[str, Any]], dict[str, Any] | None]:
    """Re-run the submission in the sandbox under `limits` (the tier's): (records, load error or None)."""
    meta, folder = case.meta, case.folder
    lim = meta.get("limits") if isinstance(meta.get("limits"), dict) else {}
    if lim and (lim.get("memory_mb"), lim.get("timeout_s")) != (limits.memory_mb, limits.timeout_s):
        case.warnings.append(f"the submission ran under memory {lim.get('memory_mb')} MiB, wall clock "
                             f"{lim.get('timeout_s')} s; the re-run uses the tier's: {limits.memory_mb} MiB, "
                             f"{limits.timeout_s:g} s")
    work = Path(tempfile.mkdtemp(prefix="verify-", dir=folder))
    try:
        if meta.get("agent_kind") == "file":  # the archived copy, at the same place relative to the run folder
            shutil.copytree(folder / "agent", work / "agent")
            (work / "agent").chmod(0o755)
            for f in (work / "agent").iterdir():
                f.chmod(0o644)
        run = run_split(str(meta.get("agent_run_ref") or meta.get("agent_ref")), meta["tasks"], meta["tier"],
                        run_dir=work / "run", limits=limits, run_timeout_s=float(limits.timeout_s),
                        seeds=meta.get("seeds"), indices=meta.get("indices"), extra_paths=case.extra, sandbox=sandbox)
    finally:
        if not keep_run_dir:
            shutil.rmtree(work, ignore_errors=True)
    return run.records, run.load_error


def _compare_runs(case: _Case, results: list[dict[str, Any]], records: list[dict[str, Any]], tol: float,
                  atol: float) -> int:
    """Compare the re-run's records with the submission's (reasons for every difference); the runs compared."""
    old = {(r["task_id"], int(r["index"]), int(r["seed"])): r for r in results}
    new = {(r["task_id"], int(r["index"]), int(r["seed"])): r for r in records}
    for key_ in sorted(set(old) ^ set(new)):
        case.reasons.append(f"{key_[0]}[{key_[1]}] seed {key_[2]}: in "
                            f"{'the submission' if key_ in old else 'the re-run'} only")
    for key_ in sorted(set(old) & set(new)):
        case.reasons.extend(_compare(old[key_], new[key_], tol, atol))
    if not case.reasons:
        case.checked.append(f"{len(set(old) & set(new))} run(s) re-run under the tier's limits and reproduced")
        if case.ledger_path is not None:
            with Ledger(case.ledger_path) as book:
                book.record(str(case.meta.get("name")), records, "verify")
    return len(set(old) & set(new))
