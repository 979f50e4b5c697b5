"""The leaderboard's Markdown: a table per board, its notes and failures, and the command that reproduces it."""

from __future__ import annotations

import math
from typing import Mapping, Sequence

from ..results.stats import Interval
from .board import PRIVILEGED_LABEL, AgentRow, Board, distinct_values, plural, stratum
from .currency import stale_by_agent
from .sources import SUBMISSIONS_DIR

__all__ = ["reproduce_command", "section_title", "render_markdown", "HEADER", "SHORT_HEADER"]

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


def _partial_coverage_notes(board: Board) -> list[str]:
    """A note for every row scored on only some of the section's variants: its mean J is over those alone."""
    variants = distinct_values(board.records, "task_id")
    if len(variants) < 2:
        return []
    covered: dict[str, set[str]] = {}
    for rec in board.records:
        covered.setdefault(str(rec.get("agent_ref") or rec.get("agent")), set()).add(str(rec.get("task_id")))
    out = []
    for row in board.rows:
        mine = covered.get(row.agent_ref or row.agent, set())
        if 0 < len(mine) < len(variants):
            out.append(f"- {row.label}: scored on {len(mine)} of the {len(variants)} variants "
                       f"({', '.join(f'`{t}`' for t in sorted(mine))}); its mean J is over those alone, so compare "
                       "it per variant (below), not with the rows scored on every variant")
    return out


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
        notes += _partial_coverage_notes(board)
        if notes:
            out += notes + [""]
        recs = board.records
        tasks = distinct_values(recs, "task_id")
        n_tasks = plural(len({stratum(r) for r in recs}), "test task")
        n_refs = sum(1 for r in recs if not r.get("_submission"))
        subs = (f", submissions: `../{SUBMISSIONS_DIR}/<name>/metadata.json`"
                if any(r.get("_submission") for r in recs) else "")
        out += [
            f"- test tasks: {', '.join(f'`{t}`' for t in tasks)} ({n_tasks})",
            f"- seeds: {', '.join(distinct_values(recs, 'seed'))}",
            f"- test-manifest hash: {', '.join(f'`{h}`' for h in distinct_values(recs, 'manifest_hash')) or '—'}",
            f"- versions: {', '.join(f'`{v}`' for v in distinct_values(recs, 'versions')) or '—'}",
            f"- git commit: {', '.join(f'`{c}`' for c in distinct_values(recs, 'git_commit')) or '—'}",
            f"- raw records: `<run_id>.json` in this folder ({n_refs} reference runs){subs}",
        ]
        if len(distinct_values(recs, "manifest_hash")) > 1:
            out.append("- **warning**: the runs of this section used different test manifests")
        stale = stale_by_agent(recs)
        if stale:
            out.append("- **not made by the current code** (older agent code or configuration, or a dirty checkout; "
                       "`uavbench recheck` calls them \"code changed\"; docs/protocol.md, Recomputing every "
                       "leaderboard): " + ", ".join(f"{agent} {n} of {total} runs"
                                                   for agent, (n, total) in stale.items()))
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
