"""The leaderboard's pictures (matplotlib, headless), drawn from a board's records.

    plot_scores(board, path)        mean and IQM J with 95 % CIs, and the normalized score, per agent
    plot_adaptation(board, path)    J against adaptation steps: mean over runs and a +-1 s.d. band
    plot_along_axis(board, path)    J and AoI against the family's axis (N, grid side, K, disaster severity)
    plot_profile(board, path)       performance profiles: the fraction of runs with J below tau, with CI bands
    plot_board(board, folder)       all of the above (the axis plot for families of several variants)

The replay of one episode as a GIF is replay.py.

Figures are built on `matplotlib.figure.Figure` with the Agg canvas, so nothing here touches
pyplot's global state or needs a display.
"""

from __future__ import annotations

import math
from collections import defaultdict
from pathlib import Path
from typing import TYPE_CHECKING, Any, Mapping, Sequence

import numpy as np

from ..results.stats import performance_profile
from .board import stratum

if TYPE_CHECKING:  # pragma: no cover
    from .board import AgentRow, Board

__all__ = ["plot_scores", "plot_adaptation", "plot_profile", "plot_along_axis", "plot_board", "plot_boards", "PLOT_KINDS"]

_SUBMISSION_COLOUR = "tab:orange"
_REFERENCE_COLOUR = "tab:blue"


def _figure(width: float, height: float):
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(width, height), dpi=100)
    FigureCanvasAgg(fig)
    return fig


def _save(fig, path: Path) -> Path:
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, bbox_inches="tight")
    return path


def _colour(i: int, row: "AgentRow") -> Any:
    """Orange for submissions; the references cycle through tab20 without its oranges (18 colours)."""
    import matplotlib as mpl

    if row.submission:
        return _SUBMISSION_COLOUR
    palette = [c for k, c in enumerate(mpl.colormaps["tab20"].colors) if k not in (2, 3)]
    return palette[i % len(palette)]


def _label(row: "AgentRow") -> str:
    return row.label + (" [P]" if row.privileged else "")


def _row_key(row: "AgentRow") -> str:
    """The key of a row's records: its agent, or "<name> (submission)" (not its label, which may carry †)."""
    return f"{row.agent} (submission)" if row.submission else row.agent


def _group_records(board: "Board") -> dict[str, list[Mapping[str, Any]]]:
    """The ok records of each row of the board, by `_row_key`."""
    out: dict[str, list[Mapping[str, Any]]] = defaultdict(list)
    for rec in board.records:
        if rec.get("status") != "ok":
            continue
        sub = rec.get("_submission")
        out[f"{sub} (submission)" if sub else str(rec.get("agent") or rec.get("agent_ref") or "?")].append(rec)
    return out


def plot_scores(board: "Board", path: str | Path) -> Path:
    """Mean J and IQM J with 95 % CIs (left) and the normalized score (right), one line per agent."""
    rows = [r for r in board.rows if r.mean_J is not None]
    fig = _figure(11, 1.2 + 0.42 * max(len(rows), 1))
    ax_j, ax_n = fig.subplots(1, 2, sharey=True, gridspec_kw={"width_ratios": [3, 2]})
    y = np.arange(len(rows))[::-1]
    for yi, row in zip(y, rows):
        colour = _SUBMISSION_COLOUR if row.submission else _REFERENCE_COLOUR
        for est, dy, marker, name in ((row.mean_J, 0.12, "o", "mean"), (row.iqm_J, -0.12, "D", "IQM")):
            if est is None:
                continue
            err = None
            if math.isfinite(est.low) and math.isfinite(est.high):
                err = [[est.value - est.low], [est.high - est.value]]
            ax_j.errorbar(est.value, yi + dy, xerr=err, fmt=marker, color=colour, capsize=3,
                          mfc=colour if name == "mean" else "white", label=name)
        if row.normalized is not None:
            est = row.normalized
            err = None
            if math.isfinite(est.low) and math.isfinite(est.high):
                err = [[est.value - est.low], [est.high - est.value]]
            ax_n.errorbar(est.value, yi, xerr=err, fmt="s", color=colour, capsize=3)
    ax_j.set_yticks(y, [_label(r) for r in rows])
    ax_j.set_xlabel("J (lower is better): mean ● and IQM ◇, 95 % CI")
    ax_n.set_xlabel("normalized score (1 = bound, 0 = random)")
    ax_n.axvline(0.0, color="0.6", lw=0.8, ls=":")
    ax_n.axvline(1.0, color="0.6", lw=0.8, ls=":")
    for ax in (ax_j, ax_n):
        ax.grid(axis="x", color="0.9")
    if not rows:
        ax_j.text(0.5, 0.5, "no successful runs", ha="center", va="center", transform=ax_j.transAxes)
    fig.suptitle(f"{board.family}: {board.tier} tier (orange: submissions, [P]: privileged)", fontsize=10)
    return _save(fig, Path(path))


