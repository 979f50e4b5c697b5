"""Aggregate statistics of runs: mean and IQM with stratified-bootstrap CIs, probability of improvement.

The estimators are those of rliable (Agarwal et al., "Deep RL at the edge of the statistical
precipice", NeurIPS 2021), implemented on NumPy/SciPy (rliable itself pins `arch < 8` and
pulls pandas and seaborn):

- scores are grouped in *strata*, one per task (here a test task: variant and index), each
  holding one score per run (seed);
- `mean`: the mean over strata of the per-stratum means (rliable's `aggregate_mean`);
- `iqm`: the 25 % trimmed mean of all scores pooled (rliable's `aggregate_iqm`,
  `scipy.stats.trim_mean(x, 0.25)`: int(n / 4) scores cut from each end);
- confidence intervals: percentile intervals of the statistic over `reps` stratified
  bootstrap resamples, each resampling the runs of every stratum with replacement and keeping
  the strata fixed (rliable's `StratifiedBootstrap` with `task_bootstrap=False`);
- `probability_of_improvement(x, y)`: the mean over the strata both share of
  P(X > Y) + P(X = Y) / 2 for a run of X and a run of Y drawn independently (the Mann-Whitney
  U statistic divided by n_x n_y, rliable's definition), for scores where higher is better;
- `performance_profile(strata, taus)`: the fraction of runs with a score below each tau (the mean
  over strata of each stratum's fraction; rliable's run-score distribution for a score where
  lower is better), with stratified-bootstrap CI bands.

tests/bench/results/test_stats.py checks these against rliable on the same scores.

`summarize(records)` builds the leaderboard rows: per family and overall, per agent.
With one seed per task (the smoke and quick tiers) every stratum has one run and the
bootstrap intervals have zero width: they measure the seed-to-seed spread only.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass
from typing import Any, Callable, Collection, Sequence

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .records import PROTOCOL, RunRecord

__all__ = ["Interval", "iqm", "mean_of_strata", "stratified_bootstrap", "stratified_bootstrap_ci",
           "probability_of_improvement", "performance_profile", "Profile",
           "poi_interval", "SummaryRow", "summarize", "is_reference"]


@dataclass(frozen=True)
class Interval:
    """A point estimate and its confidence interval [low, high]."""

    value: float
    low: float
    high: float

    def to_dict(self) -> dict[str, float | None]:
        return {k: (None if v is None or not math.isfinite(v) else float(v)) for k, v in asdict(self).items()}


def _strata(strata: Sequence[ArrayLike]) -> list[NDArray[np.float64]]:
    out = [np.asarray(s, dtype=np.float64).reshape(-1) for s in strata]
    out = [s for s in out if s.size]
    if not out:
        raise ValueError("no scores: every stratum is empty")
    return out


def trim_mean(a: ArrayLike, proportion: float, axis: int | None = None) -> Any:
    """Mean after cutting int(proportion * n) of the sorted values from each end (scipy's definition)."""
    arr = np.asarray(a, dtype=np.float64)
    if axis is None:
        arr, axis = arr.reshape(-1), 0
    n = arr.shape[axis]
    cut = int(proportion * n)
    if cut >= n - cut:
        raise ValueError(f"proportion {proportion} cuts every one of the {n} values")
    part = np.partition(arr, (cut, n - cut - 1), axis=axis) if n > 1 else arr
    return np.mean(np.take(part, np.arange(cut, n - cut), axis=axis), axis=axis)


def iqm(scores: ArrayLike | Sequence[ArrayLike], axis: int | None = None) -> Any:
    """Interquartile mean: the mean of the middle 50 % (scipy's trim_mean with 0.25 cut from each end)."""
    if isinstance(scores, (list, tuple)) and scores and np.ndim(scores[0]) > 0 and axis is None:
        scores = np.concatenate([np.asarray(s, dtype=np.float64).reshape(-1) for s in scores])
    return trim_mean(np.asarray(scores, dtype=np.float64), 0.25, axis=axis)


def mean_of_strata(strata: Sequence[ArrayLike]) -> float:
    """The mean over strata of each stratum's mean."""
    return float(np.mean([s.mean() for s in _strata(strata)]))


_STATISTICS = ("mean", "iqm")


def stratified_bootstrap(strata: Sequence[ArrayLike], statistic: str | Callable[[list[NDArray]], NDArray] = "mean",
                         *, reps: int = 2000, confidence: float = 0.95, seed: int = 0) -> Interval:
    """The statistic ("mean", "iqm", or a function of the list of resampled strata, each (reps, n_m),
    returning (reps,)) with its percentile CI over `reps` stratified bootstrap resamples."""
    data = _strata(strata)
    if not 0 < confidence < 1:
        raise ValueError(f"confidence must be in (0, 1), got {confidence!r}")
    if isinstance(statistic, str):
        if statistic not in _STATISTICS:
            raise ValueError(f"statistic must be one of {_STATISTICS} or a function, got {statistic!r}")
        name = statistic

        def statistic(res: list[NDArray]) -> NDArray:
            if name == "mean":
                return np.mean(np.stack([r.mean(axis=1) for r in res], axis=1), axis=1)
            return trim_mean(np.concatenate(res, axis=1), 0.25, axis=1)

    point = float(statistic([s[None, :] for s in data])[0])
    rng = np.random.default_rng(seed)
    resampled = [s[rng.integers(0, s.size, size=(reps, s.size))] for s in data]
    values = np.asarray(statistic(resampled), dtype=np.float64)
    alpha = (1.0 - confidence) / 2.0
    low, high = np.percentile(values, [100 * alpha, 100 * (1 - alpha)])
    return Interval(point, float(low), float(high))


def stratified_bootstrap_ci(values: ArrayLike, strata: Sequence[Any], statistic: str = "mean", *, reps: int = 2000,
                            confidence: float = 0.95, seed: int = 0) -> tuple[float, float]:
    """(low, high) of `stratified_bootstrap` for flat `values` labelled by `strata` (one label per value)."""
    vals = np.asarray(values, dtype=np.float64).reshape(-1)
    if len(strata) != vals.size:
        raise ValueError(f"one stratum label per value is needed: {vals.size} values, {len(strata)} labels")
    groups: dict[Any, list[float]] = {}
    for v, key in zip(vals, strata, strict=True):
        groups.setdefault(key, []).append(float(v))
    ci = stratified_bootstrap(list(groups.values()), statistic, reps=reps, confidence=confidence, seed=seed)
    return ci.low, ci.high


def _poi_pairs(x: NDArray, y: NDArray) -> float:
    diff = x[:, None] - y[None, :]
    return float(((diff > 0).sum() + 0.5 * (diff == 0).sum()) / diff.size)


def _paired(x_strata: Sequence[ArrayLike], y_strata: Sequence[ArrayLike]) -> list[tuple[NDArray, NDArray]]:
    """The strata (by position) where both x and y have scores, as flat float arrays."""
    if len(x_strata) != len(y_strata):
        raise ValueError(f"x and y need the same strata, got {len(x_strata)} and {len(y_strata)}")
    pairs = [(np.asarray(a, float).reshape(-1), np.asarray(b, float).reshape(-1))
             for a, b in zip(x_strata, y_strata, strict=True)]
    pairs = [(a, b) for a, b in pairs if a.size and b.size]
    if not pairs:
        raise ValueError("no stratum has scores of both x and y")
    return pairs


def probability_of_improvement(x_strata: Sequence[ArrayLike], y_strata: Sequence[ArrayLike]) -> float:
    """Mean over strata of P(X > Y) + P(X = Y)/2 (higher scores are better); strata are paired by position."""
    return float(np.mean([_poi_pairs(a, b) for a, b in _paired(x_strata, y_strata)]))


def poi_interval(x_strata: Sequence[ArrayLike], y_strata: Sequence[ArrayLike], *, reps: int = 2000,
                 confidence: float = 0.95, seed: int = 0) -> Interval:
    """`probability_of_improvement` with a CI: x's and y's runs are resampled independently per stratum."""
    point = probability_of_improvement(x_strata, y_strata)
    pairs = _paired(x_strata, y_strata)
    rng = np.random.default_rng(seed)
    total = np.zeros(reps)
    for a, b in pairs:
        ra = a[rng.integers(0, a.size, size=(reps, a.size))]
        rb = b[rng.integers(0, b.size, size=(reps, b.size))]
        diff = ra[:, :, None] - rb[:, None, :]
        total += ((diff > 0).sum(axis=(1, 2)) + 0.5 * (diff == 0).sum(axis=(1, 2))) / (a.size * b.size)
    values = total / len(pairs)
    alpha = (1.0 - confidence) / 2.0
    low, high = np.percentile(values, [100 * alpha, 100 * (1 - alpha)])
    return Interval(point, float(low), float(high))


@dataclass(frozen=True)
class Profile:
    """A performance profile: at each threshold tau, the fraction of runs below it and its CI band."""

    taus: NDArray[np.float64]      # (T,) thresholds, increasing
    fraction: NDArray[np.float64]  # (T,) mean over strata of the fraction of a stratum's runs with score < tau
    low: NDArray[np.float64]       # (T,) lower end of the percentile CI at each tau
    high: NDArray[np.float64]      # (T,) upper end


def performance_profile(strata: Sequence[ArrayLike], taus: ArrayLike, *, reps: int = 2000, confidence: float = 0.95,
                        seed: int = 0) -> Profile:
    """The fraction of runs with a score below each of `taus` (lower scores are better, as J), averaged over
    strata, with percentile bands over `reps` stratified bootstrap resamples (as `stratified_bootstrap`)."""
    data = _strata(strata)
    if not 0 < confidence < 1:
        raise ValueError(f"confidence must be in (0, 1), got {confidence!r}")
    grid = np.asarray(taus, dtype=np.float64).reshape(-1)
    point = np.mean([(s[:, None] < grid[None, :]).mean(axis=0) for s in data], axis=0)
    rng = np.random.default_rng(seed)
    boot = np.zeros((reps, grid.size))
    for s in data:
        resampled = s[rng.integers(0, s.size, size=(reps, s.size))]
        boot += (resampled[:, :, None] < grid[None, None, :]).mean(axis=1)
    boot /= len(data)
    alpha = (1.0 - confidence) / 2.0
    low, high = np.percentile(boot, [100 * alpha, 100 * (1 - alpha)], axis=0)
    return Profile(grid, point, low, high)


# ------------------------------------------------------------------------------------ leaderboard rows
def is_reference(agent_ref: str, references: Collection[str] | None = None) -> bool:
    """Whether `agent_ref` is a reference agent: one of `references` (e.g. `uavbench.agents.list_agents()`),
    or, without them, a plain name (not a file or module reference, "path.py:Class" / "module:Class")."""
    if ":" in agent_ref:
        return False
    return True if references is None else agent_ref in references


@dataclass
class SummaryRow:
    """One agent in one group (a family, or "overall"): the aggregates of its ok runs."""

    group: str
    agent: str
    agent_ref: str
    privileged: bool
    runs: int
    ok: int
    failed: int
    violations: int
    tasks: int
    J: Interval | None
    J_iqm: Interval | None
    gap: Interval | None
    normalized: Interval | None
    normalized_iqm: Interval | None
    zero_shot_J: float | None
    adapt_auc: float | None
    poi: Interval | None
    """P(this agent's J < the best reference's J) (ties 1/2), None for the best reference itself."""
    best_reference: str | None

    def to_dict(self) -> dict[str, Any]:
        out = {k: v for k, v in asdict(self).items()}
        for key in ("J", "J_iqm", "gap", "normalized", "normalized_iqm", "poi"):
            value = getattr(self, key)
            out[key] = value.to_dict() if value is not None else None
        return out


def _strata_of(records: Sequence[RunRecord], metric: str) -> dict[tuple[str, int], list[float]]:
    out: dict[tuple[str, int], list[float]] = {}
    for rec in records:
        value = rec.metric(metric) if rec.ok else None
        if value is not None and math.isfinite(value):
            out.setdefault((rec.task_id, rec.index), []).append(value)
    return out


def _group_rows(group: str, records: Sequence[RunRecord], *, reps: int, seed: int, raw_j: bool,
                references: Collection[str] | None) -> list[SummaryRow]:
    by_agent: dict[str, list[RunRecord]] = {}
    # A canonical order (the bootstrap draws stratum by stratum, means sum in order): every number of a row
    # is then a function of the scores alone, not of the order the store returned them in.
    for rec in sorted(records, key=lambda r: (r.task_id, r.index, r.seed, r.run_id)):
        by_agent.setdefault(rec.agent_ref, []).append(rec)

    def interval(strata: dict, stat: str) -> Interval | None:
        values = [v for v in strata.values() if v]
        return stratified_bootstrap(values, stat, reps=reps, seed=seed) if values else None

    def mean_of(recs: list[RunRecord], metric: str) -> float | None:
        vals = [rec.metric(metric) for rec in recs if rec.ok and rec.metric(metric) is not None]
        return float(np.mean(vals)) if vals else None

    j_strata = {ref: _strata_of(recs, "J") for ref, recs in by_agent.items()}
    norm = {ref: interval(_strata_of(recs, "normalized"), "mean") for ref, recs in by_agent.items()}
    refs = [ref for ref in by_agent if is_reference(ref, references) and j_strata[ref]]

    def rank_key(ref: str) -> float:
        n = norm[ref]
        if n is not None:
            return -n.value
        return mean_of_strata(list(j_strata[ref].values()))

    best = min(refs, key=rank_key) if refs else None
    rows = []
    for ref, recs in by_agent.items():
        js = j_strata[ref]
        poi = None
        if best is not None and ref != best and js:
            shared = [key for key in js if key in j_strata[best]]
            if shared:  # J: lower is better, so compare -J
                poi = poi_interval([-np.array(js[k]) for k in shared], [-np.array(j_strata[best][k]) for k in shared],
                                   reps=reps, seed=seed)
        statuses = [r.status for r in recs]
        rows.append(SummaryRow(
            group=group, agent=recs[0].agent, agent_ref=ref, privileged=any(r.privileged for r in recs),
            runs=len(recs), ok=statuses.count("ok"), failed=statuses.count("failed"),
            violations=statuses.count("violation"), tasks=len(js),
            J=interval(js, "mean") if raw_j else None, J_iqm=interval(js, "iqm") if raw_j else None,
            gap=interval(_strata_of(recs, "gap"), "mean"), normalized=norm[ref],
            normalized_iqm=interval(_strata_of(recs, "normalized"), "iqm"),
            zero_shot_J=mean_of(recs, "zero_shot_J") if raw_j else None,
            adapt_auc=mean_of(recs, "adapt_auc") if raw_j else None, poi=poi, best_reference=best,
        ))
    rows.sort(key=lambda r: (r.J.value if r.J is not None else math.inf,
                             -(r.normalized.value if r.normalized is not None else -math.inf)))
    return rows


def summarize(records: Sequence[RunRecord], *, references: Collection[str] | None = None, reps: int = 2000,
              seed: int = 0) -> list[SummaryRow]:
    """Leaderboard rows: for each family (ranked by mean J) and "overall" (ranked by normalized score).

    `references`: the agent refs P(improvement) may compare against (the best of them by normalized
    score; `is_reference`), e.g. `uavbench.agents.list_agents()`; None: every plain name.
    Only ok runs enter the aggregates; failed runs and violations are counted in every row.
    Raw J (and its IQM, zero-shot J, AUC) is left out of "overall" when it spans several
    families, whose J scales differ; the gap and the normalized score are scale-free.
    """
    by_family: dict[str, list[RunRecord]] = {}
    for rec in records:  # a family's v1 ("discover") runs follow another protocol: a group of their own
        group = rec.family if rec.protocol == PROTOCOL else f"{rec.family} ({rec.protocol.removeprefix('uavbench-')})"
        by_family.setdefault(group, []).append(rec)
    rows: list[SummaryRow] = []
    for family in sorted(by_family):
        rows.extend(_group_rows(family, by_family[family], reps=reps, seed=seed, raw_j=True, references=references))
    if len(by_family) > 1:
        overall = _group_rows("overall", list(records), reps=reps, seed=seed, raw_j=False, references=references)
        overall.sort(key=lambda r: -(r.normalized.value if r.normalized is not None else -math.inf))
        rows.extend(overall)
    return rows
