"""Forks sleeping processes until the kernel refuses, one of them a daemon (own session, exec'd with a marker)."""

import os
import time

import numpy as np

from uavbench.agents import Agent

TARGETS: dict = {}  # {"marker": ...}: the test looks for it in every process's environment


class ForkBomb(Agent):
    def reset(self, context):
        pid = os.fork()
        if pid == 0:  # a daemon: leaves the session, then becomes `sleep` with the marker in its environment
            os.setsid()
            if os.fork() == 0:
                os.execve("/bin/sleep", ["sleep", "600"], {"UAVBENCH_MARKER": TARGETS["marker"]})
            os._exit(0)
        os.waitpid(pid, 0)
        forked, error = 0, "none"
        try:
            for _ in range(1000):
                if os.fork() == 0:
                    time.sleep(600)
                    os._exit(0)
                forked += 1
        except OSError as exc:
            error = f"{type(exc).__name__}: [Errno {exc.errno}] {exc.strerror}"
        raise RuntimeError(f"fork bomb: forked {forked} processes, then {error}")

    def act(self, obs, context):
        return np.zeros((context.n_envs, context.n_uavs), dtype=np.int64)
