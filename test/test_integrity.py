"""Integrity tests on synthetic innovations with known statistics (seeded)."""

import math

from gnss_ins_fusion.core.integrity import fault_detection as ig
import numpy as np
import pytest
from scipy import stats


def _geometry(rng, n_sat=8):
    """Make a linear snapshot: position (3) + clock (1), one code row per satellite, prior P."""
    u = rng.normal(size=(n_sat, 3))
    u[:, 2] = -np.abs(u[:, 2]) - 0.3                 # satellites above (NED: up is -z)
    u /= np.linalg.norm(u, axis=1)[:, None]
    H = np.hstack([-u, np.ones((n_sat, 1))])
    R = np.diag(rng.uniform(0.5, 2.0, n_sat) ** 2)
    P = np.diag([25.0, 25.0, 50.0, 1e4])
    S = H @ P @ H.T + R
    K = P @ H.T @ np.linalg.inv(S)
    P_post = (np.eye(4) - K @ H) @ P
    return H, R, P, S, K, P_post


def test_thresholds_and_detectable_noncentrality():
    assert ig.chi2_threshold(4, 0.01) == pytest.approx(13.2767, rel=1e-4)
    thr = ig.chi2_threshold(6, 1e-3)
    lam = ig.lambda_detectable(6, thr, 1e-3)
    assert stats.ncx2.cdf(thr, 6, lam) == pytest.approx(1e-3, rel=1e-4)


def test_false_alarm_rate_matches_the_configuration():
    rng = np.random.default_rng(1)
    _, _, _, S, _, _ = _geometry(rng)
    L = np.linalg.cholesky(S)
    groups = {f'G{k:02d}': [k] for k in range(8)}
    p_fa, n = 0.01, 20000
    alarms = 0
    for _ in range(n):
        res = ig.detect_exclude(L @ rng.normal(size=8), S, groups, p_fa)
        alarms += res.status != 'ok'
    # binomial: 200 expected, sd 14
    assert abs(alarms - p_fa * n) < 4.0 * math.sqrt(p_fa * n)


def test_eight_sigma_step_is_detected_and_the_right_satellite_excluded():
    rng = np.random.default_rng(2)
    groups = {k: [k] for k in range(8)}
    detected = correct = 0
    trials = 1000
    for t in range(trials):
        _, _, _, S, _, _ = _geometry(rng)
        L = np.linalg.cholesky(S)
        k = int(rng.integers(8))
        y = L @ rng.normal(size=8)
        y[k] += 8.0 * math.sqrt(S[k, k])
        res = ig.detect_exclude(y, S, groups, 1e-3)
        detected += res.status != 'ok'
        correct += res.excluded == [k]
    assert detected / trials >= 0.99 and correct / trials >= 0.95


def test_w_test_is_standard_normal_and_two_faults_need_two_exclusions():
    rng = np.random.default_rng(3)
    _, _, _, S, _, _ = _geometry(rng, n_sat=10)
    L = np.linalg.cholesky(S)
    w = np.array([ig.w_test(L @ rng.normal(size=10), S) for _ in range(4000)])
    assert np.allclose(w.mean(axis=0), 0.0, atol=0.08)
    assert np.allclose(w.std(axis=0), 1.0, atol=0.06)
    y = L @ rng.normal(size=10)
    y[2] += 12 * math.sqrt(S[2, 2])
    y[7] -= 12 * math.sqrt(S[7, 7])
    groups = {k: [k] for k in range(10)}
    one = ig.detect_exclude(y, S, groups, 1e-3, max_exclusions=1)
    two = ig.detect_exclude(y, S, groups, 1e-3, max_exclusions=2)
    assert one.status == 'alert'
    assert two.status == 'excluded' and sorted(two.excluded) == [2, 7]


def test_protection_level_bounds_the_fault_free_error():
    """Fault-free, linear-Gaussian: the error exceeds the HPL no more often than p_ff."""
    rng = np.random.default_rng(4)
    H, R, P, S, K, P_post = _geometry(rng)
    groups = {k: [k] for k in range(8)}
    hpl, vpl = ig.protection_level(S, K[:3], groups, 1e-3, 1e-3, 1e-3, P_post[:3, :3])
    L_prior = np.linalg.cholesky(P)
    L_r = np.linalg.cholesky(R)
    n, over_h, over_v = 20000, 0, 0
    for _ in range(n):
        dx = L_prior @ rng.normal(size=4)             # prior error (estimate - truth)
        y = H @ dx + L_r @ rng.normal(size=8)         # z = H dx + v
        err = dx - K @ y
        over_h += math.hypot(err[0], err[1]) > hpl
        over_v += abs(err[2]) > vpl
    assert over_h / n <= 1e-3 + 3 * math.sqrt(1e-3 / n) and over_v / n <= 2e-3
    # and an undetected fault of the worst size is still inside it (the slope term)
    assert hpl > 3.3 * math.sqrt(np.linalg.eigvalsh(P_post[:2, :2]).max())


def test_ramp_is_found_by_the_windowed_test_before_the_snapshot_test():
    rng = np.random.default_rng(5)
    det = ig.RampDetector(windows=(30.0, 60.0), p_fa=1e-4)
    false = 0
    for t in range(3000):                  # fault-free: 3000 epochs x 5 satellites
        false += len(det.update(float(t), {s: rng.normal() for s in range(5)}))
    assert false <= 5
    det.reset()
    t_found = None
    for t in range(200):                   # a ramp of 0.05 sigma per epoch on satellite 3
        w = {s: rng.normal() + (0.05 * t if s == 3 else 0.0) for s in range(5)}
        flagged = det.update(float(t), w)
        if 3 in flagged and t_found is None:
            t_found = t
            assert set(flagged) == {3}
    # a snapshot 4-sigma test would wait until 0.05 t = 4, t = 80
    assert t_found is not None and t_found < 60
