"""
Correlated GNSS position errors: a whiteness test of the fixes and an honest effective R.

Single-point fixes have time-correlated errors (multipath, the atmosphere: a Gauss-Markov
part of about 1 m over about 60 s) that the receiver's covariance does not describe as
such.  A filter that takes every fix as white averages them as independent samples: its
position covariance shrinks far below the error, which the correlated part keeps (position
NEES/3 of 7-11 on real drives), while its innovations look nearly right (the estimate
follows the slow part, the innovation sees only what is left).  Two statistics, over the
fixes of the last ``fixcorr.window`` seconds, evaluated every ``fixcorr.interval`` seconds:

Whiteness (detection) [Mehra 1970; Ljung & Box 1978]
    The normalised horizontal innovations nu_k = y_k / sqrt(S_kk) of the accepted fixes
    (north and east), their lag-j autocorrelations rho_j = sum nu_k nu_k+j / sum nu_k^2,
    j = 1..``fixcorr.lags``, and the portmanteau statistic, per axis and summed,
        Q = n (n + 2) sum_j rho_j^2 / (n - j)  ~  chi2(lags) per axis for white innovations.
    ``whiteness`` reports rho_1 and Q over its bound (false-alarm probability `P_WHITE`).

The correlated share (handling): a short-lag variogram of the open-loop residuals
    u_k = (predicted - measured)_k - C_k, C the sum of the position corrections the fixes
    made since the start (x = x_est - dx moves the position by -dx), is the fix error minus
    the INS's own drift, without the filter's tracking of the slow part.  Normalised by the
    reported sigma (u / sqrt(R)), its semivariance at lags of 1..`SHORT_LAGS` fix intervals
        gamma(L) = 1/2 E[(u(t + L) - u(t))^2] = A + B (1 - exp(-L / tau)) + drift(L) ~ A
    is the white share A of the reported variance (B (1 - exp(-L / tau)) is below 0.02 for
    B = 0.2 at 5 s, tau = ``fixcorr.time_constant`` = 60 s).  When the receiver's covariance
    is the honest marginal one (A + B = 1), what the fix-to-fix scatter lacks is the
    correlated share, B = 1 - A; it counts when above ``fixcorr.min_share`` and `MIN_T`
    standard errors (chi-square pairs: gamma sqrt(1.5 / pairs), neighbours share a fix; the
    short lags together taken as worth two independent ones).  A covariance of the white
    part alone (A = 1) shows no deficit; its correlated part grows with the lag like the
    INS's own drift (the open-loop drift of a consumer IMU at 60 s is larger than the fixes'
    1 m), so it is not learned: the whiteness test reports it.  ``fixcorr.prior_share``
    (default 0: none) is the share taken until the data tell (a share that counts, or a
    deficit MIN_T standard errors below the prior: none).

Effective R (``fixcorr.enable``): the fixes count as fewer independent samples.  A filter
with position gain g on fixes with a Gauss-Markov share B (coefficient a = exp(-dt / tau)
from one fix to the next) has, in steady state, the error variance of a filter that takes
white fixes of variance
    R_eff = R (1 + B (1 + b) / (1 - b)),   b = (1 - g) a
(the exponential smoother of an AR(1) error; b -> a, the integrated autocorrelation
(1 + a) / (1 - a), for a small gain; 1 + B, about the marginal, for a gain near 1: a filter
that takes the fix as it is), g = p / (p + R_eff) with p = H P H^T (horizontal mean),
solved by a few fixed-point steps; bounded by ``fixcorr.max_inflation``.  The factor is
kept on the fix, so that a replay of the history applies the same one.  A fix updated with
an inflated R does not drive the adaptive process noise (`core.engine.updater`): its NIS is
against a discounted R, not the spread of its innovation, and it would hold Q down.

Warning (``warning``, /diagnostics WARN): the filter is overconfident when a correlated share
is learned while the factor in use is below half the one it asks for (handling off, or at
its bound), or when the whiteness test fails with rho_1 above `RHO_WARN` while nothing is
inflated (the fixes correlated, taken as white).

Cost: a deque append and a 2 x n product per fix, two small numpy passes per interval;
nothing per IMU sample.
"""

import collections
import dataclasses
import math

from gnss_ins_fusion.core.filter.fix_share import FixShare
from gnss_ins_fusion.core.filter.gating import chi2_threshold
import numpy as np

