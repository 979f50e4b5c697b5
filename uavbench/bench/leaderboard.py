"""The leaderboard: run records in, one folder per task family out.

    >>> from uavbench.bench.leaderboard import render_leaderboard
    >>> paths = render_leaderboard("runs/results.sqlite", out_dir="leaderboards")

For every family that has records, `leaderboards/<family>/` receives

    <run_id>.json           one raw run record per file (versions, seed, tier, manifest hash, ...)
    LEADERBOARD.md          a table per (protocol, tier): the agents sorted by mean J ascending
    scores_<tier>.png       mean and IQM J with 95 % CIs per agent
    adaptation_<tier>.png   J against adaptation steps, mean and spread over runs
    along_<tier>.png        J and AoI against the family's axis (N, grid side, K, severity; uavbench.tasks.axis)
    index.html              the same tables, sortable by clicking a header, with the plots;
                            self-contained (inline CSS and JS, relative image paths, no network)

and `leaderboards/index.html` / `leaderboards/README.md` link the families. Submissions (the
folders `uavbench submit` writes under `leaderboards/submissions/<NAME>/`) are read from their
`metadata.json` and appear as rows marked "(submission)"; their records are never copied into
the reference results. Only runs with status "ok" enter the scores; the others are counted as
failures, with their reasons listed under the table.

Scores of one agent within a (family, protocol, tier) section pool its runs over the section's
test tasks: the 95 % confidence intervals come from a bootstrap stratified by test task
(`uavbench.bench.stats`), and P(improvement) is the probability that a run of the agent beats
(has a lower J than) a run of the best reference on the same test task, averaged over tasks.
"""

from __future__ import annotations

import json
import math
import re
from collections import defaultdict
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Iterable, Mapping, Sequence

from . import stats
from .records import RunRecord
from .stats import Interval
from .tiers import TIERS

__all__ = [
    "AgentRow",
    "Board",
    "as_record_dict",
    "build_boards",
    "load_records",
    "load_submission_records",
    "render_leaderboard",
    "render_markdown",
    "reproduce_command",
]

PRIVILEGED_LABEL = "privileged: knows the sensor map"
SUBMISSIONS_DIR = "submissions"
_FILE_SAFE = re.compile(r"[^A-Za-z0-9_.\-]+")


# Records ----------------------------------------------------------------------------------------
def as_record_dict(record: Any) -> dict[str, Any]:
    """A run record as its JSON dict: a dict, a `RunRecord` (via `to_json`), or a JSON string."""
    if isinstance(record, Mapping):
        return dict(record)
    if isinstance(record, (str, bytes)):
        return dict(json.loads(record))
    to_json = getattr(record, "to_json", None)
    if callable(to_json):
        return as_record_dict(to_json())
    raise TypeError(f"a run record must be a dict, a RunRecord or a JSON string, got {type(record).__name__}")


def _read_json_records(path: Path) -> list[dict[str, Any]]:
    data = json.loads(path.read_text(encoding="utf-8"))
    if isinstance(data, list):
        return [as_record_dict(r) for r in data]
    if isinstance(data, dict) and isinstance(data.get("results"), list):  # a submission's metadata.json
        return [as_record_dict(r) for r in data["results"]]
    return [as_record_dict(data)]


def _store_records(store: Any) -> list[dict[str, Any]]:
    for name in ("records",):
        method = getattr(store, name, None)
        if callable(method):
            return [as_record_dict(r) for r in method()]
    raise TypeError(f"cannot read records from {type(store).__name__}: it has no records() method")


def _read_store_file(path: Path) -> list[dict[str, Any]]:
    from .store import Store

    with Store(path) as store:
        return _store_records(store)


def load_records(source: Any) -> list[dict[str, Any]]:
    """The run records (as dicts) of `source`, without the submissions.

    `source`: a results store object, a path to a SQLite store, a JSON file (one record or a
    list), a leaderboard folder (its `<family>/<run_id>.json`), or an iterable of records.
    """
    if isinstance(source, (str, Path)):
        path = Path(source)
        if path.is_dir():
            files = sorted(f for f in path.glob("*/*.json") if f.parent.name != SUBMISSIONS_DIR)
            return [r for f in files for r in _read_json_records(f) if "run_id" in r and "metrics" in r]
        if path.suffix == ".json":
            return _read_json_records(path)
        if not path.exists():
            raise ValueError(f"no results store, JSON file or leaderboard folder at {path}")
        return _read_store_file(path)
    if isinstance(source, Mapping) or hasattr(source, "to_json"):
        return [as_record_dict(source)]
    if callable(getattr(source, "records", None)):
        return _store_records(source)
    if isinstance(source, Iterable):
        return [as_record_dict(r) for r in source]
    raise TypeError(f"cannot read run records from {type(source).__name__}")


