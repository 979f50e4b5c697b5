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


TIERS: dict[str, Tier] = {
    t.name: t
    for t in (
        Tier("smoke", 3_000, 1_500, 2, 1, 1, 3, "seconds per agent: for CI, checks that everything runs"),
        Tier("quick", 40_000, 8_000, 4, 2, 1, 5, "all references on one task variant within ~15 minutes on 2 cores"),
        Tier("standard", 300_000, 40_000, 8, 5, 3, 9,
             "the reference leaderboard of one task variant (5 test tasks x 3 seeds) within ~2 hours on 2 cores"),
        Tier(
            "paper",
            100 * 20 * 20 * 2 * STEPS_PER_PAPER_EPISODE,  # M=100 meta-iterations, I=20 tasks, W=20 (+W validation)
            10_000 * STEPS_PER_PAPER_EPISODE,             # 10,000 adaptation episodes (Fig. 3)
            20, 10, 3, 21,
            "the paper's Table I scale (M=100, I=20, W=20, 10,000 adaptation episodes): for a GPU or a cluster",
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
