"""Hand-computed cases of docs/model.md with the Table I defaults.

Every expectation is written out from the formulas of docs/model.md in the test itself (with the
helper `xi_of`, a transcription of eqs. 1-4 in tests/core/aoi_reference.py), never from the
code under test.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

import uavbench
from uavbench import SystemParams
from uavbench.core.channel import upload_time_s

from aoi_reference import TABLE_I, RefSim, numeric_time_averages, xi_of

MOVE = 0.1 + 50.0 / 20.0  # phi + l / v = 2.6 s


# ---------------------------------------------------------------------------- parameters
def test_defaults_are_table_one():
    p = SystemParams()
    for name, value in TABLE_I.items():
        assert getattr(p, name) == pytest.approx(value, rel=0, abs=0), name


def test_derived_geometry_defaults():
    p = SystemParams()
    assert p.cells_per_side == 20  # ceil(1000 / 50)
    assert p.n_cells == 400
    assert p.flight_time_s == pytest.approx(2.5)
    assert p.move_time_s == pytest.approx(2.6)


# ---------------------------------------------------------------------------- upload time
def _xi_by_hand(horizontal: float) -> float:
    """Eqs. 1-4 of docs/model.md, Table I values written out literally."""
    h, a, b = 62.0, 9.61, 0.16
    d = math.sqrt(horizontal**2 + h**2)
    theta = math.degrees(math.asin(h / d))
    p_los = 1.0 / (1.0 + a * math.exp(-b * (theta - a)))
    snr_los = 1e-6 * 0.1 / (d**2 * 1.0 * 1e-14)                # delta P / (d^2 beta_LoS sigma2)
    snr_nlos = 1e-6 * 0.1 / (d**2 * 10 ** 0.3 * 1e-14)         # beta_NLoS = 3 dB
    r_los = 10e6 * math.log2(1 + snr_los)
    r_nlos = 10e6 * math.log2(1 + snr_nlos)
    return p_los * 1e6 / r_los + (1 - p_los) * 1e6 / r_nlos


def test_snr_below_the_uav_is_about_34_db():
    snr = 1e-6 * 0.1 / (62.0**2 * 1e-14)
    assert 10 * math.log10(snr) == pytest.approx(34.15, abs=0.01)


def test_upload_time_directly_below_is_8_8_ms():
    xi = _xi_by_hand(0.0)
    assert xi == pytest.approx(8.8e-3, abs=0.05e-3)
    assert xi == pytest.approx(xi_of(0.0), rel=1e-12)
    assert float(upload_time_s(0.0, SystemParams())) == pytest.approx(xi, rel=1e-12)


def test_upload_time_at_cell_corner_is_9_1_ms():
    corner = math.hypot(25.0, 25.0)
    xi = _xi_by_hand(corner)
    assert xi == pytest.approx(9.1e-3, abs=0.05e-3)
    assert float(upload_time_s(corner, SystemParams())) == pytest.approx(xi, rel=1e-12)


def test_upload_time_grows_with_distance():
    r = np.linspace(0.0, 40.0, 41)
    xi = upload_time_s(r, SystemParams())
    assert np.all(np.diff(xi) > 0)
    for ri, x in zip(r, xi):
        assert x == pytest.approx(_xi_by_hand(float(ri)), rel=1e-12)


def test_upload_time_with_other_parameters():
    over = dict(altitude_m=100.0, transmit_power_w=0.5, bandwidth_hz=2e6, packet_bits=3e5,
                excess_loss_nlos_db=20.0, los_a=4.88, los_b=0.43, noise_power_dbm=-100.0,
                gain_at_1m_db=-50.0, excess_loss_los_db=1.0)
    p = SystemParams(**over)
    ref = dict(TABLE_I, **over)
    for r in (0.0, 10.0, 35.0):
        assert float(upload_time_s(r, p)) == pytest.approx(xi_of(r, ref), rel=1e-12)


# ---------------------------------------------------------------------------- moves
def _env(positions, **kw):
    kw.setdefault("area_side_m", 150.0)
    return uavbench.AoIEnv(sensor_positions=positions, **kw)


def test_step_over_an_empty_cell_lasts_phi_plus_l_over_v():
    env = _env([[125.0, 125.0]])
    env.reset()
    _, _, term, trunc, info = env.step(0)  # up into the empty cell (0, 1)
    assert info["dt"] == pytest.approx(2.6, abs=1e-12)
    assert info["t"] == pytest.approx(2.6, abs=1e-12)
    assert not term and not trunc
    _, _, _, _, info = env.step(3)  # right into the empty cell (1, 1)
    assert info["dt"] == pytest.approx(2.6, abs=1e-12)
    assert info["t"] == pytest.approx(5.2, abs=1e-12)


def test_step_over_an_occupied_cell_adds_the_upload_times():
    # cell (1, 0) has centre (75, 25): one SN right below it, one at its corner (50, 0) (in cell
    # (1, 0) since floor(50 / 50) = 1), one at (99, 49); and one SN elsewhere.
    pos = [[75.0, 25.0], [50.0, 0.0], [99.0, 49.0], [125.0, 125.0]]
    env = _env(pos)
    env.reset()
    _, _, _, _, info = env.step(3)
    hover = _xi_by_hand(0.0) + _xi_by_hand(math.hypot(25, 25)) + _xi_by_hand(math.hypot(24, 24))
    assert info["dt"] == pytest.approx(2.6 + hover, rel=1e-12)
    assert info["dt"] == pytest.approx(2.6 + 0.0088 + 0.0091 + 0.0091, abs=2e-4)


def test_corner_sensor_step_matches_corner_upload_time():
    # (50, 50) is the lower-left corner of cell (1, 1), whose centre is (75, 75).
    env = _env([[50.0, 50.0]])
    env.reset()
    env.step(3)
    _, _, _, _, info = env.step(0)
    assert info["dt"] == pytest.approx(2.6 + _xi_by_hand(math.hypot(25, 25)), rel=1e-12)
    assert info["dt"] - 2.6 == pytest.approx(9.1e-3, abs=0.05e-3)


def test_aoi_after_a_collection_is_eq_8():
    # three SNs in cell (1, 0) with indices 0, 2, 4; two SNs elsewhere
    pos = [[60.0, 10.0], [10.0, 140.0], [75.0, 25.0], [140.0, 140.0], [99.0, 49.0]]
    xi = {0: _xi_by_hand(math.hypot(15, 15)), 2: _xi_by_hand(0.0), 4: _xi_by_hand(math.hypot(24, 24))}
    env = _env(pos)
    env.reset()
    env.step(0)  # -> (0, 1), empty
    env.step(3)  # -> (1, 1), empty
    obs, reward, _, _, info = env.step(1)  # -> (1, 0): collects 0, 2, 4 in this order
    hover = xi[0] + xi[2] + xi[4]
    assert info["dt"] == pytest.approx(2.6 + hover, rel=1e-12)
    t = 5.2 + 2.6 + hover
    expected = np.array([hover, t, xi[2] + xi[4], t, xi[4]])
    aoi = env.unwrapped.sim.aoi()[0]
    np.testing.assert_allclose(aoi, expected, rtol=1e-9, atol=1e-12)
    assert info["t"] == pytest.approx(t, rel=1e-12)
    assert info["avg_aoi"] == pytest.approx(expected.mean(), rel=1e-9)
    assert info["max_aoi"] == pytest.approx(t, rel=1e-9)
    # paper observation: the first N entries are AoI / T
    np.testing.assert_allclose(obs[:5], expected / 1800.0, rtol=1e-5, atol=1e-9)
    # reward (14)
    assert reward == pytest.approx(10 / (1 + expected.mean()) + 10 / (1 + t), rel=1e-9)


def test_sensor_in_hangar_cell_is_not_collected_at_start_but_on_return():
    env = _env([[25.0, 25.0], [125.0, 125.0]])
    env.reset()
    env.step(0)
    _, _, _, _, info = env.step(1)  # back to the hangar cell: collects SN 0
    xi0 = _xi_by_hand(0.0)
    aoi = env.unwrapped.sim.aoi()[0]
    assert info["dt"] == pytest.approx(2.6 + xi0, rel=1e-12)
    np.testing.assert_allclose(aoi, [xi0, 5.2 + xi0], rtol=1e-9)


@pytest.mark.parametrize("action", [1, 2])  # down and left leave the area from the hangar
def test_out_of_area_move(action):
    # an SN in the hangar's own cell: the UAV stays over it but must not collect it
    env = _env([[25.0, 25.0], [125.0, 125.0]], weight_avg_aoi=3.0, weight_max_aoi=7.0, out_of_area_penalty=0.5)
    obs0, _ = env.reset()
    obs, reward, term, _, info = env.step(action)
    assert reward == -0.5
    assert info["out_of_bounds"] is True
    assert info["dt"] == pytest.approx(2.6, abs=1e-12)
    np.testing.assert_allclose(env.unwrapped.sim.aoi()[0], [2.6, 2.6], rtol=1e-12)
    assert int(env.unwrapped.sim.uav_cell[0, 0]) == 0
    # the UAV has not moved: the offsets to the cell centres are unchanged
    np.testing.assert_array_equal(obs[2 : 2 + 18], obs0[2 : 2 + 18])
    assert not term
    # the next in-area move is not penalised, and reads out_of_bounds False
    _, reward, _, _, info = env.step(0)
    assert info["out_of_bounds"] is False
    assert reward == pytest.approx(3.0 / (1 + 5.2) + 7.0 / (1 + 5.2), rel=1e-12)


@pytest.mark.parametrize("action", [0, 3])
def test_out_of_area_at_the_top_right_corner(action):
    env = _env([[125.0, 125.0]])
    env.reset()
    for a in (0, 0, 3, 3):  # -> (2, 2), collecting the SN on the last move
        env.step(a)
    t_before = env.unwrapped.sim.t[0]
    aoi_before = env.unwrapped.sim.aoi()[0].copy()
    _, reward, _, _, info = env.step(action)
    assert reward == -2.0 and info["out_of_bounds"]
    assert info["t"] - t_before == pytest.approx(2.6, abs=1e-12)
    np.testing.assert_allclose(env.unwrapped.sim.aoi()[0], aoi_before + 2.6, rtol=1e-12)
    assert int(env.unwrapped.sim.uav_cell[0, 0]) == 8


def test_reward_weights_are_not_swapped():
    pos = [[75.0, 25.0], [125.0, 125.0]]
    env = _env(pos, weight_avg_aoi=3.0, weight_max_aoi=7.0)
    env.reset()
    _, reward, _, _, _ = env.step(3)
    xi0 = _xi_by_hand(0.0)
    t = 2.6 + xi0
    avg, mx = (xi0 + t) / 2, t
    assert reward == pytest.approx(3.0 / (1 + avg) + 7.0 / (1 + mx), rel=1e-12)
    assert reward != pytest.approx(7.0 / (1 + avg) + 3.0 / (1 + mx), rel=1e-6)


# ---------------------------------------------------------------------------- episode end
# phi = 0.5 s and v = 25 m/s make every move exactly 2.5 s (binary-exact times).
EXACT = dict(area_side_m=500.0, decision_time_s=0.5, speed_mps=25.0)


def _run_up(horizon, n_steps=10):
    env = uavbench.AoIEnv(sensor_positions=[[475.0, 475.0]], horizon_s=horizon, **EXACT)
    env.reset()
    out = []
    for _ in range(n_steps):
        step = env.step(0)
        out.append(step)
        if step[2]:
            break
    return env, out


def test_episode_terminates_at_the_first_epoch_reaching_T_exactly():
    env, out = _run_up(7.5)
    assert [s[4]["t"] for s in out] == [2.5, 5.0, 7.5]
    assert [s[2] for s in out] == [False, False, True]
    assert not any(s[3] for s in out)
    stats = out[-1][4]["episode"]
    # J counts the epochs t <= T: 2.5, 5 and 7.5; avg = max = t (nothing collected)
    assert stats["J"] == pytest.approx(np.mean([20 * 2.5, 20 * 5.0, 20 * 7.5]), rel=1e-12)
    assert stats["time_avg_aoi"] == pytest.approx(7.5 / 2, rel=1e-12)
    assert stats["time_max_aoi"] == pytest.approx(7.5 / 2, rel=1e-12)
    assert stats["moves"] == 3
    assert out[-1][1] == pytest.approx(10 / 8.5 + 10 / 8.5, rel=1e-12)


def test_episode_terminates_at_the_first_epoch_passing_T():
    env, out = _run_up(7.4)
    assert [s[2] for s in out] == [False, False, True]
    assert out[-1][4]["t"] == 7.5
    stats = out[-1][4]["episode"]
    assert stats["J"] == pytest.approx(np.mean([20 * 2.5, 20 * 5.0]), rel=1e-12)  # 7.5 > T not counted
    # time averages integrate over [0, T] only: (1/T) * T^2 / 2
    assert stats["time_avg_aoi"] == pytest.approx(7.4 / 2, rel=1e-12)
    assert stats["time_max_aoi"] == pytest.approx(7.4 / 2, rel=1e-12)
    # the state at the final epoch has no remaining time (clipped at 0)
    assert out[-1][0][1 + 2 * 100] == 0.0


def test_no_episode_info_before_the_end():
    _, out = _run_up(7.4)
    assert all("episode" not in s[4] for s in out[:-1])


# ---------------------------------------------------------------------------- J and integrals
def _two_cell_case():
    """3 SNs on a 2x2 grid: SNs 0, 1 share cell (1, 0), SN 2 is in cell (0, 1)."""
    pos = [[75.0, 25.0], [60.0, 40.0], [25.0, 75.0]]
    xi = [_xi_by_hand(0.0), _xi_by_hand(math.hypot(15, 15)), _xi_by_hand(0.0)]
    return pos, xi


def _hand_trajectory(xi):
    """Epochs and AoI vectors of right, up, left, down, right from t = 0 (by hand)."""
    x0, x1, x2 = xi
    epochs = []
    # 1: right -> (1, 0), collects SN 0 then SN 1
    t1 = MOVE + x0 + x1
    epochs.append((t1, [x0 + x1, x1, t1]))
    # 2: up -> (1, 1), empty
    t2 = t1 + MOVE
    epochs.append((t2, [x0 + x1 + MOVE, x1 + MOVE, t2]))
    # 3: left -> (0, 1), collects SN 2
    t3 = t2 + MOVE + x2
    epochs.append((t3, [x0 + x1 + 2 * MOVE + x2, x1 + 2 * MOVE + x2, x2]))
    # 4: down -> (0, 0), empty
    t4 = t3 + MOVE
    epochs.append((t4, [x0 + x1 + 3 * MOVE + x2, x1 + 3 * MOVE + x2, x2 + MOVE]))
    # 5: right -> (1, 0), collects SN 0 and SN 1 again
    t5 = t4 + MOVE + x0 + x1
    epochs.append((t5, [x0 + x1, x1, x2 + 2 * MOVE + x0 + x1]))
    receptions = [  # (time, sensor, generation time)
        (MOVE + x0, 0, MOVE), (MOVE + x0 + x1, 1, MOVE + x0),
        (t2 + MOVE + x2, 2, t2 + MOVE),
        (t4 + MOVE + x0, 0, t4 + MOVE), (t4 + MOVE + x0 + x1, 1, t4 + MOVE + x0),
    ]
    return epochs, receptions


def _horizons():
    _, xi = _two_cell_case()
    epochs, _ = _hand_trajectory(xi)
    t4 = epochs[3][0]
    return {
        "T=11 (receptions of the last move after T)": 11.0,
        "T in the middle of the last hover": t4 + MOVE + xi[0] + 0.5 * xi[1],
        "T between the 2nd and 3rd epoch": epochs[1][0] + 1.0,
    }


@pytest.mark.parametrize("label", list(_horizons()))
def test_objective_and_time_averages_by_hand(label):
    horizon = _horizons()[label]
    pos, xi = _two_cell_case()
    epochs, receptions = _hand_trajectory(xi)
    env = uavbench.AoIEnv(sensor_positions=pos, area_side_m=100.0, horizon_s=horizon)
    env.reset()
    seen = []
    for action, (t_hand, aoi_hand) in zip([3, 0, 2, 1, 3], epochs):
        _, reward, term, _, info = env.step(action)
        assert info["t"] == pytest.approx(t_hand, rel=1e-12)
        np.testing.assert_allclose(env.unwrapped.sim.aoi()[0], aoi_hand, rtol=1e-9, atol=1e-12)
        assert reward == pytest.approx(10 / (1 + np.mean(aoi_hand)) + 10 / (1 + max(aoi_hand)), rel=1e-9)
        seen.append((t_hand, aoi_hand))
        assert term == (t_hand >= horizon)
        if term:
            break
    assert term, "the hand trajectory must reach T"
    counted = [(t, a) for t, a in seen if t <= horizon]
    j_hand = np.mean([10 * np.mean(a) + 10 * max(a) for _, a in counted])
    stats = info["episode"]
    assert stats["J"] == pytest.approx(j_hand, rel=1e-12)
    assert stats["decision_epochs"] == len(seen)
    num_avg, num_max = numeric_time_averages(3, receptions, horizon)
    assert stats["time_avg_aoi"] == pytest.approx(num_avg, rel=2e-5)
    assert stats["time_max_aoi"] == pytest.approx(num_max, rel=2e-5)
    # and the exact piecewise-linear integral of the reference model
    ref = RefSim(pos, area_side_m=100.0, horizon_s=horizon)
    for action in [3, 0, 2, 1, 3][: len(seen)]:
        ref.step([action])
    assert stats["time_avg_aoi"] == pytest.approx(ref.time_avg, rel=1e-9)
    assert stats["time_max_aoi"] == pytest.approx(ref.time_max, rel=1e-9)
    assert stats["J"] == pytest.approx(ref.objective, rel=1e-12)


def test_time_max_aoi_analytic_for_two_cell_case():
    """Max AoI: t until SN 2 is first received at r = t2 + MOVE + x2, then t - MOVE (SN 0's g)."""
    horizon = 11.0
    pos, xi = _two_cell_case()
    epochs, _ = _hand_trajectory(xi)
    r = epochs[1][0] + MOVE + xi[2]
    assert r < horizon < epochs[4][0]
    # max AoI is t on [0, r] and t - MOVE on [r, T] (SN 0, received first, has g = MOVE)
    integral = r**2 / 2 + ((horizon - MOVE) ** 2 - (r - MOVE) ** 2) / 2
    env = uavbench.AoIEnv(sensor_positions=pos, area_side_m=100.0, horizon_s=horizon)
    env.reset()
    for action in [3, 0, 2, 1, 3]:
        _, _, term, _, info = env.step(action)
        if term:
            break
    assert info["episode"]["time_max_aoi"] == pytest.approx(integral / horizon, rel=1e-12)


# ---------------------------------------------------------------------------- several UAVs
def _fleet_case():
    """SNs 0, 1 right below the centre of cell (1, 1); SN 2 at (99, 1) in cell (1, 0)."""
    pos = [[75.0, 75.0], [75.0, 75.0], [99.0, 1.0]]
    x0 = _xi_by_hand(0.0)
    xb = _xi_by_hand(math.hypot(24.0, 24.0))
    assert x0 < xb < 2 * x0
    return pos, x0, xb


def test_two_uavs_event_driven_hand_case():
    pos, x0, xb = _fleet_case()
    env = uavbench.parallel_env(n_uavs=2, sensor_positions=pos, area_side_m=150.0, horizon_s=100.0)
    env.reset()
    # epoch 1: uav_0 up -> (0, 1) empty (ends 2.6); uav_1 right -> (1, 0) with SN 2 (ends 2.6 + xb)
    _, rew, _, _, inf = env.step({"uav_0": 0, "uav_1": 3})
    assert inf["uav_0"]["t"] == pytest.approx(2.6, abs=1e-12)
    assert inf["uav_0"]["ready"] and not inf["uav_1"]["ready"]
    assert inf["uav_1"]["action_mask"].tolist() == [1, 0, 0, 0]  # busy: the placeholder only
    assert rew["uav_1"] == 0.0
    assert rew["uav_0"] == pytest.approx(10 / 3.6 + 10 / 3.6, rel=1e-12)
    # epoch 2: uav_0 right -> (1, 1), arrives 5.2, receives SN 0 at 5.2 + x0, SN 1 at 5.2 + 2 x0;
    # uav_1 is busy: its provided action (left, back to the hangar) must be ignored
    _, rew, _, _, inf = env.step({"uav_0": 3, "uav_1": 2})
    t2 = 2.6 + xb
    assert inf["uav_1"]["t"] == pytest.approx(t2, rel=1e-12)
    assert inf["uav_1"]["ready"] and not inf["uav_0"]["ready"]
    assert inf["uav_1"]["dt"] == pytest.approx(xb, rel=1e-9)
    aoi = [t2, t2, xb]
    np.testing.assert_allclose(env.sim.aoi()[0], aoi, rtol=1e-9)
    assert rew["uav_0"] == 0.0
    assert rew["uav_1"] == pytest.approx(10 / (1 + np.mean(aoi)) + 10 / (1 + t2), rel=1e-9)
    assert int(env.sim.uav_cell[0, 1]) == 1  # (1, 0): the busy UAV's action was not applied
    # epoch 3: uav_1 right -> (2, 0) empty, ends 5.2 + xb: in the middle of uav_0's hover
    _, rew, _, _, inf = env.step({"uav_1": 3})
    t3 = 5.2 + xb
    assert inf["uav_1"]["t"] == pytest.approx(t3, rel=1e-12)
    aoi = [t3 - 5.2, t3, t3 - 2.6]  # SN 0 received at 5.2 + x0 < t3, SN 1 not yet
    np.testing.assert_allclose(env.sim.aoi()[0], aoi, rtol=1e-9)
    assert inf["uav_1"]["max_aoi"] == pytest.approx(t3, rel=1e-12)
    assert rew["uav_0"] == 0.0
    assert rew["uav_1"] == pytest.approx(10 / (1 + np.mean(aoi)) + 10 / (1 + t3), rel=1e-9)
    # epoch 4: uav_1 up -> (2, 1); uav_0's hover ends at 5.2 + 2 x0
    _, rew, _, _, inf = env.step({"uav_1": 0})
    t4 = 5.2 + 2 * x0
    assert inf["uav_0"]["t"] == pytest.approx(t4, rel=1e-12)
    assert inf["uav_0"]["ready"] and not inf["uav_1"]["ready"]
    aoi = [2 * x0, x0, t4 - 2.6]
    np.testing.assert_allclose(env.sim.aoi()[0], aoi, rtol=1e-9)
    assert rew["uav_0"] == pytest.approx(10 / (1 + np.mean(aoi)) + 10 / (1 + max(aoi)), rel=1e-9)
    assert rew["uav_1"] == 0.0


def test_two_uavs_over_the_same_cell_with_overlapping_hovers():
    """uav_0 hovers over (1, 1) from 5.2, uav_1 arrives there at 5.2 + xb while it still hovers."""
    pos, x0, xb = _fleet_case()
    env = uavbench.parallel_env(n_uavs=2, sensor_positions=pos, area_side_m=150.0, horizon_s=100.0)
    env.reset()
    env.step({"uav_0": 0, "uav_1": 3})   # t = 2.6
    env.step({"uav_0": 3})               # t = 2.6 + xb; uav_0 heads for (1, 1), arrives 5.2
    _, rew, _, _, inf = env.step({"uav_1": 0})  # uav_1 heads for (1, 1), arrives 5.2 + xb
    t3 = 5.2 + 2 * x0                     # uav_0's hover ends first
    assert inf["uav_0"]["t"] == pytest.approx(t3, rel=1e-12)
    assert inf["uav_0"]["ready"] and not inf["uav_1"]["ready"]
    # uav_0 received SN 0 (g = 5.2) and SN 1 (g = 5.2 + x0); uav_1 has received nothing yet
    aoi = [2 * x0, x0, t3 - 2.6]
    np.testing.assert_allclose(env.sim.aoi()[0], aoi, rtol=1e-9)
    assert inf["uav_0"]["max_aoi"] == pytest.approx(t3 - 2.6, rel=1e-9)
    assert inf["uav_0"]["avg_aoi"] == pytest.approx(np.mean(aoi), rel=1e-9)
    _, rew, _, _, inf = env.step({"uav_0": 0})  # uav_0 -> (1, 2)
    t4 = 5.2 + xb + 2 * x0                # uav_1's hover ends: fresher packets of SNs 0 and 1
    assert inf["uav_1"]["t"] == pytest.approx(t4, rel=1e-12)
    aoi = [2 * x0, x0, t4 - 2.6]
    np.testing.assert_allclose(env.sim.aoi()[0], aoi, rtol=1e-9)
    assert inf["uav_1"]["max_aoi"] == pytest.approx(t4 - 2.6, rel=1e-9)
    # the reference model agrees on J and the integrals at the end
    ref = RefSim(pos, n_uavs=2, area_side_m=150.0, horizon_s=100.0)
    for a in ([0, 3], [3, 0], [0, 0], [0, 0]):
        ref.step(a)
    np.testing.assert_allclose(env.sim.aoi()[0], ref.aoi(), rtol=1e-9)
    assert float(env.sim.objective[0]) == pytest.approx(ref.objective, rel=1e-9)
    assert float(env.sim.time_avg_aoi[0]) == pytest.approx(ref.time_avg, rel=1e-9)
    assert float(env.sim.time_max_aoi[0]) == pytest.approx(ref.time_max, rel=1e-9)


def test_two_uavs_in_lockstep_collect_the_same_cell_together():
    """Both UAVs fly the same path: each SN is received twice at the same instant."""
    pos = [[75.0, 25.0], [60.0, 40.0], [25.0, 75.0]]
    env = uavbench.parallel_env(n_uavs=2, sensor_positions=pos, area_side_m=100.0, horizon_s=100.0)
    env.reset()
    ref = RefSim(pos, n_uavs=2, area_side_m=100.0, horizon_s=100.0)
    for a in (3, 0, 2, 1):
        _, rew, _, _, inf = env.step({"uav_0": a, "uav_1": a})
        r = ref.step([a, a])
        assert inf["uav_0"]["ready"] and inf["uav_1"]["ready"]
        assert inf["uav_0"]["t"] == pytest.approx(r.t, rel=1e-12)
        np.testing.assert_allclose(env.sim.aoi()[0], r.aoi, rtol=1e-9, atol=1e-12)
        assert rew["uav_0"] == rew["uav_1"] == pytest.approx(r.reward[0], rel=1e-9)
    assert float(env.sim.time_max_aoi[0]) == pytest.approx(ref.time_max, rel=1e-9)
    assert float(env.sim.time_avg_aoi[0]) == pytest.approx(ref.time_avg, rel=1e-9)


# ---------------------------------------------------------------------------- geometry
def test_cell_assignment_and_hangar():
    from uavbench.core.grid import cell_centres, cell_of

    p = SystemParams(area_side_m=150.0)
    pos = np.array([[0, 0], [49.999, 0], [50, 0], [0, 50], [150, 150], [150, 0], [99.9, 149.9]], dtype=float)
    # row-major from the lower-left: index = row * C + col with C = 3
    assert cell_of(pos, p).tolist() == [0, 0, 1, 3, 8, 2, 7]
    centres = cell_centres(p)
    assert centres[0].tolist() == [25.0, 25.0]        # the hangar
    assert centres[5].tolist() == [125.0, 75.0]       # (col 2, row 1)


def test_non_divisible_area_rounds_the_grid_up():
    p = SystemParams(area_side_m=120.0)
    assert p.cells_per_side == 3  # ceil(120 / 50)
    env = uavbench.AoIEnv(sensor_positions=[[120.0, 120.0]], area_side_m=120.0, horizon_s=50.0)
    env.reset()
    for a in (3, 3):
        env.step(a)
    _, r, _, _, info = env.step(3)  # column 3 does not exist
    assert info["out_of_bounds"] and r == -2.0
    env.step(0)
    _, _, _, _, info = env.step(0)  # -> (2, 2), centre (125, 125): the SN at (120, 120) is 5 m, 5 m off
    assert info["dt"] == pytest.approx(2.6 + _xi_by_hand(math.hypot(5.0, 5.0)), rel=1e-12)
