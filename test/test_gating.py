"""Chi-square gate, NIS and robust inflation factors against hand values."""

from gnss_ins_fusion.core.filter import gating
from gnss_ins_fusion.core.filter.gating import (chi2_threshold, huber_factor, IGG3_CAP,
                                                igg3_factor, nis, robust_inflation)
import numpy as np
import pytest


def test_chi2_thresholds_known_values():
    assert chi2_threshold(1, 0.05) == pytest.approx(3.841, abs=5e-4)
    assert chi2_threshold(3, 0.01) == pytest.approx(11.345, abs=5e-4)
    assert chi2_threshold(2, 0.05) == pytest.approx(5.991, abs=5e-4)
    assert chi2_threshold(6, 0.001) == pytest.approx(22.458, abs=5e-4)


def test_chi2_threshold_is_cached_and_validated():
    gating._chi2_isf.cache_clear()
    chi2_threshold(4, 0.02)
    chi2_threshold(4, 0.02)
    info = gating._chi2_isf.cache_info()
    assert info.hits == 1 and info.misses == 1
    with pytest.raises(ValueError):
        chi2_threshold(0, 0.05)
    with pytest.raises(ValueError):
        chi2_threshold(2, 1.5)


def test_nis_hand_example_without_inverse(monkeypatch):
    def _no_inverse(*_a, **_k):
        raise AssertionError('explicit inverse used')
    monkeypatch.setattr(np.linalg, 'inv', _no_inverse)
    # S^-1 = [[1, -0.5], [-0.5, 2]] / 1.75  ->  y^T S^-1 y = 7 / 1.75 = 4
    assert nis([1.0, 2.0], [[2.0, 0.5], [0.5, 1.0]]) == pytest.approx(4.0, rel=1e-12)
    assert nis([3.0], [[4.0]]) == pytest.approx(2.25)
    assert nis(np.array([0.5, -1.0, 2.0]), np.diag([0.25, 1.0, 4.0])) == pytest.approx(3.0)


def test_nis_matches_quadratic_form_random_and_rejects_non_pd():
    rng = np.random.default_rng(0)
    a = rng.normal(size=(5, 5))
    S = a @ a.T + 0.5 * np.eye(5)
    y = rng.normal(size=5)
    assert nis(y, S) == pytest.approx(float(y @ np.linalg.solve(S, y)), rel=1e-10)
    with pytest.raises(np.linalg.LinAlgError):
        nis([1.0, 1.0], [[1.0, 2.0], [2.0, 1.0]])


def test_huber_hand_values():
    assert huber_factor(0.0) == 1.0
    assert huber_factor(1.345) == 1.0
    assert huber_factor(-2.69) == pytest.approx(2.0)
    assert huber_factor(3.0, k=1.5) == pytest.approx(2.0)
    np.testing.assert_allclose(huber_factor(np.array([0.5, -4.035])), [1.0, 3.0])


def test_igg3_hand_values():
    assert igg3_factor(1.0) == 1.0
    assert igg3_factor(-1.5) == 1.0
    # (2/1.5) (1.5/1)^2 = 3
    assert igg3_factor(2.0) == pytest.approx(3.0)
    # (2.5/1.5) (1.5/0.5)^2 = 15
    assert igg3_factor(-2.5) == pytest.approx(15.0)
    assert igg3_factor(3.0) == IGG3_CAP
    assert igg3_factor(50.0) == IGG3_CAP
    assert igg3_factor(2.0, k0=1.0, k1=4.0) == pytest.approx(2.0 * (3.0 / 2.0) ** 2)
    # continuous at k0, monotone, >= 1, capped
    u = np.linspace(0.0, 3.5, 701)
    f = igg3_factor(u)
    assert np.all(f >= 1.0) and np.all(np.diff(f) >= 0.0) and f.max() == IGG3_CAP
    assert igg3_factor(1.5 + 1e-9) == pytest.approx(1.0, abs=1e-8)
    with pytest.raises(ValueError):
        igg3_factor(1.0, k0=3.0, k1=2.0)


def test_robust_inflation_uses_standardized_residuals():
    S = np.diag([1.0, 4.0, 9.0])
    S[0, 1] = S[1, 0] = 0.3                      # off-diagonal terms do not enter u
    y = np.array([1.0, 4.0, 30.0])               # u = (1, 2, 10)
    np.testing.assert_allclose(robust_inflation(y, S, 'none'), [1.0, 1.0, 1.0])
    np.testing.assert_allclose(robust_inflation(y, S, 'huber'), [1.0, 2 / 1.345, 10 / 1.345])
    np.testing.assert_allclose(robust_inflation(y, S, 'huber', k=2.0), [1.0, 1.0, 5.0])
    np.testing.assert_allclose(robust_inflation(y, S, 'igg3'), [1.0, 3.0, IGG3_CAP])
    np.testing.assert_allclose(robust_inflation(y, S, 'igg3', k0=1.0, k1=12.0),
                               [1.0, 2.0 * (11.0 / 10.0) ** 2, 10.0 * (11.0 / 2.0) ** 2])
    # the EKF passes (k0, k1) to every scheme: Huber then uses k0, 'none' ignores them
    np.testing.assert_allclose(robust_inflation(y, S, 'huber', k0=2.0, k1=5.0), [1.0, 1.0, 5.0])
    np.testing.assert_allclose(robust_inflation(y, S, 'none', k0=2.0, k1=5.0), [1.0, 1.0, 1.0])
    assert robust_inflation([2.0], [[1.0]], 'huber').shape == (1,)
    with pytest.raises(ValueError):
        robust_inflation(y, S, 'cauchy')
