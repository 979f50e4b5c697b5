"""The record of one run of protocol v0 (`RunRecord`): its schema, canonical JSON and evaluation seed.

One *run* is one cell (agent, task variant, test index, seed, tier). Its record is a flat,
JSON-ready dataclass whose schema is documented in docs/protocol.md ("The run record"); the
results store keeps it, and the leaderboards export it as `leaderboards/<family>/*.json`.

    >>> rec = RunRecord.from_json(text)         # a ValueError names a missing or unknown field
    >>> rec.to_json() == text                   # canonical: sorted keys, no NaN

A record's `config_hash` (protocol/config.py) is the sha256 of everything that can change its
score; its `run_id` the first 16 hex digits. The provenance it carries: results/provenance.py.
"""

from __future__ import annotations

import dataclasses
import json
import math
from dataclasses import dataclass, field
from typing import Any

__all__ = ["PROTOCOL", "PROTOCOL_DISCOVER", "protocol_of", "SCHEMA_VERSION", "STATUSES", "METRIC_KEYS", "RunRecord", "eval_seed"]

#: The protocol these records follow (docs/protocol.md); bumped by any change that can change a score.
PROTOCOL = "uavbench-protocol-v0"
#: The protocol of the v1 tasks ("discover" information model): the same phases and budgets, but what an
#: agent is handed (contexts, the adaptation env, env_factory's envs) follows the information model.
PROTOCOL_DISCOVER = "uavbench-protocol-v1"


def protocol_of(task_id: str) -> str:
    """The protocol a run on `task_id` follows: v1 for a "discover" task, v0 otherwise (unknown ids too)."""
    from ...tasks import task_spec

    try:
        information = task_spec(task_id).information
    except (ValueError, TypeError):
        return PROTOCOL
    return PROTOCOL_DISCOVER if information == "discover" else PROTOCOL
#: Version of the RunRecord JSON schema (bumped by any change of its fields).
SCHEMA_VERSION = 1
#: A run is "ok", "failed" (crash, hang, out of memory, bad action) or "violation" (over budget).
STATUSES: tuple[str, ...] = ("ok", "failed", "violation", "not_applicable")
#: The keys of `RunRecord.metrics`, in report order (a value is None where it does not exist).
METRIC_KEYS: tuple[str, ...] = (
    "J", "time_avg_aoi", "time_max_aoi", "moves", "oob_moves", "zero_shot_J", "adapt_auc",
    "J_bound", "gap", "J_random", "normalized",
)
#: Offset of the evaluation seed: the episodes of seed s are evaluated with seed EVAL_SEED_OFFSET + s.
EVAL_SEED_OFFSET = 1_000_000


def eval_seed(seed: int) -> int:
    """The seed of the evaluation episodes (the agent's `context.rng`) of training seed `seed`."""
    return EVAL_SEED_OFFSET + int(seed)


@dataclass
class RunRecord:
    """One finished run: who, on what, under which budgets, how it ended, and its scores."""

    protocol: str
    """The protocol version, "uavbench-protocol-v0"."""
    run_id: str
    """First 16 hex digits of `config_hash`: the key of the run in the store."""
    agent: str
    """Display name: the registered name, or the agent class's `name` (its class name if empty)."""
    agent_ref: str
    """How the agent was given: a registered name, "path/file.py:Class", "package.module:Class", an entry point."""
    privileged: bool
    """True for agents that read `context.world` (they know the sensor map)."""
    task_id: str
    family: str
    variant: str
    split: str
    """Always "test" in protocol v0."""
    index: int
    """Index of the test task within the variant's test split."""
    seed: int
    """Training seed (pre-training, adaptation); the evaluation uses `eval_seed`."""
    tier: str
    status: str
    """One of STATUSES."""
    reason: str
    """Empty when ok; otherwise one line saying what went wrong and in which phase."""
    metrics: dict[str, float | None]
    """The scores (METRIC_KEYS); None where a value does not exist (e.g. J of a failed run)."""
    curve: list[list[float]]
    """The adaptation curve [[budget_steps, J], ...]: J after `budget_steps` of adaptation allowance."""
    curve_steps_used: list[int]
    """Adaptation steps the agent had actually used at each curve point."""
    episodes: list[dict[str, float | int]]
    """The final evaluation episodes: J, time_avg_aoi, time_max_aoi, moves, oob_moves, epochs."""
    versions: dict[str, str]
    """Versions of uavbench, python, numpy, and torch where installed."""
    git_commit: str | None
    """Commit of the uavbench checkout ("+dirty" when it had changes), None outside a checkout."""
    config_hash: str
    manifest_hash: str
    """sha256 of uavbench/tasks/test_manifest.json."""
    wall_s: float
    """Seconds of this cell (adaptation and evaluations) plus its job's shared pre-training."""
    pretrain_steps_used: int
    adapt_steps_used: int
    created_at: str
    """UTC time the record was made, ISO 8601."""
    eval_seed: int = 0
    budgets: dict[str, int] = field(default_factory=dict)
    """The tier's budgets: pretrain_steps, adapt_steps, eval_episodes, curve_points."""
    timings: dict[str, float] = field(default_factory=dict)
    """Seconds per phase: pretrain_s (shared by the job's cells), adapt_s, eval_s."""
    traceback: str | None = None
    """The end of the Python traceback of a failed run (None otherwise)."""
    training_note: str = ""
    """The agent's `training_note` (e.g. "imitation start ..."), shown beside its name on the leaderboards."""
    schema: int = SCHEMA_VERSION

    def __post_init__(self) -> None:
        if self.status not in STATUSES:
            raise ValueError(f"RunRecord.status must be one of {STATUSES}, got {self.status!r}")

    @property
    def ok(self) -> bool:
        return self.status == "ok"

    def metric(self, key: str) -> float | None:
        """`metrics[key]`, None when missing."""
        value = self.metrics.get(key)
        return None if value is None else float(value)

    def to_dict(self) -> dict[str, Any]:
        return _clean(dataclasses.asdict(self))

    def to_json(self, indent: int | None = None) -> str:
        """Canonical JSON: sorted keys, NaN/inf written as null (so it is always valid JSON)."""
        return json.dumps(self.to_dict(), sort_keys=True, indent=indent, allow_nan=False)

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> "RunRecord":
        names = [f.name for f in dataclasses.fields(cls)]
        required = [f.name for f in dataclasses.fields(cls)
                    if f.default is dataclasses.MISSING and f.default_factory is dataclasses.MISSING]
        missing = [n for n in required if n not in data]
        unknown = sorted(set(data) - set(names))
        if missing or unknown:
            raise ValueError(f"not a RunRecord: missing field(s) {missing}, unknown field(s) {unknown}")
        if data.get("schema", SCHEMA_VERSION) != SCHEMA_VERSION:
            raise ValueError(f"RunRecord schema {data['schema']!r} is not {SCHEMA_VERSION} (this uavbench)")
        return cls(**data)

    @classmethod
    def from_json(cls, text: str | bytes | dict[str, Any]) -> "RunRecord":
        return cls.from_dict(text if isinstance(text, dict) else json.loads(text))


def _clean(value: Any) -> Any:
    """Plain JSON types: NaN and inf become None, NumPy scalars Python numbers, tuples lists."""
    if isinstance(value, dict):
        return {str(k): _clean(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_clean(v) for v in value]
    if isinstance(value, bool) or value is None or isinstance(value, str):
        return value
    if hasattr(value, "item") and not isinstance(value, (int, float)):
        value = value.item()
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return value
