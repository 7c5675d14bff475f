"""
Integrity tests on innovations (numpy/scipy only).

Global chi-square test, Baarda's w-test, iterative fault exclusion, windowed slow-ramp tests,
protection levels.

The measurement model of one epoch is the filter's, linearised: innovations y (predicted
minus measured, m rows) with covariance S = H P H^T + R, and the update's position gain
K_pos (the rows of K = P H^T S^-1 for the position error).  A fault is a bias b on a group
of rows (one satellite's code and rate rows): y = y_0 + E b.

* Global test [Teunissen, Testing Theory, sec. 3.3]: NIS = y^T S^-1 y against the
  chi-square (m dof) quantile at the false-alarm probability.
* Local test for a group E [Teunissen sec. 4.3; Baarda 1968 for one row]: the likelihood
  ratio T_E = y^T S^-1 E (E^T S^-1 E)^-1 E^T S^-1 y, chi-square with rank(E) dof; for one
  row it is w^2 with Baarda's w = (S^-1 y)_i / sqrt((S^-1)_ii).
* Exclusion: while the global test fails, remove the group with the largest T_E relative to
  its threshold and test again (at most ``max_exclusions``).
* Protection levels: the position error a fault just large enough to be missed with
  probability P_md would cause, the worst over the groups, plus the fault-free error at the
  integrity risk.  For group E the smallest bias detected with 1 - P_md has non-centrality
  lambda_det (noncentral chi-square, m dof), reached by |b| = sqrt(lambda_det /
  (E^T S^-1 E)); its horizontal effect is |K_h E| |b| (the slope) [Walter & Enge 1995,
  WRAIM; the Kalman-filter form of Joerger & Pervan 2013].  Method chosen because it needs
  only what the filter already computes per epoch and gives a bound that is tested by
  Monte Carlo (bench/integrity.py).

Nuisance parameters: a state the prediction knows nothing about (the receiver clock, when the
prediction comes from another node's odometry; the position itself, for snapshot RAIM) enters
as columns G with no prior, y = ... + G c.  Eliminating c by least squares leaves the
information matrix W = S^-1 - S^-1 G (G^T S^-1 G)^-1 G^T S^-1 and m - rank(G) degrees of
freedom [Teunissen sec. 3.4; for snapshot RAIM, S = R and y^T W y is the weighted sum of
squared least-squares residuals, Brown 1992].  Every test here takes W in place of S^-1.
"""

import dataclasses
import math

from gnss_ins_fusion.core.filter.distributions import chi2_isf, ncx2_cdf, norm_isf
import numpy as np
from scipy import linalg, optimize


def chi2_threshold(dof, p_fa):
    """Return the chi-square quantile exceeded with probability ``p_fa`` at ``dof`` dof."""
    return chi2_isf(p_fa, dof)


def lambda_detectable(dof, threshold, p_md):
    """
    Return the non-centrality lambda at which the test (``dof``, ``threshold``) misses.

    With probability ``p_md``: P(chi2(dof, lambda) < threshold) = p_md.
    """
    def miss(lam):
        return ncx2_cdf(threshold, dof, lam) - p_md
    hi = max(1.0, threshold)
    while miss(hi) > 0.0:
        hi *= 2.0
    return float(optimize.brentq(miss, 1e-9, hi, xtol=1e-9))


def information(S, nuisance=None):
    """
    Return (W, dof) of innovations with covariance ``S``.

    (W, dof) of innovations with covariance ``S``: S^-1 and m, or with ``nuisance`` columns G (m,
    k) eliminated W = S^-1 - S^-1 G (G^T S^-1 G)^+ G^T S^-1 and m - rank(G) (module docstring).
    All-zero columns of G (a parameter no row sees) are ignored.
    """
    S = np.asarray(S, dtype=float)
    m = S.shape[0]
    if m == 0:
        return np.zeros((0, 0)), 0
    # S^-1 by Cholesky solves against I (S is symmetric positive definite)
    s_inv = linalg.cho_solve(linalg.cho_factor(S, lower=True), np.eye(len(S)))
    s_inv = 0.5 * (s_inv + s_inv.T)
    if nuisance is None:
        return s_inv, m
    G = np.asarray(nuisance, dtype=float).reshape(m, -1)
    G = G[:, np.abs(G).sum(axis=0) > 0.0]
    if G.shape[1] == 0:
        return s_inv, m
    sg = s_inv @ G
    normal = G.T @ sg
    rank = int(np.linalg.matrix_rank(normal))
    W = s_inv - sg @ np.linalg.pinv(normal, hermitian=True) @ sg.T
    return 0.5 * (W + W.T), m - rank


