"""Read and validate one declarative family file (TOML) into its variants' `TaskSpec`s.

The schema (docs/tasks.md has the long form):

    family = "density"            # lower-case letters/digits, no dash
    version = 0                   # int >= 0; a variant may override it
    description = "..."
    [defaults]                    # any variant field except name/description/version
    ...
    [[variants]]
    name = "n120"                 # "default" gives the id uavbench/{family}-v{version}
    n_sensors = 120               # int >= 1
    cells_per_side = 20           # int >= 1; L = cells_per_side * cell_side_m
    cell_side_m = 50.0            # metres
    n_uavs = 1                    # int >= 1
    placement = "uniform"         # optional, default "uniform"
    stream = "..."                # optional, default "{family}-{name}"
    disaster = { model = "landslide", fraction_moved = 0.3, displacement_m = 150.0 }
    params = { horizon_s = 1800.0 }          # optional SystemParams overrides
    information = "discover"      # optional, default "full": the information model (docs/model.md)
    train_seeds = { start = 0, count = 100 }
    test_seeds = { start = 1000000, count = 20 }
    [versions.1]                  # optional: every variant again, at version 1, with these keys replaced
    information = "discover"

A variant's key replaces the default's value entirely (tables are not merged). Every error
is a `TaskFileError` naming the file, the field and what was expected.
"""

from __future__ import annotations

import dataclasses
import difflib
import math
import re
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from ..core.belief import INFORMATION_MODELS
from ..core.params import SystemParams
from .disasters import DISASTERS
from .generator import PLACEMENTS
from .types import DisasterSpec, SeedRange, TaskSpec

try:  # Python >= 3.11
    import tomllib
except ModuleNotFoundError:  # pragma: no cover - Python 3.10
    try:
        import tomli as tomllib  # type: ignore[no-redef]
    except ModuleNotFoundError:
        tomllib = None  # type: ignore[assignment]

__all__ = ["FamilySpec", "TaskFileError", "load_family_file", "parse_family", "task_id_for"]

_SLUG = re.compile(r"^[a-z0-9][a-z0-9_.x]*$")
_FAMILY = re.compile(r"^[a-z][a-z0-9_]*$")
_STREAM = re.compile(r"^[A-Za-z0-9_.:/-]+$")
_TOP_KEYS = ("family", "version", "description", "defaults", "variants", "versions")
_VARIANT_ONLY = ("name", "description", "version")
_SHARED_KEYS = (
    "n_sensors", "cells_per_side", "cell_side_m", "n_uavs", "placement", "stream",
    "disaster", "params", "train_seeds", "test_seeds", "information",
)
_REQUIRED = ("n_sensors", "cells_per_side", "cell_side_m", "n_uavs", "disaster", "train_seeds", "test_seeds")
_GRID_FIELDS = ("area_side_m", "cell_side_m")  # set by cells_per_side and cell_side_m, not by params


class TaskFileError(ValueError):
    """A family file that cannot be read: names the file, the field and what was expected."""

    def __init__(self, source: str, field: str, expected: str, got: Any = dataclasses.MISSING) -> None:
        self.source, self.field, self.expected = source, field, expected
        tail = "" if got is dataclasses.MISSING else f", got {got!r} ({type(got).__name__})"
        super().__init__(f"{source}: field {field!r}: expected {expected}{tail}")


@dataclass(frozen=True)
class FamilySpec:
    """One family file: its name, description, version and registered variants."""

    family: str
    version: int
    description: str
    variants: tuple[TaskSpec, ...]
    source: str


def task_id_for(family: str, variant: str, version: int) -> str:
    """`uavbench/{family}-{variant}-v{version}`, or `uavbench/{family}-v{version}` for "default"."""
    middle = family if variant == "default" else f"{family}-{variant}"
    return f"uavbench/{middle}-v{version}"


