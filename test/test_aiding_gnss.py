"""GNSS position/velocity aiding: hand-derived cases and finite-difference Jacobians."""

import math

from gnss_ins_fusion.core.aiding import gnss
from gnss_ins_fusion.core.aiding.gnss import antenna_lla, GnssPosition, GnssVelocity
from gnss_ins_fusion.core.nav import earth
from gnss_ins_fusion.core.nav.attitude import euler_to_quat
from gnss_ins_fusion.core.nav.state import NavState, perturb, StateIndex
from gnss_ins_fusion.core.nav.units import deg
from jacobian_check import check_fd, LAYOUTS, rate_est
import numpy as np
import pytest


def _truth(seed=0, level=False, yaw=None):
    rng = np.random.default_rng(seed)
    roll, pitch = (0.0, 0.0) if level else (deg(6.0), deg(-9.0))
    yaw = deg(130.0) if yaw is None else yaw
    nav = NavState(
        t=10.0, lat=deg(47.4), lon=deg(8.55), h=420.0,
        vel_ned=np.array([12.0, -5.0, 0.7]),
        quat_nb=euler_to_quat(roll, pitch, yaw),
        gyro_bias=rng.normal(0, 1e-3, 3), accel_bias=rng.normal(0, 0.05, 3),
        gyro_scale=rng.normal(0, 3e-3, 3), accel_scale=rng.normal(0, 3e-3, 3),
        lever_arm=np.array([1.2, -0.4, -0.9]))
    omega_true = np.array([0.15, -0.3, 0.45])
    raw = (1.0 + nav.gyro_scale) * omega_true + nav.gyro_bias
    nav.omega_ib_b = rate_est(nav, raw)
    return nav, raw


# ------------------------------------------------------------------ position, hand cases

def test_position_forward_antenna_heading_east_shifts_one_metre_east():
    nav, _ = _truth(level=True, yaw=deg(90.0))
    idx = StateIndex.build()
    meas = GnssPosition(10.0, nav.lat, nav.lon, nav.h, np.eye(3), lever_arm=[1.0, 0.0, 0.0])
    z, H, R = meas.model(nav, idx)
    np.testing.assert_allclose(z, [0.0, 1.0, 0.0], atol=1e-9)
    np.testing.assert_allclose(R, np.eye(3))
    lat_a, lon_a, h_a = antenna_lla(nav, [1.0, 0.0, 0.0])
    r_m, r_n = earth.radii(nav.lat)
    assert lat_a == pytest.approx(nav.lat, abs=1e-15)
    assert (lon_a - nav.lon) * (r_n + nav.h) * math.cos(nav.lat) == pytest.approx(1.0, rel=1e-9)
    assert h_a == pytest.approx(nav.h)


def test_position_antenna_above_and_north_offset_measurement():
    nav, _ = _truth(level=True, yaw=0.0)
    idx = StateIndex.build()
    r_m, _ = earth.radii(nav.lat)
    # the fix is 2 m north of the IMU; antenna 1 m above the IMU (FRD z = -1)
    meas = GnssPosition(10.0, nav.lat + 2.0 / (r_m + nav.h), nav.lon, nav.h, np.eye(3),
                        lever_arm=[0.0, 0.0, -1.0])
    z, _, _ = meas.model(nav, idx)
    np.testing.assert_allclose(z, [-2.0, 0.0, -1.0], atol=1e-9)


def test_position_lever_rule_estimated_lever_wins():
    nav, _ = _truth(level=True, yaw=0.0)
    nav.lever_arm = np.array([0.0, 0.5, 0.0])
    meas = GnssPosition(10.0, nav.lat, nav.lon, nav.h, np.eye(3), lever_arm=[3.0, 0.0, 0.0])
    z_est, _, _ = meas.model(nav, StateIndex.build(lever_arm=True))
    z_fix, _, _ = meas.model(nav, StateIndex.build())
    np.testing.assert_allclose(z_est, [0.0, 0.5, 0.0], atol=1e-9)    # nav.lever_arm
    np.testing.assert_allclose(z_fix, [3.0, 0.0, 0.0], atol=1e-9)    # configured arm
    meas_none = GnssPosition(10.0, nav.lat, nav.lon, nav.h, np.eye(3))
    np.testing.assert_allclose(meas_none.model(nav, StateIndex.build())[0], [0.0, 0.5, 0.0],
                               atol=1e-9)                              # falls back to nav


def test_position_consistent_fix_zero_and_linear_in_error():
    nav, _ = _truth()
    idx = LAYOUTS['full']
    lat, lon, h = antenna_lla(nav, nav.lever_arm)
    meas = GnssPosition(10.0, lat, lon, h, np.diag([1.0, 1.0, 4.0]))
    z, H, _ = meas.model(nav, idx)
    np.testing.assert_allclose(z, 0.0, atol=1e-8)
    rng = np.random.default_rng(3)
    dx = np.zeros(idx.dim)
    dx[idx.POS] = rng.normal(0, 2.0, 3)
    dx[idx.ATT] = rng.normal(0, 1e-4, 3)
    dx[idx.LEVER] = rng.normal(0, 0.05, 3)
    z_err, _, _ = meas.model(perturb(nav, dx, idx), idx)
    # exact up to second-order terms (|phi| |dl| ~ 5e-6 m)
    np.testing.assert_allclose(z_err, H @ dx, atol=2e-5)


