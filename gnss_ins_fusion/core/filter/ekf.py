"""
Error-state Kalman filter algebra: covariance prediction, gated Joseph-form update, health.

The filter holds only the covariance P of the error state; the error-state mean is zero
between updates because every correction is injected into the navigation state at once
(closed loop, [Groves Sec. 14.1.1]).  Nothing here knows what sensor a measurement came from.
"""

import dataclasses
import functools
import math

from gnss_ins_fusion.core.filter import gating
from gnss_ins_fusion.core.filter.measurement import InnovationRecord
import numpy as np
from scipy.linalg.lapack import dpotrf, dpotrs


@dataclasses.dataclass(frozen=True)
class UpdatePolicy:
    """
    How one kind of measurement is tested and weighted.

    p_false_alarm: chi-square gate probability (0 disables the gate);
    robust: 'none' | 'huber' | 'igg3' (inflate R of suspicious components instead of, or
    before, rejecting); robust_k0, robust_k1: the scheme's thresholds on the standardised
    innovation.
    """

    p_false_alarm: float
    robust: str
    robust_k0: float = 1.5
    robust_k1: float = 3.0


# ndarray.sum() itself (numpy's add.reduce over every axis) without the method's Python wrapper
_SUM = functools.partial(np.add.reduce, axis=None)
_FLOAT_SUM_MAX = 128    # entries of z, H, R summed as Python floats by `_entry_sum`


def _float_array(x, ndim):
    """``x`` as a float array of at least ``ndim`` (1 or 2) dimensions; itself when it is one."""
    if type(x) is np.ndarray and x.dtype == np.float64 and x.ndim >= ndim:
        return x
    x = np.asarray(x, dtype=float)
    return np.atleast_1d(x) if ndim == 1 else np.atleast_2d(x)


def _entry_sum(z, H, R):
    """
    Return the sum of every entry of z, H and R (finite exactly when all of them are).

    Up to `_FLOAT_SUM_MAX` entries as sums of Python floats (a position or velocity update's
    few dozen: half the cost of three numpy reductions), beyond by numpy (a raw epoch's
    rows: Python floats would cost ten times more).
    """
    if z.size + H.size + R.size <= _FLOAT_SUM_MAX:
        return sum(z.tolist()) + sum(H.ravel().tolist()) + sum(R.ravel().tolist())
    return _SUM(z) + _SUM(H) + _SUM(R)


@functools.lru_cache(maxsize=None)
def _ones(m):
    """Return a read-only (m,) array of ones (the weights of an update with no robust scheme)."""
    out = np.ones(m)
    out.flags.writeable = False
    return out


class CovarianceError(RuntimeError):
    """The covariance lost symmetry or positive definiteness beyond repair."""