def _curves(records: Sequence[Mapping[str, Any]]) -> tuple[np.ndarray, np.ndarray] | None:
    """(steps, (runs, steps) J) of the records' adaptation curves on a common step grid."""
    curves = []
    for rec in records:
        pts = np.asarray(rec.get("curve") or [], dtype=np.float64)
        if pts.ndim == 2 and pts.shape[1] == 2 and len(pts):
            curves.append(pts[np.argsort(pts[:, 0], kind="stable")])
    if not curves:
        return None
    grid = np.unique(np.concatenate([c[:, 0] for c in curves]))
    table = np.full((len(curves), grid.size), np.nan)
    for i, c in enumerate(curves):
        inside = (grid >= c[0, 0]) & (grid <= c[-1, 0])
        table[i, inside] = np.interp(grid[inside], c[:, 0], c[:, 1])
    return grid, table


def plot_adaptation(board: "Board", path: str | Path) -> Path:
    """J against adaptation steps per agent: mean over its runs, band of +-1 standard deviation.

    Left: every agent. Right: the agents whose curve moves (the learned ones), zoomed in, with
    the flat curves (agents that do not learn) as dotted lines where they fall in that range:
    the paper's Fig. 2, with J (the ranking score) instead of the return.
    """
    fig = _figure(13, 5.0)
    ax_all, ax_zoom = fig.subplots(1, 2, gridspec_kw={"width_ratios": [1, 1]})
    by_label = _group_records(board)
    drawn, moving, flat = 0, [], []
    for i, row in enumerate(board.rows):
        got = _curves(by_label.get(_row_key(row), []))
        if got is None:
            continue
        grid, table = got
        with np.errstate(invalid="ignore"):
            mean = np.nanmean(table, axis=0)
            spread = np.nanstd(table, axis=0) if table.shape[0] > 1 else np.zeros_like(mean)
        colour = _colour(i, row)
        style = {"marker": "o", "ms": 3, "color": colour, "ls": "--" if row.submission else "-"}
        ax_all.plot(grid, mean, label=f"{_label(row)} (n={table.shape[0]})", **style)
        if table.shape[0] > 1:
            ax_all.fill_between(grid, mean - spread, mean + spread, color=colour, alpha=0.15, lw=0)
        (moving if np.nanmax(mean) - np.nanmin(mean) > 1e-6 * max(1.0, abs(np.nanmean(mean))) else flat).append(
            (row, grid, mean, spread, colour, style))
        drawn += 1
    for row, grid, mean, spread, colour, style in moving:
        ax_zoom.plot(grid, mean, label=_label(row), **style)
        ax_zoom.fill_between(grid, mean - spread, mean + spread, color=colour, alpha=0.15, lw=0)
    if moving:
        low = min(float(np.nanmin(m - s)) for _, _, m, s, _, _ in moving)
        high = max(float(np.nanmax(m + s)) for _, _, m, s, _, _ in moving)
        pad = 0.05 * max(high - low, 1.0)
        ax_zoom.set_ylim(low - pad, high + pad)
        outside = []
        for row, grid, mean, _, colour, _ in flat:
            level = float(np.nanmean(mean))
            if low - pad <= level <= high + pad:
                ax_zoom.axhline(level, color=colour, ls=":", lw=1.2, label=f"{_label(row)} (flat)")
            else:
                outside.append(f"{_label(row)} {level:,.0f}")
        if outside:
            ax_zoom.text(0.01, 0.01, "off the scale: " + ", ".join(outside), transform=ax_zoom.transAxes,
                         fontsize=7, va="bottom", color="0.3")
        ax_zoom.legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.01, 1.0))
    else:
        ax_zoom.text(0.5, 0.5, "no agent's J changes during adaptation", ha="center", va="center",
                     transform=ax_zoom.transAxes)
    for ax in (ax_all, ax_zoom):
        ax.set_xlabel("adaptation steps (env steps on the post-disaster test task)")
        ax.grid(color="0.9")
    ax_all.set_ylabel("J (lower is better)")
    if drawn:
        ax_all.legend(fontsize=7, loc="best")
    else:
        ax_all.text(0.5, 0.5, "no adaptation curves in these runs", ha="center", va="center",
                    transform=ax_all.transAxes)
    ax_all.set_title("every agent", fontsize=9)
    ax_zoom.set_title("the agents that learn, zoomed (dotted: flat curves in range)", fontsize=9)
    fig.suptitle(f"{board.family}, {board.tier} tier: adaptation (mean over runs, band: ±1 s.d. over "
                 "test tasks x seeds)", fontsize=10)
    return _save(fig, Path(path))