def submission_standings(submissions_dir: str | Path, *, ledger: Any = None,
                         key: bytes | None = None) -> list[Any]:
    """The `integrity.Standing` of every accepted submission under `submissions_dir`: verified (by the
    harness's ledger, or a maintainer's signature under `key`) with the records to rank, or not, and why.

    `ledger`: an `integrity.Ledger`, its path, or None (no ledger: only signatures vouch)."""
    from .integrity import Ledger, Standing, standing

    root = Path(submissions_dir)
    out: list[Any] = []
    if not root.is_dir():
        return out
    book = Ledger(ledger) if isinstance(ledger, (str, Path)) else ledger
    try:
        for meta_path in sorted(root.glob("*/metadata.json")):
            try:
                meta = json.loads(meta_path.read_text(encoding="utf-8"))
            except (OSError, ValueError, RecursionError):
                out.append(Standing(meta_path.parent.name, False, "its metadata.json cannot be read"))
                continue
            if not isinstance(meta, dict) or meta.get("status") != "accepted":
                continue
            meta.setdefault("name", meta_path.parent.name)
            out.append(standing(meta, ledger=book, key=key))
            out[-1].meta = meta  # type: ignore[attr-defined]
    finally:
        if isinstance(ledger, (str, Path)) and book is not None:
            book.close()
    return out


def load_submission_records(submissions_dir: str | Path, *, ledger: Any = None, key: bytes | None = None,
                            standings: list[Any] | None = None) -> list[dict[str, Any]]:
    """The records of every verified submission under `submissions_dir` (`submission_standings`), each
    tagged with `_submission` = its name and `_sandbox`, the sandbox that ran it. The records are the
    ledger's (what the harness computed), never metadata.json's unless a valid signature covers them.
    Unverified submissions add nothing; their standings are appended to `standings` when given."""
    out: list[dict[str, Any]] = []
    for st in submission_standings(submissions_dir, ledger=ledger, key=key):
        if standings is not None:
            standings.append(st)
        if not st.verified:
            continue
        meta = getattr(st, "meta", {})
        sandbox = meta.get("sandbox") if isinstance(meta.get("sandbox"), dict) else {}
        for rec in st.records:
            rec = as_record_dict(rec)
            rec["_submission"] = st.name
            rec["_sandbox"] = str(sandbox.get("kind") or "landlock")
            out.append(rec)
    return out


# Scores -----------------------------------------------------------------------------------------
@dataclass
class AgentRow:
    """One agent's line of a leaderboard section (the aggregates come from `stats.summarize`)."""

    agent: str
    submission: str | None
    privileged: bool
    runs: int
    failures: int
    mean_J: Interval | None = None
    iqm_J: Interval | None = None
    time_avg_aoi: float | None = None
    time_max_aoi: float | None = None
    zero_shot_J: float | None = None
    adapt_auc: float | None = None
    gap: Interval | None = None
    normalized: Interval | None = None
    prob_improvement: Interval | None = None
    agent_ref: str = ""
    failure_reasons: list[str] = field(default_factory=list)
    training_note: str = ""
    submission_note: str = ""
    """For a submission: the sandbox that ran it, that its training budget is self-reported, and the
    runs the harness saw over the tier's wall-time allowance."""

    @property
    def label(self) -> str:
        name = f"{self.agent} (submission)" if self.submission else self.agent
        return f"{name} †" if self.training_note else name


