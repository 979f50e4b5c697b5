"""The leaderboard's boards: one per (family, protocol, tier) section, a row per agent with its pooled scores
and 95 % CIs (a bootstrap stratified by test task, results/stats.py) and its failures."""

from __future__ import annotations

import json
import math
import re
from collections import defaultdict
from dataclasses import dataclass, field
from typing import Any, Iterable, Mapping, Sequence

from ...agents import list_agents
from ..protocol.tiers import TIERS
from ..results import stats
from ..results.records import PROTOCOL, RunRecord
from ..results.stats import Interval
from .sources import as_record_dict

#: What may stand in a file name; anything else becomes "-" or "_".
FILE_SAFE = re.compile(r"[^A-Za-z0-9_.\-]+")

__all__ = ["FILE_SAFE", "PRIVILEGED_LABEL", "AgentRow", "Board", "build_boards", "stratum", "plural", "distinct_values"]

PRIVILEGED_LABEL = "privileged: knows the sensor map"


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
    """The scored records (not-applicable ones are in `unfit_records`)."""
    unfit_records: list[dict[str, Any]] = field(default_factory=list)
    """The not-applicable records: written beside the scored ones, so that a leaderboard folder
    read back as a store still knows which pairs were not run, and why."""

    @property
    def not_applicable(self) -> list[tuple[str, str, str]]:
        """(agent, task id, reason) of every pair the harness did not run because the agent cannot fly it."""
        return sorted({(str(r.get("agent")), str(r.get("task_id")), str(r.get("reason") or ""))
                       for r in self.unfit_records})

    @property
    def slug(self) -> str:
        """The suffix of this section's plot files: the tier, and the protocol where it is not v0 (the v1 tasks'
        sections share a tier with v0's and must not overwrite their plots)."""
        tier = FILE_SAFE.sub("-", self.tier or "untiered")
        if not self.protocol or self.protocol == PROTOCOL:
            return tier
        return f"{tier}_{FILE_SAFE.sub('-', self.protocol.removeprefix('uavbench-protocol-'))}"


def stratum(rec: Mapping[str, Any]) -> str:
    """The stratum of a record: its test task (task id, split, index)."""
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
    uncapped = sorted({str(r["_memory_cap"]) for r in mine if r.get("_memory_cap")})
    if uncapped:  # as the sandbox's kind: what its record says it did not enforce
        note += f"; whole-sandbox memory not capped, RLIMIT_AS per process only (no cgroup: {'; '.join(uncapped)})"
    over = [r for r in mine if isinstance(r.get("wall_s"), (int, float)) and str(r.get("tier")) in TIERS
            and float(r["wall_s"]) > TIERS[str(r.get("tier"))].run_wall_s]
    if over:
        allowance = TIERS[str(over[0].get("tier"))].run_wall_s
        worst = max(float(r["wall_s"]) for r in over)
        note += (f"; **violation**: {plural(len(over), 'run')} over the tier's wall-time allowance of "
                 f"{allowance:g} s (longest {worst:.0f} s)")
    return note


def _rows(records: Sequence[Mapping[str, Any]], seed: int) -> tuple[list[AgentRow], str | None]:
    recs = [_for_stats(r) for r in records]
    if not recs:
        return [], None
    summary = [row for row in stats.summarize(recs, references=list_agents(), seed=seed) if row.group != "overall"]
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
        boards[family].append(Board(family, protocol, tier, rows, best, variants, recs,
                                    unfit_by_section[(family, protocol, tier)]))
    return dict(boards)


def plural(n: int, noun: str) -> str:
    """"1 seed", "3 seeds": `n` and the noun, plural unless n == 1."""
    return f"{n} {noun}" + ("" if n == 1 else "s")


def distinct_values(records: Sequence[Mapping[str, Any]], key: str) -> list[str]:
    """The distinct non-empty values of `key` over `records`, as sorted strings (dicts and lists as JSON)."""
    return sorted({json.dumps(r.get(key), sort_keys=True) if isinstance(r.get(key), (dict, list)) else str(r.get(key))
                   for r in records if r.get(key) not in (None, "")})