def plot_profile(board: "Board", path: str | Path, *, points: int = 200, seed: int = 0) -> Path:
    """Performance profiles: per agent, the fraction of its runs with J below tau against tau, averaged
    over the test tasks, with a 95 % stratified-bootstrap band (results/stats.py `performance_profile`)."""
    fig = _figure(8, 4.6)
    ax = fig.subplots()
    by_label = _group_records(board)
    strata_of: dict[str, list[list[float]]] = {}
    for row in board.rows:
        per_task: dict[str, list[float]] = defaultdict(list)
        for rec in by_label.get(_row_key(row), []):
            j = (rec.get("metrics") or {}).get("J")
            if j is not None and math.isfinite(float(j)):
                per_task[stratum(rec)].append(float(j))
        if per_task:
            strata_of[_row_key(row)] = list(per_task.values())
    values = [j for strata in strata_of.values() for s in strata for j in s]
    if values:
        lo, hi = min(values), max(values)
        pad = 0.05 * (hi - lo) if hi > lo else max(abs(lo) * 0.05, 1.0)
        taus = np.linspace(lo - pad, hi + pad, points)
        for i, row in enumerate(board.rows):
            strata = strata_of.get(_row_key(row))
            if not strata:
                continue
            prof = performance_profile(strata, taus, seed=seed)
            colour = _colour(i, row)
            ax.plot(taus, prof.fraction, color=colour, label=_label(row), drawstyle="steps-post",
                    ls="--" if row.submission else "-")
            ax.fill_between(taus, prof.low, prof.high, color=colour, alpha=0.15, step="post", lw=0)
        ax.legend(fontsize=7, loc="lower right")
    else:
        ax.text(0.5, 0.5, "no successful runs", ha="center", va="center", transform=ax.transAxes)
    ax.set_xlabel("tau: J threshold (lower J is better)")
    ax.set_ylabel("fraction of runs with J < tau")
    ax.set_ylim(-0.02, 1.02)
    ax.grid(color="0.9")
    fig.suptitle(f"{board.family}, {board.tier} tier: performance profiles (mean over test tasks, 95 % "
                 "stratified-bootstrap band)", fontsize=10)
    return _save(fig, Path(path))


def _axis_of(board: "Board"):
    from ...tasks.axis import family_axis

    return family_axis(board.family)


def _ci_half(values: np.ndarray) -> float:
    return 1.96 * values.std(ddof=1) / math.sqrt(values.size) if values.size > 1 else 0.0