P_WHITE = 1e-3             # false-alarm probability of the whiteness test
RHO_WARN = 0.1             # lag-1 autocorrelation of a strongly correlated sequence
MIN_T = 3.0                # standard errors the white-share deficit needs to count
SHORT_LAGS = 5             # variogram lags, in fix intervals
CLIP = 25.0                # [-] largest normalised squared difference counted (5 sigma)
FIXED_POINT_STEPS = 4
FIXES_CORRELATED = 'GNSS position errors correlated: the filter is overconfident'
INNOVATIONS_CORRELATED = 'GNSS position innovations correlated: the filter is overconfident'


@dataclasses.dataclass(frozen=True)
class FixCorrelationConfig:
    """The ``fixcorr.*`` settings (`from_params`)."""

    enable: bool
    time_constant: float
    window: float
    interval: float
    lags: int
    min_fixes: int
    min_share: float
    prior_share: float
    max_inflation: float
    states: str = 'never'             # the GPOS states (`core.filter.fix_error`)
    state_share: float = 0.2
    state_min_sigma: float = 0.3
    prior_sigma: float = 0.1          # the share's prior sigma (`core.filter.fix_share`)
    max_share: float = 0.5
    prior_white: float = 0.5          # the prior probability of white fixes (`fix_share`)

    @staticmethod
    def from_params(p):
        """Build from a merged parameter dictionary (`core.params`)."""
        return FixCorrelationConfig(
            enable=bool(p['fixcorr.enable']), time_constant=float(p['fixcorr.time_constant']),
            window=float(p['fixcorr.window']), interval=float(p['fixcorr.interval']),
            lags=int(p['fixcorr.lags']), min_fixes=int(p['fixcorr.min_fixes']),
            min_share=float(p['fixcorr.min_share']),
            prior_share=float(p['fixcorr.prior_share']),
            max_inflation=float(p['fixcorr.max_inflation']),
            states=str(p['fixcorr.states']), state_share=float(p['fixcorr.state_share']),
            state_min_sigma=float(p['fixcorr.state_min_sigma']),
            prior_sigma=float(p['fixcorr.prior_sigma']),
            max_share=float(p['fixcorr.max_share']),
            prior_white=float(p['fixcorr.prior_white']))


def portmanteau(nu, lags):
    """
    Return (rho (lags,), Q) of one sequence ``nu``: the Ljung-Box statistic (module docstring).

    (nan, nan) when the sequence is shorter than 2 lags.
    """
    nu = np.asarray(nu, dtype=float)
    n = nu.size
    if n < 2 * lags or lags < 1:
        return np.full(max(lags, 0), math.nan), math.nan
    c0 = float(nu @ nu)
    if c0 <= 0.0:
        return np.zeros(lags), 0.0
    rho = np.array([float(nu[:-j] @ nu[j:]) / c0 for j in range(1, lags + 1)])
    q = n * (n + 2.0) * float(np.sum(rho * rho / (n - np.arange(1, lags + 1))))
    return rho, q


def variogram(t, u, segment, lags):
    """
    Return (gamma (len(lags),), pairs (len(lags),)): semivariograms of ``u`` (n, m) at ``lags``.

    Pairs (i, j) of the same ``segment`` with t_j - t_i within 25 % of the lag (or half the
    median fix interval) of it, the nearest one per i; each squared difference clipped at
    `CLIP` per component.
    """
    gam, cnt = np.full(len(lags), math.nan), np.zeros(len(lags), dtype=int)
    if t.size < 3:
        return gam, cnt
    half_dt = 0.5 * float(np.median(np.diff(t)))
    for k, lag in enumerate(lags):
        j = np.searchsorted(t, t + lag)
        j = np.minimum(j, t.size - 1)
        lo = np.maximum(j - 1, 0)
        # the nearer of the two neighbours of t + lag
        pick = np.where(np.abs(t[lo] - t - lag) < np.abs(t[j] - t - lag), lo, j)
        ok = ((np.abs(t[pick] - t - lag) <= max(0.25 * lag, half_dt)) & (pick > np.arange(
            t.size)) & (segment[pick] == segment))
        if not ok.any():
            continue
        d = np.minimum((u[pick[ok]] - u[ok]) ** 2, CLIP)
        gam[k] = 0.5 * float(d.mean())
        cnt[k] = int(ok.sum())
    return gam, cnt


