"""The benchmark harness: protocol, budgets, results store, executors, scoring, leaderboard.

    >>> from uavbench.bench import run_protocol, summarize
    >>> records = run_protocol(["random", "greedy-max-aoi"], ["uavbench/paper-v0"], tier="smoke",
    ...                        store="runs/results.sqlite")
    >>> for row in summarize(records): print(row.agent, row.J, row.normalized)

docs/protocol.md is the versioned specification of protocol v0 and of the run record.
"""

from .budget import BudgetExceeded, EnvFactory, StepMeter, adaptation_env, metering
from .loading import ENTRY_POINT_GROUP, AgentFactory, load_agent
from .protocol import DEFAULT_TASK, Job, TrainTasks, run_job, run_protocol
from .records import METRIC_KEYS, PROTOCOL, STATUSES, RunRecord
from .stats import (Interval, SummaryRow, iqm, poi_interval, probability_of_improvement, stratified_bootstrap,
                    summarize)
from .store import DEFAULT_STORE, Store
from .tiers import TIERS, Tier, get_tier

__all__ = [
    "TIERS", "Tier", "get_tier",
    "run_protocol", "run_job", "Job", "TrainTasks", "DEFAULT_TASK",
    "load_agent", "AgentFactory", "ENTRY_POINT_GROUP",
    "RunRecord", "PROTOCOL", "STATUSES", "METRIC_KEYS",
    "Store", "DEFAULT_STORE",
    "BudgetExceeded", "StepMeter", "EnvFactory", "adaptation_env", "metering",
    "summarize", "SummaryRow", "Interval", "iqm", "stratified_bootstrap", "probability_of_improvement", "poi_interval",
]
