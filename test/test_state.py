"""Error-state layout and perturb/correct/error_between (core/state.py)."""

import math

from gnss_ins_fusion.core.nav import earth
from gnss_ins_fusion.core.nav.attitude import euler_to_quat, quat_to_mat, rotvec_to_mat, skew
from gnss_ins_fusion.core.nav.state import correct, error_between, NavState, perturb, StateIndex
import numpy as np
import pytest

OPTIONS = [
    {},
    {'scale_factors': True},
    {'lever_arm': True},
    {'scale_factors': True, 'lever_arm': True},
    {'scale_factors': True, 'lever_arm': True, 'clock': True},
    {'clock': True},
    {'clock': True, 'n_isb': 2},
    {'scale_factors': True, 'lever_arm': True, 'clock': True, 'n_isb': 3},
    {'mounting': 2},
    {'scale_factors': True, 'lever_arm': True, 'clock': True, 'n_isb': 1, 'mounting': 3},
]


def _nav(rng, n_isb=0):
    return NavState(
        t=12.5, lat=math.radians(rng.uniform(-70, 70)), lon=math.radians(rng.uniform(-179, 179)),
        h=rng.uniform(-50.0, 3000.0), vel_ned=rng.normal(0.0, 10.0, 3),
        quat_nb=euler_to_quat(rng.uniform(-1, 1), rng.uniform(-1, 1), rng.uniform(-3, 3)),
        gyro_bias=rng.normal(0.0, 1e-4, 3), accel_bias=rng.normal(0.0, 1e-2, 3),
        gyro_scale=rng.normal(0.0, 1e-3, 3), accel_scale=rng.normal(0.0, 1e-3, 3),
        lever_arm=rng.normal(0.0, 1.0, 3), clock_bias=rng.normal(0.0, 100.0),
        clock_drift=rng.normal(0.0, 1.0), isb=rng.normal(0.0, 10.0, n_isb),
        quat_vb=euler_to_quat(*rng.normal(0.0, 0.2, 3)))


def _dx(rng, idx):
    """Draw a random error with realistic magnitudes per block (small attitude error)."""
    dx = np.zeros(idx.dim)
    dx[idx.POS] = rng.uniform(5.0, 50.0, 3) * rng.choice([-1.0, 1.0], 3)
    dx[idx.VEL] = rng.normal(0.0, 0.5, 3)
    dx[idx.ATT] = rng.normal(0.0, 1e-5, 3)
    dx[idx.BG] = rng.normal(0.0, 1e-5, 3)
    dx[idx.BA] = rng.normal(0.0, 1e-3, 3)
    if idx.SG is not None:
        dx[idx.SG] = rng.normal(0.0, 1e-4, 3)
        dx[idx.SA] = rng.normal(0.0, 1e-4, 3)
    if idx.LEVER is not None:
        dx[idx.LEVER] = rng.normal(0.0, 0.05, 3)
    if idx.CLK is not None:
        dx[idx.CLK] = rng.normal(0.0, [30.0, 0.3])
    if idx.ISB is not None:
        dx[idx.ISB] = rng.normal(0.0, 3.0, idx.ISB.stop - idx.ISB.start)
    if idx.MOUNT is not None:
        dx[idx.MOUNT] = rng.normal(0.0, 1e-5, idx.MOUNT.stop - idx.MOUNT.start)
    return dx


def test_layout_15():
    idx = StateIndex.build()
    assert idx.dim == 15
    assert (idx.POS, idx.VEL, idx.ATT, idx.BG, idx.BA) == (
        slice(0, 3), slice(3, 6), slice(6, 9), slice(9, 12), slice(12, 15))
    assert idx.SG is None and idx.SA is None and idx.LEVER is None
    assert idx.CLK is None and idx.ISB is None


def test_layout_21_24_26():
    idx = StateIndex.build(scale_factors=True)
    assert idx.dim == 21 and idx.SG == slice(15, 18) and idx.SA == slice(18, 21)
    idx = StateIndex.build(scale_factors=True, lever_arm=True)
    assert idx.dim == 24 and idx.LEVER == slice(21, 24)
    idx = StateIndex.build(scale_factors=True, lever_arm=True, clock=True)
    assert idx.dim == 26 and idx.CLK == slice(24, 26)
    # options are packed in table order with no gaps
    idx = StateIndex.build(lever_arm=True, clock=True)
    assert idx.dim == 20 and idx.LEVER == slice(15, 18) and idx.CLK == slice(18, 20)
    idx = StateIndex.build(clock=True, n_isb=2)
    assert idx.dim == 19 and idx.CLK == slice(15, 17) and idx.ISB == slice(17, 19)


