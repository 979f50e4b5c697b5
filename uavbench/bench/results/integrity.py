"""Whether a submission's scores are the harness's own: the submissions ledger and the maintainer's signature.

    >>> key = load_key()                               # UAVBENCH_SIGNING_KEY(_FILE), or None
    >>> meta["signature"] = sign(meta, key)            # `submit`, with a key
    >>> Ledger(path).record(name, results, "submit")   # `submit`: the records the harness computed
    >>> standing(meta, ledger=Ledger(path), key=key)   # the leaderboard and `verify --no-rerun`

A submission's `metadata.json` is a file anybody can edit, and its `results_sha256` only shows
that it is consistent with itself (an edited score with a recomputed hash passes). Two anchors
kept outside the submission folder make an edit visible:

* the **ledger**, an SQLite file of the harness's own (default `runs/submissions.sqlite`,
  beside the results store), holding the records `submit` computed or a `verify` re-run
  reproduced; the leaderboard ranks a submission from the ledger's records, never from
  metadata.json;
* the **signature**, an HMAC-SHA256 under a maintainer's key (the environment variable
  `UAVBENCH_SIGNING_KEY`, or a key file: `UAVBENCH_SIGNING_KEY_FILE` or `--key-file`) over
  what identifies the run: name, results hash, agent source hash, tier, tasks, seeds, indices
  and the sandbox that ran it. Whoever holds the key can sign anything: keep it off the
  machines that run submissions you do not trust, and out of every submission folder.
"""

from __future__ import annotations

import hashlib
import hmac
import json
import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Mapping, Sequence

__all__ = ["canonical_json", "results_sha256", "KEY_ENV", "KEY_FILE_ENV", "DEFAULT_LEDGER", "Ledger", "Standing", "load_key", "sign", "check_signature",
           "signed_payload", "standing", "ledger_beside"]

KEY_ENV = "UAVBENCH_SIGNING_KEY"
KEY_FILE_ENV = "UAVBENCH_SIGNING_KEY_FILE"
#: Where `submit` records what it computed unless told otherwise (beside the default results store).
DEFAULT_LEDGER = Path("runs") / "submissions.sqlite"
_ALG = "hmac-sha256"



def canonical_json(value: Any) -> bytes:
    """The canonical JSON bytes of `value`: sorted keys, no spaces, UTF-8, no NaN."""
    return json.dumps(value, sort_keys=True, separators=(",", ":"), ensure_ascii=False, allow_nan=False).encode("utf-8")


def results_sha256(results: Sequence[Mapping[str, Any]]) -> str:
    """sha256 hex of the canonical JSON of a submission's results (its list of run records)."""
    return hashlib.sha256(canonical_json(list(results))).hexdigest()

def _canonical(value: Any) -> bytes:
    return json.dumps(value, sort_keys=True, separators=(",", ":"), ensure_ascii=False, allow_nan=False).encode()


def load_key(key_file: str | Path | None = None) -> bytes | None:
    """The maintainer's signing key: `key_file`, else $UAVBENCH_SIGNING_KEY_FILE, else $UAVBENCH_SIGNING_KEY
    (its text), else None. An empty or unreadable key file is a ValueError naming it."""
    path = key_file if key_file is not None else os.environ.get(KEY_FILE_ENV)
    if path:
        try:
            data = Path(path).read_bytes().strip()
        except OSError as exc:
            raise ValueError(f"cannot read the signing key file {path}: {exc.strerror or exc}") from None
        if not data:
            raise ValueError(f"the signing key file {path} is empty")
        return data
    text = os.environ.get(KEY_ENV, "")
    return text.encode() if text else None


def key_id(key: bytes) -> str:
    """A short public name of a key (the first 16 hex digits of its sha256): which key signed, not the key."""
    return hashlib.sha256(key).hexdigest()[:16]


def signed_payload(meta: Mapping[str, Any]) -> dict[str, Any]:
    """The fields of a submission's metadata a signature covers: what was run, how, and the results' hash."""
    sandbox = meta.get("sandbox") if isinstance(meta.get("sandbox"), Mapping) else {}
    return {"format": meta.get("format"), "name": meta.get("name"), "status": meta.get("status"),
            "results_sha256": meta.get("results_sha256"), "agent_sha256": meta.get("agent_sha256"),
            "agent_ref": meta.get("agent_ref"), "tier": meta.get("tier"), "tasks": meta.get("tasks"),
            "seeds": meta.get("seeds"), "indices": meta.get("indices"), "sandbox": sandbox.get("kind")}


def sign(meta: Mapping[str, Any], key: bytes) -> dict[str, str]:
    """The signature of a submission's metadata under `key` (stored in metadata.json as "signature")."""
    mac = hmac.new(key, _canonical(signed_payload(meta)), hashlib.sha256).hexdigest()
    return {"alg": _ALG, "key_id": key_id(key), "mac": mac}


