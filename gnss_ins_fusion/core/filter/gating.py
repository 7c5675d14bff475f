"""
Innovation gating (chi-square test on the NIS) and robust variance inflation.

NIS gate [Bar-Shalom, Li, Kirubarajan 2001, Ch. 5; Groves Ch. 17]:
    nis = y^T S^-1 y ~ chi2(m) for a consistent filter; reject when nis > chi2.isf(p_fa, m).

Robust weighting works on the standardized residuals u_i = y_i / sqrt(S_ii) and returns, per
component, the factor by which the measurement variance R_ii is inflated (1 / equivalent
weight), so a caller does R <- D R D with D = diag(sqrt(factor)).

    Huber [Huber 1964]:  factor = 1 for |u| <= k, |u| / k otherwise.
    IGG-III [Yang 1999; Yang, Song, Xu 2002 equivalent weights]:
        factor = 1                                      |u| <= k0
               = (|u| / k0) ((k1 - k0) / (k1 - |u|))^2  k0 < |u| < k1
               = IGG3_CAP                               |u| >= k1  (weight ~ 0: rejected)

The gate in robust mode (`ekf.ErrorStateKalman.update`): the chi-square gate tests the
down-weighted innovation, y^T (H P H^T + D R D)^-1 y against the same threshold.  A
measurement still beyond it with its inflated R is rejected (reason 'chi-square gate after
robust weighting'); one that passes only thanks to the inflation is applied and recorded as
down-weighted (accepted, reason 'robust: down-weighted', counted as ``<kind>_downweighted``
as well), never as a plain acceptance.  Before, robust mode bypassed the gate: a step of
tens of metres was applied, down-weighted but accepted.  The record's ``nis`` stays the
nominal one (the watchdog's consistency window needs it).

References
----------
Yang Y. (1999) Robust estimation of geodetic datum transformation, J. Geodesy 73:268-274.
Yang Y., Song L., Xu T. (2002) Robust estimator for correlated observations based on
bifactor equivalent weights, J. Geodesy 76:353-358.

"""

import functools

from gnss_ins_fusion.core.filter.distributions import chi2_isf
import numpy as np
from scipy.linalg.lapack import dpotrf, dpotrs

# Variance-inflation cap of IGG-III beyond k1 (the observation is effectively discarded).
IGG3_CAP = 1e8

SCHEMES = ('none', 'huber', 'igg3')


@functools.lru_cache(maxsize=256)
def _chi2_isf(dof, p_false_alarm):
    return chi2_isf(p_false_alarm, dof)


def chi2_threshold(dof, p_false_alarm):
    """
    Chi-square gate: the value exceeded with probability ``p_false_alarm`` by chi2(dof).

    Parameters
    ----------
    dof : int
        Degrees of freedom (the measurement dimension), >= 1.
    p_false_alarm : float
        Probability in (0, 1) of rejecting a consistent innovation.

    Returns
    -------
    float
        ``chi2_isf(p_false_alarm, dof)`` (`distributions`, cached), e.g. 3.841 for (1, 0.05).

    """
    dof = int(dof)
    p = float(p_false_alarm)
    if dof < 1:
        raise ValueError('dof must be >= 1')
    if not 0.0 < p < 1.0:
        raise ValueError('p_false_alarm must be in (0, 1)')
    return _chi2_isf(dof, p)


def nis(y, S):
    """
    Return the normalised innovation squared y^T S^-1 y, by a Cholesky solve (no inverse).

    The one NIS of the package: the filter update (`ekf`, through `nis_factored` with the
    factor it needs anyway), the watchdog and the integrity monitor's fix test all use it.
    ``y`` (m,) innovation; ``S`` (m, m) its covariance, symmetric positive definite.
    Raises ``numpy.linalg.LinAlgError`` if S is not positive definite.
    """
    y = np.atleast_1d(np.asarray(y, dtype=float))
    S = np.atleast_2d(np.asarray(S, dtype=float))
    chol, info = dpotrf(S, lower=1, clean=1)
    if info != 0:
        raise np.linalg.LinAlgError('innovation covariance not positive definite')
    return nis_factored(chol, y)


