"""The leaderboard's static HTML pages: self-contained, sortable, readable from the file system.

`render_family_html` writes `leaderboards/<family>/index.html`: one table per (protocol, tier)
section, sortable by clicking a header (numbers by value, missing values always last), the
plots embedded by relative path, the reproduce command. Everything is inline (CSS and a
little JS, no network, no external file but the PNGs next to the page), so the page works
opened as `file://.../index.html`.

Self-test hook, for headless browsers: opening the page with the URL hash `#selftest` runs
the sorting on every table once the page has loaded and writes a JSON verdict into
`<pre id="selftest-result" data-status="pass|fail">`, which `chromium --dump-dom` shows.
"""

from __future__ import annotations

import html
import json
import math
from typing import Any, Mapping, Sequence

from ..results.stats import Interval
from .board import PRIVILEGED_LABEL, AgentRow, Board, distinct_values, plural, stratum
from .findings import section_finding
from .markdown import reproduce_command, section_title

__all__ = ["render_family_html", "render_index_html", "COLUMNS"]

#: (key, header, type) of the table's columns; type "num" sorts by the cell's data-value.
COLUMNS: tuple[tuple[str, str, str], ...] = (
    ("rank", "#", "num"),
    ("agent", "agent", "text"),
    ("privileged", "privileged", "text"),
    ("mean_J", "mean J [95% CI]", "num"),
    ("iqm_J", "IQM J [95% CI]", "num"),
    ("time_avg_aoi", "time-avg AoI (s)", "num"),
    ("time_max_aoi", "time-max AoI (s)", "num"),
    ("zero_shot_J", "zero-shot J", "num"),
    ("adapt_auc", "adaptation AUC", "num"),
    ("gap", "gap to bound", "num"),
    ("normalized", "normalized [95% CI]", "num"),
    ("prob_improvement", "P(improvement)", "num"),
    ("runs", "runs", "num"),
    ("failures", "failures", "num"),
)

_CSS = """
body { font-family: system-ui, -apple-system, "Segoe UI", Roboto, sans-serif; margin: 1.5rem auto; max-width: 1700px;
       padding: 0 1rem; color: #1d1d1f; line-height: 1.4; }
h1 { font-size: 1.5rem; } h2 { font-size: 1.2rem; margin-top: 2rem; border-bottom: 1px solid #ddd; }
table.lb { border-collapse: collapse; font-size: 0.85rem; width: 100%; }
table.lb th, table.lb td { border: 1px solid #d0d0d0; padding: 0.25rem 0.45rem; text-align: right;
                          white-space: nowrap; }
table.lb td.text, table.lb th.text { text-align: left; }
table.lb th { background: #f1f3f6; cursor: pointer; user-select: none; position: sticky; top: 0; }
table.lb th:hover { background: #e2e7ef; }
table.lb th[aria-sort="ascending"]::after { content: " \\25B2"; font-size: 0.7em; }
table.lb th[aria-sort="descending"]::after { content: " \\25BC"; font-size: 0.7em; }
table.lb tr.submission td { background: #fff6e5; }
table.lb tr:nth-child(even):not(.submission) td { background: #fafbfc; }
.badge { display: inline-block; font-size: 0.72rem; padding: 0 0.35rem; border-radius: 0.6rem; margin-left: 0.3rem; }
.badge.sub { background: #ffd9a0; } .badge.priv { background: #dde7ff; } .badge.note { background: #e4f5d9; }
.ci { color: #666; font-size: 0.78rem; }
ul.meta { font-size: 0.8rem; color: #444; } code, pre { font-size: 0.8rem; }
pre.cmd { background: #f6f8fa; padding: 0.6rem; overflow-x: auto; }
figure { margin: 1rem 0; } figure img { max-width: 100%; border: 1px solid #eee; }
details { font-size: 0.8rem; margin: 0.5rem 0; }
.note { font-size: 0.85rem; color: #444; }
.scroll { overflow-x: auto; }
"""

