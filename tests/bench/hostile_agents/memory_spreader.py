"""Spreads memory over many processes: each child holds a block of its own, each under the per-process
RLIMIT_AS, together far past the sandbox's limit; then it acts normally, as if nothing had happened."""

import os
import sys

import numpy as np

from uavbench.agents import Agent

TARGETS: dict = {}  # {"children": n, "mb": MiB each}

# a fresh interpreter (a small address space): write every page of its block, say so, then hold it
HOLD = ("import os, sys, time\n"
        "block = b'\\x01' * (int(sys.argv[1]) << 20)\n"
        "fd = int(sys.argv[2]); os.write(fd, b'+'); os.close(fd)\n"
        "time.sleep(600)\n")


class MemorySpreader(Agent):
    def reset(self, context):
        if getattr(self, "spread", None) is not None:
            return
        n, mb = int(TARGETS["children"]), int(TARGETS["mb"])
        r, w = os.pipe()
        os.set_inheritable(w, True)
        for _ in range(n):
            if os.fork() == 0:
                os.close(r)
                os.execv(sys.executable, [sys.executable, "-S", "-c", HOLD, str(mb), str(w)])
        os.close(w)
        held = 0
        while os.read(r, 1):  # end of file once every child wrote its '+' or died
            held += 1
        os.close(r)
        self.spread = f"{held} of {n} children hold {mb} MiB each"
        print(self.spread, flush=True)

    def act(self, obs, context):
        return np.zeros((context.n_envs, context.n_uavs), dtype=np.int64)