@dataclass
class Board:
    """One section of a family's leaderboard: one protocol, one budget tier."""

    family: str
    protocol: str
    tier: str
    rows: list[AgentRow]
    best_reference: str | None
    """The label of the best reference (the registered agent of highest normalized score)."""
    variants: dict[str, list[AgentRow]]
    records: list[dict[str, Any]]
    """The scored records (not-applicable ones are in `not_applicable`)."""
    not_applicable: list[tuple[str, str, str]] = field(default_factory=list)
    """(agent, task id, reason) of every pair the harness did not run because the agent cannot fly it."""

    @property
    def slug(self) -> str:
        """The suffix of this section's plot files."""
        return _FILE_SAFE.sub("-", self.tier or "untiered")


def _stratum(rec: Mapping[str, Any]) -> str:
    return f"{rec.get('task_id')}#{rec.get('split', 'test')}#{rec.get('index')}"


def _reason_line(rec: Mapping[str, Any]) -> str:
    where = f"{rec.get('task_id')} {rec.get('split', 'test')}[{rec.get('index')}] seed {rec.get('seed')}"
    return f"{rec.get('status')}: {where}: {rec.get('reason') or 'no reason given'}"


def _for_stats(rec: Mapping[str, Any]) -> RunRecord:
    """The RunRecord `stats` reads; a submission's runs get the agent ref 'submission:<name>' so
    that two submissions of one file stay two rows, and never count as references."""
    data = {k: v for k, v in rec.items() if not k.startswith("_")}
    if rec.get("_submission"):
        data["agent_ref"] = f"submission:{rec['_submission']}"
        data["agent"] = str(rec["_submission"])
    return RunRecord.from_dict(data)


def _strata_mean(recs: Sequence[RunRecord], metric: str) -> float | None:
    strata: dict[tuple[str, int], list[float]] = defaultdict(list)
    for rec in recs:
        value = rec.metric(metric) if rec.ok else None
        if value is not None and math.isfinite(value):
            strata[(rec.task_id, rec.index)].append(value)
    return stats.mean_of_strata(list(strata.values())) if strata else None


def _submission_note(records: Sequence[Mapping[str, Any]], name: str) -> str:
    """'sandbox bwrap; training budget self-reported; ...' for the runs of submission `name`."""
    mine = [r for r in records if r.get("_submission") == name]
    sandbox = sorted({str(r.get("_sandbox") or "landlock") for r in mine})
    note = (f"sandbox {', '.join(sandbox)}; training budget self-reported (counted in the agent's own process, "
            "which the agent controls)")
    over = [r for r in mine if isinstance(r.get("wall_s"), (int, float)) and str(r.get("tier")) in TIERS
            and float(r["wall_s"]) > TIERS[str(r.get("tier"))].run_wall_s]
    if over:
        allowance = TIERS[str(over[0].get("tier"))].run_wall_s
        worst = max(float(r["wall_s"]) for r in over)
        note += (f"; **violation**: {_count(len(over), 'run')} over the tier's wall-time allowance of "
                 f"{allowance:g} s (longest {worst:.0f} s)")
    return note


def _rows(records: Sequence[Mapping[str, Any]], seed: int) -> tuple[list[AgentRow], str | None]:
    recs = [_for_stats(r) for r in records]
    if not recs:
        return [], None
    summary = [row for row in stats.summarize(recs, seed=seed) if row.group != "overall"]
    by_ref: dict[str, list[RunRecord]] = defaultdict(list)
    for rec in recs:
        by_ref[rec.agent_ref].append(rec)
    rows: list[AgentRow] = []
    best_label = None
    for s in summary:
        mine = by_ref[s.agent_ref]
        submission = s.agent_ref.removeprefix("submission:") if s.agent_ref.startswith("submission:") else None
        row = AgentRow(
            agent=s.agent, submission=submission, privileged=s.privileged, runs=s.runs,
            failures=s.failed + s.violations, mean_J=s.J, iqm_J=s.J_iqm,
            time_avg_aoi=_strata_mean(mine, "time_avg_aoi"), time_max_aoi=_strata_mean(mine, "time_max_aoi"),
            zero_shot_J=s.zero_shot_J, adapt_auc=s.adapt_auc, gap=s.gap, normalized=s.normalized,
            prob_improvement=s.poi, agent_ref=s.agent_ref,
            failure_reasons=[_reason_line(r.to_dict()) for r in mine if not r.ok],
            training_note=next((r.training_note for r in mine if r.training_note), ""),
            submission_note=_submission_note(records, submission) if submission else "",
        )
        rows.append(row)
        if s.best_reference is not None and s.agent_ref == s.best_reference:
            best_label = row.label
    return rows, best_label


