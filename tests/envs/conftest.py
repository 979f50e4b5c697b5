"""Headless matplotlib, and the reference model of tests/core importable from here."""

import os
import sys

os.environ.setdefault("MPLBACKEND", "Agg")

_CORE = os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))), "core")
if _CORE not in sys.path:
    sys.path.insert(0, _CORE)
