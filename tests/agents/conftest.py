"""Fixtures of the agent tests; makes agent_helpers importable whatever pytest's import mode."""

import os
import sys

import pytest

_HERE = os.path.dirname(os.path.abspath(__file__))
if _HERE not in sys.path:
    sys.path.insert(0, _HERE)

from agent_helpers import sensors_at, tiny_params  # noqa: E402


@pytest.fixture
def corners_3x3():
    """A 3 x 3 grid with one sensor in each corner cell (0, 2, 6, 8): the optimal tour is the
    8-move perimeter."""
    params = tiny_params(3, moves=200)
    return sensors_at([0, 2, 6, 8], params), params
