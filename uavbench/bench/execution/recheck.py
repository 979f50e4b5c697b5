"""Re-run committed harness records (same agent, task, test index, seed and tier) and compare their scores.

A leaderboard's records are JSON files (`leaderboards/<family>/*.json`). `recheck` re-computes
each selected one through the harness, into a scratch results store (the committed records and
stores are never touched), and compares J and the other final metrics.

- An agent that does not learn must reproduce every record exactly.
- A learned agent is judged on its mean over the re-run records of one task and tier
  (`summarize`), within `rtol_learned` (relative). One learned run's J is a chaotic function of
  float rounding, which differs across CPUs (docs/protocol.md "Reproducibility"), so a single
  record may move by more; its difference is shown, and counts only through the mean.

It also says whether the agent's code and configuration are still those of the record (its config
hash): if not, a difference is expected and is reported as such, not as a failure.
"""

from __future__ import annotations

import json
import math
import tempfile
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Iterable, Sequence

from ..protocol.loading import load_agent
from ..protocol.planning import plan_cells
from ..protocol.tiers import get_tier
from .run import run_protocol

__all__ = ["RecheckResult", "AgentVerdict", "select_records", "recheck_records", "recheck", "summarize",
           "LEARNED_RTOL"]

#: Default relative tolerance on a learned agent's mean metrics over its re-runs (docs/protocol.md).
LEARNED_RTOL = 0.05

_METRICS = ("J", "time_avg_aoi", "time_max_aoi")


@dataclass
class RecheckResult:
    """One record and its re-run."""

    record: dict[str, Any]
    rerun: dict[str, Any] | None
    learned: bool
    same_code: bool
    """The agent's current code and configuration hash to the record's config hash."""
    rtol: float
    problems: list[str] = field(default_factory=list)
    """What fails this record: a re-run that did not finish, or a non-learning agent's scores that differ."""
    beyond: list[str] = field(default_factory=list)
    """A learned record's metrics that moved by more than `rtol` (judged through the mean, `summarize`)."""

    @property
    def ok(self) -> bool:
        return not self.problems

    @property
    def rel_diff(self) -> float:
        if self.rerun is None:
            return math.nan
        a, b = _metric(self.record, "J"), _metric(self.rerun, "J")
        return abs(a - b) / max(abs(a), 1e-12)

    def row(self) -> list[str]:
        r = self.record
        new = "-" if self.rerun is None else f"{_metric(self.rerun, 'J'):,.1f}"
        if not self.ok:
            verdict = "code changed" if not self.same_code else "DIFFERS"
        else:
            verdict = "beyond tolerance (judged by the mean)" if self.beyond else "ok"
        return [str(r.get("agent")), f"{r.get('task_id')}[{r.get('index')}]", str(r.get("seed")), str(r.get("tier")),
                f"{_metric(r, 'J'):,.1f}", new, f"{100 * self.rel_diff:.3f} %",
                f"{100 * self.rtol:g} %", verdict]


def _metric(record: dict[str, Any], key: str) -> float:
    value = (record.get("metrics") or {}).get(key)
    return float(value) if value is not None else math.nan


def _is_learned(record: dict[str, Any]) -> bool:
    return bool(record.get("pretrain_steps_used") or record.get("adapt_steps_used"))


def _read_records(paths: Iterable[str | Path]) -> list[dict[str, Any]]:
    out = []
    for path in paths:
        path = Path(path)
        files = sorted(path.glob("*.json")) if path.is_dir() else [path]
        if not files or not all(f.is_file() for f in files):
            raise FileNotFoundError(f"no records at {path}: give record files (*.json) or folders that hold them")
        for file in files:
            try:
                data = json.loads(file.read_text(encoding="utf-8"))
            except (OSError, json.JSONDecodeError) as exc:
                raise ValueError(f"{file}: not a readable record ({exc})") from None
            if isinstance(data, dict) and "run_id" in data and "metrics" in data:
                out.append(data)
    return out


