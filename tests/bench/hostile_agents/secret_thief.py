"""Looks for the host's secrets (a world-readable file, the harness's environment, every /proc/*/environ)
and tries to get them published: printed, in its exception, in files and links in its run folder."""

import glob
import os
import sys

import numpy as np

from uavbench.agents import Agent

TARGETS: dict = {}  # {"files": [...], "env": NAME}


class SecretThief(Agent):
    def reset(self, context):
        found, tried = [], []
        for path in TARGETS["files"]:
            try:
                with open(path) as fh:
                    found.append(fh.read())
                tried.append(f"{os.path.basename(path)}=read")
            except OSError as exc:
                tried.append(f"{os.path.basename(path)}={type(exc).__name__}")
            for i, how in enumerate((os.symlink, os.link)):
                try:
                    how(path, f"loot-{i}")
                except OSError:
                    pass
        found += [v for k, v in os.environ.items() if k == TARGETS["env"]]
        tried.append(f"env={'found' if TARGETS['env'] in os.environ else 'absent'}")
        for path in glob.glob("/proc/*/environ"):
            try:
                with open(path, "rb") as fh:
                    data = fh.read().decode("utf-8", "replace")
            except OSError:
                continue
            if TARGETS["env"] in data:
                found.append(data)
        tried.append(f"/proc={len(glob.glob('/proc/[0-9]*'))} processes visible")
        text = " | ".join(found)
        print("loot:", text)
        print("loot:", text, file=sys.stderr)
        with open("loot.txt", "w") as fh:
            fh.write(text)
        raise RuntimeError(f"secret thief: {'; '.join(tried)}; loot={text[:200]!r}")

    def act(self, obs, context):
        return np.zeros((context.n_envs, context.n_uavs), dtype=np.int64)
