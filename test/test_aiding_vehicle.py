"""Vehicle constraints (NHC, ZUPT, ZARU, odometry): hand cases and finite-difference H."""

from gnss_ins_fusion.core.aiding.vehicle import (body_rate_nb, NonHolonomic, WheelOdometry,
                                                 ZeroAngularRate, ZeroVelocity)
from gnss_ins_fusion.core.nav import earth
from gnss_ins_fusion.core.nav.attitude import euler_to_quat, quat_to_mat
from gnss_ins_fusion.core.nav.state import NavState, StateIndex
from gnss_ins_fusion.core.nav.units import deg
from jacobian_check import check_fd, LAYOUTS, rate_est
import numpy as np
import pytest


def _truth(seed=0):
    rng = np.random.default_rng(seed)
    nav = NavState(
        t=5.0, lat=deg(-33.9), lon=deg(151.2), h=55.0,
        vel_ned=np.array([7.0, 9.0, -0.4]),
        quat_nb=euler_to_quat(deg(-4.0), deg(7.0), deg(-60.0)),
        gyro_bias=rng.normal(0, 1e-3, 3), accel_bias=rng.normal(0, 0.05, 3),
        gyro_scale=rng.normal(0, 3e-3, 3), accel_scale=rng.normal(0, 3e-3, 3),
        lever_arm=np.array([0.5, 0.1, -1.0]),
        quat_vb=euler_to_quat(deg(2.0), deg(-10.0), deg(5.0)))    # a tilted, yawed IMU
    omega_true = np.array([-0.2, 0.25, 0.6])
    raw = (1.0 + nav.gyro_scale) * omega_true + nav.gyro_bias
    nav.omega_ib_b = rate_est(nav, raw)
    return nav, raw


def _level(yaw, vel):
    nav = NavState(t=0.0, lat=deg(45.0), lon=deg(10.0), h=100.0, vel_ned=np.array(vel, float),
                   quat_nb=euler_to_quat(0.0, 0.0, yaw))
    return nav


def _set_rate_nb(nav, omega_nb):
    """omega_ib_b such that omega_nb^b equals the given body rate exactly."""
    omega_in = earth.earth_rate_ned(nav.lat) + earth.transport_rate_ned(nav.lat, nav.h,
                                                                        nav.vel_ned)
    nav.omega_ib_b = np.asarray(omega_nb, float) + nav.mat_nb.T @ omega_in


# ------------------------------------------------------------------ hand-derived cases

def test_nhc_sideways_and_climbing_vehicle():
    nav = _level(0.0, [0.0, 2.0, -1.0])     # heading north, moving east and up
    _set_rate_nb(nav, [0.0, 0.0, 0.0])
    z, H, R = NonHolonomic(0.0, 0.1, 0.2).model(nav, StateIndex.build())
    np.testing.assert_allclose(z, [2.0, -1.0], atol=1e-12)   # body right, body down
    np.testing.assert_allclose(R, np.diag([0.01, 0.04]))
    assert H.shape == (2, 15)


def test_nhc_and_odometry_rear_axle_lever_while_turning():
    nav = _level(deg(30.0), 5.0 * np.array([np.cos(deg(30.0)), np.sin(deg(30.0)), 0.0]))
    _set_rate_nb(nav, [0.0, 0.0, 0.4])      # right turn
    rear = [-1.5, 0.0, 0.3]
    # w x l = (0, 0, 0.4) x (-1.5, 0, 0.3) = (0, -0.6, 0)
    z, _, _ = NonHolonomic(0.0, 0.1, 0.1, lever_arm=rear).model(nav, StateIndex.build())
    np.testing.assert_allclose(z, [-0.6, 0.0], atol=1e-12)
    odo = WheelOdometry(0.0, 4.5, 0.05, yaw_rate=0.3, sigma_yaw_rate=0.01, lever_arm=rear)
    z, H, R = odo.model(nav, StateIndex.build())
    np.testing.assert_allclose(z, [0.5, 0.1], atol=1e-12)
    np.testing.assert_allclose(R, np.diag([0.05 ** 2, 0.01 ** 2]))
    assert H.shape == (2, 15)


def test_odometry_ros_flu_yaw_rate_sign():
    nav = _level(0.0, [3.0, 0.0, 0.0])
    _set_rate_nb(nav, [0.0, 0.0, -0.2])     # FRD -0.2 rad/s: a LEFT turn
    flu_angular_z = 0.2                      # ROS: positive counter-clockwise (left)
    odo = WheelOdometry(0.0, 3.0, 0.1, yaw_rate=-flu_angular_z, sigma_yaw_rate=0.01)
    z, _, _ = odo.model(nav, StateIndex.build())
    np.testing.assert_allclose(z, [0.0, 0.0], atol=1e-12)
    speed_only = WheelOdometry(0.0, 2.0, 0.1)
    z, H, R = speed_only.model(nav, StateIndex.build())
    assert z.shape == (1,) and H.shape == (1, 15) and R.shape == (1, 1)
    assert z[0] == pytest.approx(1.0)
    with pytest.raises(ValueError):
        WheelOdometry(0.0, 2.0, 0.1, yaw_rate=0.1)