def test_layout_mounting():
    idx = StateIndex.build(mounting=2)
    assert idx.dim == 17 and idx.MOUNT == slice(15, 17) and idx.mount_axes() == (1, 2)
    idx = StateIndex.build(scale_factors=True, clock=True, mounting=3)
    assert idx.dim == 26 and idx.MOUNT == slice(23, 26) and idx.mount_axes() == (0, 1, 2)
    assert idx.names()[-3:] == ['MOUNT0', 'MOUNT1', 'MOUNT2']
    assert StateIndex.build().mount_axes() == ()
    with pytest.raises(ValueError):
        StateIndex.build(mounting=1)


def test_mount_error_convention():
    """mat_vb_est = (I - [m x]) mat_vb: a positive yaw element turns the estimate back."""
    idx = StateIndex.build(mounting=2)
    nav = NavState(t=0.0, lat=0.5, lon=0.1, h=0.0, vel_ned=np.zeros(3),
                   quat_nb=euler_to_quat(0.0, 0.0, 0.0), quat_vb=euler_to_quat(0.0, 0.1, 0.05))
    dx = np.zeros(idx.dim)
    dx[idx.MOUNT] = [0.0, 1e-3]            # (pitch, yaw) about the vehicle y and z
    est = perturb(nav, dx, idx)
    want = (np.eye(3) - skew([0.0, 0.0, 1e-3])) @ quat_to_mat(nav.quat_vb)
    np.testing.assert_allclose(quat_to_mat(est.quat_vb), want, atol=1e-6)


def test_isb_needs_clock():
    with pytest.raises(ValueError):
        StateIndex.build(n_isb=1)
    with pytest.raises(ValueError):
        StateIndex.build(scale_factors=True, lever_arm=True, n_isb=2)


def test_names():
    assert StateIndex.build().names() == [
        'POS0', 'POS1', 'POS2', 'VEL0', 'VEL1', 'VEL2', 'ATT0', 'ATT1', 'ATT2',
        'BG0', 'BG1', 'BG2', 'BA0', 'BA1', 'BA2']
    idx = StateIndex.build(scale_factors=True, lever_arm=True, clock=True, n_isb=2)
    names = idx.names()
    assert len(names) == idx.dim == 28
    assert names[15:] == ['SG0', 'SG1', 'SG2', 'SA0', 'SA1', 'SA2', 'LEVER0', 'LEVER1',
                          'LEVER2', 'CLK0', 'CLK1', 'ISB0', 'ISB1']
    assert len(set(names)) == len(names)


@pytest.mark.parametrize('opts', OPTIONS)
def test_perturb_then_error_between_recovers_dx(opts):
    rng = np.random.default_rng(len(str(opts)))
    idx = StateIndex.build(**opts)
    for _ in range(20):
        nav = _nav(rng, opts.get('n_isb', 0))
        dx = _dx(rng, idx)
        est = perturb(nav, dx, idx)
        got = error_between(est, nav, idx)
        # relative to each block's size (a tiny component of a block only keeps the block's
        # absolute rounding)
        for name in ('POS', 'VEL', 'ATT', 'BG', 'BA', 'SG', 'SA', 'LEVER', 'CLK', 'ISB',
                     'MOUNT'):
            sl = getattr(idx, name)
            if sl is not None:
                scale = np.max(np.abs(dx[sl]))
                np.testing.assert_allclose(got[sl], dx[sl], rtol=0.0, atol=1e-9 * scale,
                                           err_msg=name)
        # the truth itself has zero error
        np.testing.assert_array_equal(error_between(nav, nav, idx), np.zeros(idx.dim))


