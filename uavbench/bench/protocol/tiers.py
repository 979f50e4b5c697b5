"""Budget tiers of protocol v0: how many env steps every learned agent gets, per phase.

An env step is one decision of one UAV in one env copy (one `step` of a vector env of B copies
counts B). One episode of the paper's setting (T = 1800 s, 2.6 s moves) is about 690 steps.
Every learned agent gets the same budgets within a tier; the harness enforces them.
"""

from __future__ import annotations

import difflib
from dataclasses import dataclass

__all__ = ["Tier", "TIERS", "get_tier", "STEPS_PER_PAPER_EPISODE"]

#: About how many decisions one episode of the paper's setting takes (T / 2.6 s).
STEPS_PER_PAPER_EPISODE = 690


@dataclass(frozen=True)
class Tier:
    """One budget tier of the protocol."""

    name: str
    pretrain_steps: int
    """Env-step budget of pre-training (meta-training) on the family's train tasks."""
    adapt_steps: int
    """Env-step budget of adaptation on one held-out test task (its post-disaster layout)."""
    eval_episodes: int
    """Episodes of evaluation after adaptation, without learning (fixed seeds)."""
    test_tasks: int
    """How many test tasks of each variant are scored."""
    seeds: int
    """Independent training seeds per (agent, task)."""
    curve_points: int
    """Evaluations along the adaptation (the learning curve), including the zero-shot one."""
    description: str
    memory_mb: int = 4096
    """The sandbox's address-space limit for a submission (RLIMIT_AS), MiB."""
    timeout_s: float = 3600.0
    """The wall clock of a whole submission's sandbox, s (`submit`'s default, what `verify` re-runs under)."""
    run_wall_s: float = 1800.0
    """The wall time one run (one test task of one seed, its share of pre-training included) is allowed, s:
    a submission's run over it is marked on the leaderboard (its training budget is self-reported)."""


TIERS: dict[str, Tier] = {
    t.name: t
    for t in (
        Tier("smoke", 3_000, 1_500, 2, 1, 1, 3, "seconds per agent: for CI, checks that everything runs",
             memory_mb=4096, timeout_s=900.0, run_wall_s=300.0),
        Tier("quick", 40_000, 8_000, 4, 2, 1, 5, "all references on one task variant within ~15 minutes on 2 cores",
             memory_mb=4096, timeout_s=3600.0, run_wall_s=1800.0),
        Tier("standard", 300_000, 40_000, 8, 5, 3, 9,
             "the reference leaderboard of one task variant (5 test tasks x 3 seeds) within ~2 hours on 2 cores",
             memory_mb=8192, timeout_s=6 * 3600.0, run_wall_s=2 * 3600.0),
        Tier(
            "paper",
            100 * 20 * 20 * 2 * STEPS_PER_PAPER_EPISODE,  # M=100 meta-iterations, I=20 tasks, W=20 (+W validation)
            10_000 * STEPS_PER_PAPER_EPISODE,             # 10,000 adaptation episodes (Fig. 3)
            20, 10, 3, 21,
            "the paper's Table I scale (M=100, I=20, W=20, 10,000 adaptation episodes): for a GPU or a cluster",
            memory_mb=16384, timeout_s=7 * 24 * 3600.0, run_wall_s=2 * 24 * 3600.0,
        ),
    )
}


def get_tier(name: str) -> Tier:
    """The tier called `name`; an unknown name is a ValueError listing the tiers."""
    try:
        return TIERS[name]
    except KeyError:
        close = difflib.get_close_matches(name, TIERS, n=1)
        hint = f" (did you mean {close[0]!r}?)" if close else ""
        raise ValueError(f"unknown tier {name!r}{hint}; tiers are {sorted(TIERS)}") from None