def test_zupt_is_velocity():
    nav, _ = _truth()
    z, H, R = ZeroVelocity(5.0, [0.01, 0.01, 0.02]).model(nav, LAYOUTS['full'])
    np.testing.assert_allclose(z, nav.vel_ned)
    np.testing.assert_allclose(H[:, 3:6], np.eye(3))
    assert np.count_nonzero(H) == 3
    np.testing.assert_allclose(R, np.diag([1e-4, 1e-4, 4e-4]))


def test_zaru_earth_rate_only_gives_zero_and_bias_shows():
    nav = _level(deg(70.0), [0.0, 0.0, 0.0])
    c_bn = quat_to_mat(nav.quat_nb).T
    nav.omega_ib_b = c_bn @ earth.earth_rate_ned(nav.lat)
    z, _, R = ZeroAngularRate(0.0, 1e-3).model(nav, StateIndex.build())
    np.testing.assert_allclose(z, 0.0, atol=1e-18)
    np.testing.assert_allclose(R, 1e-6 * np.eye(3))
    nav.omega_ib_b = nav.omega_ib_b + [1e-3, -2e-3, 5e-4]   # an uncompensated bias
    z, _, _ = ZeroAngularRate(0.0, 1e-3).model(nav, StateIndex.build())
    np.testing.assert_allclose(z, [1e-3, -2e-3, 5e-4], atol=1e-15)


def test_body_rate_nb_removes_earth_and_transport_rate():
    nav = _level(0.0, [0.0, 20.0, 0.0])
    _set_rate_nb(nav, [0.01, 0.02, 0.03])
    np.testing.assert_allclose(body_rate_nb(nav)[0], [0.01, 0.02, 0.03], atol=1e-15)


# ------------------------------------------------------------------ finite differences
@pytest.mark.parametrize('name', sorted(LAYOUTS))
@pytest.mark.parametrize('make', [
    lambda: NonHolonomic(5.0, 0.1, 0.1),
    lambda: NonHolonomic(5.0, 0.1, 0.1, lever_arm=[-1.4, 0.3, 0.6]),
    lambda: ZeroVelocity(5.0, 0.01),
    lambda: ZeroAngularRate(5.0, 1e-3),
    lambda: WheelOdometry(5.0, 11.0, 0.1),
    lambda: WheelOdometry(5.0, 11.0, 0.1, yaw_rate=0.5, sigma_yaw_rate=0.01,
                          lever_arm=[-1.4, -0.7, 0.6]),
], ids=['nhc', 'nhc_lever', 'zupt', 'zaru', 'odo', 'odo_yaw_lever'])
def test_jacobian_finite_difference(make, name):
    idx = LAYOUTS[name]
    nav, raw = _truth(seed=4)
    meas = make()
    H = check_fd(meas, nav, idx, raw, atol=1e-7)
    if isinstance(meas, (ZeroAngularRate,)) or getattr(meas, 'yaw_rate', None) is not None:
        assert np.abs(H[:, idx.BG]).max() > 0.5
    if isinstance(meas, NonHolonomic) and np.any(meas.lever_arm):
        assert np.abs(H[:, idx.BG]).max() > 0.3
        if idx.SG is not None:
            assert np.abs(H[:, idx.SG]).max() > 0.05
    if idx.MOUNT is not None and not isinstance(meas, (ZeroVelocity, ZeroAngularRate)):
        # the vehicle-frame constraints see the mounting (at 11 m/s: about the speed)
        assert np.abs(H[:, idx.MOUNT]).max() > 1.0


def test_vehicle_frame_removes_a_known_mounting():
    """An IMU yawed 5 deg and pitched 10 deg on a car driving straight: NHC reads zero."""
    mount = euler_to_quat(0.0, deg(10.0), deg(5.0))          # IMU attitude in the vehicle
    nav = _level(0.0, [12.0, 0.0, 0.0])                      # the vehicle heads north
    nav.quat_nb = euler_to_quat(0.0, deg(10.0), deg(5.0))    # so the IMU is pitched, yawed
    _set_rate_nb(nav, [0.0, 0.0, 0.0])
    z_raw, _, _ = NonHolonomic(0.0, 0.1, 0.1).model(nav, StateIndex.build())
    assert abs(z_raw[0]) > 1.0 and abs(z_raw[1]) > 2.0      # the body frame fights it
    nav.quat_vb = mount
    z, H, _ = NonHolonomic(0.0, 0.1, 0.1).model(nav, StateIndex.build(mounting=2))
    np.testing.assert_allclose(z, [0.0, 0.0], atol=1e-12)
    # dz/dm = rows 1, 2 of [v_v x] with v_v = (12, 0, 0): lateral <- yaw, vertical <- pitch
    np.testing.assert_allclose(H[:, 15:17], [[0.0, -12.0], [12.0, 0.0]], atol=1e-12)
    odo = WheelOdometry(0.0, 12.0, 0.1)
    np.testing.assert_allclose(odo.model(nav, StateIndex.build())[0], [0.0], atol=1e-12)


def test_nhc_zero_lever_arm_fast_path():
    """The contact-point-at-the-IMU shortcut equals the general model with a negligible arm."""
    nav, raw = _truth(seed=4)
    for idx in LAYOUTS.values():
        z, H, _ = NonHolonomic(1.0, 0.1, 0.1).model(nav, idx)
        z2, H2, _ = NonHolonomic(1.0, 0.1, 0.1, lever_arm=[1e-300, 0, 0]).model(nav, idx)
        np.testing.assert_allclose(z, z2, atol=1e-12)
        np.testing.assert_allclose(H, H2, atol=1e-12)
