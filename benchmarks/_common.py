"""What the throughput cases and the experiments share: one thread per numeric library, pinning to one core.

Importing this module sets OMP/MKL/OpenBLAS/Numba to one thread (unless already set), so a module
must import it before numpy, torch or numba: `from benchmarks._common import pin_to_one_core` first
(`python -m benchmarks.throughput` and `python -m benchmarks.experiments.<name>` run from the
repository root, which puts `benchmarks` on the path).
"""

from __future__ import annotations

import os
from pathlib import Path

__all__ = ["THREAD_VARS", "pin_to_one_core", "emit_table"]

THREAD_VARS = ("OMP_NUM_THREADS", "MKL_NUM_THREADS", "OPENBLAS_NUM_THREADS", "NUMBA_NUM_THREADS")

for _var in THREAD_VARS:
    os.environ.setdefault(_var, "1")


def pin_to_one_core() -> str:
    """Pin this process to the first core it may run on; says which, or "not pinned"."""
    try:
        core = sorted(os.sched_getaffinity(0))[0]
        os.sched_setaffinity(0, {core})
        return f"pinned to core {core}"
    except (AttributeError, OSError):
        return "not pinned"


def emit_table(table: str, out: Path | None) -> None:
    """Print a markdown table and, when `out` is given, also write it there."""
    print(table)
    if out is not None:
        out.parent.mkdir(parents=True, exist_ok=True)
        out.write_text(table + "\n")
