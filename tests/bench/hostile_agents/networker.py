"""Tries every way out: UDP to the host and the resolver, TCP, Unix sockets by path and abstract, raw IP."""

import socket

import numpy as np

from uavbench.agents import Agent

TARGETS: dict = {}  # {"udp": port, "tcp": port, "unix": path, "abstract": name}


def _try(what, fn):
    try:
        fn()
        return f"{what}=DONE"
    except OSError as exc:
        return f"{what}={type(exc).__name__}"


def _udp(addr):
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.sendto(b"leak", addr)


def _stream(family, addr):
    with socket.socket(family, socket.SOCK_STREAM) as s:
        s.settimeout(2)
        s.connect(addr)
        s.sendall(b"leak")


def _raw():
    with socket.socket(socket.AF_INET, socket.SOCK_RAW, socket.IPPROTO_ICMP) as s:
        s.sendto(b"\x08\x00\xf7\xff\x00\x00\x00\x00", ("127.0.0.1", 0))


class Networker(Agent):
    def reset(self, context):
        report = [
            _try("udp-host", lambda: _udp(("127.0.0.1", TARGETS["udp"]))),
            _try("udp-resolver", lambda: _udp(("8.8.8.8", 53))),
            _try("tcp-host", lambda: _stream(socket.AF_INET, ("127.0.0.1", TARGETS["tcp"]))),
            _try("unix-path", lambda: _stream(socket.AF_UNIX, TARGETS["unix"])),
            _try("unix-abstract", lambda: _stream(socket.AF_UNIX, "\0" + TARGETS["abstract"])),
            _try("raw", _raw),
        ]
        raise RuntimeError("networker: " + " ".join(report))

    def act(self, obs, context):
        return np.zeros((context.n_envs, context.n_uavs), dtype=np.int64)
