"""An independent, deliberately naive reference of the model in docs/model.md (pure Python, no NumPy).

The tests compute their expectations with this module (or by hand), never with the code under
test. It is written straight from docs/model.md: one event at a time, plain floats and lists.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

#: Table I of the paper (docs/model.md "Time, moves and AoI"), plus the decision time phi = 0.1 s.
TABLE_I: dict[str, float] = {
    "area_side_m": 1000.0,
    "cell_side_m": 50.0,
    "altitude_m": 62.0,
    "coverage_radius_m": 36.0,
    "speed_mps": 20.0,
    "horizon_s": 1800.0,
    "decision_time_s": 0.1,
    "los_a": 9.61,
    "los_b": 0.16,
    "excess_loss_los_db": 0.0,
    "excess_loss_nlos_db": 3.0,
    "transmit_power_w": 0.1,
    "bandwidth_hz": 10e6,
    "noise_power_dbm": -110.0,
    "gain_at_1m_db": -60.0,
    "packet_bits": 1e6,
    "weight_avg_aoi": 10.0,
    "weight_max_aoi": 10.0,
    "out_of_area_penalty": 2.0,
}

ACTION_DELTA = {0: (0, 1), 1: (0, -1), 2: (-1, 0), 3: (1, 0)}  # up, down, left, right


def ref_params(**overrides: float) -> dict[str, float]:
    unknown = set(overrides) - set(TABLE_I)
    assert not unknown, unknown
    p = dict(TABLE_I)
    p.update(overrides)
    return p


def xi_of(horizontal_m: float, p: dict[str, float] | None = None) -> float:
    """Expected upload time of one SN at horizontal distance `horizontal_m` (eqs. 1-4, docs/model.md)."""
    p = TABLE_I if p is None else p
    h = p["altitude_m"]
    d = math.sqrt(horizontal_m**2 + h**2)
    theta = (180.0 / math.pi) * math.asin(h / d)
    a, b = p["los_a"], p["los_b"]
    p_los = 1.0 / (1.0 + a * math.exp(-b * (theta - a)))
    delta = 10.0 ** (p["gain_at_1m_db"] / 10.0)
    sigma2 = 10.0 ** ((p["noise_power_dbm"] - 30.0) / 10.0)
    power = p["transmit_power_w"]

    def rate(beta_db: float) -> float:
        beta = 10.0 ** (beta_db / 10.0)
        snr = delta * power / (d * d * beta * sigma2)
        return p["bandwidth_hz"] * math.log2(1.0 + snr)

    bits = p["packet_bits"]
    return p_los * bits / rate(p["excess_loss_los_db"]) + (1.0 - p_los) * bits / rate(p["excess_loss_nlos_db"])


def cells_per_side(p: dict[str, float]) -> int:
    return int(math.ceil(p["area_side_m"] / p["cell_side_m"]))


def cell_of(x: float, y: float, p: dict[str, float]) -> tuple[int, int]:
    c = cells_per_side(p)
    l = p["cell_side_m"]
    return min(int(math.floor(x / l)), c - 1), min(int(math.floor(y / l)), c - 1)


def centre(col: int, row: int, p: dict[str, float]) -> tuple[float, float]:
    l = p["cell_side_m"]
    return (col + 0.5) * l, (row + 0.5) * l


@dataclass
class _Move:
    end: float = 0.0
    oob: bool = False


@dataclass
class RefStep:
    t: float
    dt: float
    aoi: list[float]
    avg: float
    max: float
    reward: list[float]
    ready: list[bool]
    oob: list[bool]          # for the UAVs whose move ends now
    terminated: bool
    cells: list[tuple[int, int]]
    receptions: list[tuple[float, int, float]] = field(default_factory=list)  # (time, sensor, g)


class RefSim:
    """Event-driven reference of docs/model.md for K UAVs over one sensor map.

    Besides the model it records every packet reception (time, sensor, new generation time)
    so the tests can integrate the AoI numerically.
    """

    def __init__(self, positions, n_uavs: int = 1, **overrides: float) -> None:
        self.p = ref_params(**overrides)
        self.c = cells_per_side(self.p)
        self.k = n_uavs
        self.pos = [(float(x), float(y)) for x, y in positions]
        self.n = len(self.pos)
        self.sensor_cell = [cell_of(x, y, self.p) for x, y in self.pos]
        self.xi = []
        for (x, y), (col, row) in zip(self.pos, self.sensor_cell):
            cx, cy = centre(col, row, self.p)
            self.xi.append(xi_of(math.hypot(x - cx, y - cy), self.p))
        self.move_time = self.p["decision_time_s"] + self.p["cell_side_m"] / self.p["speed_mps"]
        self.reset()

    def cell_sensors(self, cell: tuple[int, int]) -> list[int]:
        return [i for i in range(self.n) if self.sensor_cell[i] == cell]  # ascending index

    def hover(self, cell: tuple[int, int]) -> float:
        total = 0.0
        for i in self.cell_sensors(cell):
            total += self.xi[i]
        return total

    def reset(self) -> None:
        self.t = 0.0
        self.g = [0.0] * self.n
        self.cells = [(0, 0)] * self.k
        self.moves = [_Move() for _ in range(self.k)]
        self.ready = [True] * self.k
        self.pending: list[tuple[float, int, float]] = []  # (reception time, sensor, sample time)
        self.all_receptions: list[tuple[float, int, float]] = []
        self.obj_sum = 0.0
        self.obj_m = 0
        self.int_avg = 0.0
        self.int_max = 0.0
        self.done = False

    def aoi(self) -> list[float]:
        return [self.t - g for g in self.g]

    def _integrate(self, a: float, b: float) -> None:
        """Add the exact integrals of the avg and max AoI over [a, b] (constant g on it)."""
        if b <= a:
            return
        mid = 0.5 * (a + b)
        self.int_avg += (b - a) * (mid - sum(self.g) / self.n)
        self.int_max += (b - a) * (mid - min(self.g))

    def step(self, actions) -> RefStep:
        assert not self.done
        p = self.p
        t0 = self.t
        for k in range(self.k):
            if not self.ready[k]:
                continue
            dc, dr = ACTION_DELTA[int(actions[k])]
            col, row = self.cells[k][0] + dc, self.cells[k][1] + dr
            if not (0 <= col < self.c and 0 <= row < self.c):
                self.moves[k] = _Move(end=t0 + self.move_time, oob=True)
                continue
            self.cells[k] = (col, row)
            arrive = t0 + self.move_time
            offset = 0.0
            for s in self.cell_sensors((col, row)):
                sample = arrive + offset
                offset += self.xi[s]
                self.pending.append((arrive + offset, s, sample))
            self.moves[k] = _Move(end=t0 + self.move_time + offset, oob=False)
        first = min(m.end for m in self.moves)
        # move ends less than 1e-9 s apart are one epoch (the documented rule)
        t1 = max(m.end for m in self.moves if m.end <= first + 1e-9)
        horizon = p["horizon_s"]
        now = sorted(e for e in self.pending if e[0] <= t1)
        self.pending = [e for e in self.pending if e[0] > t1]
        cursor = t0
        for tau, s, sample in now:
            self._integrate(min(cursor, horizon), min(tau, horizon))
            cursor = tau
            if sample > self.g[s]:
                self.g[s] = sample
            self.all_receptions.append((tau, s, sample))
        self._integrate(min(cursor, horizon), min(t1, horizon))
        self.t = t1
        aoi = self.aoi()
        avg = sum(aoi) / self.n
        mx = max(aoi)
        state_reward = p["weight_avg_aoi"] / (1.0 + avg) + p["weight_max_aoi"] / (1.0 + mx)
        self.ready = [m.end <= t1 for m in self.moves]
        reward = [
            (-p["out_of_area_penalty"] if m.oob else state_reward) if r else 0.0
            for m, r in zip(self.moves, self.ready)
        ]
        oob = [r and m.oob for m, r in zip(self.moves, self.ready)]
        if t1 <= horizon:
            self.obj_sum += p["weight_avg_aoi"] * avg + p["weight_max_aoi"] * mx
            self.obj_m += 1
        self.done = t1 >= horizon
        return RefStep(t1, t1 - t0, aoi, avg, mx, reward, list(self.ready), oob, self.done,
                       list(self.cells), now)

    @property
    def objective(self) -> float:
        return self.obj_sum / self.obj_m if self.obj_m else float("nan")

    @property
    def time_avg(self) -> float:
        return self.int_avg / self.p["horizon_s"]

    @property
    def time_max(self) -> float:
        return self.int_max / self.p["horizon_s"]


def numeric_time_averages(n: int, receptions, horizon: float, points: int = 400_000) -> tuple[float, float]:
    """(1/T) * integral over [0, T] of the avg and max AoI by the midpoint rule on a fine grid.

    `receptions` is a list of (reception time, sensor, new generation time); before its first
    reception a sensor's generation time is 0. Independent of `RefSim`'s exact integration.
    """
    import numpy as np

    dt = horizon / points
    ts = (np.arange(points) + 0.5) * dt
    g = np.zeros((n, points))
    for tau, s, sample in sorted(receptions):
        g[s] = np.where(ts >= tau, np.maximum(g[s], sample), g[s])
    aoi = ts[None, :] - g
    return float(aoi.mean(axis=0).sum() * dt / horizon), float(aoi.max(axis=0).sum() * dt / horizon)
