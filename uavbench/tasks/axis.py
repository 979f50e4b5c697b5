"""The axis a task family varies along, read from its variants, so that every family gets its plots.

`family_axis(family)` compares the family's variants field by field (N, grid side, K, the
disaster's share moved and displacement, the system-parameter overrides): if exactly one
number varies, that number is the axis (e.g. N for density, K for fleet); if several vary in
step (each one a monotone function of the other, as N grows with the grid side to keep the
density), the first of grid side, K, N, displacement, share moved is the axis and the label says
what varies with it; otherwise (disaster severity: the model changes too) the axis is the
variants' order in the family file, labelled by their names (ordinal). A family of one
variant has no axis. Nothing here knows a family by name: a family file added later gets its axis
the same way.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from typing import Callable, Sequence

from .types import TaskSpec

__all__ = ["FamilyAxis", "family_axis", "axis_of_variants"]

#: The numbers of a variant that may vary within a family, with the axis label of each, in the
#: order of preference when several vary in step.
_FIELDS: dict[str, tuple[str, Callable[[TaskSpec], float]]] = {
    "cells_per_side": ("grid side C (cells)", lambda s: float(s.cells_per_side)),
    "n_uavs": ("number of UAVs K", lambda s: float(s.n_uavs)),
    "n_sensors": ("number of sensors N", lambda s: float(s.n_sensors)),
    "disaster.displacement_m": ("disaster displacement (m)", lambda s: float(s.disaster.displacement_m)),
    "disaster.fraction_moved": ("share of sensors the disaster moves", lambda s: float(s.disaster.fraction_moved)),
    "cell_side_m": ("cell side l (m)", lambda s: float(s.cell_side_m)),
}
_SHORT = {"cells_per_side": "C", "n_uavs": "K", "n_sensors": "N", "disaster.displacement_m": "displacement",
          "disaster.fraction_moved": "share moved", "cell_side_m": "l"}


@dataclass(frozen=True)
class FamilyAxis:
    """Where each variant of a family sits on its axis."""

    family: str
    field: str
    """The varying field ("n_sensors", "disaster.displacement_m", "params.horizon_s", ...) or "variant"."""
    label: str
    values: dict[str, float]
    """task_id -> position on the axis."""
    ticks: dict[float, str] | None = None
    """For an ordinal axis: position -> variant name."""

    @property
    def ordinal(self) -> bool:
        return self.ticks is not None

    def value(self, task_id: str) -> float | None:
        return self.values.get(task_id)


def _param_fields(specs: Sequence[TaskSpec]) -> dict[str, tuple[str, Callable[[TaskSpec], float]]]:
    names = sorted({name for s in specs for name, _ in s.param_overrides})
    return {f"params.{name}": (name.replace("_", " "), lambda s, name=name: float(getattr(s.params, name)))
            for name in names}


def _in_step(specs: Sequence[TaskSpec], getters: list[Callable[[TaskSpec], float]]) -> bool:
    """Whether every field orders the variants the same way (strictly), so one can stand for all."""
    first = getters[0]
    if len({first(s) for s in specs}) != len(specs):
        return False
    ordered = sorted(specs, key=first)
    for get in getters[1:]:
        values = [get(s) for s in ordered]
        rising = all(a < b for a, b in zip(values, values[1:]))
        falling = all(a > b for a, b in zip(values, values[1:]))
        if not (rising or falling):
            return False
    return True


def axis_of_variants(family: str, specs: Sequence[TaskSpec]) -> FamilyAxis | None:
    """The axis of a family given its variants in file order (see the module doc)."""
    if len(specs) < 2:
        return None
    fields = {**_FIELDS, **_param_fields(specs)}
    varying = {name: (label, get) for name, (label, get) in fields.items()
               if len({get(s) for s in specs}) > 1}
    models = {s.disaster.model for s in specs}
    if varying and len(models) == 1 and _in_step(specs, [get for _, get in varying.values()]):
        name, (label, get) = next(iter(varying.items()))
        others = [_SHORT.get(n, n) for n in list(varying)[1:]]
        if others:
            label += f" ({', '.join(others)} {'vary' if len(others) > 1 else 'varies'} with it)"
        return FamilyAxis(family, name, label, {s.task_id: get(s) for s in specs})
    order = {s.task_id: float(i) for i, s in enumerate(specs)}
    return FamilyAxis(family, "variant", f"{family} variant", order,
                      ticks={float(i): s.variant for i, s in enumerate(specs)})


def family_axis(family: str) -> FamilyAxis | None:
    """The axis of the registered family `family` (None: unknown, or a single variant)."""
    from .registry import families

    for spec in families():
        if spec.family == family:
            return _axis_over_versions(family, list(spec.variants))
    return None


def _axis_over_versions(family: str, specs: list[TaskSpec]) -> FamilyAxis | None:
    """The axis of the family's first version's variants; a variant of a later version (e.g. the v1
    "discover" ids) sits where the variant of the same name does."""
    first = [s for s in specs if s.version == specs[0].version]
    axis = axis_of_variants(family, first)
    if axis is None:
        return None
    by_name = {s.variant: axis.values[s.task_id] for s in first}
    values = {s.task_id: by_name[s.variant] for s in specs if s.variant in by_name}
    return replace(axis, values=values)
