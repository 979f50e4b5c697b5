"""The benchmarks' tests import `benchmarks` from the repository root, on one thread as its scripts run."""

from __future__ import annotations

from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]


@pytest.fixture()
def benchmarks_importable(monkeypatch):
    """`benchmarks` importable, with the thread variables its `_common` sets on import restored afterwards."""
    for var in ("OMP_NUM_THREADS", "MKL_NUM_THREADS", "OPENBLAS_NUM_THREADS", "NUMBA_NUM_THREADS"):
        monkeypatch.setenv(var, "1")
    monkeypatch.syspath_prepend(str(ROOT))
    return ROOT