_JS = r"""
(function () {
  "use strict";
  function value(td, type) {
    var v = td.getAttribute("data-value");
    if (type === "num") { var x = parseFloat(v); return isNaN(x) ? null : x; }
    return (v === null ? td.textContent : v).trim().toLowerCase();
  }
  function sortTable(table, col, dir) {
    var body = table.tBodies[0], th = table.tHead.rows[0].cells[col];
    var type = th.getAttribute("data-type"), sign = dir === "descending" ? -1 : 1;
    var rows = Array.prototype.slice.call(body.rows);
    rows.sort(function (a, b) {
      var x = value(a.cells[col], type), y = value(b.cells[col], type);
      if (x === null || y === null) { return (x === null) - (y === null); }  // missing values last
      return x < y ? -sign : x > y ? sign : 0;
    });
    rows.forEach(function (r) { body.appendChild(r); });
    Array.prototype.forEach.call(table.tHead.rows[0].cells, function (h) { h.removeAttribute("aria-sort"); });
    th.setAttribute("aria-sort", dir);
  }
  function onClick(event) {
    var th = event.currentTarget, table = th.closest("table");
    var dir = th.getAttribute("aria-sort") === "ascending" ? "descending" : "ascending";
    sortTable(table, th.cellIndex, dir);
  }
  var tables = document.querySelectorAll("table.lb");
  Array.prototype.forEach.call(tables, function (table) {
    Array.prototype.forEach.call(table.tHead.rows[0].cells, function (th) { th.addEventListener("click", onClick); });
  });
  window.uavbenchSort = sortTable;

  function column(table, key) {
    var cells = table.tHead.rows[0].cells;
    for (var i = 0; i < cells.length; i++) { if (cells[i].getAttribute("data-key") === key) { return i; } }
    return -1;
  }
  function values(table, col, type) {
    return Array.prototype.map.call(table.tBodies[0].rows, function (r) { return value(r.cells[col], type); });
  }
  function ordered(xs, sign) {
    var seen = xs.filter(function (x) { return x !== null; });
    for (var i = 1; i < seen.length; i++) { if ((seen[i] - seen[i - 1]) * sign < 0 && sign !== 0) { return false; } }
    for (var j = seen.length; j < xs.length; j++) { if (xs[j] !== null) { return false; } }  // nulls at the end
    return true;
  }
  function textOrdered(xs) {
    for (var i = 1; i < xs.length; i++) { if (xs[i - 1] > xs[i]) { return false; } }
    return true;
  }
  function selftest() {
    var report = { tables: tables.length, rows: [], checks: [], ok: true };
    Array.prototype.forEach.call(tables, function (table) {
      var n = table.tBodies[0].rows.length, j = column(table, "mean_J"), a = column(table, "agent");
      report.rows.push(n);
      var initial = values(table, j, "num");
      var c0 = table.getAttribute("data-initial-sort") !== "mean_J" || ordered(initial, 1);
      var th = table.tHead.rows[0].cells[j];
      th.click();  // ascending
      var c1 = ordered(values(table, j, "num"), 1) && th.getAttribute("aria-sort") === "ascending";
      th.click();  // descending
      var c2 = ordered(values(table, j, "num"), -1) && th.getAttribute("aria-sort") === "descending";
      table.tHead.rows[0].cells[a].click();
      var c3 = textOrdered(values(table, a, "text"));
      th.click();  // back to ascending by mean J
      var c4 = ordered(values(table, j, "num"), 1) && table.tBodies[0].rows.length === n;
      report.checks.push({ initial_by_J: c0, click_ascending: c1, click_descending: c2, agent_alphabetical: c3,
                           restored: c4 });
      report.ok = report.ok && n > 0 && c0 && c1 && c2 && c3 && c4;
    });
    report.ok = report.ok && tables.length > 0;
    var out = document.getElementById("selftest-result");
    out.textContent = JSON.stringify(report);
    out.setAttribute("data-status", report.ok ? "pass" : "fail");
    out.hidden = false;
  }
  if (window.location.hash === "#selftest") { selftest(); }
})();
"""


def _e(text: Any) -> str:
    return html.escape(str(text), quote=True)


def _num_value(value: float | None) -> str:
    return "" if value is None or not math.isfinite(value) else repr(float(value))


def _est_cell(est: "Interval | None", digits: int = 1) -> tuple[str, str]:
    if est is None or est.value is None or not math.isfinite(est.value):
        return "", "—"
    text = f"{est.value:.{digits}f}"
    if est.low is not None and est.high is not None and math.isfinite(est.low) and math.isfinite(est.high):
        text += f' <span class="ci">[{est.low:.{digits}f}, {est.high:.{digits}f}]</span>'
    return _num_value(est.value), text