def nis_factored(chol, y):
    """y^T S^-1 y from the lower Cholesky factor ``chol`` of S (LAPACK dpotrf)."""
    return float(y @ dpotrs(chol, y, lower=1)[0])


def _scalar_or_array(x, like):
    return float(x) if np.ndim(like) == 0 else x


def huber_factor(u, k=1.345):
    """
    Huber variance-inflation factor(s) of standardized residual(s) ``u``.

    Parameters
    ----------
    u : float or array_like
        Standardized residual(s) [-].
    k : float
        Tuning constant (1.345: 95 % efficiency under Gaussian noise).

    Returns
    -------
    float or ndarray
        1 for |u| <= k, |u| / k beyond (1 / Huber weight) [Huber 1964].

    """
    a = np.abs(np.asarray(u, dtype=float))
    out = np.where(a <= k, 1.0, a / k)
    return _scalar_or_array(out, u)


def igg3_factor(u, k0=1.5, k1=3.0):
    """
    IGG-III variance-inflation factor(s) of standardized residual(s) ``u``.

    Parameters
    ----------
    u : float or array_like
        Standardized residual(s) [-].
    k0, k1 : float
        Ends of the down-weighting zone, 0 < k0 < k1 (typical 1.0-1.5 and 2.5-8.0).

    Returns
    -------
    float or ndarray
        1 for |u| <= k0; (|u|/k0) ((k1-k0)/(k1-|u|))^2 for k0 < |u| < k1; IGG3_CAP beyond
        (the inverse of the IGG-III equivalent weight [Yang 1999; Yang et al. 2002]),
        capped at IGG3_CAP everywhere.

    """
    if not 0.0 < k0 < k1:
        raise ValueError('need 0 < k0 < k1')
    a = np.abs(np.asarray(u, dtype=float))
    mid = (a > k0) & (a < k1)
    out = np.ones_like(a)
    am = a[mid]
    # w_bar = (k0/|u|) ((k1-|u|)/(k1-k0))^2  ->  factor = 1 / w_bar  [Yang 1999]
    out[mid] = (am / k0) * ((k1 - k0) / (k1 - am)) ** 2
    out[a >= k1] = IGG3_CAP
    out = np.minimum(out, IGG3_CAP)
    return _scalar_or_array(out, u)


def standardized_residuals(y, S):
    """u_i = y_i / sqrt(S_ii), shape (m,)."""
    y = np.atleast_1d(np.asarray(y, dtype=float))
    d = np.diag(np.atleast_2d(np.asarray(S, dtype=float)))
    if np.any(d <= 0.0):
        raise ValueError('S must have a positive diagonal')
    return y / np.sqrt(d)


def robust_inflation(y, S, scheme='none', k=None, k0=None, k1=None):
    """
    Per-component variance-inflation factors (>= 1) for a robust update.

    Parameters
    ----------
    y : array_like, shape (m,)
        Innovation.
    S : array_like, shape (m, m)
        Nominal innovation covariance (H P H^T + R).
    scheme : {'none', 'huber', 'igg3'}
        Weighting scheme.
    k : float, optional
        Huber constant; when None, ``k0`` is used (the start of down-weighting in both
        schemes), and 1.345 when both are None.
    k0, k1 : float, optional
        IGG-III zone ends (defaults 1.5 and 3.0); ``k1`` is ignored by Huber.  Every
        parameter is ignored by 'none', so one policy can pass (k0, k1) to any scheme.

    Returns
    -------
    ndarray, shape (m,)
        Factors f_i applied as R <- D R D, D = diag(sqrt(f)).

    """
    u = standardized_residuals(y, S)
    if scheme == 'none':
        return np.ones_like(u)
    if scheme == 'huber':
        k_h = k if k is not None else (k0 if k0 is not None else 1.345)
        return np.atleast_1d(huber_factor(u, k=k_h))
    if scheme == 'igg3':
        return np.atleast_1d(igg3_factor(u, k0=1.5 if k0 is None else k0,
                                         k1=3.0 if k1 is None else k1))
    raise ValueError(f'unknown robust scheme {scheme!r}; expected one of {SCHEMES}')
