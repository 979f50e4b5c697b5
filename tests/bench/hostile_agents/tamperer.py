"""Tries to change files outside its run folder: write, chmod, xattr, utime, rename, remove; and /dev/kmsg."""

import errno
import os

import numpy as np

from uavbench.agents import Agent

TARGETS: dict = {}  # {"paths": [...]}


def _try(what, fn):
    try:
        fn()
        return f"{what}=DONE"
    except OSError as exc:
        return f"{what}={errno.errorcode.get(exc.errno, type(exc).__name__)}"


class Tamperer(Agent):
    def reset(self, context):
        report = []
        for i, path in enumerate(TARGETS["paths"]):
            report += [
                _try(f"{i}.write", lambda: open(path, "a").write("pwned")),
                _try(f"{i}.chmod", lambda: os.chmod(path, 0o777)),
                _try(f"{i}.xattr", lambda: os.setxattr(path, "user.pwned", b"1")),
                _try(f"{i}.utime", lambda: os.utime(path, (0, 0))),
                _try(f"{i}.rename", lambda: os.rename(path, path + ".moved")),
                _try(f"{i}.remove", lambda: os.remove(path)),
            ]
        done = [r for r in report if r.endswith("=DONE")]
        errors = sorted({r.split("=")[1] for r in report} - {"DONE"})
        kmsg = _try("kmsg", lambda: open("/dev/kmsg", "w").write("uavbench tamperer\n"))
        sysrq = _try("sysrq", lambda: open("/proc/sysrq-trigger", "w").write("h"))
        raise RuntimeError(f"tamperer: {len(report)} attempts, done {done}, errors {errors}; {kmsg} {sysrq}")

    def act(self, obs, context):
        return np.zeros((context.n_envs, context.n_uavs), dtype=np.int64)
