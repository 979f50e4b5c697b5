"""The message channel between the harness and an agent's sandboxed process: framed JSON plus raw arrays.

A frame is a 12-byte prefix (header length, payload length; network order), a JSON header
(a dict) and a payload of the arrays the header lists by name, dtype, shape and byte count.
Nothing is unpickled: arrays are rebuilt with `np.frombuffer` from numeric dtypes only
(bool, ints, floats, complex), every size is checked against the payload, and a reader caps
what it accepts (header bytes, payload bytes, nesting depth: `MAX_DEPTH`, checked before the JSON
decoder runs), so a frame from untrusted code can be wrong but never executes anything nor
exhausts the reader's stack.
An array of another dtype (object, strings) travels as an `Opaque` (its dtype name and
shape, no data), so the receiver can still say what was wrong with it.
"""

from __future__ import annotations

import json
import math
import re
import socket
import struct
import threading
import time
from dataclasses import dataclass
from typing import Any, Mapping

import numpy as np

__all__ = ["Channel", "ChannelError", "ChannelClosed", "ChannelTimeout", "Opaque", "MAX_HEADER_BYTES", "MAX_DEPTH",
           "json_depth"]

_PREFIX = struct.Struct("!IQ")
#: The largest JSON header a reader accepts.
MAX_HEADER_BYTES = 1 << 20
#: The deepest nesting of lists and objects a header may have (the harness's own headers use 3).
MAX_DEPTH = 32
_STRINGS = re.compile(rb'"(?:[^"\\]|\\.)*"')


def json_depth(data: bytes) -> int:
    """How deep lists and objects nest in the JSON text `data` (brackets inside strings do not count),
    found without parsing it: a deeply nested header must be refused before the decoder recurses."""
    stripped = np.frombuffer(_STRINGS.sub(b'""', data), dtype=np.uint8)
    if stripped.size == 0:
        return 0
    steps = (np.isin(stripped, (0x5B, 0x7B)).astype(np.int64) - np.isin(stripped, (0x5D, 0x7D)))
    return int(np.cumsum(steps).max(initial=0))
_NUMERIC = re.compile(r"^[<>|=]?[biufc][0-9]{1,2}$")
_MAX_DIMS = 32


class ChannelError(RuntimeError):
    """A frame that breaks the format (sizes, dtypes, JSON), or one larger than the reader accepts."""


class ChannelClosed(ChannelError):
    """The other end closed the channel (its process ended)."""


class ChannelTimeout(ChannelError):
    """No complete frame before the deadline."""


@dataclass(frozen=True)
class Opaque:
    """An array whose dtype does not travel (object, strings): its dtype name and shape only."""

    dtype: str
    shape: tuple[int, ...]


def _shape(value: Any) -> tuple[int, ...]:
    if not isinstance(value, list) or len(value) > _MAX_DIMS:
        raise ChannelError(f"an array shape must be a list of at most {_MAX_DIMS} ints, got {str(value)[:80]}")
    if not all(isinstance(d, int) and not isinstance(d, bool) and 0 <= d < 2**40 for d in value):
        raise ChannelError(f"an array shape must hold ints >= 0, got {str(value)[:80]}")
    return tuple(value)