@pytest.mark.parametrize('name', sorted(LAYOUTS))
def test_position_jacobian_finite_difference(name):
    idx = LAYOUTS[name]
    nav, raw = _truth(seed=1)
    lat, lon, h = antenna_lla(nav, nav.lever_arm)
    r_m, _ = earth.radii(nav.lat)
    meas = GnssPosition(10.0, lat + 3.0 / r_m, lon, h - 1.5, np.eye(3),
                        lever_arm=[0.3, 0.2, -1.1])
    H = check_fd(meas, nav, idx, raw)
    np.testing.assert_allclose(H[:, idx.POS], np.eye(3))
    assert np.all(H[:, idx.VEL] == 0.0) and np.all(H[:, idx.BA] == 0.0)
    if idx.LEVER is not None:
        np.testing.assert_allclose(H[:, idx.LEVER], nav.mat_nb)


# ------------------------------------------------------------------ velocity
def test_velocity_yawing_forward_antenna_moves_sideways():
    nav, _ = _truth(level=True, yaw=0.0)
    nav.vel_ned = np.array([10.0, 0.0, 0.0])
    nav.omega_ib_b = np.array([0.0, 0.0, 0.5])     # right turn (FRD, about down)
    meas = GnssVelocity(10.0, [10.0, 0.0, 0.0], 0.01, lever_arm=[2.0, 0.0, 0.0])
    z, _, R = meas.model(nav, StateIndex.build())
    # w x l = (0, 0, 0.5) x (2, 0, 0) = (0, 1, 0); Earth/transport terms < 2e-4 m/s
    np.testing.assert_allclose(z, [0.0, 1.0, 0.0], atol=2e-4)
    np.testing.assert_allclose(R, 0.01 * np.eye(3))
    # heading east: the same body-right velocity points south
    nav.quat_nb = euler_to_quat(0.0, 0.0, deg(90.0))
    nav.vel_ned = np.array([0.0, 10.0, 0.0])
    meas_east = GnssVelocity(10.0, [0.0, 10.0, 0.0], 0.01, lever_arm=[2.0, 0.0, 0.0])
    z, _, _ = meas_east.model(nav, StateIndex.build())
    np.testing.assert_allclose(z, [-1.0, 0.0, 0.0], atol=2e-4)


def test_velocity_no_lever_is_plain_velocity_difference():
    nav, _ = _truth()
    nav.lever_arm = np.zeros(3)
    meas = GnssVelocity(10.0, [11.0, -5.5, 1.0], np.eye(3))
    z, H, _ = meas.model(nav, StateIndex.build())
    np.testing.assert_allclose(z, [1.0, 0.5, -0.3], atol=1e-12)
    np.testing.assert_allclose(H[:, 3:6], np.eye(3), atol=1e-15)
    assert np.all(H[:, 6:] == 0.0)


@pytest.mark.parametrize('name', sorted(LAYOUTS))
def test_velocity_jacobian_finite_difference(name):
    idx = LAYOUTS[name]
    nav, raw = _truth(seed=2)
    meas = GnssVelocity(10.0, nav.vel_ned + [0.2, -0.1, 0.05], np.eye(3),
                        lever_arm=[0.8, -0.6, -1.3])
    H = check_fd(meas, nav, idx, raw, atol=1e-7)
    assert np.abs(H[:, idx.BG]).max() > 0.1          # the lever-arm rate term is there
    if idx.SG is not None:
        assert np.abs(H[:, idx.SG]).max() > 1e-2
    if idx.LEVER is not None:
        assert np.abs(H[:, idx.LEVER]).max() > 0.1


@pytest.mark.parametrize('name', ['base', 'full'])
def test_velocity_zero_lever_arm_fast_path(name):
    """The antenna-at-the-IMU shortcut gives the same z and H as the general model."""
    idx = LAYOUTS[name]
    nav, raw = _truth(seed=3)
    nav.lever_arm = np.zeros(3)
    meas = GnssVelocity(10.0, nav.vel_ned + [0.2, -0.1, 0.05], np.eye(3), lever_arm=[0, 0, 0])
    z, H, _ = meas.model(nav, idx)
    general = GnssVelocity(10.0, meas.vel_ned, np.eye(3), lever_arm=[1e-300, 0, 0])
    z2, H2, _ = general.model(nav, idx)
    np.testing.assert_allclose(z, z2, atol=1e-12)
    np.testing.assert_allclose(H, H2, atol=1e-12)
    check_fd(meas, nav, idx, raw, atol=1e-7)


