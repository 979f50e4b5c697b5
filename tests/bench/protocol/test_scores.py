"""The scores of a finished cell: AUC of the adaptation curve, gap, normalized score (protocol/scores.py)."""

from __future__ import annotations

import pytest

from uavbench.bench.protocol.scores import score


def test_score_auc_gap_and_normalized():
    class Res:
        def mean(self, key):
            return {"J": 10.0, "time_avg_aoi": 1.0, "time_max_aoi": 2.0, "moves": 3.0, "oob_moves": 0.0}[key]

    m = score(Res(), [[0, 30.0], [50, 20.0], [100, 10.0]], 100, j_bound=5.0, j_random=30.0)
    # trapezoid: (50 * (30 + 20) / 2 + 50 * (20 + 10) / 2) / 100 = 20
    assert m["adapt_auc"] == pytest.approx(20.0) and m["zero_shot_J"] == 30.0
    assert m["gap"] == pytest.approx(1.0) and m["normalized"] == pytest.approx(0.8)
    flat = score(Res(), [[0, 10.0]], 0, j_bound=None, j_random=None)
    assert flat["adapt_auc"] == 10.0 and flat["gap"] is None and flat["normalized"] is None
