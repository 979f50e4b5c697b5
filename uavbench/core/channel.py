"""Air-to-ground channel and expected upload time of one sensor (paper eqs. 1-4, docs/model.md)."""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .params import SystemParams, db_to_linear

__all__ = ["los_probability", "rate_bps", "upload_time_s"]


def _distance_m(horizontal_m: ArrayLike, params: SystemParams) -> NDArray[np.float64]:
    horizontal = np.asarray(horizontal_m, dtype=np.float64)
    return np.sqrt(horizontal**2 + params.altitude_m**2)


def los_probability(horizontal_m: ArrayLike, params: SystemParams) -> NDArray[np.float64]:
    """P_LoS = 1 / (1 + a exp(-b (theta - a))), theta = elevation angle in degrees.

    The standard air-to-ground form; the paper's `- a` inside arcsin is a typo (docs/model.md).
    """
    d = _distance_m(horizontal_m, params)
    theta_deg = np.degrees(np.arcsin(params.altitude_m / d))
    return 1.0 / (1.0 + params.los_a * np.exp(-params.los_b * (theta_deg - params.los_a)))


def rate_bps(horizontal_m: ArrayLike, params: SystemParams, *, los: bool) -> NDArray[np.float64]:
    """Shannon rate R_w = B log2(1 + delta P / (d^2 beta_w sigma^2)) of a LoS or NLoS link."""
    d = _distance_m(horizontal_m, params)
    excess = db_to_linear(params.excess_loss_los_db if los else params.excess_loss_nlos_db)
    snr = params.gain_at_1m * params.transmit_power_w / (d**2 * excess * params.noise_power_w)
    return params.bandwidth_hz * np.log2(1.0 + snr)


def upload_time_s(horizontal_m: ArrayLike, params: SystemParams) -> NDArray[np.float64]:
    """Expected time xi for one sensor at horizontal distance `horizontal_m` to upload its packet."""
    p_los = los_probability(horizontal_m, params)
    t_los = params.packet_bits / rate_bps(horizontal_m, params, los=True)
    t_nlos = params.packet_bits / rate_bps(horizontal_m, params, los=False)
    return p_los * t_los + (1.0 - p_los) * t_nlos