def test_antenna_velocity_is_the_derivative_of_the_antenna_position():
    """
    Match the antenna velocity model to the time derivative of the antenna position.

    The antenna velocity model of loose and tight coupling (`antenna_velocity`, Earth rate
    only) is the ECEF time derivative of the antenna position r + C_b^e l, resolved in NED,
    on a simulated car drive with a 2 m lever arm; the former loose model (the full rate of
    the NED frame, omega_ie + omega_en) is off by |v| |l| / R.
    """
    from gnss_ins_fusion.core.aiding.gnss import antenna_velocity
    from gnss_ins_fusion.sim import scenarios
    truth = scenarios.car_drive(duration=60.0, rate=100.0)
    lever = np.array([1.2, -0.8, -1.5])
    dt = 1e-3
    worst = worst_in = 0.0
    for k in range(500, 5500, 250):
        t = float(truth.t[k])
        ends = truth.interpolate(np.array([t - dt, t + dt]))
        r = [earth.lla_to_ecef(ends.lat[j], ends.lon[j], ends.h[j])
             + earth.mat_en(ends.lat[j], ends.lon[j]) @ ends.mat_nb[j] @ lever for j in (0, 1)]
        mid = truth.interpolate(np.array([t]))
        nav = NavState(t=t, lat=float(mid.lat[0]), lon=float(mid.lon[0]), h=float(mid.h[0]),
                       vel_ned=mid.vel_ned[0], quat_nb=mid.quat_nb[0],
                       omega_ib_b=mid.omega_ib_b[0])
        fd = earth.mat_en(nav.lat, nav.lon).T @ (r[1] - r[0]) / (2.0 * dt)
        v_ant, c_l, _, _, _ = antenna_velocity(nav, lever)
        w_en = earth.transport_rate_ned(nav.lat, nav.h, nav.vel_ned)
        worst = max(worst, float(np.abs(v_ant - fd).max()))
        worst_in = max(worst_in, float(np.abs(v_ant - np.cross(w_en, c_l) - fd).max()))
    # central difference over 2 ms: the truth's own interpolation error is ~1e-7 m/s
    assert worst < 2e-6, worst
    assert worst_in > 2.0 * worst


# ------------------------------------------------------------------ time-offset state
@pytest.mark.parametrize('tau', [0.0, 0.25])
def test_time_offset_jacobians_finite_difference(tau):
    """H_TOFF = v_ant (+ a tau) for a fix, the acceleration for a velocity; every column."""
    idx = LAYOUTS['full_toff']
    nav, raw = _truth(seed=2)
    nav.f_ib_b = np.array([1.5, -2.0, -9.5])      # accelerating in a turn
    nav.time_offset = tau
    lat, lon, h = antenna_lla(nav, nav.lever_arm)
    fix = GnssPosition(10.0, lat, lon, h, np.eye(3))
    vel = GnssVelocity(10.0, nav.vel_ned, np.eye(3) * 0.01)
    H_pos = check_fd(fix, nav, idx, raw, atol=1e-5)
    H_vel = check_fd(vel, nav, idx, raw, atol=1e-5)
    acc = gnss.acceleration_ned(nav)
    # a = C f + g - (2 w_ie + w_en) x v: the Coriolis part is below 2e-3 m/s^2 here
    np.testing.assert_allclose(acc, nav.mat_nb @ nav.f_ib_b + [0.0, 0.0, 9.81], atol=0.01)
    np.testing.assert_allclose(H_vel[:, idx.TOFF.start], acc)
    v_ant = gnss.antenna_velocity(nav, nav.lever_arm)[0]
    np.testing.assert_allclose(H_pos[:, idx.TOFF.start], v_ant + tau * acc)


def test_time_offset_prediction_is_the_state_at_t_plus_tau():
    """A fix of the antenna tau later is predicted by the state at t with its TOFF tau."""
    idx = StateIndex.build(time_offset=True)
    nav, _ = _truth(level=True)
    nav.lever_arm = np.zeros(3)
    nav.omega_ib_b = np.zeros(3)
    nav.f_ib_b = np.array([0.0, 0.0, -earth.gravity(nav.lat, nav.h)])   # steady velocity
    tau = 0.3
    r_m, r_n = earth.radii(nav.lat)
    # the antenna 0.3 s later: moved by v tau (NED)
    d = nav.vel_ned * tau
    fix = GnssPosition(10.0, nav.lat + d[0] / (r_m + nav.h),
                       nav.lon + d[1] / ((r_n + nav.h) * math.cos(nav.lat)), nav.h - d[2],
                       np.eye(3))
    z0 = fix.model(nav, idx)[0]
    np.testing.assert_allclose(np.linalg.norm(z0), np.linalg.norm(d), rtol=1e-3)
    nav.time_offset = tau
    np.testing.assert_allclose(fix.model(nav, idx)[0], 0.0, atol=1e-3)
