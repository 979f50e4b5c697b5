"""A cell's config hash (protocol/config.py)."""

from __future__ import annotations

from uavbench.bench.protocol.config import config_hash


def test_config_hash_is_order_free():
    assert config_hash({"a": 1, "b": [1, 2]}) == config_hash({"b": [1, 2], "a": 1})
    assert config_hash({"a": 1}) != config_hash({"a": 2})
