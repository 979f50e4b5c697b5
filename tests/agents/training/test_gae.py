"""The one GAE: a scalar reference per chain, episodes one after another in a column, both dtypes."""

from __future__ import annotations

import numpy as np
import pytest

from uavbench.agents.training.gae import gae, time_major


def _reference(reward, value, last, discount, lam, bootstrap):
    t_max, b = reward.shape
    adv = np.zeros((t_max, b))
    for c in range(b):
        run, nxt = 0.0, 0.0
        for t in range(t_max - 1, -1, -1):
            if last[t, c]:
                run, nxt = 0.0, bootstrap[c]
            run = reward[t, c] + discount[t, c] * nxt - value[t, c] + discount[t, c] * lam * run
            nxt = value[t, c]
            adv[t, c] = run
    return adv


@pytest.mark.parametrize("dtype", [np.float32, np.float64])
def test_gae_matches_a_scalar_reference_with_per_step_discounts(dtype):
    rng = np.random.default_rng(0)
    reward, value = rng.normal(size=(9, 3)), rng.normal(size=(9, 3))
    last = rng.random((9, 3)) < 0.3
    last[-1] = True
    discount = 0.9 ** rng.integers(1, 4, size=(9, 3))
    bootstrap = rng.normal(size=3)
    adv, ret = gae(reward.astype(dtype), value.astype(dtype), last, discount, 0.8, bootstrap=bootstrap)
    assert adv.dtype == dtype and ret.dtype == dtype
    ref = _reference(reward, value, last, discount, 0.8, bootstrap)
    assert np.allclose(adv, ref, atol=1e-4 if dtype == np.float32 else 1e-12)
    assert np.allclose(ret, adv + value.astype(dtype))


def test_padding_gets_nothing_and_time_major_keeps_each_chain_in_order():
    row, col, t_max, b = time_major(np.array([4, 1, 4, 4, 1]))
    assert (t_max, b) == (3, 2)
    assert row.tolist() == [0, 0, 1, 2, 1] and col.tolist() == [1, 0, 1, 1, 0]
    valid = np.array([[True], [False]])
    adv, ret = gae(np.ones((2, 1)), np.ones((2, 1)), np.array([[True], [False]]), 0.9, 0.5, valid=valid)
    assert adv[1, 0] == 0.0 and ret[1, 0] == 0.0 and adv[0, 0] == 0.0  # 1 + 0.9 * 0 - 1