def group_statistic(y, s_inv, rows):
    """
    Return the test statistic T_E of the rows of group E, with its dof.

    T_E = y^T W E (E^T W E)^+ E^T W y (W = S^-1, or the information with nuisance parameters
    eliminated); dof = rank(E^T W E).
    """
    g = s_inv @ y
    sub = s_inv[np.ix_(rows, rows)]
    sol, _, rank, _ = np.linalg.lstsq(sub, g[rows], rcond=1e-10)
    return float(g[rows] @ sol), int(rank)


def w_test(y, S, nuisance=None):
    """
    Return Baarda's normalised innovations w_i = (W y)_i / sqrt(W_ii).

    Each N(0, 1) without a fault (NaN for a row the nuisance parameters absorb entirely).
    """
    W, _ = information(S, nuisance)
    d = np.diag(W)
    with np.errstate(invalid='ignore', divide='ignore'):
        return np.where(d > 1e-12 * max(d.max(), 1e-300), (W @ y) / np.sqrt(d), np.nan)


@dataclasses.dataclass
class FdeResult:
    """
    The outcome of one epoch of the global test and exclusion.

    The outcome of one epoch: ``status`` 'ok' (passed as is), 'excluded' (passed after excluding
    ``excluded``), or 'alert' (failed, or the exclusion limit was reached);
    ``nis``/``dof``/``threshold`` of the last global test; ``kept`` the rows still used;
    ``statistics`` T_E per group at the first test.
    """

    status: str
    nis: float
    dof: int
    threshold: float
    kept: np.ndarray
    excluded: list
    statistics: dict


def detect_exclude(y, S, groups, p_fa, max_exclusions=1, nuisance=None):
    """
    Global test, then iterative exclusion of the worst group (module docstring).

    Parameters
    ----------
    y : (m,)
        Innovations.
    S : (m, m)
        Their covariance.
    groups : dict
        Name -> row indices (e.g. a satellite's code and rate rows).
    p_fa : float
        False-alarm probability of the global test.
    max_exclusions : int
        Groups that may be excluded in one epoch.
    nuisance : (m, k) or None
        Columns of parameters with no prior (see `information`).

    """
    y = np.asarray(y, dtype=float)
    S = np.asarray(S, dtype=float)
    G = None if nuisance is None else np.asarray(nuisance, dtype=float).reshape(len(y), -1)
    keep = np.arange(len(y))
    excluded = []
    first = None
    while True:
        ys = y[keep]
        s_inv, dof = information(S[np.ix_(keep, keep)], None if G is None else G[keep])
        nis = float(ys @ s_inv @ ys)
        thr = chi2_threshold(dof, p_fa) if dof > 0 else math.inf
        local = {}
        pos = {k: i for i, k in enumerate(keep)}
        for name, rows in groups.items():
            if name in excluded:
                continue
            r = [pos[k] for k in rows if k in pos]
            if r and len(r) < dof:
                t, rank = group_statistic(ys, s_inv, r)
                if rank > 0:
                    local[name] = (t, rank)
        if first is None:
            first = {k: v[0] for k, v in local.items()}
        if nis <= thr:
            return FdeResult('excluded' if excluded else 'ok', nis, dof, thr, keep,
                             excluded, first)
        if len(excluded) >= max_exclusions or not local:
            return FdeResult('alert', nis, dof, thr, keep, excluded, first)
        # the group whose statistic stands out most against its own chi-square law (its
        # Wilson-Hilferty normal score: comparable across dof, no underflow of tail sizes)
        worst = max(local, key=lambda k: _wilson_hilferty(*local[k]))
        excluded.append(worst)
        drop = set(groups[worst])
        keep = np.array([k for k in keep if k not in drop], dtype=int)


def _wilson_hilferty(t, dof):
    """
    Return the normal score of a chi-square(dof) value t [Wilson & Hilferty 1931].

    ((t/k)^(1/3) - (1 - 2/(9k))) / sqrt(2/(9k)).
    """
    c = 2.0 / (9.0 * dof)
    return ((t / dof) ** (1.0 / 3.0) - (1.0 - c)) / math.sqrt(c)