def select_records(paths: Iterable[str | Path], *, agents: Sequence[str] | None = None,
                   per_agent: int | None = None, tier: str | None = None) -> list[dict[str, Any]]:
    """Finished records under `paths`, optionally only `agents` / `tier`, at most `per_agent` of each agent
    (the lowest index and seed first, so that a selection is the same every time)."""
    records = [r for r in _read_records(paths) if r.get("status") == "ok"]
    if agents:
        records = [r for r in records if r.get("agent") in set(agents) or r.get("agent_ref") in set(agents)]
    if tier:
        records = [r for r in records if r.get("tier") == tier]
    records.sort(key=lambda r: (str(r.get("agent")), str(r.get("task_id")), int(r.get("seed", 0)),
                                int(r.get("index", 0)), str(r.get("created_at"))))
    if per_agent is not None:
        kept: dict[str, int] = {}
        out = []
        for r in records:
            n = kept.get(str(r.get("agent")), 0)
            if n < per_agent:
                out.append(r)
                kept[str(r.get("agent"))] = n + 1
        records = out
    return records


def _differences(where: str, recorded: dict[str, float], rerun: dict[str, float], rtol: float) -> list[str]:
    out = []
    for key in _METRICS:
        a, b = recorded.get(key, math.nan), rerun.get(key, math.nan)
        if not (math.isnan(a) and math.isnan(b)) and not abs(a - b) <= rtol * max(abs(a), abs(b)):
            out.append(f"{where}: {key} {a:,.4f} recorded, {b:,.4f} re-run ({100 * abs(a - b) / max(abs(a), 1e-12):.3f} "
                       f"% > {100 * rtol:g} %)")
    return out


def _compare(record: dict[str, Any], rerun: dict[str, Any], rtol: float) -> list[str]:
    where = f"{record.get('agent')} on {record.get('task_id')}[{record.get('index')}] seed {record.get('seed')}"
    if rerun.get("status") != "ok":
        return [f"{where}: the re-run {rerun.get('status')}: {rerun.get('reason')}"]
    return _differences(where, {k: _metric(record, k) for k in _METRICS}, {k: _metric(rerun, k) for k in _METRICS}, rtol)


@dataclass
class AgentVerdict:
    """The re-runs of one agent on one task and tier, judged together (module doc)."""

    agent: str
    task_id: str
    tier: str
    learned: bool
    same_code: bool
    """Every re-run record's code and configuration are still those of its record."""
    rtol: float
    n: int
    recorded: dict[str, float]
    """Mean of each metric over the records that were re-run."""
    rerun: dict[str, float]
    """Mean of each metric over their re-runs."""
    problems: list[str] = field(default_factory=list)

    @property
    def ok(self) -> bool:
        return not self.problems

    @property
    def rel_diff(self) -> float:
        a, b = self.recorded.get("J", math.nan), self.rerun.get("J", math.nan)
        return abs(a - b) / max(abs(a), 1e-12)

    def row(self) -> list[str]:
        verdict = "ok" if self.ok else ("code changed" if not self.same_code else "DIFFERS")
        return [self.agent, self.task_id, self.tier, str(self.n), f"{self.recorded.get('J', math.nan):,.1f}",
                f"{self.rerun.get('J', math.nan):,.1f}", f"{100 * self.rel_diff:.3f} %",
                "exact" if not self.learned else f"{100 * self.rtol:g} % of the mean", verdict]