def _plain(value: float | None, digits: int = 1, scale: float = 1.0, unit: str = "") -> tuple[str, str]:
    if value is None:
        return "", "—"
    return _num_value(value), f"{scale * value:.{digits}f}{unit}"


def _cells(rank: int, row: "AgentRow", best: str | None) -> list[tuple[str, str, str]]:
    agent = _e(row.agent)
    if row.submission:
        agent += ' <span class="badge sub">submission</span>'
    if row.submission_note:
        kind = "violation" if "violation" in row.submission_note else "self-reported budget"
        agent += f' <span class="badge note" title="{_e(row.submission_note.replace("**", ""))}">{_e(kind)}</span>'
    if row.training_note:
        agent += f' <span class="badge note" title="{_e(row.training_note)}">{_e(row.training_note.split(":")[0])}</span>'
    prob = ("", "(best reference)") if row.label == best else _est_cell(row.prob_improvement, 2)
    cells = {
        "rank": (str(rank), str(rank)),
        "agent": (row.label, agent),
        "privileged": ("privileged" if row.privileged else "no",
                       f'<span class="badge priv">{_e(PRIVILEGED_LABEL)}</span>' if row.privileged else "no"),
        "mean_J": _est_cell(row.mean_J),
        "iqm_J": _est_cell(row.iqm_J),
        "time_avg_aoi": _plain(row.time_avg_aoi),
        "time_max_aoi": _plain(row.time_max_aoi),
        "zero_shot_J": _plain(row.zero_shot_J),
        "adapt_auc": _plain(row.adapt_auc),
        "gap": _plain(row.gap.value if row.gap is not None else None, 1, 100.0, " %"),
        "normalized": _est_cell(row.normalized, 3),
        "prob_improvement": prob,
        "runs": (str(row.runs), str(row.runs)),
        "failures": (str(row.failures), str(row.failures)),
    }
    return [(kind, *cells[key]) for key, _, kind in COLUMNS]


def _table(board: "Board") -> str:
    head = "".join(f'<th data-key="{key}" data-type="{kind}" class="{kind}" title="sort by {_e(name)}">{_e(name)}</th>'
                   for key, name, kind in COLUMNS)
    body = []
    for rank, row in enumerate(board.rows, 1):
        tds = "".join(f'<td class="{kind}" data-value="{_e(value)}">{shown}</td>'
                      for kind, value, shown in _cells(rank, row, board.best_reference))
        body.append(f'<tr class="{"submission" if row.submission else "reference"}">{tds}</tr>')
    return (f'<div class="scroll"><table class="lb" id="lb-{_e(board.slug)}" data-initial-sort="mean_J">'
            f'<thead><tr>{head}</tr></thead>'
            f'<tbody>\n{chr(10).join(body)}\n</tbody></table></div>')


def _section(board: "Board", plots: Sequence[str]) -> str:
    recs = board.records
    meta = [
        ("test tasks", ", ".join(distinct_values(recs, "task_id"))
         + f" ({plural(len({stratum(r) for r in recs}), 'test task')})"),
        ("seeds", ", ".join(distinct_values(recs, "seed"))),
        ("test-manifest hash", ", ".join(distinct_values(recs, "manifest_hash")) or "—"),
        ("versions", ", ".join(distinct_values(recs, "versions")) or "—"),
        ("git commit", ", ".join(distinct_values(recs, "git_commit")) or "—"),
    ]
    parts = [f"<section><h2>{_e(section_title(board, markdown=False))}</h2>", _table(board),
             '<ul class="meta">' + "".join(f"<li><b>{_e(k)}</b>: <code>{_e(v)}</code></li>" for k, v in meta) + "</ul>"]
    failed = [(row.label, reason) for row in board.rows for reason in row.failure_reasons]
    if failed:
        parts.append(f"<details><summary>{len(failed)} failed run(s)</summary><ul>"
                     + "".join(f"<li><b>{_e(a)}</b>: {_e(r)}</li>" for a, r in failed) + "</ul></details>")
    if board.not_applicable:
        parts.append(f"<details><summary>{len(board.not_applicable)} agent-variant pair(s) not applicable (not run)"
                     "</summary><ul>" + "".join(f"<li><b>{_e(a)}</b> on <code>{_e(t)}</code>: {_e(r)}</li>"
                                                for a, t, r in board.not_applicable) + "</ul></details>")
    for name in plots:
        parts.append(f'<figure><img src="{_e(name)}" alt="{_e(name)}" loading="lazy"><figcaption class="note">'
                     f"{_e(name)}</figcaption></figure>")
    parts.append(f'<p class="note">Reproduce:</p><pre class="cmd">{_e(reproduce_command(board))}</pre></section>')
    return "\n".join(parts)