def build_boards(records: Iterable[Any], *, seed: int = 0) -> dict[str, list[Board]]:
    """The leaderboard sections of every family: {family: [Board per (protocol, tier)]}."""
    by_section: dict[tuple[str, str, str], list[dict[str, Any]]] = defaultdict(list)
    for rec in map(as_record_dict, records):
        key = (str(rec.get("family") or "unknown"), str(rec.get("protocol") or ""), str(rec.get("tier") or ""))
        by_section[key].append(rec)
    unfit_by_section: dict[tuple[str, str, str], list[dict[str, Any]]] = defaultdict(list)
    for key, recs in list(by_section.items()):
        unfit_by_section[key] = [r for r in recs if r.get("status") == "not_applicable"]
        by_section[key] = [r for r in recs if r.get("status") != "not_applicable"]
    tier_rank = {name: i for i, name in enumerate(TIERS)}
    boards: dict[str, list[Board]] = defaultdict(list)
    for (family, protocol, tier), recs in sorted(by_section.items(), key=lambda kv: (kv[0][0], kv[0][1],
                                                                                     tier_rank.get(kv[0][2], 99))):
        rows, best = _rows(recs, seed)
        variants: dict[str, list[AgentRow]] = {}
        task_ids = sorted({str(r.get("task_id")) for r in recs})
        if len(task_ids) > 1:
            for task_id in task_ids:
                variants[task_id], _ = _rows([r for r in recs if str(r.get("task_id")) == task_id], seed)
        unfit = sorted({(str(r.get("agent")), str(r.get("task_id")), str(r.get("reason") or ""))
                        for r in unfit_by_section[(family, protocol, tier)]})
        boards[family].append(Board(family, protocol, tier, rows, best, variants, recs, unfit))
    return dict(boards)


# Markdown ---------------------------------------------------------------------------------------
def _num(value: float | None, digits: int = 1) -> str:
    return "—" if value is None else f"{value:.{digits}f}"


def _est(value: Interval | None, digits: int = 1) -> str:
    """'12.3 [10.1, 14.2]'; the interval is left out when it is missing or has zero width."""
    if value is None or value.value is None or not math.isfinite(value.value):
        return "—"
    text = f"{value.value:.{digits}f}"
    if (value.low is not None and value.high is not None and math.isfinite(value.low) and math.isfinite(value.high)):
        text += f" [{value.low:.{digits}f}, {value.high:.{digits}f}]"
    return text


def _pct(value: Interval | None) -> str:
    return "—" if value is None or value.value is None else f"{100 * value.value:.1f} %"


def _count(n: int, noun: str) -> str:
    return f"{n} {noun}" + ("" if n == 1 else "s")


def _distinct(records: Sequence[Mapping[str, Any]], key: str) -> list[str]:
    return sorted({json.dumps(r.get(key), sort_keys=True) if isinstance(r.get(key), (dict, list)) else str(r.get(key))
                   for r in records if r.get(key) not in (None, "")})


def reproduce_command(board: Board) -> str:
    """The shell commands that re-create the reference runs of a section and re-render it."""
    refs = sorted({str(r.get("agent_ref") or r.get("agent")) for r in board.records if not r.get("_submission")})
    tasks = sorted({str(r.get("task_id")) for r in board.records if not r.get("_submission")})
    seeds = sorted({int(r["seed"]) for r in board.records if r.get("seed") is not None and not r.get("_submission")})
    lines = []
    if refs:
        cmd = f"uavbench run --agents {' '.join(refs)} --tasks {' '.join(tasks)} --tier {board.tier}"
        if seeds:
            cmd += f" --seeds {' '.join(map(str, seeds))}"
        lines.append(cmd)
    for name in sorted({str(r["_submission"]) for r in board.records if r.get("_submission")}):
        lines.append(f"uavbench verify leaderboards/{SUBMISSIONS_DIR}/{name}")
    lines.append("uavbench leaderboard")
    return "\n".join(lines)


HEADER = [
    "#", "agent", "privileged", "mean J [95% CI]", "IQM J [95% CI]", "time-avg AoI (s)", "time-max AoI (s)",
    "zero-shot J", "adaptation AUC", "gap to bound", "normalized [95% CI]", "P(improvement)", "runs", "failures",
]