def inflation(share, dt, tau, p, r, max_factor):
    """Return R_eff / R (module docstring) for a share ``share``, gain from ``p`` and ``r``."""
    if not share > 0.0 or not dt > 0.0:
        return 1.0
    a = math.exp(-dt / tau)
    f = 1.0
    for _ in range(FIXED_POINT_STEPS):
        g = p / (p + f * r) if p + f * r > 0.0 else 1.0
        b = (1.0 - g) * a
        f = min(1.0 + share * (1.0 + b) / (1.0 - b), max_factor)
    return f


class FixCorrelation:
    """Whiteness test, correlated share and effective R of the position fixes (module doc)."""

    __slots__ = ('cfg', 'buf', 'corr', 'segment', 't_eval', 't_last', 'share', 'share_se',
                 'white', 'rho1', 'q_ratio', 'n_used', 'factor', 'needed', 'breaks_seen',
                 'p_last', 'r_last', 'modelled', 'fix_share')

    def __init__(self, cfg):
        self.cfg = cfg                  # `FixCorrelationConfig`
        self.buf = collections.deque()  # (t, segment, u_n, u_e, nu_n, nu_e)
        self.corr = [0.0, 0.0]          # [m] sum of the north, east corrections injected
        self.segment = 0                # open-loop track pieces (a reset, a replay: a break)
        self.share = cfg.prior_share    # Gauss-Markov share B of the reported variance
        self.share_se = math.nan
        self.white = math.nan
        self.t_last = None              # time of the last fix added
        self.breaks_seen = 0
        self.modelled = False           # the last fix's slow error carried by GPOS states
        # the fixes against the GNSS velocity: kept over resets (`core.filter.fix_share`)
        self.fix_share = FixShare.from_config(cfg)
        self.reset()

    def reset(self):
        """Forget the fixes (an engine reset); the learned share is kept (the receiver's)."""
        self.buf.clear()
        self.segment += 1
        self.t_eval = -math.inf
        self.t_last = None
        self.rho1 = self.q_ratio = math.nan
        self.n_used = 0
        self.factor = self.needed = 1.0
        self.p_last, self.r_last = 0.0, 1.0     # H P H^T and R (horizontal) at the last fix

    def effective_r(self, meas, H, P, R):
        """Return the R to update with: R x the factor (module docstring), kept on ``meas``."""
        kept = getattr(meas, 'r_inflation', None)
        # (this object, factor): a fix fed to another engine too gets its own factor there
        f = kept[1] if kept is not None and kept[0] is self else None
        if f is None:
            f = 1.0
            # a fix whose slow error the GPOS states carry is not inflated (`fix_error`)
            self.modelled = bool(getattr(meas, 'fix_error_share', None))
            if self.share > 0.0 and self.t_last is not None and not self.modelled:
                hp = H[:2] @ P @ H[:2].T
                self.p_last = 0.5 * float(hp[0, 0] + hp[1, 1])
                self.r_last = 0.5 * float(R[0, 0] + R[1, 1])
                dt, tau = meas.time - self.t_last, self.cfg.time_constant
                self.needed = inflation(self.share, dt, tau, self.p_last, self.r_last,
                                        math.inf)
                if self.cfg.enable:
                    f = min(self.needed, self.cfg.max_inflation)
            meas.r_inflation = (self, f)
        self.factor = f
        return R * f if f != 1.0 else R

    def add(self, rec, R, dx, pos, breaks):
        """
        Take in a new fix's record, before its correction ``dx`` (None: rejected) is injected.

        ``R`` the reported covariance, ``pos`` the position slice of dx, ``breaks`` the
        resets so far (a break of the open-loop track).  Only accepted fixes with a
        3-dimensional innovation count; a replay of the history re-applies fixes, whose
        corrections are not counted again (the track is the first pass's).
        """
        if breaks != self.breaks_seen:
            self.breaks_seen = breaks
            self.segment += 1
        if not rec.accepted or rec.y.shape != (3,):
            return
        t = rec.time
        if self.t_last is not None and t <= self.t_last:
            self.segment += 1
        # (as Python floats: the same numbers as numpy's scalars, without their cost)
        y, S, r = rec.y.tolist(), rec.S.diagonal().tolist(), R.diagonal().tolist()
        rn, re = math.sqrt(r[0]), math.sqrt(r[1])
        buf = self.buf
        # the open-loop residual u = y - C (module docstring), then this fix's correction
        buf.append((t, self.segment, (y[0] - self.corr[0]) / rn, (y[1] - self.corr[1]) / re,
                    y[0] / math.sqrt(S[0]), y[1] / math.sqrt(S[1])))
        if dx is not None:
            # x = x_est - dx: the position moves by -dx
            self.corr[0] -= float(dx[pos.start])
            self.corr[1] -= float(dx[pos.start + 1])
        self.t_last = t
        while buf and buf[0][0] <= t - self.cfg.window:
            buf.popleft()
        if t - self.t_eval >= self.cfg.interval and len(buf) >= self.cfg.min_fixes:
            self.t_eval = t
            self._evaluate()

    def _evaluate(self):
        """Run the whiteness test and the short-lag variogram over the window (module doc)."""
        c = self.cfg
        a = np.array(self.buf)
        t, seg = a[:, 0], a[:, 1]
        last = seg == seg[-1]
        q = 0.0
        rho1 = []
        for col in (4, 5):
            rho, qa = portmanteau(a[last, col], c.lags)
            q += qa
            rho1.append(rho[0] if rho.size else math.nan)
        self.n_used = int(last.sum())
        self.rho1 = float(np.mean(rho1))
        self.q_ratio = q / chi2_threshold(2 * c.lags, P_WHITE)
        dt = float(np.median(np.diff(t))) if t.size > 1 else math.nan
        lags = tuple(dt * k for k in range(1, SHORT_LAGS + 1))
        gam, pairs = variogram(t, a[:, 2:4], seg, lags)
        ok = pairs > 0
        white = float(np.mean(gam[ok])) if ok.any() else math.nan
        # chi-square pairs, x 1.5 for neighbours sharing a fix; the short lags together worth
        # two independent ones (module docstring)
        white_se = white * math.sqrt(1.5 / max(int(pairs[0]), 1) / 2.0)
        deficit = 1.0 - white
        self.white, self.share_se = white, white_se
        if deficit > c.min_share and deficit > MIN_T * white_se:
            self.share = deficit
        elif deficit + MIN_T * white_se < c.prior_share or c.prior_share <= 0.0:
            # the data rule the prior out (or there is none)
            self.share = 0.0
        else:
            self.share = c.prior_share
        self.needed = inflation(self.share, dt, c.time_constant, self.p_last, self.r_last,
                                math.inf)

    @property
    def correlated(self):
        """Tell whether the whiteness test fails with a strong lag-1 autocorrelation."""
        return self.q_ratio > 1.0 and self.rho1 > RHO_WARN

    @property
    def found_correlated(self):
        """Tell whether either statistic finds the fixes correlated (a share, or `correlated`)."""
        return self.share > 0.0 or self.correlated

    @property
    def warning(self):
        """
        Return a fixed reason while the filter is overconfident for correlated errors.

        `FIXES_CORRELATED` only where the fixes are shown correlated and nothing handles it:
        the fixes against the GNSS velocity (`fix_share`, the INS left out), or the
        short-lag share while that test does not rule it out; innovations that fail the
        whiteness test otherwise say `INNOVATIONS_CORRELATED` (the INS's own unmodelled
        error is as slow as a fix's: the innovations cannot tell which).
        """
        fs = self.fix_share
        handled = self.modelled or self.factor >= 0.5 * self.needed
        if fs.found and not self.modelled and self.factor == 1.0:
            return FIXES_CORRELATED
        if self.share > 0.0 and not handled and not fs.shown_white:
            return FIXES_CORRELATED
        if self.correlated and self.factor == 1.0:
            return INNOVATIONS_CORRELATED
        return None

    def values(self):
        """Return the /diagnostics key/values of the two statistics (fixed keys)."""
        out = self.fix_share.values()
        if not self.n_used:
            return dict(out, gnss_pos_whiteness='not enough fixes yet')
        return dict(out, gnss_pos_whiteness=(
            f'lag-1 autocorrelation {self.rho1:.2f}, portmanteau {self.q_ratio:.2f} x its '
            f'bound over {self.n_used} fixes'), gnss_pos_white_share=f'{self.white:.3f}',
            gnss_pos_correlated_share=f'{self.share:.3f}',
            gnss_pos_r_inflation=f'{self.factor:.2f}')
