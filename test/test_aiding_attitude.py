"""AHRS attitude / heading aiding: hand cases, declination, finite-difference H."""

from gnss_ins_fusion.core.aiding.ahrs import (apply_declination, AttitudeAiding, heading_jacobian,
                                              inv_left_jacobian_so3)
from gnss_ins_fusion.core.nav.attitude import (euler_to_quat, quat_mult, quat_to_euler,
                                               quat_to_mat, rotvec_to_quat)
from gnss_ins_fusion.core.nav.state import error_between, NavState, perturb, StateIndex
from gnss_ins_fusion.core.nav.units import deg
import numpy as np
import pytest

LAYOUTS = {
    'base': StateIndex.build(),
    'full': StateIndex.build(scale_factors=True, lever_arm=True),
}


def _nav(roll, pitch, yaw):
    return NavState(t=1.0, lat=deg(52.2), lon=deg(0.1), h=30.0, vel_ned=np.array([3.0, 1.0, 0.0]),
                    quat_nb=euler_to_quat(roll, pitch, yaw))


def _check_fd(meas, nav_true, idx, eps=1e-6, atol=1e-8):
    _, H, _ = meas.model(nav_true, idx)
    for k in range(idx.dim):
        zs = []
        for s in (+1.0, -1.0):
            dx = np.zeros(idx.dim)
            dx[k] = s * eps
            zs.append(meas.model(perturb(nav_true, dx, idx), idx)[0])
        fd = (zs[0] - zs[1]) / (2.0 * eps)
        np.testing.assert_allclose(fd, H[:, k], atol=atol, err_msg=f'column {k}')
    return H


def test_full_attitude_yaw_error_hand_case():
    nav = _nav(0.0, 0.0, deg(10.0))          # estimate yawed +10 deg
    meas = AttitudeAiding(1.0, euler_to_quat(0.0, 0.0, 0.0), deg(1.0) ** 2)
    z, H, R = meas.model(nav, StateIndex.build())
    # C_est = Rz(10) C_true = (I - [phi x]) C_true  ->  phi = (0, 0, -10 deg)
    np.testing.assert_allclose(z, [0.0, 0.0, -deg(10.0)], atol=1e-12)
    np.testing.assert_allclose(R, deg(1.0) ** 2 * np.eye(3))
    assert meas.kind == 'attitude'
    assert H.shape == (3, 15)


def test_full_attitude_z_is_the_phi_error_and_h_is_identity_at_zero_residual():
    truth = _nav(deg(12.0), deg(-20.0), deg(100.0))
    idx = StateIndex.build()
    dx = np.zeros(idx.dim)
    dx[idx.ATT] = [0.01, -0.02, 0.015]
    est = perturb(truth, dx, idx)
    meas = AttitudeAiding(1.0, truth.quat_nb, np.eye(3) * 1e-4)
    z, H, _ = meas.model(est, idx)
    np.testing.assert_allclose(z, dx[idx.ATT], atol=1e-12)
    np.testing.assert_allclose(z, error_between(est, truth, idx)[idx.ATT], atol=1e-5)
    _, H0, _ = meas.model(truth, idx)
    np.testing.assert_allclose(H0[:, idx.ATT], np.eye(3), atol=1e-15)
    assert np.count_nonzero(H0) == 3


@pytest.mark.parametrize('name', sorted(LAYOUTS))
@pytest.mark.parametrize('offset', [[0.0, 0.0, 0.0], [0.03, -0.05, 0.04], [0.3, 0.2, -0.5]])
def test_full_attitude_jacobian_finite_difference(name, offset):
    idx = LAYOUTS[name]
    truth = _nav(deg(12.0), deg(-20.0), deg(100.0))
    # the AHRS disagrees with the truth by a finite rotation: H = J_l^-1(-z0), not I
    q_meas = quat_mult(rotvec_to_quat(offset), truth.quat_nb)
    meas = AttitudeAiding(1.0, q_meas, np.eye(3) * 1e-4)
    H = _check_fd(meas, truth, idx)
    z0 = meas.model(truth, idx)[0]
    np.testing.assert_allclose(H[:, idx.ATT], inv_left_jacobian_so3(-z0))


def test_heading_hand_cases_and_wrap():
    idx = StateIndex.build()
    meas = AttitudeAiding(1.0, euler_to_quat(0.0, 0.0, 0.0), deg(2.0) ** 2, heading_only=True)
    z, H, R = meas.model(_nav(0.0, 0.0, deg(10.0)), idx)
    assert meas.kind == 'heading'
    np.testing.assert_allclose(z, [deg(10.0)], atol=1e-12)
    np.testing.assert_allclose(H[0, idx.ATT], [0.0, 0.0, -1.0], atol=1e-15)
    np.testing.assert_allclose(R, [[deg(2.0) ** 2]])
    wrap = AttitudeAiding(1.0, euler_to_quat(0.0, 0.0, deg(-179.0)), 1e-4, heading_only=True)
    z, _, _ = wrap.model(_nav(0.0, 0.0, deg(179.0)), idx)
    np.testing.assert_allclose(z, [deg(-2.0)], atol=1e-12)
    # 3x3 covariance at level attitude: R is the Down-axis variance
    cov = np.diag([1e-4, 2e-4, 9e-4])
    lev = AttitudeAiding(1.0, euler_to_quat(0.0, 0.0, 0.3), cov, heading_only=True)
    np.testing.assert_allclose(lev.model(_nav(0, 0, 0.3), idx)[2], [[9e-4]], rtol=1e-12)


def test_heading_jacobian_closed_form():
    roll, pitch, yaw = deg(25.0), deg(30.0), deg(-140.0)
    h = heading_jacobian(quat_to_mat(euler_to_quat(roll, pitch, yaw)))
    np.testing.assert_allclose(
        h, [-np.cos(yaw) * np.tan(pitch), -np.sin(yaw) * np.tan(pitch), -1.0], atol=1e-12)


@pytest.mark.parametrize('name', sorted(LAYOUTS))
def test_heading_jacobian_finite_difference(name):
    idx = LAYOUTS[name]
    truth = _nav(deg(15.0), deg(25.0), deg(-120.0))
    meas = AttitudeAiding(1.0, euler_to_quat(0.1, 0.2, deg(-118.0)), np.eye(3) * 1e-4,
                          heading_only=True)
    H = _check_fd(meas, truth, idx)
    assert H.shape == (1, idx.dim)
    assert abs(H[0, idx.ATT][0]) > 0.1        # tilt couples into heading


def test_apply_declination():
    q_mag = euler_to_quat(deg(3.0), deg(-4.0), deg(10.0))
    q_true = apply_declination(q_mag, deg(5.0))        # magnetic north 5 deg east of true
    np.testing.assert_allclose(quat_to_euler(q_true), [deg(3.0), deg(-4.0), deg(15.0)],
                               atol=1e-12)
    q2 = apply_declination(q_mag, deg(-12.0), yaw_offset_rad=deg(2.0))
    np.testing.assert_allclose(quat_to_euler(q2), [deg(3.0), deg(-4.0), deg(0.0)], atol=1e-12)
    assert np.linalg.norm(q2) == pytest.approx(1.0)