class ErrorStateKalman:
    """Covariance of the error state and the update algebra."""

    def __init__(self, P0):
        self.P = np.array(P0, dtype=float)
        self.n = self.P.shape[0]
        self._eye = np.eye(self.n)
        self.repairs = 0
        self._gates = {}    # (dof, p_false_alarm) -> chi-square gate (`gating.chi2_threshold`)

    def predict(self, phi, qd):
        """P = Phi P Phi^T + Qd  [Groves eq. 3.46]."""
        P = phi @ self.P @ phi.T + qd
        # keep P exactly symmetric
        P_sym = P + P.T
        P_sym *= 0.5
        self.P = P_sym

    def update(self, kind, time, z, H, R, policy):
        """
        Gated, optionally robust, Joseph-form update.

        Returns (record, dx): the `InnovationRecord`, and the error-state correction dx
        (None when the measurement was rejected).  With z = H dx + v the optimal estimate of
        the error is dx = K z.
        """
        P = self.P
        z, H, R = _float_array(z, 1), _float_array(H, 2), _float_array(R, 2)
        m = z.shape[0]
        # a finite sum: every element finite (a NaN or Inf makes the sum NaN or Inf); the
        # elementwise test only when it is not (it may be an overflow of finite values)
        if not math.isfinite(_entry_sum(z, H, R)) and not (
                np.isfinite(z).all() and np.isfinite(H).all() and np.isfinite(R).all()):
            # no innovation covariance can be formed: S is recorded as NaN, not as R
            rec = InnovationRecord(kind, time, z, np.full((m, m), np.nan), float('nan'), m,
                                   float('nan'), False, reason='non-finite measurement')
            return rec, None
        PHt = P @ H.T
        # S = H P H^T + R
        S = H @ PHt
        S += R
        cS, info = dpotrf(S, lower=1, clean=1)
        if info != 0:
            rec = InnovationRecord(kind, time, z, S, float('nan'), m, float('nan'), False,
                                   reason='innovation covariance not positive definite')
            return rec, None
        # NIS = y^T S^-1 y, by a Cholesky solve (never an explicit inverse;
        # `gating.nis_factored` inline: the same operations)
        nis = float(z @ dpotrs(cS, z, lower=1)[0])
        p_false_alarm = policy.p_false_alarm
        threshold = self._gates.get((m, p_false_alarm)) if p_false_alarm > 0.0 else math.inf
        if threshold is None:
            threshold = self._gates[m, p_false_alarm] = gating.chi2_threshold(m, p_false_alarm)
        weight = _ones(m)
        reason = ''
        gated = nis                     # the statistic the gate tests
        if policy.robust != 'none':
            weight = gating.robust_inflation(z, S, policy.robust, k0=policy.robust_k0,
                                             k1=policy.robust_k1)
            if np.all(weight >= gating.IGG3_CAP):
                # every component is beyond the rejection threshold: the equivalent weight
                # is zero, which is a rejection (and is counted as one)
                rec = InnovationRecord(kind, time, z, S, nis, m, threshold, False, weight,
                                       reason='robust weight: outlier')
                return rec, None
            if np.any(weight > 1.0):
                # equivalent weights: R_ii -> R_ii * inflation_i (correlations scaled alike)
                sw = np.sqrt(weight)
                R = R * np.outer(sw, sw)
                S = H @ PHt + R
                cS, info = dpotrf(S, lower=1, clean=1)
                if info != 0:
                    rec = InnovationRecord(kind, time, z, S, nis, m, threshold, False, weight,
                                           reason='inflated innovation covariance not PD')
                    return rec, None
                # robust mode gates the down-weighted innovation: what is still beyond the
                # gate with its inflated R is rejected; what passes is applied, recorded as
                # down-weighted (module docstring of `gating`)
                gated = gating.nis_factored(cS, z)
                reason = 'robust: down-weighted'
        if gated > threshold:
            rec = InnovationRecord(kind, time, z, S, nis, m, threshold, False, weight,
                                   reason='chi-square gate' + (' after robust weighting'
                                                               if reason else ''))
            return rec, None
        # K = P H^T S^-1  (Cholesky solve of S K^T = H P)
        HP = PHt.T
        K = dpotrs(cS, HP, lower=1)[0].T
        dx = K @ z
        # Joseph form: P = (I - K H) P (I - K H)^T + K R K^T  [Groves eq. 3.58]; kept as a
        # product (positive semi-definite by construction), not expanded
        ikh = K @ H
        np.subtract(self._eye, ikh, out=ikh)
        P = ikh @ P @ ikh.T
        P += K @ R @ K.T
        P_sym = P + P.T
        P_sym *= 0.5
        self.P = P_sym
        rec = InnovationRecord(kind, time, z, S, nis, m, threshold, True, weight, reason)
        return rec, dx

    def check(self, max_sigma=None):
        """
        Check symmetry, finiteness and positive definiteness; repair small violations.

        Returns a short status string ('ok' or what was repaired).  Raises CovarianceError
        when P holds NaN/Inf (nothing sensible can be repaired then).
        """
        P = self.P
        s = float(_SUM(P))
        if s - s != 0.0 and not np.isfinite(P).all():
            # (a finite sum: every entry finite; else the elementwise test, for an overflow)
            raise CovarianceError('covariance has NaN or Inf entries')
        if dpotrf(P, lower=1, clean=0)[1] == 0:
            status = 'ok'
        else:
            # clip the spectrum: the nearest symmetric PSD matrix, plus a floor
            w, V = np.linalg.eigh(0.5 * (P + P.T))
            floor = max(1e-12, 1e-12 * float(np.max(np.abs(w))))
            self.P = (V * np.maximum(w, floor)) @ V.T
            self.repairs += 1
            status = 'repaired: not positive definite'
        if max_sigma is not None:
            d = np.sqrt(np.diag(self.P))
            if np.any(d > max_sigma):
                status = 'sigma above bound'
        return status