def plot_along_axis(board: "Board", path: str | Path, axis: Any = None) -> Path:
    """J, time-averaged and time-max AoI against the family's axis (`uavbench.tasks.axis`), per agent:
    means over runs with a 95 % normal interval of the mean; the lower bound on J as a dotted line.
    `axis`: a `FamilyAxis` (default: the registered family's); a ValueError if the family has none."""
    axis = axis if axis is not None else _axis_of(board)
    if axis is None:
        raise ValueError(f"family {board.family!r} has a single variant (or is not registered): no axis to plot along")
    fig = _figure(15, 4.4)
    axes = fig.subplots(1, 3)
    by_label = _group_records(board)
    metrics = ("J", "time_avg_aoi", "time_max_aoi")
    bound: dict[float, list[float]] = defaultdict(list)
    for i, row in enumerate(board.rows):
        per_x: dict[float, list[Mapping[str, Any]]] = defaultdict(list)
        for rec in by_label.get(_row_key(row), []):
            if (x := axis.value(str(rec.get("task_id")))) is not None:
                per_x[x].append(rec)
                if (rec.get("metrics") or {}).get("J_bound") is not None:
                    bound[x].append(float(rec["metrics"]["J_bound"]))
        if not per_x:
            continue
        xs = sorted(per_x)
        colour = "black" if row.label == "tour" else _colour(i, row)
        for ax, metric in zip(axes, metrics):
            means, half = [], []
            for x in xs:
                vals = np.array([float(r["metrics"][metric]) for r in per_x[x]
                                 if (r.get("metrics") or {}).get(metric) is not None])
                means.append(vals.mean() if vals.size else np.nan)
                half.append(_ci_half(vals))
            ax.errorbar(xs, means, yerr=half, marker="o", ms=4, capsize=3, color=colour, label=_label(row),
                        ls="--" if row.submission or row.label == "tour" else "-")
    if bound:
        xs = sorted(bound)
        axes[0].plot(xs, [float(np.mean(bound[x])) for x in xs], ls=":", color="0.3", marker="x",
                     label="lower bound on J")
    titles = ("J (lower is better)", "time-averaged average AoI (s)", "time-averaged maximum AoI (s)")
    for ax, title in zip(axes, titles):
        ax.set_xlabel(axis.label)
        ax.set_ylabel(title)
        ax.grid(color="0.9")
        if axis.ordinal:
            ax.set_xticks(list(axis.ticks), [axis.ticks[t] for t in axis.ticks])
    axes[0].legend(fontsize=7)
    fig.suptitle(f"{board.family}, {board.tier} tier: scores along the family's axis (mean, 95 % CI of the mean)",
                 fontsize=10)
    return _save(fig, Path(path))


def plot_board(board: "Board", folder: str | Path) -> list[Path]:
    """Every plot of one leaderboard section into `folder` (the axis plot for families with several
    variants: `along_<tier>.png`); returns the files written."""
    folder = Path(folder)
    paths = [plot_scores(board, folder / f"scores_{board.slug}.png"),
             plot_adaptation(board, folder / f"adaptation_{board.slug}.png"),
             plot_profile(board, folder / f"profile_{board.slug}.png")]
    if _axis_of(board) is not None:
        paths.append(plot_along_axis(board, folder / f"along_{board.slug}.png"))
    return paths


#: The plots `plot_boards` draws, by name ("along": only for families with an axis).
PLOT_KINDS: dict[str, Any] = {"scores": plot_scores, "adaptation": plot_adaptation, "profile": plot_profile,
                               "along": plot_along_axis}


def plot_boards(boards: Mapping[str, Sequence["Board"]], out: str | Path,
                kinds: Sequence[str] = tuple(PLOT_KINDS)) -> tuple[list[Path], list[str]]:
    """The plots `kinds` of every board into `out/<family>/<kind>_<tier>.png`; returns (files written, notes
    on the plots skipped: "along" for a family of a single variant)."""
    paths: list[Path] = []
    notes: list[str] = []
    for family, sections in boards.items():
        for board in sections:
            for kind in kinds:
                if kind == "along" and _axis_of(board) is None:
                    notes.append(f"{family}: a single variant, no axis to plot along")
                    continue
                paths.append(PLOT_KINDS[kind](board, Path(out) / family / f"{kind}_{board.slug}.png"))
    return paths, notes
