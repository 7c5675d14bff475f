"""Error-state Kalman algebra (core/ekf.py) against hand-computed textbook results."""

import dataclasses

from gnss_ins_fusion.core.config import update_policies
from gnss_ins_fusion.core.filter.ekf import CovarianceError, ErrorStateKalman
import numpy as np
import pytest


def _policy(p_false_alarm, robust='none', **scheme):
    """
    Return an `UpdatePolicy` through the registry (gate.gnss_pos.*).

    Its scheme constants replaced.
    """
    policy = update_policies({'gate.gnss_pos.p_false_alarm': p_false_alarm,
                              'gate.gnss_pos.robust': robust})['gnss_pos']
    return dataclasses.replace(policy, **scheme)


NO_GATE = _policy(0.0)
P2 = np.array([[4.0, 1.0], [1.0, 2.0]])


def _spd(rng, n):
    a = rng.standard_normal((n, n))
    return a @ a.T + n * np.eye(n)


def test_scalar_update_hand_example():
    kf = ErrorStateKalman(P2)
    rec, dx = kf.update('test', 1.0, [2.0], [[1.0, 0.0]], [[1.0]], NO_GATE)
    # S = 4 + 1 = 5, K = (4, 1)/5, dx = K z, P = (I - K H) P
    np.testing.assert_allclose(dx, [1.6, 0.4], rtol=1e-14)
    np.testing.assert_allclose(kf.P, [[0.8, 0.2], [0.2, 1.8]], rtol=1e-14)
    assert rec.accepted and rec.reason == ''
    assert rec.nis == pytest.approx(4.0 / 5.0, rel=1e-14)
    np.testing.assert_allclose(rec.S, [[5.0]])
    assert rec.dof == 1 and rec.kind == 'test' and rec.time == 1.0
    assert rec.threshold == float('inf')
    np.testing.assert_array_equal(rec.weight, [1.0])


def test_vector_update_hand_example():
    kf = ErrorStateKalman(P2)
    z = np.array([1.0, -1.0])
    rec, dx = kf.update('test', 0.0, z, np.eye(2), np.diag([1.0, 2.0]), NO_GATE)
    # S = [[5, 1], [1, 4]], S^-1 = [[4, -1], [-1, 5]] / 19
    # K = P S^-1 = [[15, 1], [2, 9]] / 19; dx = K z = (14, -7) / 19
    # P+ = (I - K) P = [[15, 2], [2, 18]] / 19; NIS = z^T S^-1 z = 11 / 19
    np.testing.assert_allclose(dx, np.array([14.0, -7.0]) / 19.0, rtol=1e-14)
    np.testing.assert_allclose(kf.P, np.array([[15.0, 2.0], [2.0, 18.0]]) / 19.0, rtol=1e-13)
    assert rec.nis == pytest.approx(11.0 / 19.0, rel=1e-14)
    assert rec.accepted


def test_update_matches_textbook_kf_and_joseph_is_symmetric_pd():
    rng = np.random.default_rng(0)
    for n, m in [(2, 1), (6, 3), (15, 6)]:
        P = _spd(rng, n)
        H = rng.standard_normal((m, n))
        R = _spd(rng, m) * 0.1
        z = rng.standard_normal(m)
        kf = ErrorStateKalman(P)
        rec, dx = kf.update('x', 0.0, z, H, R, NO_GATE)
        S = H @ P @ H.T + R
        K = P @ H.T @ np.linalg.inv(S)
        np.testing.assert_allclose(dx, K @ z, rtol=1e-10, atol=1e-12)
        np.testing.assert_allclose(kf.P, (np.eye(n) - K @ H) @ P, rtol=1e-9, atol=1e-10)
        assert rec.nis == pytest.approx(float(z @ np.linalg.solve(S, z)), rel=1e-10)
        np.testing.assert_array_equal(kf.P, kf.P.T)
        assert np.min(np.linalg.eigvalsh(kf.P)) > 0.0
        # information can only be gained
        assert np.all(np.diag(kf.P) <= np.diag(P) + 1e-12)