def _row_cells(i: int, row: AgentRow) -> list[str]:
    return [
        str(i), row.label + (" ‡" if row.submission_note else ""), PRIVILEGED_LABEL if row.privileged else "no",
        _est(row.mean_J), _est(row.iqm_J),
        _num(row.time_avg_aoi), _num(row.time_max_aoi), _num(row.zero_shot_J), _num(row.adapt_auc),
        _pct(row.gap), _est(row.normalized, 3), _est(row.prob_improvement, 2),
        str(row.runs), str(row.failures),
    ]


def _table(rows: Sequence[AgentRow], best: str | None) -> list[str]:
    lines = ["| " + " | ".join(HEADER) + " |", "|" + "|".join("---" for _ in HEADER) + "|"]
    for i, row in enumerate(rows, 1):
        cells = _row_cells(i, row)
        if row.label == best:
            cells[11] = "(best reference)"
        lines.append("| " + " | ".join(c.replace("|", "\\|") for c in cells) + " |")
    return lines


SHORT_HEADER = ["agent", "privileged", "mean J [95% CI]", "IQM J [95% CI]", "gap to bound", "normalized", "runs",
                "failures"]


def _short_table(rows: Sequence[AgentRow]) -> list[str]:
    lines = ["| " + " | ".join(SHORT_HEADER) + " |", "|" + "|".join("---" for _ in SHORT_HEADER) + "|"]
    for row in rows:
        lines.append("| " + " | ".join([
            row.label, "yes" if row.privileged else "no", _est(row.mean_J), _est(row.iqm_J),
            _pct(row.gap), _est(row.normalized, 3), str(row.runs), str(row.failures),
        ]) + " |")
    return lines


def section_title(board: Board, *, markdown: bool = True) -> str:
    tick = "`" if markdown else ""
    return f"Protocol {board.protocol or '?'}, tier {tick}{board.tier or '?'}{tick}"


def render_markdown(family: str, boards: Sequence[Board], plots: Mapping[str, Sequence[str]] | None = None) -> str:
    """The text of `leaderboards/<family>/LEADERBOARD.md`."""
    out = [f"# Leaderboard: the `{family}` family", "",
           "Lower J (the paper's objective, eq. 9) is better; rows are sorted by mean J. *mean J* is the mean over "
           "the section's test tasks of each task's mean over runs (seeds), *IQM J* the interquartile mean of all "
           "runs; the brackets are 95 % stratified-bootstrap confidence intervals (strata: test tasks; with one "
           "seed per task they have zero width). *gap to bound* is (J - J_bound) / J_bound against the task's "
           "lower bound; *normalized* is (J_random - J) / (J_random - J_bound) (1 = the bound, 0 = the random "
           "agent). *P(improvement)* is the probability that a run of the agent has a lower J than a run of the "
           "best reference (the registered reference of highest normalized score) on the same test task. "
           "*zero-shot J* is J before any adaptation; *adaptation AUC* is the mean J over the adaptation curve "
           "(its area divided by the adaptation budget). Only runs with status `ok` are scored; *failures* counts "
           "the failed and violation runs (their reasons are listed under the table). Rows marked *(submission)* "
           f"are third-party submissions (`leaderboards/{SUBMISSIONS_DIR}/`). `{PRIVILEGED_LABEL}` marks agents "
           "that read the sensor map through `context.world`; the others act on observations only.", ""]
    for board in boards:
        out += [f"## {section_title(board)}", ""]
        out += _table(board.rows, board.best_reference)
        out.append("")
        notes = [f"- † {row.agent}: {row.training_note}" for row in board.rows if row.training_note]
        notes += [f"- ‡ {row.label}: {row.submission_note}" for row in board.rows if row.submission_note]
        if notes:
            out += notes + [""]
        recs = board.records
        tasks = _distinct(recs, "task_id")
        n_tasks = _count(len({_stratum(r) for r in recs}), "test task")
        n_refs = sum(1 for r in recs if not r.get("_submission"))
        subs = (f", submissions: `../{SUBMISSIONS_DIR}/<name>/metadata.json`"
                if any(r.get("_submission") for r in recs) else "")
        out += [
            f"- test tasks: {', '.join(f'`{t}`' for t in tasks)} ({n_tasks})",
            f"- seeds: {', '.join(_distinct(recs, 'seed'))}",
            f"- test-manifest hash: {', '.join(f'`{h}`' for h in _distinct(recs, 'manifest_hash')) or '—'}",
            f"- versions: {', '.join(f'`{v}`' for v in _distinct(recs, 'versions')) or '—'}",
            f"- git commit: {', '.join(f'`{c}`' for c in _distinct(recs, 'git_commit')) or '—'}",
            f"- raw records: `<run_id>.json` in this folder ({n_refs} reference runs){subs}",
        ]
        if len(_distinct(recs, "manifest_hash")) > 1:
            out.append("- **warning**: the runs of this section used different test manifests")
        out.append("")
        failed = [(row.label, reason) for row in board.rows for reason in row.failure_reasons]
        if failed:
            out += ["Failed runs:", ""] + [f"- {label}: {reason}" for label, reason in failed] + [""]
        if board.not_applicable:
            out += ["Not applicable (not run):", ""] + [f"- {agent} on `{task_id}`: {reason}"
                                                        for agent, task_id, reason in board.not_applicable] + [""]
        if board.variants:
            out += ["### Per variant", ""]
            for task_id, rows in board.variants.items():
                out += [f"`{task_id}`", ""] + _short_table(rows) + [""]
        for name in (plots or {}).get(board.slug, []):
            out += [f"![{name}]({name})", ""]
        out += ["Reproduce:", "", "```bash", reproduce_command(board), "```", ""]
    return "\n".join(out).rstrip() + "\n"


