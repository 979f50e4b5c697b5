"""System parameters of the AoI data-collection model (paper Table I), typed and validated."""

from __future__ import annotations

import dataclasses
import math
import numbers
from dataclasses import dataclass
from typing import Any

__all__ = ["SystemParams", "db_to_linear", "dbm_to_watt"]


def db_to_linear(value_db: float) -> float:
    """Convert a power ratio in dB to linear scale."""
    return 10.0 ** (value_db / 10.0)


def dbm_to_watt(value_dbm: float) -> float:
    """Convert a power in dBm to watts."""
    return 10.0 ** ((value_dbm - 30.0) / 10.0)


@dataclass(frozen=True)
class SystemParams:
    """Physical and objective parameters; defaults are the paper's Table I (see docs/model.md).

    Units are in the field names' docstrings; every field is validated on construction so a
    bad value fails here with its name, never deep inside the simulator.
    """

    area_side_m: float = 1000.0
    """L: side of the square area, metres."""
    cell_side_m: float = 50.0
    """l: side of a square sub-area (cell), metres. Must satisfy l <= sqrt(2) * r."""
    altitude_m: float = 62.0
    """h: flight altitude of every UAV, metres."""
    coverage_radius_m: float = 36.0
    """r: communicable radius on the ground, metres."""
    speed_mps: float = 20.0
    """v: flight speed, metres per second."""
    horizon_s: float = 1800.0
    """T: duration of the data-collection mission, seconds."""
    decision_time_s: float = 0.1
    """phi: time to take a decision before each move, seconds (not given by the paper)."""
    los_a: float = 9.61
    """a: environment constant of the LoS probability model."""
    los_b: float = 0.16
    """b: environment constant of the LoS probability model."""
    excess_loss_los_db: float = 0.0
    """beta_LoS: excess path loss of a line-of-sight link, dB."""
    excess_loss_nlos_db: float = 3.0
    """beta_NLoS: excess path loss of a non-line-of-sight link, dB."""
    transmit_power_w: float = 0.1
    """P: transmit power of a sensor, watts."""
    bandwidth_hz: float = 10e6
    """B: channel bandwidth, hertz."""
    noise_power_dbm: float = -110.0
    """sigma^2: total noise power, dBm."""
    gain_at_1m_db: float = -60.0
    """delta: channel power gain at the 1 m reference distance, dB."""
    packet_bits: float = 1e6
    """L_bits: size of one sensor's packet, bits."""
    weight_avg_aoi: float = 10.0
    """eps1: weight of the average AoI in the objective and the reward."""
    weight_max_aoi: float = 10.0
    """eps2: weight of the maximum AoI in the objective and the reward."""
    out_of_area_penalty: float = 2.0
    """e: reward penalty of a move that would leave the area."""

    def __post_init__(self) -> None:
        for field in dataclasses.fields(self):
            value = getattr(self, field.name)
            if isinstance(value, bool) or not isinstance(value, numbers.Real):
                raise TypeError(
                    f"SystemParams.{field.name} must be a real number, got {type(value).__name__} {value!r}"
                )
            if not math.isfinite(value):
                raise ValueError(f"SystemParams.{field.name} must be finite, got {value!r}")
            object.__setattr__(self, field.name, float(value))
        positive = (
            "area_side_m", "cell_side_m", "altitude_m", "coverage_radius_m", "speed_mps",
            "horizon_s", "los_a", "los_b", "transmit_power_w", "bandwidth_hz", "packet_bits",
        )
        for name in positive:
            if getattr(self, name) <= 0:
                raise ValueError(f"SystemParams.{name} must be > 0, got {getattr(self, name)!r}")
        for name in ("decision_time_s", "weight_avg_aoi", "weight_max_aoi", "out_of_area_penalty"):
            if getattr(self, name) < 0:
                raise ValueError(f"SystemParams.{name} must be >= 0, got {getattr(self, name)!r}")
        if self.cell_side_m > math.sqrt(2.0) * self.coverage_radius_m + 1e-9:
            raise ValueError(
                "SystemParams.cell_side_m must satisfy l <= sqrt(2) * r so that the coverage disc "
                f"covers a whole cell: l = {self.cell_side_m} m > sqrt(2) * {self.coverage_radius_m} m "
                f"= {math.sqrt(2.0) * self.coverage_radius_m:.3f} m"
            )
        if self.horizon_s < self.move_time_s:
            raise ValueError(
                f"SystemParams.horizon_s = {self.horizon_s} s is shorter than one move "
                f"(decision_time_s + cell_side_m / speed_mps = {self.move_time_s} s): no decision epoch fits in T"
            )
        if self.cell_side_m > self.area_side_m:
            raise ValueError(
                f"SystemParams.cell_side_m ({self.cell_side_m}) must not exceed area_side_m ({self.area_side_m})"
            )

    # Derived quantities -------------------------------------------------------------------
    @property
    def cells_per_side(self) -> int:
        """C = ceil(L / l): number of cells along each side of the area."""
        return int(math.ceil(self.area_side_m / self.cell_side_m - 1e-9))

    @property
    def n_cells(self) -> int:
        """J = C^2: number of cells (square centre points)."""
        return self.cells_per_side**2

    @property
    def flight_time_s(self) -> float:
        """varsigma = l / v: time to fly from one cell centre to a neighbour, seconds."""
        return self.cell_side_m / self.speed_mps

    @property
    def move_time_s(self) -> float:
        """phi + varsigma: duration of a move before any hovering, seconds."""
        return self.decision_time_s + self.flight_time_s

    @property
    def max_decisions(self) -> int:
        """Upper bound on one UAV's decisions in an episode: every move lasts at least phi + l/v."""
        return int(math.ceil(self.horizon_s / self.move_time_s - 1e-9)) + 1

    @property
    def noise_power_w(self) -> float:
        return dbm_to_watt(self.noise_power_dbm)

    @property
    def gain_at_1m(self) -> float:
        return db_to_linear(self.gain_at_1m_db)

    def replace(self, **overrides: Any) -> "SystemParams":
        """A copy with some fields replaced; an unknown field name is an error."""
        return self.with_overrides(overrides)

    def with_overrides(self, overrides: dict[str, Any]) -> "SystemParams":
        names = {f.name for f in dataclasses.fields(self)}
        unknown = sorted(set(overrides) - names)
        if unknown:
            import difflib

            hints = {u: difflib.get_close_matches(u, names, n=1) for u in unknown}
            detail = ", ".join(f"{u!r}" + (f" (did you mean {h[0]!r}?)" if h else "") for u, h in hints.items())
            raise TypeError(f"unknown SystemParams field(s): {detail}")
        return dataclasses.replace(self, **overrides)

    def to_dict(self) -> dict[str, float]:
        return dataclasses.asdict(self)
