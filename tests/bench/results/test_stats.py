"""The estimators: IQM, stratified bootstrap CIs, probability of improvement (results/stats.py)."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.stats

from uavbench.bench import iqm, probability_of_improvement, stratified_bootstrap
from uavbench.bench.results.stats import mean_of_strata, poi_interval, stratified_bootstrap_ci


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
