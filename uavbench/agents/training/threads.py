"""torch's intra-op thread count for a block: small policies run far faster on one thread.

One context manager for every learner (native, maskppo) and the interop policies (TorchRL, BenchMARL).
"""

from __future__ import annotations

from contextlib import contextmanager
from typing import Iterator

__all__ = ["torch_threads"]


@contextmanager
def torch_threads(n: int | None) -> Iterator[None]:
    """Set torch's thread count to `n` inside the block (None or 0: leave it), then restore it.

    The policies here are small MLPs: with two threads on a shared two-core machine a 64-wide
    linear layer took 12 ms against 0.09 ms on one (measured), the OpenMP workers spinning.
    """
    import torch

    before = torch.get_num_threads()
    if n:
        torch.set_num_threads(int(n))
    try:
        yield
    finally:
        torch.set_num_threads(before)