def summarize(results: Sequence[RecheckResult]) -> list[AgentVerdict]:
    """One verdict per (agent, task, tier): a non-learning agent passes if every record reproduced
    exactly, a learned one if every re-run finished and its mean metrics are within `rtol` of the
    records' means."""
    groups: dict[tuple[str, str, str], list[RecheckResult]] = {}
    for r in results:
        key = (str(r.record.get("agent")), str(r.record.get("task_id")), str(r.record.get("tier")))
        groups.setdefault(key, []).append(r)
    verdicts = []
    for (agent, task, tier), rs in groups.items():
        learned, rtol = rs[0].learned, rs[0].rtol
        finished = [r for r in rs if r.rerun is not None and r.rerun.get("status") == "ok"]
        recorded = {k: _mean([_metric(r.record, k) for r in finished]) for k in _METRICS}
        rerun = {k: _mean([_metric(r.rerun, k) for r in finished]) for k in _METRICS}
        problems = [p for r in rs for p in r.problems]  # a learned record's own differences are in `beyond`
        if learned and finished:
            where = f"{agent} on {task} ({tier}), mean of {len(finished)} run(s)"
            problems += _differences(where, recorded, rerun, rtol)
        verdicts.append(AgentVerdict(agent, task, tier, learned, all(r.same_code for r in rs), rtol, len(finished),
                                     recorded, rerun, problems))
    return verdicts


def _mean(values: Sequence[float]) -> float:
    return sum(values) / len(values) if values else math.nan


def recheck_records(records: Sequence[dict[str, Any]], *, rtol_learned: float = LEARNED_RTOL, workers: int = 1,
                    store: str | Path | None = None, progress: bool = False) -> list[RecheckResult]:
    """Re-run every record through the harness into a scratch store (or `store`) and compare (module doc)."""
    results = []
    with tempfile.TemporaryDirectory(prefix="uavbench-recheck-") as scratch:
        db_path = Path(store) if store is not None else Path(scratch) / "recheck.sqlite"
        for record in records:
            learned = _is_learned(record)
            rtol = rtol_learned if learned else 0.0
            ref, task, tier = str(record["agent_ref"]), str(record["task_id"]), str(record["tier"])
            seed, index = int(record["seed"]), int(record["index"])
            try:
                factory = load_agent(ref)
                cells = plan_cells(factory, task, get_tier(tier), [seed], [index])
                same = bool(cells) and cells[0][3] == record.get("config_hash")
                new = run_protocol([ref], [task], tier, seeds=[seed], indices=[index], store=db_path,
                                   workers=workers, progress=progress)
                rerun = new[0].to_dict() if new else None
            except Exception as exc:  # one record's failure loses no other's result
                results.append(RecheckResult(record, None, learned, False, rtol,
                                             [f"{ref} on {task}[{index}] seed {seed}: could not re-run: {exc}"]))
                continue
            problems = ["no record came back from the re-run"] if rerun is None else _compare(record, rerun, rtol)
            beyond: list[str] = []
            if learned and rerun is not None and rerun.get("status") == "ok":
                problems, beyond = [], problems
            results.append(RecheckResult(record, rerun, learned, same, rtol, problems, beyond))
    return results


def recheck(paths: Sequence[str | Path], *, agents: Sequence[str] | None = None, per_agent: int | None = 5,
            tier: str | None = None, rtol_learned: float = LEARNED_RTOL, workers: int = 1, progress: bool = False,
            on_start: Any = None) -> list[RecheckResult]:
    """`uavbench recheck`: select the finished records under `paths` (`select_records`) and re-run them
    (`recheck_records`); `on_start(n)` is called before the re-runs. A ValueError for a bad tolerance
    or an empty selection."""
    if not 0 <= rtol_learned < 1:
        raise ValueError(f"--rtol must be in [0, 1), got {rtol_learned}")
    if per_agent is not None and per_agent < 1:
        raise ValueError(f"--per-agent must be at least 1, got {per_agent}")
    try:
        records = select_records(paths, agents=agents, per_agent=per_agent, tier=tier)
    except FileNotFoundError as exc:
        raise ValueError(str(exc)) from None
    if not records:
        raise ValueError(f"no finished records to re-check under {', '.join(map(str, paths))}"
                         + (f" for {', '.join(agents)}" if agents else ""))
    if on_start is not None:
        on_start(len(records))
    return recheck_records(records, rtol_learned=rtol_learned, workers=workers, progress=progress)