@pytest.mark.parametrize('opts', OPTIONS)
def test_correct_undoes_perturb(opts):
    rng = np.random.default_rng(100 + len(str(opts)))
    idx = StateIndex.build(**opts)
    for _ in range(20):
        nav = _nav(rng, opts.get('n_isb', 0))
        dx = _dx(rng, idx)
        back = correct(perturb(nav, dx, idx), dx, idx)
        # position: correct() uses the radii at the estimate (all it has), so it is exact to
        # second order only: relative error ~ |dx_pos| / R ~ 1e-5 of the 50 m offset
        d_pos = earth.lla_to_ned(back.lat, back.lon, back.h, nav.lat, nav.lon, nav.h)
        assert np.max(np.abs(d_pos)) < 2e-3
        assert back.h == pytest.approx(nav.h, abs=1e-9)
        np.testing.assert_allclose(back.vel_ned, nav.vel_ned, atol=1e-13)
        np.testing.assert_allclose(quat_to_mat(back.quat_nb), quat_to_mat(nav.quat_nb),
                                   atol=1e-14)
        np.testing.assert_allclose(quat_to_mat(back.quat_vb), quat_to_mat(nav.quat_vb),
                                   atol=1e-14)
        for name in ('gyro_bias', 'accel_bias', 'gyro_scale', 'accel_scale', 'lever_arm',
                     'isb'):
            np.testing.assert_allclose(getattr(back, name), getattr(nav, name), atol=1e-13)
        assert back.clock_bias == pytest.approx(nav.clock_bias, abs=1e-11)
        assert back.clock_drift == pytest.approx(nav.clock_drift, abs=1e-13)
        # with a 1 mm position error it is exact to rounding
        dx[idx.POS] = [1e-3, -1e-3, 1e-3]
        back = correct(perturb(nav, dx, idx), dx, idx)
        assert back.lat == pytest.approx(nav.lat, abs=1e-15)
        assert back.lon == pytest.approx(nav.lon, abs=1e-15)


def test_perturb_does_not_modify_input():
    rng = np.random.default_rng(7)
    idx = StateIndex.build(scale_factors=True, lever_arm=True, clock=True)
    nav = _nav(rng)
    ref = nav.copy()
    perturb(nav, _dx(rng, idx), idx)
    correct(nav, _dx(rng, idx), idx)
    for f in ('lat', 'lon', 'h', 'clock_bias'):
        assert getattr(nav, f) == getattr(ref, f)
    for f in ('vel_ned', 'quat_nb', 'gyro_bias', 'lever_arm'):
        np.testing.assert_array_equal(getattr(nav, f), getattr(ref, f))


def test_one_metre_north_moves_latitude_by_inverse_meridian_radius():
    idx = StateIndex.build()
    nav = NavState(t=0.0, lat=math.radians(45.0), lon=math.radians(7.0), h=300.0,
                   vel_ned=np.zeros(3), quat_nb=np.array([1.0, 0.0, 0.0, 0.0]))
    r_m, r_n = earth.radii(nav.lat)
    for k, expect in enumerate([('lat', 1.0 / (r_m + 300.0)),
                                ('lon', 1.0 / ((r_n + 300.0) * math.cos(nav.lat))),
                                ('h', -1.0)]):
        dx = np.zeros(15)
        dx[idx.POS.start + k] = 1.0
        est = perturb(nav, dx, idx)
        name, delta = expect
        assert getattr(est, name) - getattr(nav, name) == pytest.approx(delta, rel=1e-9)
    # 1 m North of error is ~1 m North on the ground
    dx = np.zeros(15)
    dx[0] = 1.0
    est = perturb(nav, dx, idx)
    np.testing.assert_allclose(earth.lla_to_ned(est.lat, est.lon, est.h, nav.lat, nav.lon,
                                                nav.h), [1.0, 0.0, 0.0], atol=1e-6)


def test_attitude_error_is_phi_angle_in_n():
    """mat_nb_est = (I - [phi x]) mat_nb_true to first order (estimate - truth)."""
    idx = StateIndex.build()
    nav = NavState(t=0.0, lat=0.5, lon=0.1, h=0.0, vel_ned=np.zeros(3),
                   quat_nb=euler_to_quat(0.1, -0.2, 1.0))
    phi = np.array([1e-4, -2e-4, 3e-4])
    dx = np.zeros(15)
    dx[idx.ATT] = phi
    est = perturb(nav, dx, idx)
    m_true = quat_to_mat(nav.quat_nb)
    np.testing.assert_allclose(quat_to_mat(est.quat_nb), rotvec_to_mat(-phi) @ m_true,
                               atol=1e-15)
    np.testing.assert_allclose(quat_to_mat(est.quat_nb), (np.eye(3) - skew(phi)) @ m_true,
                               atol=1e-7)
    # a positive yaw error (phi_D > 0) makes the estimated heading smaller:
    # mat_est = Rz(-phi_D) mat_true
    dx[idx.ATT] = [0.0, 0.0, 0.01]
    est = perturb(NavState(t=0.0, lat=0.5, lon=0.1, h=0.0, vel_ned=np.zeros(3),
                           quat_nb=euler_to_quat(0.0, 0.0, 1.0)), dx, idx)
    m = quat_to_mat(est.quat_nb)
    assert math.atan2(m[1, 0], m[0, 0]) == pytest.approx(1.0 - 0.01, abs=1e-12)
