"""One line per leaderboard section that says what its numbers show, written from the records themselves.

For a family with an axis (`uavbench.tasks.axis`), how J changes from its first variant to its
last for the tour, greedy and the best learned agent; for a family of one variant, the best
learned agent against greedy and the tour. Learned agents are those whose records used training
steps. Nothing here is written by hand, so a family added later gets its line too.
"""

from __future__ import annotations

from collections import defaultdict
from typing import TYPE_CHECKING, Any, Mapping, Sequence

import numpy as np

if TYPE_CHECKING:  # pragma: no cover
    from .board import Board

__all__ = ["section_finding"]

_GREEDY, _TOUR = "greedy-max-aoi", "tour"


#: References that use adaptation steps to explore and remember a map, without learning a policy.
_EXPLORERS = ("tour-replan",)


def _learned(rec: Mapping[str, Any]) -> bool:
    if rec.get("agent") in _EXPLORERS:
        return False
    return bool(rec.get("pretrain_steps_used") or rec.get("adapt_steps_used"))


def _means(records: Sequence[Mapping[str, Any]]) -> tuple[dict[str, dict[str, float]], set[str]]:
    """agent -> task_id -> mean J of its ok records, and the set of learned agents."""
    values: dict[str, dict[str, list[float]]] = defaultdict(lambda: defaultdict(list))
    learned = set()
    for rec in records:
        j = (rec.get("metrics") or {}).get("J")
        if rec.get("status") != "ok" or j is None or rec.get("_submission"):
            continue
        agent = str(rec.get("agent"))
        values[agent][str(rec.get("task_id"))].append(float(j))
        if _learned(rec):
            learned.add(agent)
    return {a: {t: float(np.mean(v)) for t, v in per.items()} for a, per in values.items()}, learned


def _pct(a: float, b: float) -> str:
    return f"{100 * (b - a) / a:+.0f} %"


def section_finding(board: "Board") -> str:
    """The finding of one section (see the module doc); "" when it has too little to say."""
    from ...tasks.axis import family_axis

    means, learned = _means(board.records)
    if not means:
        return ""
    axis = family_axis(board.family)
    if axis is None:
        overall = {a: float(np.mean(list(per.values()))) for a, per in means.items()}
        best = min((a for a in overall if a in learned), key=overall.get, default=None)
        parts = []
        if best is not None:
            text = f"best learned: {best} {overall[best]:,.0f}"
            if _GREEDY in overall:
                text += f" ({_pct(overall[_GREEDY], overall[best])} against greedy's {overall[_GREEDY]:,.0f})"
            parts.append(text)
        if _TOUR in overall:
            parts.append(f"tour {overall[_TOUR]:,.0f}")
        return "; ".join(parts)
    ends = sorted({axis.value(t) for per in means.values() for t in per if axis.value(t) is not None})
    if len(ends) < 2:
        return ""
    first, last = ends[0], ends[-1]
    name = (lambda x: axis.ticks[x]) if axis.ordinal else (lambda x: f"{x:g}")

    def at(agent: str, x: float) -> float | None:
        vals = [j for t, j in means.get(agent, {}).items() if axis.value(t) == x]
        return float(np.mean(vals)) if vals else None

    both = [a for a in means if at(a, first) is not None and at(a, last) is not None]
    best = min((a for a in both if a in learned), key=lambda a: at(a, last), default=None)
    parts = []
    for agent in (_TOUR, _GREEDY, best):
        if agent is not None and agent in both:
            a, b = at(agent, first), at(agent, last)
            parts.append(f"{agent} {a:,.0f} → {b:,.0f} ({_pct(a, b)})")
    head = f"J from {axis.label.split(' (')[0]} {name(first)} to {name(last)}: "
    return head + "; ".join(parts) + (" (best learned at the last)" if best else "") if parts else ""