def test_joseph_form_stays_pd_with_a_very_precise_measurement():
    # the short form (I - K H) P rounds P00 to exactly 0 here (singular); Joseph keeps the
    # K R K^T term, so P stays positive definite with P00 = R
    P = np.diag([1e6, 1e6, 1.0])
    P[0, 1] = P[1, 0] = 999999.0
    kf = ErrorStateKalman(P)
    kf.update('x', 0.0, [0.0], [[1.0, 0.0, 0.0]], [[1e-12]], NO_GATE)
    np.testing.assert_array_equal(kf.P, kf.P.T)
    assert np.min(np.linalg.eigvalsh(kf.P)) > 0.0
    assert kf.P[0, 0] == pytest.approx(1e-12, rel=1e-3)


def test_chi_square_gate_rejects_and_keeps_p():
    kf = ErrorStateKalman(P2)
    policy = _policy(p_false_alarm=0.05)
    # S = 5; z = 5 -> NIS = 5 > chi2(1, 0.05) = 1.95996^2 = 3.8415
    rec, dx = kf.update('gnss_pos', 3.0, [5.0], [[1.0, 0.0]], [[1.0]], policy)
    assert dx is None
    assert rec.accepted is False
    assert rec.reason == 'chi-square gate'
    assert rec.nis == pytest.approx(5.0, rel=1e-14)
    assert rec.threshold == pytest.approx(1.959963984540054 ** 2, rel=1e-9)
    np.testing.assert_array_equal(kf.P, P2)
    # just inside the gate it is applied: z = 4 -> NIS = 3.2
    rec, dx = kf.update('gnss_pos', 3.0, [4.0], [[1.0, 0.0]], [[1.0]], policy)
    assert rec.accepted and dx is not None
    assert rec.nis == pytest.approx(3.2, rel=1e-14)


def test_gate_threshold_grows_with_dimension():
    kf = ErrorStateKalman(np.eye(3))
    policy = _policy(p_false_alarm=0.05)
    # NIS = |z|^2 / 2 = 6 with S = 2 I: rejected for 1 dof (3.84) would be, accepted for 3
    # (chi2(3, 0.05) = 7.815)
    rec, dx = kf.update('x', 0.0, [2.0, 2.0, 2.0], np.eye(3), np.eye(3), policy)
    assert rec.nis == pytest.approx(6.0)
    assert rec.threshold == pytest.approx(7.8147, abs=1e-4)
    assert rec.accepted


@pytest.mark.parametrize('bad', ['z', 'H', 'R'])
def test_non_finite_inputs_rejected(bad):
    args = {'z': [1.0], 'H': [[1.0, 0.0]], 'R': [[1.0]]}
    args[bad] = np.where(np.ones_like(np.asarray(args[bad], float)), np.nan, 0.0)
    kf = ErrorStateKalman(P2)
    rec, dx = kf.update('x', 0.0, args['z'], args['H'], args['R'], NO_GATE)
    assert dx is None and rec.accepted is False
    assert 'non-finite' in rec.reason
    np.testing.assert_array_equal(kf.P, P2)


def test_innovation_covariance_not_pd_rejected():
    kf = ErrorStateKalman(np.zeros((2, 2)))
    rec, dx = kf.update('x', 0.0, [1.0], [[1.0, 0.0]], [[-1.0]], NO_GATE)
    assert dx is None and not rec.accepted
    assert 'positive definite' in rec.reason


