"""Pinned float kernels, so that learned runs give the same numbers on more x86-64 machines with AVX2.

Not on all of them: on an Intel CPU with the Ice Lake AVX-512 extensions, 14 of 34 quick-tier
cells still differ from the committed ones (docs/protocol.md, "Reproducibility").

By default MKL (torch's BLAS on x86) picks its kernels and their blocking from the CPU it finds,
and ATen picks AVX2 or AVX-512 kernels: two machines then round differently, the sampled actions
of a learned agent part after a while, and its J differs (docs/protocol.md, "Reproducibility").
`pin_float_kernels()` asks MKL for its conditional-numerical-reproducibility AVX2 path
(`MKL_CBWR=AVX2`) and caps ATen at AVX2 (`ATEN_CPU_CAPABILITY=avx2`). Both are read when torch
loads, so this runs when `uavbench` is imported, before any torch import of the package; a value
the user has set is kept, and nothing is set on a CPU without AVX2 (or off x86-64 Linux).
"""

from __future__ import annotations

import os
import platform

__all__ = ["PINNED", "pin_float_kernels"]

#: The environment variables set, and their values.
PINNED: dict[str, str] = {"MKL_CBWR": "AVX2", "ATEN_CPU_CAPABILITY": "avx2"}


def _has_avx2() -> bool:
    try:
        with open("/proc/cpuinfo") as fh:
            for line in fh:
                if line.startswith("flags"):
                    return " avx2" in line
    except OSError:
        return False
    return False


def pin_float_kernels() -> dict[str, str]:
    """Set `PINNED` in the environment where unset (x86-64 Linux with AVX2); returns what is in effect."""
    if platform.machine().lower() in ("x86_64", "amd64") and _has_avx2():
        for key, value in PINNED.items():
            os.environ.setdefault(key, value)
    return {key: os.environ.get(key, "") for key in PINNED}
