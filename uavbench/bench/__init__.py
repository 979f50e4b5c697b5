"""The benchmark harness, as five rooms that import one way (each only from the rooms below it):

    submission/   third-party agents: submit / verify, the sandbox (bwrap, Landlock), channel, agent server
    report/       leaderboards from records: boards, Markdown, HTML, plots, findings, episode replays
    execution/    where jobs run (inline, local pool, Ray) and `run_protocol`; knows nothing of reports
    protocol/     what a run is: tiers, step meters (budget), agent loading, hosts, jobs, phases, planning
    results/      what a run leaves: records, provenance, the SQLite store, statistics, the ledger

`protocol` defines a run; `execution` runs protocol jobs and writes `results`; `report` reads
`results`; `submission` composes protocol and execution for an untrusted agent. A room takes no
other room's `_private` names (docs/architecture.md). Above the rooms, `benchmark.py` is what
`uavbench run` does: checks, resume, `run_protocol`, summary, curves and leaderboards.

    >>> from uavbench.bench import run_protocol, summarize
    >>> records = run_protocol(["random", "greedy-max-aoi"], ["uavbench/paper-v0"], tier="smoke",
    ...                        store="runs/results.sqlite")
    >>> for row in summarize(records): print(row.agent, row.J, row.normalized)

docs/protocol.md is the versioned specification of protocol v0 and of the run record.
"""

from .execution.run import run_protocol
from .protocol.budget import BudgetExceeded, EnvFactory, StepMeter, adaptation_env, metering
from .protocol.host import TrainTasks
from .protocol.job import DEFAULT_TASK, Job
from .protocol.loading import ENTRY_POINT_GROUP, AgentFactory, load_agent
from .protocol.phases import run_job
from .protocol.tiers import TIERS, Tier, get_tier
from .results.records import METRIC_KEYS, PROTOCOL, STATUSES, RunRecord
from .results.stats import (Interval, SummaryRow, iqm, poi_interval, probability_of_improvement, stratified_bootstrap,
                            summarize)
from .results.store import DEFAULT_STORE, Store

__all__ = [
    "TIERS", "Tier", "get_tier",
    "run_protocol", "run_job", "Job", "TrainTasks", "DEFAULT_TASK",
    "load_agent", "AgentFactory", "ENTRY_POINT_GROUP",
    "RunRecord", "PROTOCOL", "STATUSES", "METRIC_KEYS",
    "Store", "DEFAULT_STORE",
    "BudgetExceeded", "StepMeter", "EnvFactory", "adaptation_env", "metering",
    "summarize", "SummaryRow", "Interval", "iqm", "stratified_bootstrap", "probability_of_improvement", "poi_interval",
]
