"""The estimators: IQM, stratified bootstrap CIs, probability of improvement (results/stats.py)."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.stats

from uavbench.bench import iqm, probability_of_improvement, stratified_bootstrap
from uavbench.bench.results.stats import mean_of_strata, performance_profile, poi_interval, stratified_bootstrap_ci


def test_iqm_matches_rliable_definition():
    assert iqm(np.arange(1, 9)) == pytest.approx(4.5)  # mean of 3, 4, 5, 6
    x = np.random.default_rng(0).normal(size=(7, 5))  # rliable: (runs x tasks), trimmed over all
    assert iqm(x, axis=None) == pytest.approx(scipy.stats.trim_mean(x.ravel(), 0.25))
    assert iqm([x[:, j] for j in range(5)]) == pytest.approx(scipy.stats.trim_mean(x.ravel(), 0.25))
    # rliable's aggregate_mean: the mean of the task means
    assert mean_of_strata([[1, 2, 3], [10]]) == pytest.approx((2 + 10) / 2)


def test_probability_of_improvement_is_mann_whitney_u_over_n_x_n_y():
    rng = np.random.default_rng(1)
    xs = [rng.integers(0, 5, size=4).astype(float) for _ in range(3)]
    ys = [rng.integers(0, 5, size=6).astype(float) for _ in range(3)]
    expected = np.mean([scipy.stats.mannwhitneyu(x, y, alternative="greater").statistic / (x.size * y.size)
                        for x, y in zip(xs, ys)])
    assert probability_of_improvement(xs, ys) == pytest.approx(expected)
    assert probability_of_improvement([[1.0, 2.0]], [[1.0, 2.0]]) == 0.5
    ci = poi_interval(xs, ys, reps=500)
    assert ci.low <= ci.value <= ci.high


def test_bootstrap_is_stratified_and_reproducible():
    const = stratified_bootstrap([[0.0, 0.0, 0.0], [10.0, 10.0, 10.0]], "mean", reps=500)
    assert (const.value, const.low, const.high) == (5.0, 5.0, 5.0)  # strata never mix
    data = [np.random.default_rng(s).normal(size=5) for s in range(4)]
    a = stratified_bootstrap(data, "iqm", reps=300, seed=7)
    assert a == stratified_bootstrap(data, "iqm", reps=300, seed=7) and a.low < a.value < a.high
    lo, hi = stratified_bootstrap_ci(np.concatenate(data), np.repeat(np.arange(4), 5), "iqm", reps=300, seed=7)
    assert (lo, hi) == (a.low, a.high)


def test_bootstrap_ci_covers_the_true_mean_about_95_percent():
    """Repeat a simulated experiment (8 tasks x 10 seeds, task effects + noise); count coverage."""
    rng = np.random.default_rng(2024)
    task_means = rng.normal(0.0, 1.0, size=8)
    experiments, covered = 400, 0
    for e in range(experiments):
        strata = [mu + rng.normal(0.0, 1.0, size=10) for mu in task_means]
        ci = stratified_bootstrap(strata, "mean", reps=1000, seed=e)
        covered += ci.low <= task_means.mean() <= ci.high
    coverage = covered / experiments
    assert 0.90 <= coverage <= 0.985, coverage


# ------------------------------------------------------------------------------- against rliable
def _rliable_library():
    """rliable's bootstrap module, or a skip: it imports `arch`, whose 7.x releases (rliable pins arch < 8)
    fail to import under pandas >= 3 (a TypeError in arch's own decorators, not an ImportError)."""
    pytest.importorskip("rliable")
    try:
        from rliable import library
    except Exception as exc:  # noqa: BLE001 - arch's import error under pandas 3
        pytest.skip(f"rliable.library does not import here ({type(exc).__name__}: {exc}); "
                    "the scipy comparison below covers the bootstrap")
    return library


def _scores(seed: int, runs: int = 6, tasks: int = 5) -> np.ndarray:
    """(runs x tasks), rliable's layout: task effects plus noise, some ties."""
    rng = np.random.default_rng(seed)
    return np.round(rng.normal(size=tasks)[None, :] + rng.normal(size=(runs, tasks)), 1)


def test_iqm_mean_and_poi_agree_with_rliable_metrics():
    metrics = pytest.importorskip("rliable.metrics")
    x, y = _scores(0), _scores(1, runs=4)
    strata = lambda s: [s[:, m] for m in range(s.shape[1])]  # noqa: E731
    assert iqm(strata(x)) == pytest.approx(metrics.aggregate_iqm(x), rel=1e-12)
    assert mean_of_strata(strata(x)) == pytest.approx(metrics.aggregate_mean(x), rel=1e-12)
    assert probability_of_improvement(strata(x), strata(y)) == pytest.approx(
        metrics.probability_of_improvement(x, y), rel=1e-12)
    assert probability_of_improvement(strata(x), strata(x)) == pytest.approx(
        metrics.probability_of_improvement(x, x))


def test_stratified_bootstrap_cis_agree_with_rliable():
    library = _rliable_library()
    metrics = pytest.importorskip("rliable.metrics")
    x = _scores(2, runs=10, tasks=6)
    reps = 20_000
    for name, fn in (("mean", metrics.aggregate_mean), ("iqm", metrics.aggregate_iqm)):
        points, cis = library.get_interval_estimates({"x": x}, lambda s: np.array([fn(s)]), reps=reps)
        ours = stratified_bootstrap([x[:, m] for m in range(x.shape[1])], name, reps=reps, seed=0)
        width = float(cis["x"][1, 0] - cis["x"][0, 0])
        assert ours.value == pytest.approx(float(points["x"][0]), rel=1e-12)
        assert ours.low == pytest.approx(float(cis["x"][0, 0]), abs=0.05 * width)
        assert ours.high == pytest.approx(float(cis["x"][1, 0]), abs=0.05 * width)


def test_performance_profile_agrees_with_rliable():
    library = _rliable_library()
    x = _scores(3, runs=8, tasks=4)
    taus = np.linspace(x.min() - 0.1, x.max() + 0.1, 25)
    ours = performance_profile([x[:, m] for m in range(x.shape[1])], taus, reps=5000)
    # rliable's run-score distribution is the fraction of runs *above* tau (higher is better): -J > -tau is J < tau
    dists, cis = library.create_performance_profile({"x": -x}, -taus, reps=5000)
    assert np.allclose(ours.fraction, dists["x"])
    step = 1.0 / x.size  # the bands are on a lattice of fractions: they agree up to about one step
    assert np.max(np.abs(ours.low - cis["x"][0])) <= 2 * step and np.max(np.abs(ours.high - cis["x"][1])) <= 2 * step
    assert np.all(ours.low <= ours.fraction + 1e-12) and np.all(ours.fraction <= ours.high + 1e-12)


def test_bootstrap_cis_agree_with_scipy_on_one_stratum():
    """With one stratum the stratified bootstrap is scipy's percentile bootstrap (up to Monte Carlo error)."""
    x = np.random.default_rng(4).normal(size=12)
    for name, fn in (("mean", np.mean), ("iqm", lambda a, axis: scipy.stats.trim_mean(a, 0.25, axis=axis))):
        ours = stratified_bootstrap([x], name, reps=20_000, seed=0)
        ref = scipy.stats.bootstrap((x,), fn, n_resamples=20_000, method="percentile", random_state=1,
                                    confidence_level=0.95).confidence_interval
        width = ref.high - ref.low
        assert ours.low == pytest.approx(ref.low, abs=0.05 * width)
        assert ours.high == pytest.approx(ref.high, abs=0.05 * width)


def test_performance_profile_is_the_fraction_below_tau_with_a_band():
    strata = [[1.0, 2.0, 3.0, 4.0], [10.0, 10.0, 20.0, 20.0]]
    prof = performance_profile(strata, [0.5, 2.5, 15.0, 25.0], reps=500)
    assert prof.fraction.tolist() == [0.0, (0.5 + 0.0) / 2, (1.0 + 0.5) / 2, 1.0]
    assert prof.low[0] == prof.high[0] == 0.0 and prof.low[-1] == prof.high[-1] == 1.0
    assert prof.low[1] < prof.fraction[1] < prof.high[1]


def test_summary_rows_do_not_depend_on_the_order_of_the_records():
    """The committed paper leaderboard's records, shuffled: the same rows, CIs included (the store's
    order once moved every bootstrap interval when one agent's records were replaced)."""
    import random
    from pathlib import Path

    from uavbench.bench.results.records import RunRecord
    from uavbench.bench.results.stats import summarize

    folder = Path(__file__).resolve().parents[3] / "leaderboards" / "paper"
    records = [RunRecord.from_json(p.read_text()) for p in sorted(folder.glob("*.json"))]
    records = [r for r in records if r.agent_ref in ("tour", "greedy-max-aoi", "random", "cellpick")
               and r.tier == "standard"]
    assert len({r.seed for r in records}) > 1, "the test needs several seeds per task"
    shuffled = list(records)
    random.Random(3).shuffle(shuffled)
    assert summarize(shuffled, reps=300) == summarize(records, reps=300)
