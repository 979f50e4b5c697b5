"""`verify`: check a submission folder (its results hash, the ledger or signature, its agent's source) and
re-run it under the tier's limits to see that its scores are reproduced (docs/submit.md)."""

from __future__ import annotations

import json
import math
import shutil
import tempfile
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Mapping

from ..results.integrity import DEFAULT_LEDGER, Ledger, check_signature, load_key, results_sha256, standing
from ..results.provenance import package_versions
from .runs import run_sandboxed, tier_limits
from .sandbox import Limits
from .sources import entry_point_file, module_file, sha256_file

__all__ = ["VerifyResult", "verify", "VERIFY_RTOL_LEARNED"]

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
        elif sha256_file(copy) != meta.get("agent_sha256"):
            reasons.append(f"the archived agent source {copy} does not match agent_sha256 (it was edited)")
        else:
            checked.append("the archived agent source matches agent_sha256")
        original = Path(str(meta.get("agent_file") or ""))
        if original.is_file():
            extra.insert(0, str(original.resolve().parent))
            if sha256_file(original) != meta.get("agent_sha256"):
                warnings.append(f"{original} changed since the submission; the archived copy is re-run")
    elif meta.get("agent_sha256"):
        src = (module_file(str(run_ref), extra) if meta.get("agent_kind") == "module"
               else entry_point_file(str(run_ref))[0])
        if src is None or sha256_file(src) != meta["agent_sha256"]:
            reasons.append(f"the agent's source ({src or meta.get('agent_file')}) is missing or no longer "
                           "matches agent_sha256")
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
        _, records, load_error = run_sandboxed(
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