def test_igg3_inflates_r_for_an_outlier():
    # S = 5; z = 2.5 sqrt(5) -> u = 2.5, inside the IGG-III zone (1.5, 3):
    # factor = (2.5/1.5) ((3 - 1.5)/(3 - 2.5))^2 = 15  ->  R = 15, S = 19, K = 4/19
    z = 2.5 * np.sqrt(5.0)
    robust = _policy(p_false_alarm=1e-3, robust='igg3', robust_k0=1.5, robust_k1=3.0)
    kf_r = ErrorStateKalman(P2)
    rec_r, dx_r = kf_r.update('gnss_pos', 0.0, [z], [[1.0, 0.0]], [[1.0]], robust)
    kf_n = ErrorStateKalman(P2)
    rec_n, dx_n = kf_n.update('gnss_pos', 0.0, [z], [[1.0, 0.0]], [[1.0]], NO_GATE)
    assert rec_r.accepted
    assert rec_r.weight[0] > 1.0
    assert rec_r.weight[0] == pytest.approx(15.0, rel=1e-12)
    np.testing.assert_allclose(rec_r.S, [[19.0]], rtol=1e-14)
    # the NIS is reported with the nominal R
    assert rec_r.nis == pytest.approx(6.25, rel=1e-14)
    np.testing.assert_allclose(dx_r, np.array([4.0, 1.0]) / 19.0 * z, rtol=1e-13)
    np.testing.assert_allclose(dx_n, np.array([4.0, 1.0]) / 5.0 * z, rtol=1e-13)
    assert np.linalg.norm(dx_r) < np.linalg.norm(dx_n)
    # the covariance shrinks less with the inflated R: P00 = 4 * 15 / 19
    assert kf_r.P[0, 0] == pytest.approx(60.0 / 19.0, rel=1e-13)
    assert kf_r.P[0, 0] > kf_n.P[0, 0]


def test_robust_leaves_a_small_innovation_alone():
    z = 1.0 * np.sqrt(5.0)               # u = 1 < k0
    for scheme in ('huber', 'igg3'):
        kf = ErrorStateKalman(P2)
        rec, dx = kf.update('x', 0.0, [z], [[1.0, 0.0]], [[1.0]],
                            _policy(p_false_alarm=1e-3, robust=scheme))
        np.testing.assert_array_equal(rec.weight, [1.0])
        np.testing.assert_allclose(dx, np.array([0.8, 0.2]) * z, rtol=1e-14)


def test_predict_hand_example_and_symmetry():
    kf = ErrorStateKalman(P2)
    phi = np.array([[1.0, 0.5], [0.0, 1.0]])
    qd = np.diag([0.1, 0.2])
    kf.predict(phi, qd)
    # Phi P Phi^T = [[4 + 1 + 0.5, 1 + 1], [2, 2]]
    np.testing.assert_allclose(kf.P, [[5.6, 2.0], [2.0, 2.2]], rtol=1e-14)
    rng = np.random.default_rng(1)
    kf = ErrorStateKalman(_spd(rng, 15))
    for _ in range(50):
        kf.predict(np.eye(15) + 0.1 * rng.standard_normal((15, 15)), np.diag(rng.random(15)))
        np.testing.assert_array_equal(kf.P, kf.P.T)
    assert np.min(np.linalg.eigvalsh(kf.P)) > 0.0


def test_check_ok_repairs_indefinite_and_raises_on_nan():
    kf = ErrorStateKalman(P2)
    assert kf.check() == 'ok'
    assert kf.repairs == 0
    # eigenvalues ~ 2 and -5e-11: slightly indefinite
    bad = np.array([[1.0, 1.0], [1.0, 1.0 - 1e-10]])
    kf = ErrorStateKalman(bad)
    with pytest.raises(np.linalg.LinAlgError):
        np.linalg.cholesky(bad)
    status = kf.check()
    assert status.startswith('repaired')
    assert kf.repairs == 1
    np.linalg.cholesky(kf.P)
    np.testing.assert_allclose(kf.P, kf.P.T, atol=0)
    np.testing.assert_allclose(kf.P, bad, atol=1e-9)
    assert np.min(np.linalg.eigvalsh(kf.P)) > 0.0
    kf.P[0, 1] = np.nan
    with pytest.raises(CovarianceError):
        kf.check()
    kf.P[0, 1] = np.inf
    with pytest.raises(CovarianceError):
        kf.check()


def test_check_sigma_bound():
    kf = ErrorStateKalman(np.diag([1.0, 400.0]))
    assert kf.check(max_sigma=100.0) == 'ok'
    assert kf.check(max_sigma=10.0) == 'sigma above bound'
