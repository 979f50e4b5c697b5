"""The task registry: family files in, ids such as `uavbench/paper-v0` out.

The default registry reads every `uavbench/tasks/families/*.toml` shipped in the package (via
`importlib.resources`, so it works from a wheel) the first time it is needed, in file-name
order. Registering an id twice is an error, and so is a seed range that would hand out a
train task of one variant that equals a test task of another variant on the same stream.
"""

from __future__ import annotations

import difflib
from importlib import resources
from pathlib import Path

from .generator import generate_task
from .loader import FamilySpec, load_family_file, load_family_text
from .types import Task, TaskSpec, check_split

__all__ = [
    "Registry",
    "default_registry",
    "families",
    "list_tasks",
    "make_task",
    "n_tasks",
    "register_family_file",
    "task_spec",
]

FAMILIES_PACKAGE = "uavbench.tasks"
FAMILIES_DIR = "families"


class Registry:
    """Task variants by id, in registration order."""

    def __init__(self) -> None:
        self._specs: dict[str, TaskSpec] = {}
        self._families: dict[str, FamilySpec] = {}

    # Registration ---------------------------------------------------------------------------
    def register(self, spec: TaskSpec) -> None:
        """Add one variant; a ValueError if its id is taken or its seeds clash on its stream."""
        if spec.task_id in self._specs:
            other = self._specs[spec.task_id]
            raise ValueError(
                f"task id {spec.task_id!r} is already registered (from {other.source or 'code'}); "
                "bump the version or rename the variant"
            )
        for other in self._specs.values():
            if other.stream != spec.stream:
                continue
            for mine, theirs, what in (
                (spec.train_seeds, other.test_seeds, "train seeds overlap the test seeds"),
                (spec.test_seeds, other.train_seeds, "test seeds overlap the train seeds"),
            ):
                if mine.overlaps(theirs):
                    raise ValueError(
                        f"{spec.task_id}: {what} of {other.task_id}, which shares its stream "
                        f"{spec.stream!r}: {mine} vs {theirs}; a train task would equal a test task"
                    )
        self._specs[spec.task_id] = spec

    def register_family(self, family: FamilySpec) -> None:
        """Add every variant of a family; nothing is added when one of them fails."""
        if family.family in self._families:
            raise ValueError(
                f"{family.source}: family {family.family!r} is already registered "
                f"(from {self._families[family.family].source})"
            )
        before = dict(self._specs)
        try:
            for spec in family.variants:
                self.register(spec)
        except ValueError:
            self._specs = before
            raise
        self._families[family.family] = family

    def load_file(self, path: str | Path) -> FamilySpec:
        """Read, validate and register the family file at `path`."""
        family = load_family_file(path)
        self.register_family(family)
        return family

    # Queries --------------------------------------------------------------------------------
    def ids(self) -> list[str]:
        return list(self._specs)

    def families(self) -> list[FamilySpec]:
        return list(self._families.values())

    def spec(self, task_id: str) -> TaskSpec:
        """The variant `task_id`; a ValueError listing close matches when unknown."""
        try:
            return self._specs[task_id]
        except (KeyError, TypeError):
            raise ValueError(self._unknown_message(task_id)) from None

    def make(self, task_id: str, split: str = "test", index: int = 0) -> Task:
        return generate_task(self.spec(task_id), split, index)

    def n_tasks(self, task_id: str, split: str) -> int:
        return self.spec(task_id).seeds(check_split(split)).count

    def _unknown_message(self, task_id: object) -> str:
        ids = self.ids()
        query = str(task_id)
        candidates = {i: i for i in ids} | {i.removeprefix("uavbench/"): i for i in ids}
        scored = sorted(
            ((difflib.SequenceMatcher(None, query, c).ratio(), c) for c in candidates), key=lambda sc: -sc[0]
        )
        best = scored[0][0] if scored else 0.0
        close = [candidates[c] for score, c in scored if score >= max(0.6, best - 0.05)]
        close = list(dict.fromkeys(close))[:3]
        if not close:
            stem = query.removeprefix("uavbench/").split("-v")[0]
            close = [i for i in ids if i.removeprefix("uavbench/").startswith(stem)][:3] if stem else []
        hint = f"; did you mean {' or '.join(map(repr, close))}?" if close else f"; known ids: {', '.join(ids)}"
        return f"unknown task id {task_id!r}{hint} (list them all with `uavbench tasks`)"


def _load_default() -> Registry:
    registry = Registry()
    folder = resources.files(FAMILIES_PACKAGE).joinpath(FAMILIES_DIR)
    for entry in sorted(folder.iterdir(), key=lambda e: e.name):
        if entry.name.endswith(".toml"):
            source = f"{FAMILIES_PACKAGE.replace('.', '/')}/{FAMILIES_DIR}/{entry.name}"
            registry.register_family(load_family_text(entry.read_text(encoding="utf-8"), source))
    return registry


_DEFAULT: Registry | None = None


def default_registry() -> Registry:
    """The registry of the shipped families, loaded on first use."""
    global _DEFAULT
    if _DEFAULT is None:
        _DEFAULT = _load_default()
    return _DEFAULT


def list_tasks() -> list[str]:
    """Every registered task id, in registration order."""
    return default_registry().ids()


def families() -> list[FamilySpec]:
    """Every registered family, in registration order."""
    return default_registry().families()


def task_spec(task_id: str) -> TaskSpec:
    """The parameters of the variant `task_id` (a frozen `TaskSpec`)."""
    return default_registry().spec(task_id)


def make_task(task_id: str, split: str = "test", index: int = 0) -> Task:
    """Task `index` of `split` ("train" or "test") of the variant `task_id`, deterministically."""
    return default_registry().make(task_id, split, index)


def n_tasks(task_id: str, split: str) -> int:
    """How many tasks the variant `task_id` hands out in `split`."""
    return default_registry().n_tasks(task_id, split)


def register_family_file(path: str | Path) -> FamilySpec:
    """Register a further family file (e.g. your own) in the default registry."""
    return default_registry().load_file(path)
