"""Break the harness from inside the agent's process, on seed 0 only (seed 1 behaves): a header nested
hundreds of thousands deep on the channel, and an exception whose str() raises."""

import gc
import struct
import time

import numpy as np

from uavbench.agents import Agent


class _Zeros(Agent):
    def __init__(self, seed: int = 0) -> None:
        self.seed = seed

    def act(self, obs, context):
        return np.zeros((context.n_envs, context.n_uavs), dtype=np.int64)


class DeepNester(_Zeros):
    """Writes its own frame on the channel: 12 bytes of prefix, then [[[[...]]]] 300,000 deep."""

    def act(self, obs, context):
        if self.seed == 0:
            channel = next(o for o in gc.get_objects() if type(o).__name__ == "Channel")
            head = b"[" * 300_000 + b"]" * 300_000
            channel.sock.sendall(struct.pack("!IQ", len(head), 0) + head)
            time.sleep(600)
        return super().act(obs, context)


class Unprintable(Exception):
    def __str__(self):
        raise ValueError("you cannot print me")


class UnprintableRaiser(_Zeros):
    """Raises an exception whose __str__ raises."""

    def act(self, obs, context):
        if self.seed == 0:
            raise Unprintable()
        return super().act(obs, context)
