"""
The fast finiteness tests of the update path give the verdicts of the elementwise ones.

`ErrorStateKalman.update` tests the sum of z, H and R before each one by one,
`ErrorStateKalman.check` and the GNSS covariance check test one sum first; an infinite
entry, which can leave the NIS finite (1 / inf = 0), and a finite sum that overflows must
still be told apart.
"""

from gnss_ins_fusion.core.aiding.gnss import _cov_problem, GnssVelocity
from gnss_ins_fusion.core.config import engine_config
from gnss_ins_fusion.core.filter.ekf import CovarianceError, ErrorStateKalman, UpdatePolicy
from gnss_ins_fusion.core.filter.error_model import _entries, system_matrix
from gnss_ins_fusion.core.nav.state import StateIndex
import numpy as np
import pytest

NO_GATE = UpdatePolicy(p_false_alarm=0.0, robust='none')
P2 = np.diag([4.0, 9.0])


@pytest.mark.parametrize('bad, where', [('z', (0,)), ('H', (0, 1)), ('R', (0, 0)),
                                        ('R', (1, 1)), ('H', (1, 0))])
@pytest.mark.parametrize('value', [np.inf, -np.inf, np.nan])
def test_update_rejects_any_non_finite_input(bad, where, value):
    args = {'z': np.array([1.0, -1.0]), 'H': np.eye(2), 'R': np.eye(2)}
    args[bad][where] = value
    kf = ErrorStateKalman(P2)
    rec, dx = kf.update('x', 0.0, args['z'], args['H'], args['R'], NO_GATE)
    assert dx is None and not rec.accepted
    assert rec.reason == 'non-finite measurement'
    np.testing.assert_array_equal(kf.P, P2)


def test_update_of_finite_inputs_unchanged_by_the_fast_test():
    kf = ErrorStateKalman(P2)
    H = np.array([[1.0, 0.5]])
    rec, dx = kf.update('x', 0.0, [2.0], H, [[1.0]], NO_GATE)
    S = H @ P2 @ H.T + 1.0
    assert rec.accepted and rec.nis == pytest.approx(4.0 / S[0, 0], rel=1e-14)
    K = P2 @ H.T / S[0, 0]
    np.testing.assert_allclose(dx, K[:, 0] * 2.0, rtol=1e-14)
    # not positive definite: reported as such, not as non-finite
    rec, dx = ErrorStateKalman(P2).update('x', 0.0, [1.0], [[0.0, 0.0]], [[-1.0]], NO_GATE)
    assert dx is None and rec.reason == 'innovation covariance not positive definite'


def test_check_raises_on_non_finite_and_passes_large_finite():
    kf = ErrorStateKalman(np.diag([1e307, 1e307, 1.0]))   # the sum overflows: still finite
    assert kf.check() == 'ok'
    for value in (np.inf, np.nan):
        kf = ErrorStateKalman(np.eye(3))
        kf.P[2, 1] = value
        with pytest.raises(CovarianceError):
            kf.check()


def test_gnss_covariance_check():
    assert _cov_problem(np.eye(3)) == ''
    assert _cov_problem(np.diag([1e308, 1e308, 1.0])) == ''           # overflowing sum
    assert _cov_problem(np.diag([1.0, -1.0, 1.0])) == 'covariance not positive definite'
    for value in (np.inf, np.nan):
        cov = np.eye(3)
        cov[2, 0] = value
        assert _cov_problem(cov) == 'non-finite covariance'
    assert GnssVelocity(0.0, [1.0, 2.0, 3.0], np.eye(3)).check() == ''
    assert GnssVelocity(0.0, [1.0, np.nan, 3.0], np.eye(3)).check() == 'non-finite velocity'
    assert GnssVelocity(0.0, [1.0, -2001.0, 3.0], np.eye(3)).check() == \
        'velocity above 2 km/s'


@pytest.mark.parametrize('layout', [{}, {'scale_factors': True},
                                    {'scale_factors': True, 'clock': True},
                                    {'mounting': 3, 'lever_arm': True, 'time_offset': True}])
def test_system_matrix_entries(layout):
    idx = StateIndex.build(**layout)
    ix = _entries(idx)
    assert len(set(ix.tolist())) == len(ix) and ix.max() < idx.dim ** 2
    noise = engine_config({}).noise
    F = system_matrix(idx, 0.7, 120.0, (12.0, -3.0, 0.4), (0.9, 0.1, -0.2, 0.37),
                      (0.3, -0.2, -9.7), (0.01, -0.02, 0.05), noise)
    # exactly the entries listed can be non-zero, and the bias blocks hold -C and C
    mask = np.zeros(idx.dim ** 2, dtype=bool)
    mask[ix] = True
    assert not F.ravel()[~mask].any()
    q = np.array([0.9, 0.1, -0.2, 0.37])
    w, x, y, z = q
    mat_nb = np.array([
        [w * w + x * x - y * y - z * z, 2.0 * (x * y - w * z), 2.0 * (x * z + w * y)],
        [2.0 * (x * y + w * z), w * w - x * x + y * y - z * z, 2.0 * (y * z - w * x)],
        [2.0 * (x * z - w * y), 2.0 * (y * z + w * x), w * w - x * x - y * y + z * z]])
    np.testing.assert_array_equal(F[idx.VEL, idx.BA], -mat_nb)
    np.testing.assert_array_equal(F[idx.ATT, idx.BG], mat_nb)
    if idx.SG is not None:
        np.testing.assert_array_equal(F[idx.VEL, idx.SA], -mat_nb * np.array([0.3, -0.2, -9.7]))
