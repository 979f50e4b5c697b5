"""The benchmark harness: protocol, budgets, results store, executors, scoring, leaderboard."""

from .tiers import TIERS, Tier, get_tier

__all__ = ["TIERS", "Tier", "get_tier"]
