"""The error model F against the mechanization itself (finite differences), and Q by hand."""

import math

from gnss_ins_fusion.core.filter import error_model
from gnss_ins_fusion.core.filter.error_model import ProcessNoise
from gnss_ins_fusion.core.nav import strapdown
from gnss_ins_fusion.core.nav.attitude import euler_to_quat
from gnss_ins_fusion.core.nav.imu_grades import preset
from gnss_ins_fusion.core.nav.state import error_between, NavState, perturb, StateIndex
from gnss_ins_fusion.core.nav.strapdown import (make_pva, PVA_HEIGHT, PVA_LAT, PVA_POS, PVA_QUAT,
                                                PVA_VEL)
import numpy as np
import pytest
from scipy.linalg import expm

DT = 0.005
STEPS = 200          # 1 s


def _pva(nav):
    return make_pva(nav.lat, nav.lon, nav.h, nav.vel_ned, nav.quat_nb)


def _nav(pva, like):
    n = like.copy()
    n.lat, n.lon, n.h = pva[PVA_POS]
    n.vel_ned = np.array(pva[PVA_VEL])
    n.quat_nb = np.array(pva[PVA_QUAT])
    return n


def _run(nav, w_raw, f_raw, each_step=None):
    """
    Mechanize nav over STEPS with constant raw rates, compensating with nav's sensor errors.

    ``each_step(pva_before, pva_after)`` is called on every step when given.
    """
    pva = _pva(nav)
    vp = pva[PVA_VEL]
    dth = tuple((w_raw - nav.gyro_bias) / (1 + nav.gyro_scale) * DT)
    dv = tuple((f_raw - nav.accel_bias) / (1 + nav.accel_scale) * DT)
    for _ in range(STEPS):
        new = strapdown.step(pva, vp, dth, dv, dth, dv, DT)
        if each_step is not None:
            each_step(pva, new)
        vp, pva = pva[PVA_VEL], new
    return _nav(pva, nav)


@pytest.fixture
def setup():
    idx = StateIndex.build(scale_factors=True)
    truth = NavState(t=0.0, lat=math.radians(45.0), lon=math.radians(7.0), h=300.0,
                     vel_ned=np.array([12.0, -9.0, 0.5]),
                     quat_nb=euler_to_quat(0.05, -0.03, 2.2),
                     gyro_bias=np.array([1e-4, -2e-4, 5e-5]),
                     accel_bias=np.array([0.02, -0.01, 0.03]),
                     gyro_scale=np.array([1e-3, -2e-3, 5e-4]),
                     accel_scale=np.array([-1e-3, 2e-3, 1e-3]))
    w_true = np.array([0.02, -0.01, 0.15])
    f_true = np.array([0.8, 0.5, -9.75])
    w_raw = (1 + truth.gyro_scale) * w_true + truth.gyro_bias
    f_raw = (1 + truth.accel_scale) * f_true + truth.accel_bias
    noise = ProcessNoise.from_spec(preset('industrial'))
    return idx, truth, w_true, f_true, w_raw, f_raw, noise


def test_transition_matches_mechanization(setup):
    """Each column of Phi(1 s) equals the propagated effect of a small initial error."""
    idx, truth, w_true, f_true, w_raw, f_raw, noise = setup
    # the linearised transition along the nonlinear reference: product of per-step expm(F dt)
    phi = [np.eye(idx.dim)]

    def accumulate(before, after):
        mid = [0.5 * (a + b) for a, b in zip(before, after)]
        F, _ = error_model.continuous_model(idx, mid[PVA_LAT], mid[PVA_HEIGHT], mid[PVA_VEL],
                                            mid[PVA_QUAT], f_true, w_true, noise)
        phi[0] = expm(F * DT) @ phi[0]
    true_end = _run(truth, w_raw, f_raw, accumulate)
    phi = phi[0]
    eps = np.r_[[1.0] * 3, [0.05] * 3, [1e-3] * 3, [1e-5] * 3, [1e-3] * 3, [1e-4] * 6]
    for k in range(idx.dim):
        dx0 = np.zeros(idx.dim)
        dx0[k] = eps[k]
        est_end = _run(perturb(truth, dx0, idx), w_raw, f_raw)
        got = error_between(est_end, true_end, idx)
        want = phi @ dx0
        scale = np.abs(want) + 1e-3 * np.abs(eps / eps[k]) * eps[k]
        err = np.abs(got - want)
        # linearisation plus second-order effects: 3% of the response or a tiny floor
        assert np.all(err <= 0.03 * np.abs(want) + 2e-3 * np.abs(phi[:, k]).max() * eps[k]
                      + 1e-9), (idx.names()[k], got, want, scale)


def test_gauss_markov_and_noise_blocks(setup):
    idx, truth, w_true, f_true, _, _, noise = setup
    F, gqg = error_model.continuous_model(idx, truth.lat, truth.h, truth.vel_ned,
                                          truth.quat_nb, f_true, w_true, noise)
    s = idx.BG.start
    assert F[s, s] == pytest.approx(-1.0 / 1000.0)
    # ARW 0.15 deg/sqrt(h) -> (0.15 * pi/180 / 60)^2 rad^2/s
    assert gqg[idx.ATT.start, idx.ATT.start] == pytest.approx((0.15 * math.pi / 180 / 60) ** 2)
    # GM drive 2 sigma^2 / tau for 2 deg/h, 1000 s
    sig = 2.0 * math.pi / 180 / 3600
    assert gqg[s, s] == pytest.approx(2 * sig ** 2 / 1000.0)


def test_discretize_second_order():
    F = np.array([[0.0, 1.0], [0.0, 0.0]])
    q = np.diag([0.0, 2.0])
    phi, qd = error_model.discretize(F, q, 0.1)
    np.testing.assert_allclose(phi, [[1.0, 0.1], [0.0, 1.0]])
    # trapezoid: (Phi q Phi^T + q) dt/2 -> [[0.01, 0.1],[0.1, 2]] * 0.05 + [[0,0],[0,2]]*0.05
    np.testing.assert_allclose(qd, [[0.001, 0.01], [0.01, 0.2]])