class _Reader:
    """Typed getters that raise `TaskFileError` with the field's full path."""

    def __init__(self, source: str) -> None:
        self.source = source

    def fail(self, field: str, expected: str, got: Any = dataclasses.MISSING) -> TaskFileError:
        return TaskFileError(self.source, field, expected, got)

    def table(self, value: Any, field: str, allowed: tuple[str, ...]) -> dict[str, Any]:
        if not isinstance(value, dict):
            raise self.fail(field, "a table", value)
        for key in value:
            if key not in allowed:
                close = difflib.get_close_matches(key, allowed, n=1)
                hint = f" (did you mean {close[0]!r}?)" if close else ""
                raise self.fail(f"{field}.{key}" if field else key, f"one of the keys {', '.join(allowed)}{hint}", key)
        return value

    def integer(self, value: Any, field: str, minimum: int) -> int:
        if isinstance(value, bool) or not isinstance(value, int) or value < minimum:
            raise self.fail(field, f"an integer >= {minimum}", value)
        return value

    def number(self, value: Any, field: str, low: float = -math.inf, high: float = math.inf) -> float:
        if isinstance(value, bool) or not isinstance(value, (int, float)) or not low <= value <= high:
            if math.isinf(low) and math.isinf(high):
                bounds = "a finite number"
            elif math.isinf(high):
                bounds = f"a number >= {low:g}"
            else:
                bounds = f"a number in [{low:g}, {high:g}]"
            raise self.fail(field, bounds, value)
        if not math.isfinite(value):
            raise self.fail(field, "a finite number", value)
        return float(value)

    def text(self, value: Any, field: str, pattern: re.Pattern[str] | None = None, what: str = "a string") -> str:
        if not isinstance(value, str) or (pattern is not None and not pattern.match(value)):
            raise self.fail(field, what, value)
        return value

    def seeds(self, value: Any, field: str) -> SeedRange:
        table = self.table(value, field, ("start", "count"))
        for key in ("start", "count"):
            if key not in table:
                raise self.fail(f"{field}.{key}", "an integer (seed ranges are {start = S, count = C})")
        start = self.integer(table["start"], f"{field}.start", 0)
        count = self.integer(table["count"], f"{field}.count", 1)
        if start + count > 2**63:
            raise self.fail(field, "start + count <= 2**63", value)
        return SeedRange(start, count)

    def disaster(self, value: Any, field: str) -> DisasterSpec:
        if not isinstance(value, dict):
            raise self.fail(field, "a table {model = ..., fraction_moved = ..., displacement_m = ...}", value)
        model = self.text(value.get("model"), f"{field}.model", what=f"one of {', '.join(map(repr, DISASTERS))}")
        if model not in DISASTERS:
            raise self.fail(f"{field}.model", f"one of {', '.join(map(repr, DISASTERS))}", model)
        options = DISASTERS[model].options
        self.table(value, field, ("model", "fraction_moved", "displacement_m", *options))
        required = model != "none"
        for key in ("fraction_moved", "displacement_m"):
            if required and key not in value:
                raise self.fail(f"{field}.{key}", f"a number (required by the {model!r} model)")
        fraction = self.number(value.get("fraction_moved", 0.0), f"{field}.fraction_moved", 0.0, 1.0)
        displacement = self.number(value.get("displacement_m", 0.0), f"{field}.displacement_m", 0.0)
        if model == "none" and (fraction or displacement):
            raise self.fail(field, "fraction_moved = 0 and displacement_m = 0 for model 'none'", value)
        bounds = DISASTERS[model].option_bounds
        opts = tuple(
            (key, self.number(value[key], f"{field}.{key}", *bounds[key])) for key in sorted(options) if key in value
        )
        return DisasterSpec(model, fraction, displacement, opts)


