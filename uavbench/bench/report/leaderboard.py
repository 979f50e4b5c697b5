"""The leaderboard: run records in, one folder per task family out.

    >>> from uavbench.bench.report.leaderboard import render_leaderboard
    >>> paths = render_leaderboard("runs/results.sqlite", out_dir="leaderboards")

For every family that has records, `leaderboards/<family>/` receives

    <run_id>.json           one raw run record per file (versions, seed, tier, manifest hash, ...)
    LEADERBOARD.md          a table per (protocol, tier): the agents sorted by mean J ascending
    scores_<tier>.png       mean and IQM J with 95 % CIs per agent
    adaptation_<tier>.png   J against adaptation steps, mean and spread over runs
    profile_<tier>.png      performance profiles: the fraction of runs with J below tau, per agent, 95 % bands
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
(`uavbench.bench.results.stats`), and P(improvement) is the probability that a run of the agent beats
(has a lower J than) a run of the best reference on the same test task, averaged over tasks.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any, Mapping, Sequence

from ..results.integrity import DEFAULT_LEDGER, ledger_beside, load_key
from .board import FILE_SAFE, Board, build_boards
from .findings import section_finding
from .html import render_family_html, render_index_html
from .markdown import render_markdown, section_title
from .plots import plot_board
from .sources import SUBMISSIONS_DIR, load_records, load_submission_records, newest_per_cell

__all__ = ["render_leaderboard"]



def _write_results(family_dir: Path, records: Sequence[Mapping[str, Any]]) -> list[Path]:
    results = family_dir
    written: list[Path] = []
    for rec in records:
        if rec.get("_submission"):
            continue
        run_id = FILE_SAFE.sub("_", str(rec.get("run_id") or "")) or "unnamed"
        path = results / f"{run_id}.json"
        path.write_text(json.dumps({k: v for k, v in rec.items() if not k.startswith("_")}, indent=1, sort_keys=True)
                        + "\n", encoding="utf-8")
        written.append(path)
    keep = {p.name for p in written}
    for stale in results.glob("*.json"):  # runs no longer in the source
        if stale.name not in keep:
            stale.unlink()
    return written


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
        family_dir = out / FILE_SAFE.sub("-", family)
        family_dir.mkdir(parents=True, exist_ok=True)
        # every record of the sections, the not-applicable ones too; superseded runs are dropped
        written += _write_results(family_dir, [r for b in sections for r in (*b.records, *b.unfit_records)])
        plot_files: dict[str, list[str]] = {}
        if plots:
            for board in sections:
                paths = plot_board(board, family_dir)
                plot_files[board.slug] = [p.name for p in paths]
                written += paths
        md = family_dir / "LEADERBOARD.md"
        md.write_text(render_markdown(family, sections, plot_files), encoding="utf-8")
        written.append(md)
        if html:
            page = family_dir / "index.html"
            page.write_text(render_family_html(family, sections, plot_files), encoding="utf-8")
            written.append(page)
    unranked = [st for st in standings if not st.verified]
    if boards or unranked:  # the index lists every family, also those not re-rendered this time
        written += _write_index(out, every_board, html=html, unranked=unranked)
    return written


def _write_index(out: Path, boards: Mapping[str, Sequence[Board]], *, html: bool,
                 unranked: Sequence[Any] = ()) -> list[Path]:
    lines = ["# Leaderboards", "", "One folder per task family; lower J is better. The finding is written from "
             "the records of the family's last section (uavbench.bench.report.findings).", "",
             "| family | sections | agents | best (mean J) | finding |", "|---|---|---|---|---|"]
    for family, sections in sorted(boards.items()):
        agents = sorted({row.label for b in sections for row in b.rows})
        best = "; ".join(f"{b.tier}: {b.rows[0].label} ({b.rows[0].mean_J.value:.1f})" for b in sections
                         if b.rows and b.rows[0].mean_J is not None)
        finding = section_finding(sections[-1]) if sections else ""
        lines.append(f"| [{family}]({FILE_SAFE.sub('-', family)}/LEADERBOARD.md) | "
                     f"{', '.join(section_title(b) for b in sections)} | {len(agents)} | {best or '—'} | "
                     f"{finding or '—'} |")
    if unranked:
        lines += ["", "## Submissions not ranked", "",
                  "Their results are not the harness's own as far as this rendering can tell (no record in the "
                  "submissions ledger, no valid maintainer's signature): `uavbench verify` re-runs them.", ""]
        lines += [f"- `{FILE_SAFE.sub('_', st.name)}`: {st.how}" for st in unranked]
    readme = out / "README.md"
    readme.write_text("\n".join(lines) + "\n", encoding="utf-8")
    paths = [readme]
    if html:
        page = out / "index.html"
        page.write_text(render_index_html(boards), encoding="utf-8")
        paths.append(page)
    return paths