def protection_level(S, k_pos, groups, p_fa, p_md, p_ff, cov_pos, nuisance=None):
    """
    (HPL, VPL) [m] of one epoch (module docstring).

    ``k_pos``: (3, m) the position rows of the gain K (NED); ``cov_pos``: (3, 3) the
    position covariance after the update; ``p_ff``: the integrity risk given to the
    fault-free case (its Gaussian tail sets the fault-free term); ``nuisance``: as in
    `detect_exclude` (``k_pos`` is then the gain of the estimate with them eliminated).
    A group the test cannot see at all (E^T W E singular: e.g. the only satellite of a
    system, whose bias its inter-system clock absorbs) is skipped only when it cannot move
    the position either.
    """
    s_inv, dof = information(S, nuisance)
    if dof <= 0:
        return math.inf, math.inf
    thr = chi2_threshold(dof, p_fa)
    lam = lambda_detectable(dof, thr, p_md)
    slope_h = slope_v = 0.0
    for rows in groups.values():
        rows = list(rows)
        if not rows:
            continue
        sub = s_inv[np.ix_(rows, rows)]
        # the fault direction within the group that the test sees least: the smallest
        # eigenvalue of E^T W E gives the largest undetected bias for lambda_det
        w, v = np.linalg.eigh(sub)
        kb = k_pos[:, rows] @ v[:, 0]
        if w[0] <= 1e-12 * max(w[-1], 1e-300):
            if np.abs(kb).max() > 1e-9:
                return math.inf, math.inf        # an unseen bias that moves the position
            continue
        e = kb * math.sqrt(lam / w[0])
        slope_h = max(slope_h, math.hypot(e[0], e[1]))
        slope_v = max(slope_v, abs(e[2]))
    # fault-free: the horizontal error's major axis and the vertical, at p_ff (two-sided)
    k_ff = norm_isf(p_ff / 2.0)
    ch = np.asarray(cov_pos, dtype=float)
    major = math.sqrt(max(np.linalg.eigvalsh(ch[:2, :2]).max(), 0.0))
    return slope_h + k_ff * major, slope_v + k_ff * math.sqrt(max(ch[2, 2], 0.0))


class RampDetector:
    """
    Slow-ramp detection by windowed averages of each group's normalised innovations.

    Slow-ramp detection by windowed averages of each group's normalised innovations [AIME: Diesel &
    Dunn, "GPS/IRS AIME: calculation of thresholds and protection radius using chi-square methods",
    ION GPS 1995]: over each window of ``windows`` [s], the mean of a satellite's k normalised
    innovations w (N(0, 1) without a fault) is tested as mean^2 / var(mean), chi-square with 1 dof,
    at ``p_fa``; a ramp moves the mean long before one epoch's innovation stands out.

    A filter's innovations are white only when its measurement errors are; slowly varying
    errors (multipath, the atmosphere models') make w a white part plus a share ``a``
    (``correlated_share``) of first-order Gauss-Markov noise with correlation time tau
    (``correlation_time`` [s]; 0: white): corr(w_i, w_j) = a exp(-|t_i - t_j| / tau) for
    i != j, and the mean of k of them has the variance (1/k^2) sum_ij corr(w_i, w_j) [Brown
    & Hwang, sec. 2.13], larger than 1/k: without it the windowed test false-alarms.  (On
    the simulator the normalised innovations' autocorrelation is 0.47 at 1 s and 0.24 at
    20 s, 0.14 at 30 s: a = 0.5, tau = 30 s.)
    """

    def __init__(self, windows=(30.0, 60.0), p_fa=1e-5, correlation_time=0.0,
                 correlated_share=1.0):
        self.windows = tuple(windows)
        self.p_fa = p_fa
        self.tau = float(correlation_time)
        self.share = float(correlated_share)
        self.threshold = chi2_threshold(1, p_fa)
        self._hist = {}              # group -> list of (t, normalised innovation)

    def mean_variance(self, times):
        """Variance of the mean of unit-variance samples at ``times`` [s] (the model above)."""
        k = len(times)
        if self.tau <= 0.0 or self.share <= 0.0 or k < 2:
            return 1.0 / k
        t = np.asarray(times, dtype=float)
        corr = self.share * np.exp(-np.abs(t[:, None] - t[None, :]) / self.tau)
        np.fill_diagonal(corr, 1.0)
        return float(corr.sum()) / (k * k)

    def update(self, t, w_by_group):
        """
        Add this epoch's normalised innovations {group: w} and test.

        Return {group: (window [s], statistic, threshold)} for the flagged groups.
        """
        horizon = max(self.windows)
        flagged = {}
        for g, w in w_by_group.items():
            h = self._hist.setdefault(g, [])
            h.append((t, float(w)))
            while h and h[0][0] < t - horizon:
                h.pop(0)
        for g in list(self._hist):
            h = self._hist[g]
            if h and h[-1][0] < t - horizon:
                del self._hist[g]
                continue
            for win in self.windows:
                sel = [(tw, w) for tw, w in h if tw > t - win]
                if len(sel) < 5:
                    continue
                times, vals = zip(*sel)
                stat = float(np.mean(vals)) ** 2 / self.mean_variance(times)
                if stat > self.threshold:
                    flagged[g] = (win, stat, self.threshold)
                    break
        return flagged

    def reset(self, group=None):
        if group is None:
            self._hist.clear()
        else:
            self._hist.pop(group, None)