# Rendering --------------------------------------------------------------------------------------
def _write_results(family_dir: Path, records: Sequence[Mapping[str, Any]]) -> list[Path]:
    results = family_dir
    written: list[Path] = []
    for rec in records:
        if rec.get("_submission"):
            continue
        run_id = _FILE_SAFE.sub("_", str(rec.get("run_id") or "")) or "unnamed"
        path = results / f"{run_id}.json"
        path.write_text(json.dumps({k: v for k, v in rec.items() if not k.startswith("_")}, indent=1, sort_keys=True)
                        + "\n", encoding="utf-8")
        written.append(path)
    keep = {p.name for p in written}
    for stale in results.glob("*.json"):  # runs no longer in the source
        if stale.name not in keep:
            stale.unlink()
    return written


def newest_per_cell(records: Sequence[dict[str, Any]]) -> tuple[list[dict[str, Any]], list[dict[str, Any]]]:
    """(kept, superseded): of several records of one cell (agent, task, index, seed, tier, protocol)
    with different run ids, only the newest is kept; a changed agent's code gives a new run id
    (its `agent_source`), so its new runs replace the old ones instead of being averaged with them."""
    newest: dict[tuple, dict[str, Any]] = {}
    for rec in records:
        key = (rec.get("protocol"), rec.get("agent_ref"), rec.get("task_id"), rec.get("split"), rec.get("index"),
               rec.get("seed"), rec.get("tier"))
        best = newest.get(key)
        if best is None or str(rec.get("created_at", "")) > str(best.get("created_at", "")):
            newest[key] = rec
    kept_ids = {id(r) for r in newest.values()}
    return [r for r in records if id(r) in kept_ids], [r for r in records if id(r) not in kept_ids]