def _variant(r: _Reader, family: str, version: int, defaults: dict, raw: Any, i: int,
             extra: tuple[int, dict[str, Any]] | None = None) -> TaskSpec:
    where = f"variants[{i}]"
    raw = r.table(raw, where, (*_VARIANT_ONLY, *_SHARED_KEYS))
    name = r.text(raw.get("name"), f"{where}.name", _SLUG, "a name of lower-case letters, digits, '_', '.'")
    where = f"variants[{i}] (name {name!r})"
    merged = {key: (value, f"defaults.{key}") for key, value in defaults.items()}
    merged.update({key: (value, f"{where}.{key}") for key, value in raw.items() if key not in _VARIANT_ONLY})
    if extra is not None:  # a further version of every variant ([versions.N]): its keys replace the variant's
        merged.update({key: (value, f"versions.{extra[0]}.{key}") for key, value in extra[1].items()})
        raw = {**raw, "version": extra[0]}
    for key in _REQUIRED:
        if key not in merged:
            raise r.fail(f"{where}.{key}", "a value (in the variant or in [defaults])")
    get = {key: value for key, (value, _) in merged.items()}
    at = {key: origin for key, (_, origin) in merged.items()}
    version = r.integer(raw.get("version", version), f"{where}.version", 0)
    cells = r.integer(get["cells_per_side"], at["cells_per_side"], 1)
    cell_side = r.number(get["cell_side_m"], at["cell_side_m"], 1e-9)
    overrides = r.table(get.get("params", {}), at.get("params", f"{where}.params"),
                        tuple(f.name for f in dataclasses.fields(SystemParams) if f.name not in _GRID_FIELDS))
    for key, value in overrides.items():
        r.number(value, f"{at['params']}.{key}")
    try:
        params = SystemParams(area_side_m=cells * cell_side, cell_side_m=cell_side, **overrides)
    except (TypeError, ValueError) as exc:
        field = at["params"] if overrides else at["cell_side_m"]
        raise r.fail(field, f"valid system parameters ({exc})") from None
    train = r.seeds(get["train_seeds"], at["train_seeds"])
    test = r.seeds(get["test_seeds"], at["test_seeds"])
    if train.overlaps(test):
        raise r.fail(at["test_seeds"], f"a seed range disjoint from train_seeds {train}", get["test_seeds"])
    placement = r.text(get.get("placement", "uniform"), at.get("placement", ""), what="a placement name")
    if placement not in PLACEMENTS:
        raise r.fail(at["placement"], f"one of {', '.join(map(repr, PLACEMENTS))}", placement)
    return TaskSpec(
        task_id=task_id_for(family, name, version),
        family=family,
        variant=name,
        version=version,
        description=r.text(raw.get("description", ""), f"{where}.description"),
        n_sensors=r.integer(get["n_sensors"], at["n_sensors"], 1),
        cells_per_side=cells,
        cell_side_m=cell_side,
        n_uavs=r.integer(get["n_uavs"], at["n_uavs"], 1),
        placement=placement,
        disaster=r.disaster(get["disaster"], at["disaster"]),
        params=params,
        param_overrides=tuple(sorted((k, float(v)) for k, v in overrides.items())),
        train_seeds=train,
        test_seeds=test,
        stream=r.text(get.get("stream", f"{family}-{name}"), at.get("stream", ""), _STREAM, "a non-empty name"),
        source=r.source,
        information=_information(r, get, at, where),
    )


def _information(r: _Reader, get: dict[str, Any], at: dict[str, str], where: str) -> str:
    value = get.get("information", "full")
    if value not in INFORMATION_MODELS:
        raise r.fail(at.get("information", f"{where}.information"), f"one of {', '.join(map(repr, INFORMATION_MODELS))}",
                     value)
    return value


def parse_family(data: dict[str, Any], source: str) -> FamilySpec:
    """Validate the parsed TOML `data` of the file `source` into a `FamilySpec`."""
    r = _Reader(source)
    r.table(data, "", _TOP_KEYS)
    family = r.text(data.get("family"), "family", _FAMILY, "a family name of lower-case letters, digits, '_'")
    version = r.integer(data.get("version"), "version", 0)
    description = r.text(data.get("description"), "description")
    defaults = r.table(data.get("defaults", {}), "defaults", _SHARED_KEYS)
    variants = data.get("variants")
    if not isinstance(variants, list) or not variants:
        raise r.fail("variants", "a non-empty array of tables ([[variants]])", variants)
    specs = tuple(_variant(r, family, version, defaults, raw, i) for i, raw in enumerate(variants))
    versions = r.table(data.get("versions", {}), "versions", tuple(str(v) for v in range(version + 1, version + 100)))
    for key, table in sorted(versions.items(), key=lambda kv: int(kv[0])):
        extra = (int(key), r.table(table, f"versions.{key}", _SHARED_KEYS))
        specs += tuple(_variant(r, family, version, defaults, raw, i, extra) for i, raw in enumerate(variants))
    keys = [(s.variant, s.version) for s in specs]
    for i, key in enumerate(keys):
        if key in keys[:i]:
            raise r.fail(f"variants[{i}].name", "a (name, version) not used by another variant of the family", key[0])
    return FamilySpec(family, version, description, specs, source)


def load_family_file(path: str | Path, *, source: str | None = None) -> FamilySpec:
    """Read and validate the family file at `path` (`source` names it in messages)."""
    source = source or str(path)
    return load_family_text(Path(path).read_text(encoding="utf-8"), source)


def load_family_text(text: str, source: str) -> FamilySpec:
    """Parse the TOML `text` of a family file named `source` in messages."""
    if tomllib is None:  # pragma: no cover
        raise ImportError("reading task family files needs Python >= 3.11 (tomllib) or the tomli package")
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise TaskFileError(source, "<file>", f"valid TOML ({exc})") from None
    return parse_family(data, source)
