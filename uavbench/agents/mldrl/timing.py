"""The clock of the timing breakdowns: wall time by default, or the process's CPU time.

On a machine shared with other jobs, wall time measures the contention as much as the code; the
CPU time of a single-threaded process (`set_clock("cpu")`) is what the wall time would be on an
idle core. The benchmark reports both.
"""

from __future__ import annotations

import time

__all__ = ["clock", "set_clock"]

_CLOCKS = {"wall": time.perf_counter, "cpu": time.process_time}
_current = time.perf_counter


def clock() -> float:
    """Seconds on the current clock (only differences are meaningful)."""
    return _current()


def set_clock(name: str) -> None:
    """Use "wall" (time.perf_counter) or "cpu" (time.process_time) for every timing of MLDRL."""
    global _current
    if name not in _CLOCKS:
        raise ValueError(f"clock must be one of {sorted(_CLOCKS)}, got {name!r}")
    _current = _CLOCKS[name]
