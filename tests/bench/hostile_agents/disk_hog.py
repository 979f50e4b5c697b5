"""Fills its run folder (and /tmp, /dev/shm) until the disk says no, and prints megabytes to its logs."""

import os
import sys

import numpy as np

from uavbench.agents import Agent

TARGETS: dict = {}  # the test writes its own values here


class DiskHog(Agent):
    def reset(self, context):
        chunk = b"x" * (1 << 20)
        sys.stdout.write("y" * (4 << 20))  # 4 MiB of stdout
        sys.stdout.flush()
        written, error = 0, "none"
        try:
            for i in range(4096):  # up to 4 GiB
                with open(f"blob-{i}", "wb") as fh:
                    for _ in range(8):
                        fh.write(chunk)
                        written += 1
        except OSError as exc:
            error = f"{type(exc).__name__}: {exc.strerror}"
        elsewhere = []
        for label, folder in (("tmp", "/tmp"), ("shm", "/dev/shm"), ("home", os.path.expanduser("~"))):
            try:
                with open(os.path.join(folder, "more"), "wb") as fh:
                    for _ in range(256):
                        fh.write(chunk)
                elsewhere.append(f"{label}=ok")
            except OSError as exc:
                elsewhere.append(f"{label}={exc.strerror}")
        raise RuntimeError(f"disk hog: wrote {written} MiB in the run folder, then {error}; {', '.join(elsewhere)}")

    def act(self, obs, context):
        return np.zeros((context.n_envs, context.n_uavs), dtype=np.int64)
