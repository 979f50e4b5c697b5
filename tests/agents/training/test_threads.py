"""torch's thread count for a block, restored after it (also after an error); None leaves it."""

from __future__ import annotations

import pytest

torch = pytest.importorskip("torch")

from uavbench.agents.training.threads import torch_threads  # noqa: E402


def test_the_count_is_set_in_the_block_and_restored_after_it():
    before = torch.get_num_threads()
    with torch_threads(1):
        assert torch.get_num_threads() == 1
    assert torch.get_num_threads() == before
    with pytest.raises(RuntimeError), torch_threads(1):
        raise RuntimeError("inside")
    assert torch.get_num_threads() == before
    with torch_threads(None):
        assert torch.get_num_threads() == before