def check_signature(meta: Mapping[str, Any], key: bytes | None) -> tuple[bool | None, str]:
    """(True, how) for a valid signature under `key`, (False, why) for an invalid one, (None, why) when it
    cannot be checked (no key, or no signature)."""
    sig = meta.get("signature")
    if key is None:
        return None, "no signing key was given (UAVBENCH_SIGNING_KEY or a key file)"
    if not isinstance(sig, Mapping) or not isinstance(sig.get("mac"), str):
        return None, "the submission is not signed"
    if sig.get("alg") != _ALG:
        return False, f"unknown signature algorithm {str(sig.get('alg'))[:40]!r}"
    if sig.get("key_id") != key_id(key):
        return False, f"signed with another key (key id {str(sig.get('key_id'))[:40]}, not {key_id(key)})"
    want = sign(meta, key)["mac"]
    if not hmac.compare_digest(want, sig["mac"]):
        return False, "the signature does not match: the metadata was changed after it was signed"
    return True, f"signature valid (key {key_id(key)})"


class Ledger:
    """The harness's record of submissions: their results as the harness computed them (`submit`) or
    reproduced them (`verify`), in an SQLite file outside every submission folder."""

    def __init__(self, path: str | Path = DEFAULT_LEDGER) -> None:
        from .store import open_sqlite

        self.path = Path(path)
        self._db = open_sqlite(self.path, "submissions ledger")
        with self._db:
            self._db.execute("CREATE TABLE IF NOT EXISTS submissions (name TEXT PRIMARY KEY, results_sha256 TEXT "
                             "NOT NULL, results TEXT NOT NULL, source TEXT NOT NULL, recorded_at TEXT NOT NULL)")

    def record(self, name: str, results: Sequence[Mapping[str, Any]], source: str) -> None:
        """Keep `results` (the harness's own records) as submission `name`'s; `source`: "submit" or "verify"."""
        from .provenance import utc_now

        with self._db:
            self._db.execute("INSERT OR REPLACE INTO submissions VALUES (?, ?, ?, ?, ?)",
                             (name, results_sha256(results), json.dumps(list(results), sort_keys=True), source,
                              utc_now()))

    def get(self, name: str) -> tuple[str, list[dict[str, Any]], str] | None:
        """(results_sha256, results, source) of submission `name`, None when it is not in the ledger."""
        row = self._db.execute("SELECT results_sha256, results, source FROM submissions WHERE name = ?",
                               (name,)).fetchone()
        return None if row is None else (row[0], json.loads(row[1]), row[2])

    def close(self) -> None:
        self._db.close()

    def __enter__(self) -> "Ledger":
        return self

    def __exit__(self, *exc: Any) -> None:
        self.close()


def ledger_beside(store: Any) -> Path:
    """The ledger that goes with a results store: `submissions.sqlite` in the store file's folder, else
    `DEFAULT_LEDGER`."""
    if isinstance(store, (str, Path)) and Path(store).suffix in (".sqlite", ".db", ".sqlite3"):
        return Path(store).with_name("submissions.sqlite")
    return DEFAULT_LEDGER


@dataclass
class Standing:
    """Whether a submission's results are the harness's own, and which records to rank it by."""

    name: str
    verified: bool
    how: str
    """What vouches for the results (the ledger, a signature) or why nothing does."""
    records: list[dict[str, Any]] = field(default_factory=list)
    """The records to rank: the ledger's copy, or metadata.json's under a valid signature; [] when unverified."""
    unchecked: list[str] = field(default_factory=list)


def standing(meta: Mapping[str, Any], *, ledger: Ledger | None, key: bytes | None) -> Standing:
    """Check a submission's metadata against the ledger and the signature (module doc)."""

    name = str(meta.get("name") or "")
    results = meta.get("results") if isinstance(meta.get("results"), list) else []
    try:
        own_hash = results_sha256(results)
    except (TypeError, ValueError):
        own_hash = ""
    if own_hash != meta.get("results_sha256"):
        return Standing(name, False, "its results do not match its results_sha256 (edited after submission)")
    entry = ledger.get(name) if ledger is not None else None
    if entry is not None:
        if entry[0] != own_hash:
            return Standing(name, False, f"its results differ from the ledger's ({ledger.path.name}): edited after "
                                         f"the harness recorded them")
        made = "computed" if entry[2] == "submit" else "reproduced"
        return Standing(name, True, f"matches the records the harness {made} (ledger {ledger.path.name})", entry[1])
    ok, why = check_signature(meta, key)
    if ok:
        return Standing(name, True, why, list(results))
    if ok is False:
        return Standing(name, False, why)
    where = f"not in the ledger {ledger.path.name}" if ledger is not None else "no ledger"
    return Standing(name, False, f"nothing vouches for its results: {where}, and {why}")