def render_leaderboard(
    store_or_records: Any,
    out_dir: str | Path = "leaderboards",
    *,
    submissions_dir: str | Path | None = None,
    keep_existing: bool = True,
    plots: bool = True,
    html: bool = True,
    families: Sequence[str] | None = None,
    seed: int = 0,
    ledger: str | Path | None = None,
    key: bytes | None = None,
) -> list[Path]:
    """Render the leaderboards of every family found in `store_or_records`; return the files written.

    `store_or_records`: see `load_records` (a store, a SQLite path, a leaderboard folder, records).
    `keep_existing`: also keep the records already in `out_dir` (the source wins when both have
    a run); with False the source is the whole truth and other record files are removed.
    Submissions are read from `submissions_dir` (default `<out_dir>/submissions`). `families`
    restricts the families rendered. `seed` seeds the bootstrap (the same seed, the same CIs).
    A submission is ranked only when the harness's ledger (`ledger`, default `submissions.sqlite`
    beside the store, else `runs/submissions.sqlite`, where they exist) has its records, or a
    maintainer's signature under `key` (default `integrity.load_key()`) covers them; the others
    are listed as not ranked in `<out_dir>/README.md`, with the reason.
    """
    from .integrity import DEFAULT_LEDGER, ledger_beside, load_key

    out = Path(out_dir)
    records = load_records(store_or_records)
    if keep_existing and out.is_dir() and not (isinstance(store_or_records, (str, Path))
                                               and Path(store_or_records).resolve() == out.resolve()):
        have = {r.get("run_id") for r in records}
        records += [r for r in load_records(out) if r.get("run_id") not in have]
    records, _superseded = newest_per_cell(records)
    sub_dir = Path(submissions_dir) if submissions_dir is not None else out / SUBMISSIONS_DIR
    if ledger is None:
        ledger = next((p for p in (ledger_beside(store_or_records), DEFAULT_LEDGER) if p.exists()), None)
    standings: list[Any] = []
    records += load_submission_records(sub_dir, ledger=ledger, key=key if key is not None else load_key(),
                                       standings=standings)  # tagged with their name: never merged with other runs
    every_board = build_boards(records, seed=seed)
    boards = every_board if families is None else {f: b for f, b in every_board.items() if f in set(families)}
    written: list[Path] = []
    out.mkdir(parents=True, exist_ok=True)
    for family, sections in boards.items():
        family_dir = out / _FILE_SAFE.sub("-", family)
        family_dir.mkdir(parents=True, exist_ok=True)
        written += _write_results(family_dir, [r for b in sections for r in b.records])  # drops superseded runs
        plot_files: dict[str, list[str]] = {}
        if plots:
            from .plots import plot_board

            for board in sections:
                paths = plot_board(board, family_dir)
                plot_files[board.slug] = [p.name for p in paths]
                written += paths
        md = family_dir / "LEADERBOARD.md"
        md.write_text(render_markdown(family, sections, plot_files), encoding="utf-8")
        written.append(md)
        if html:
            from .html import render_family_html

            page = family_dir / "index.html"
            page.write_text(render_family_html(family, sections, plot_files), encoding="utf-8")
            written.append(page)
    unranked = [st for st in standings if not st.verified]
    if boards or unranked:  # the index lists every family, also those not re-rendered this time
        written += _write_index(out, every_board, html=html, unranked=unranked)
    return written


def _write_index(out: Path, boards: Mapping[str, Sequence[Board]], *, html: bool,
                 unranked: Sequence[Any] = ()) -> list[Path]:
    from .findings import section_finding

    lines = ["# Leaderboards", "", "One folder per task family; lower J is better. The finding is written from "
             "the records of the family's last section (uavbench.bench.findings).", "",
             "| family | sections | agents | best (mean J) | finding |", "|---|---|---|---|---|"]
    for family, sections in sorted(boards.items()):
        agents = sorted({row.label for b in sections for row in b.rows})
        best = "; ".join(f"{b.tier}: {b.rows[0].label} ({b.rows[0].mean_J.value:.1f})" for b in sections
                         if b.rows and b.rows[0].mean_J is not None)
        finding = section_finding(sections[-1]) if sections else ""
        lines.append(f"| [{family}]({_FILE_SAFE.sub('-', family)}/LEADERBOARD.md) | "
                     f"{', '.join(section_title(b) for b in sections)} | {len(agents)} | {best or '—'} | "
                     f"{finding or '—'} |")
    if unranked:
        lines += ["", "## Submissions not ranked", "",
                  "Their results are not the harness's own as far as this rendering can tell (no record in the "
                  "submissions ledger, no valid maintainer's signature): `uavbench verify` re-runs them.", ""]
        lines += [f"- `{_FILE_SAFE.sub('_', st.name)}`: {st.how}" for st in unranked]
    readme = out / "README.md"
    readme.write_text("\n".join(lines) + "\n", encoding="utf-8")
    paths = [readme]
    if html:
        from .html import render_index_html

        page = out / "index.html"
        page.write_text(render_index_html(boards), encoding="utf-8")
        paths.append(page)
    return paths
