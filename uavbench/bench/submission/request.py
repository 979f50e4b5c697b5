"""What a submission asks for: `SubmitRequest`, checked before anything runs, and the sandbox limits of a tier.

    >>> from uavbench.bench.submission.request import SubmitRequest
    >>> from uavbench.bench.submission.submit import submit
    >>> submit(SubmitRequest("examples/nearest_stale_agent.py:NearestStaleAgent", "nearest-stale", tier="smoke"))
"""

from __future__ import annotations

import dataclasses
import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from ..protocol.tiers import get_tier
from .sandbox import Limits

__all__ = ["SubmitRequest", "DEFAULT_TASKS", "tier_limits", "limits_for"]

#: The task a submission is scored on when none is given.
DEFAULT_TASKS: tuple[str, ...] = ("uavbench/paper-v0",)

_NAME = re.compile(r"^[A-Za-z0-9][A-Za-z0-9_.\-]{0,63}$")


def tier_limits(tier: str) -> Limits:
    """The sandbox limits of a tier: what `submit` uses by default and `verify` always re-runs under."""
    t = get_tier(tier)
    return Limits(memory_mb=t.memory_mb, timeout_s=t.timeout_s)


def limits_for(tier: str, *, memory_mb: int | None = None, timeout_s: float | None = None, cpu_s: int | None = None,
               disk_mb: int | None = None) -> Limits:
    """The sandbox limits of a submission: the ones given, the tier's (or the defaults) where one is None."""
    base = tier_limits(tier)
    return Limits(memory_mb=memory_mb if memory_mb is not None else base.memory_mb,
                  timeout_s=timeout_s if timeout_s is not None else base.timeout_s, cpu_s=cpu_s,
                  disk_mb=disk_mb if disk_mb is not None else Limits.disk_mb)


@dataclass(frozen=True)
class SubmitRequest:
    """One submission to score and file (`submit.submit`); `checked()` validates it and fills the defaults."""

    agent_ref: str
    """'path/to/file.py:Class', 'package.module:Class' or an entry point name."""
    name: str
    """The submission's name: 1-64 letters, digits, '.', '_' or '-' (not first)."""
    tier: str = "quick"
    """The budget tier."""
    tasks: tuple[str, ...] = DEFAULT_TASKS
    """The task variants it is scored on."""
    seeds: tuple[int, ...] | None = None
    """Training seeds (None: the tier's)."""
    indices: tuple[int, ...] | None = None
    """Test task indices (None: the tier's)."""
    out_dir: Path = Path("leaderboards")
    """The leaderboard folder the submission is filed under (`submissions/<name>/`)."""
    store: Any = None
    """The reference results the leaderboard is re-rendered with (a store, its path or a leaderboard folder;
    only read; None: `runs/results.sqlite` if it exists, else the records already in `out_dir`)."""
    limits: Limits | None = None
    """The sandbox's memory, CPU and wall-clock limits (None: the tier's, `tier_limits`)."""
    run_timeout_s: float | None = None
    """The harness's timeout of one phase of the agent inside the sandbox (None: the wall clock)."""
    force: bool = False
    """Replace a submission of the same name."""
    render: bool = True
    """Re-render the leaderboard afterwards."""
    keep_run_dir: bool = False
    """Keep the regular files the agent left in its run folder (capped) in `run-files/`."""
    sandbox: str = "auto"
    """"auto" (bwrap where it works, else Landlock, said in the metadata), "bwrap" or "landlock"."""
    ledger: Path | None = None
    """The harness's ledger of submissions (None: `submissions.sqlite` beside the store)."""
    key: bytes | None = field(default=None, repr=False)
    """The maintainer's signing key (None: `integrity.load_key()`)."""

    def __post_init__(self) -> None:
        for name in ("tasks", "seeds", "indices"):
            value = getattr(self, name)
            if value is not None and not isinstance(value, tuple):
                object.__setattr__(self, name, tuple(value))
        object.__setattr__(self, "out_dir", Path(self.out_dir))
        if self.ledger is not None:
            object.__setattr__(self, "ledger", Path(self.ledger))

    def checked(self) -> "SubmitRequest":
        """This request with its defaults filled in; a ValueError for a bad name, tier, task, sandbox or store."""
        from ...tasks import task_spec
        from .sandbox import choose_sandbox

        if not isinstance(self.name, str) or not _NAME.match(self.name):
            raise ValueError(f"submission name must be 1-64 letters, digits, '.', '_' or '-' (not first), "
                             f"got {self.name!r}")
        tier = get_tier(self.tier).name
        tasks = self.tasks or DEFAULT_TASKS
        for task_id in tasks:
            task_spec(task_id)  # unknown ids: a ValueError with close matches
        choose_sandbox(self.sandbox)  # "bwrap" where it cannot run: refused before anything is made
        if isinstance(self.store, (str, Path)) and not Path(self.store).exists():
            raise ValueError(f"no results store, JSON file or leaderboard folder at {self.store} (--store is only read)")
        limits = self.limits or tier_limits(tier)
        timeout = float(self.run_timeout_s if self.run_timeout_s is not None else limits.timeout_s)
        return dataclasses.replace(self, tier=tier, tasks=tasks, limits=limits, run_timeout_s=timeout)
