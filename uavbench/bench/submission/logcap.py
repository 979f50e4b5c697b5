"""Capture a child's stdout or stderr through a pipe into a log file that never grows past a cap.

    >>> log = CappedLog(run_dir / "stderr.log", cap_bytes=LOG_CAP_BYTES)
    >>> proc = subprocess.Popen(..., stderr=log.write_fd); log.started()
    >>> ...; log.join(); log.tail()          # the last bytes it wrote, for a crash's reason

The child never holds the file itself, only the pipe's write end: whatever it prints, the file
holds at most `cap_bytes` (over all the children that append to it), then one line saying how
much was dropped; the end of the output is still kept in memory (`tail`).
"""

from __future__ import annotations

import os
import threading
from pathlib import Path

__all__ = ["CappedLog", "LOG_CAP_BYTES", "read_capped"]

#: What one log file of a sandboxed agent may hold (stdout and stderr each).
LOG_CAP_BYTES = 256 * 1024
_TAIL = 8192


class CappedLog:
    """A pipe whose read end a thread copies into `path` (appending), up to `cap_bytes` in the file."""

    def __init__(self, path: str | Path, cap_bytes: int = LOG_CAP_BYTES) -> None:
        self.path = Path(path)
        self.cap_bytes = int(cap_bytes)
        self.dropped = 0
        self._tail = bytearray()
        self._read_fd, self.write_fd = os.pipe()
        self._thread = threading.Thread(target=self._copy, name=f"log {self.path.name}", daemon=True)
        self._thread.start()

    def started(self) -> None:
        """Close this process's copy of the write end (the child has its own): EOF comes when the child's ends close."""
        if self.write_fd >= 0:
            os.close(self.write_fd)
            self.write_fd = -1

    def _copy(self) -> None:
        flags = os.O_WRONLY | os.O_CREAT | os.O_APPEND | getattr(os, "O_NOFOLLOW", 0) | getattr(os, "O_CLOEXEC", 0)
        try:
            out = os.open(self.path, flags, 0o600)
        except OSError:  # not a file we can append to (a link, say): the child's output is still drained
            out = os.open(os.devnull, os.O_WRONLY)
        try:
            room = max(self.cap_bytes - os.fstat(out).st_size, 0)
            while True:
                chunk = os.read(self._read_fd, 65536)
                if not chunk:
                    break
                self._tail = (self._tail + chunk)[-_TAIL:]
                if room > 0:
                    kept = chunk[:room]
                    os.write(out, kept)
                    room -= len(kept)
                    chunk = chunk[len(kept):]
                self.dropped += len(chunk)
            if self.dropped:
                os.write(out, f"\n[uavbench: {self.dropped} more bytes of output dropped: the log is capped at "
                              f"{self.cap_bytes} bytes]\n".encode())
        finally:
            os.close(out)
            os.close(self._read_fd)

    def join(self, timeout_s: float = 5.0) -> None:
        """Wait (at most `timeout_s`) for the child's output to end (not for a process that keeps the pipe open)."""
        self.started()
        self._thread.join(timeout_s)

    def tail(self, n: int = 4000) -> str:
        """The last `n` bytes the child wrote (dropped ones included), as text."""
        return bytes(self._tail[-n:]).decode("utf-8", "replace")


def read_capped(path: str | Path, cap_bytes: int = LOG_CAP_BYTES) -> bytes | None:
    """The first `cap_bytes` of the regular file `path` (never following a link), None if it is not one."""
    try:
        fd = os.open(path, os.O_RDONLY | getattr(os, "O_NOFOLLOW", 0) | getattr(os, "O_NONBLOCK", 0))
    except OSError:
        return None
    try:
        import stat

        if not stat.S_ISREG(os.fstat(fd).st_mode):
            return None
        data = bytearray()
        while len(data) < cap_bytes:
            chunk = os.read(fd, min(65536, cap_bytes - len(data)))
            if not chunk:
                break
            data += chunk
        return bytes(data)
    finally:
        os.close(fd)