def _page(title: str, body: str) -> str:
    return (f'<!DOCTYPE html>\n<html lang="en"><head><meta charset="utf-8">'
            f'<meta name="viewport" content="width=device-width, initial-scale=1"><title>{_e(title)}</title>'
            f"<style>{_CSS}</style></head><body>\n{body}\n"
            '<pre id="selftest-result" data-status="pending" hidden></pre>\n'
            f"<script>{_JS}</script>\n</body></html>\n")


def render_family_html(family: str, boards: Sequence["Board"], plots: Mapping[str, Sequence[str]] | None = None) -> str:
    """The HTML text of `leaderboards/<family>/index.html`."""
    intro = (f"<h1>uavbench leaderboard: the <code>{_e(family)}</code> family</h1>"
             '<p class="note">Lower J (the paper\'s objective, eq. 9) is better; rows start sorted by mean J. Click a '
             "header to sort by it (again to reverse). Intervals are 95 % stratified-bootstrap CIs over test tasks. "
             "<i>gap to bound</i> = (J − J<sub>bound</sub>) / J<sub>bound</sub>; <i>normalized</i> = "
             "(J<sub>random</sub> − J) / (J<sub>random</sub> − J<sub>bound</sub>); <i>P(improvement)</i>: "
             "probability that a run beats a run of the best reference on the same task. Orange rows are "
             "third-party submissions. "
             'See <a href="LEADERBOARD.md">LEADERBOARD.md</a> and <a href="../index.html">all families</a>.</p>')
    sections = [_section(b, (plots or {}).get(b.slug, [])) for b in boards]
    return _page(f"uavbench leaderboard: {family}", intro + "\n".join(sections))


def render_index_html(boards: Mapping[str, Sequence["Board"]]) -> str:
    """The HTML text of `leaderboards/index.html`: one row per family and section."""
    head = "".join(f'<th data-key="{k}" data-type="{t}" class="{t}">{_e(n)}</th>' for k, n, t in (
        ("family", "family", "text"), ("section", "section", "text"), ("agent", "best agent", "text"),
        ("mean_J", "its mean J", "num"), ("runs", "agents", "num"), ("finding", "finding", "text")))
    rows = []
    for family, sections in sorted(boards.items()):
        for b in sections:
            best = b.rows[0] if b.rows and b.rows[0].mean_J is not None else None
            link = f'<a href="{_e(family)}/index.html">{_e(family)}</a>'
            rows.append("<tr>" + "".join([
                f'<td class="text" data-value="{_e(family)}">{link}</td>',
                f'<td class="text">{_e(section_title(b, markdown=False))}</td>',
                f'<td class="text">{_e(best.label) if best else "—"}</td>',
                f'<td class="num" data-value="{_num_value(best.mean_J.value) if best else ""}">'
                f'{f"{best.mean_J.value:.1f}" if best else "—"}</td>',
                f'<td class="num" data-value="{len(b.rows)}">{len(b.rows)}</td>',
                f'<td class="text">{_e(section_finding(b) or "—")}</td>',
            ]) + "</tr>")
    body = ("<h1>uavbench leaderboards</h1><p class=\"note\">One page per task family; lower J is better.</p>"
            f'<table class="lb" id="lb-index"><thead><tr>{head}</tr></thead><tbody>{"".join(rows)}</tbody></table>')
    return _page("uavbench leaderboards", body)


def selftest_verdict(dom: str) -> dict[str, Any] | None:
    """The JSON verdict of the `#selftest` hook found in a dumped DOM (None when absent)."""
    import re

    m = re.search(r'<pre id="selftest-result"[^>]*>(.*?)</pre>', dom, re.S)
    if not m or not m.group(1).strip():
        return None
    return json.loads(html.unescape(m.group(1)))