class Channel:
    """One end of a connected socket, speaking frames; `send` is thread-safe, `recv` is for one reader."""

    def __init__(self, sock: socket.socket, *, max_payload_bytes: int | None = None) -> None:
        self.sock = sock
        self.max_payload_bytes = max_payload_bytes
        self._send_lock = threading.Lock()
        self._pending = bytearray()

    def close(self) -> None:
        try:
            self.sock.close()
        except OSError:  # pragma: no cover - already closed
            pass

    # ---------------------------------------------------------------------------- send
    def send(self, header: Mapping[str, Any], arrays: Mapping[str, Any] | None = None, *,
             deadline: float | None = None) -> None:
        """Write one frame: `header` (JSON-able) and `arrays` (name -> array-like); by `deadline` (monotonic)."""
        specs: list[dict[str, Any]] = []
        chunks: list[bytes | memoryview] = []
        for name, value in (arrays or {}).items():
            a = np.asarray(value)
            if a.dtype.kind in "biufc":
                a = a if a.flags.c_contiguous else a.copy(order="C")  # (ascontiguousarray makes 0-d arrays 1-d)
                specs.append({"name": name, "dtype": a.dtype.str, "shape": list(a.shape), "nbytes": a.nbytes})
                chunks.append(memoryview(a.reshape(-1).view(np.uint8)))
            else:
                specs.append({"name": name, "opaque": str(a.dtype)[:60], "shape": list(a.shape), "nbytes": 0})
        head = json.dumps({**header, "arrays": specs}, allow_nan=False, separators=(",", ":")).encode("utf-8")
        payload = sum(len(c) for c in chunks)
        data = b"".join([_PREFIX.pack(len(head), payload), head, *chunks])
        with self._send_lock:
            self._settimeout(deadline)
            try:
                self.sock.sendall(data)
            except socket.timeout:
                raise ChannelTimeout("the other end did not read in time") from None
            except OSError as exc:
                raise ChannelClosed(f"the channel is closed ({exc})") from None

    # ---------------------------------------------------------------------------- recv
    def recv(self, *, deadline: float | None = None) -> tuple[dict[str, Any], dict[str, np.ndarray | Opaque]]:
        """Read one frame: (header, arrays); raises ChannelTimeout, ChannelClosed or ChannelError."""
        head_len, payload_len = _PREFIX.unpack(self._read(_PREFIX.size, deadline))
        if head_len > MAX_HEADER_BYTES:
            raise ChannelError(f"a header of {head_len} bytes is larger than the {MAX_HEADER_BYTES} accepted")
        if self.max_payload_bytes is not None and payload_len > self.max_payload_bytes:
            raise ChannelError(f"a message of {payload_len} bytes is larger than the {self.max_payload_bytes} accepted")
        raw = bytes(self._read(head_len, deadline))
        depth = json_depth(raw)
        if depth > MAX_DEPTH:
            raise ChannelError(f"a header nested {depth} levels deep (at most {MAX_DEPTH} are accepted)")
        try:
            header = json.loads(raw.decode("utf-8"))
        except (UnicodeDecodeError, ValueError, RecursionError) as exc:
            raise ChannelError(f"a header that is not JSON: {str(exc)[:200]}") from None
        if not isinstance(header, dict):
            raise ChannelError("a header that is not a JSON object")
        payload = self._read(payload_len, deadline)
        return header, self._arrays(header.pop("arrays", []), payload)

    @staticmethod
    def _arrays(specs: Any, payload: bytearray) -> dict[str, np.ndarray | Opaque]:
        if not isinstance(specs, list):
            raise ChannelError("the header's 'arrays' must be a list")
        out: dict[str, np.ndarray | Opaque] = {}
        offset = 0
        for spec in specs:
            if not isinstance(spec, dict) or not isinstance(spec.get("name"), str):
                raise ChannelError("an array without a name")
            shape = _shape(spec.get("shape"))
            if "opaque" in spec:
                out[spec["name"]] = Opaque(str(spec["opaque"])[:60], shape)
                continue
            text = spec.get("dtype")
            if not isinstance(text, str) or not _NUMERIC.match(text):
                raise ChannelError(f"array {spec['name']!r} has a dtype that is not numeric: {str(text)[:40]}")
            dtype = np.dtype(text)
            nbytes = math.prod(shape) * dtype.itemsize
            if spec.get("nbytes") != nbytes or offset + nbytes > len(payload):
                raise ChannelError(f"array {spec['name']!r}: its size does not match its shape and dtype")
            view = memoryview(payload)[offset:offset + nbytes]
            out[spec["name"]] = np.frombuffer(view, dtype=dtype).reshape(shape)  # writable: the payload is a bytearray
            offset += nbytes
        if offset != len(payload):
            raise ChannelError("the payload is longer than its arrays")
        return out

    def _settimeout(self, deadline: float | None) -> None:
        if deadline is None:
            self.sock.settimeout(None)
        else:
            remaining = deadline - time.monotonic()
            if remaining <= 0:
                raise ChannelTimeout("the deadline has passed")
            self.sock.settimeout(remaining)

    def _read(self, n: int, deadline: float | None) -> bytearray:
        """The next `n` bytes of the stream; reads whatever is there (one syscall per frame, usually)."""
        while len(self._pending) < n:
            self._settimeout(deadline)
            try:
                chunk = self.sock.recv(max(n - len(self._pending), 1 << 16))
            except socket.timeout:
                raise ChannelTimeout("no complete message before the deadline") from None
            except OSError as exc:
                raise ChannelClosed(f"the channel is closed ({exc})") from None
            if not chunk:
                raise ChannelClosed("the other end closed the channel")
            self._pending += chunk
        out = self._pending[:n]
        del self._pending[:n]
        return out
