"""
Noise terms read off an Allan deviation curve, and their mapping to the filter's model.

Asymptotes of the Allan deviation sigma(tau) of a rate sensor [IEEE Std 952-1997, Annex C.1;
El-Sheimy et al., IEEE Trans. Instrum. Meas. 57(1), 2008, Table 1]:

- white rate noise (angle / velocity random walk) N:   sigma = N / sqrt(tau)   (slope -1/2),
  N read off the fitted line at tau = 1 s, with the curve's error there;
- bias instability B (flicker floor):                   sigma = 0.664 B        (slope 0),
  B = sigma_min / 0.664 at the flat minimum, the minimum taken from a fit of the three terms
  (`fit_model`) so that it is neither pulled down by the scatter of the long clusters nor up
  by the white noise still left at the minimum's tau;
- rate random walk K:                                   sigma = K sqrt(tau / 3) (slope +1/2),
  K read off the fitted line at tau = 3 s.

Each figure carries the fit's tau range and the relative 1-sigma error of the Allan deviation
it rests on (`core.allan`: 1 / sqrt(2 K) for K clusters; neighbouring taus are strongly
correlated, so a fit over many of them is not much better than its best point, and that point's
error is the one reported).

Mapping to the filter (`core.imu_grades`: bias = turn-on constant + first-order Gauss-Markov
with steady-state sigma_b and correlation time T_b).  The filter's process is fitted to the
curve itself (`fit_gauss_markov`): white noise from the -1/2 line plus the Gauss-Markov
(sigma_b, T_b) whose sum is closest to the measured Allan deviation, in relative terms, over
the analysed taus.  A Gauss-Markov process's Allan deviation has a single hump, 0.6174
sigma_b at tau = 1.8926 T_b (`gm_avar`, maximised numerically), so a floor alone is no
mapping: where the hump sits decides how the filter's bias wanders between GNSS fixes, and
placing it on the floor's last point (sigma_min / 0.6174, tau_min / 1.8926) left the model
far below a flicker floor at the tens of seconds an outage lasts, and gave a Gauss-Markov IMU
correlation times of seconds instead of its own.
"""

import dataclasses
import math

import numpy as np

BI_FACTOR = 0.664            # flicker floor / B [IEEE Std 952-1997, C.1.3]
GM_PEAK = 0.6174             # Gauss-Markov Allan-deviation maximum / sigma_b
GM_PEAK_TAU = 1.8926         # ... at tau / T_b
SLOPE_TOL = 0.15             # a local log-log slope within this of -1/2 or +1/2 counts
MAX_REL_ERROR = 0.35         # the model is fitted where the relative error is at most this
MAX_WHITE_TAU = 10.0         # [s] the random-walk line is fitted at tau at most this


def gm_avar(tau, sigma, corr_time):
    """
    Return the Allan variance of a first-order Gauss-Markov rate process.

    The process has steady-state std sigma and correlation time T:
    AVAR = sigma^2 (2u - 3 + 4 e^-u - e^-2u) / u^2, u = tau / T.

    From the structure function of its integral, D(s) = 2 sigma^2 T^2 (s/T - 1 + e^-s/T),
    and AVAR(tau) = (4 D(tau) - D(2 tau)) / (2 tau^2) [IEEE Std 952-1997, Annex C.1.6].
    """
    u = np.asarray(tau, dtype=float) / corr_time
    small = u < 1e-2
    us = np.where(small, 1.0, u)
    f = (2.0 * us - 3.0 + 4.0 * np.exp(-us) - np.exp(-2.0 * us)) / (us * us)
    # series for u -> 0 (the closed form cancels there): 2u/3 - u^2/2 + 7u^3/30 - u^4/12;
    # its first term is a rate random walk, K = sigma sqrt(2/T)
    f = np.where(small, u * (2.0 / 3.0 + u * (-0.5 + u * (7.0 / 30.0 - u / 12.0))), f)
    return sigma * sigma * f


@dataclasses.dataclass
class Fit:
    """
    One fitted noise coefficient with its error and the tau range it came from.

    value in SI units (rate * sqrt(s) for N, rate for B, rate / sqrt(s) for K), NaN when
    not found; rel_error: relative 1-sigma error; tau_range (lo, hi) [s] of the fit.
    """

    value: float
    rel_error: float
    tau_range: tuple

    @property
    def found(self):
        return math.isfinite(self.value)


NOT_FOUND = Fit(math.nan, math.nan, (math.nan, math.nan))


@dataclasses.dataclass
class AxisFit:
    """
    The noise fits of one axis.

    The fits of one axis, the floor's (tau_min, sigma_min), the filter's Gauss-Markov bias
    (gm_sigma [rate], gm_corr_time [s], gm_at_bound: T_b hit the top of its search range, so
    it is a lower bound) and warnings (text).
    """

    white: Fit
    bias_instability: Fit
    rate_random_walk: Fit
    tau_min: float
    sigma_min: float
    warnings: list
    gm_sigma: float = math.nan
    gm_corr_time: float = math.nan
    gm_at_bound: bool = False


def local_slopes(tau, adev):
    """Return d log sigma / d log tau at each tau, over +-2 neighbours (smooths long-tau noise)."""
    lt, la = np.log(tau), np.log(adev)
    n = len(tau)
    out = np.full(n, np.nan)
    for i in range(n):
        lo, hi = max(0, i - 2), min(n, i + 3)
        if hi - lo >= 2:
            out[i] = np.polyfit(lt[lo:hi], la[lo:hi], 1)[0]
    return out


def _run_around(mask, start):
    """Return the contiguous run of True in ``mask`` that contains index ``start``."""
    lo = hi = start
    while lo > 0 and mask[lo - 1]:
        lo -= 1
    while hi < len(mask) - 1 and mask[hi + 1]:
        hi += 1
    return lo, hi


def fit_white(tau, adev, rel, slopes):
    """
    Fit N, the coefficient of the slope -1/2 line.

    N is sigma sqrt(tau) averaged in log over the run of slope -1/2 +- SLOPE_TOL
    (tau <= MAX_WHITE_TAU) nearest to tau = 1 s.
    """
    ok = (np.abs(slopes + 0.5) <= SLOPE_TOL) & (tau <= MAX_WHITE_TAU)
    if not ok.any():
        return NOT_FOUND
    near = np.flatnonzero(ok)[np.argmin(np.abs(np.log(tau[ok])))]
    lo, hi = _run_around(ok, near)
    sel = slice(lo, hi + 1)
    # sigma = N tau^-1/2  =>  log N = log sigma + log(tau) / 2, weighted by 1 / rel^2
    w = 1.0 / rel[sel] ** 2
    log_n = np.sum(w * (np.log(adev[sel]) + 0.5 * np.log(tau[sel]))) / np.sum(w)
    # its error: the curve's at the tau nearest 1 s in the range (where N is read)
    i_one = lo + int(np.argmin(np.abs(np.log(tau[sel]))))
    return Fit(math.exp(log_n), float(rel[i_one]), (float(tau[lo]), float(tau[hi])))


def fit_model(tau, adev, rel, lo):
    """
    Fit the white, flicker-floor and rate-random-walk terms by weighted least squares.

    Weighted non-negative least squares of AVAR = N^2 / tau + C + K^2 tau / 3 over
    tau[lo:] where rel <= MAX_REL_ERROR: the white, flicker-floor and rate-random-walk terms
    of the curve added as variances [IEEE Std 952-1997, Eq. C.12 (the terms are independent);
    the regression of El-Sheimy et al. 2008, Sec. III].  Weights 1 / (2 rel AVAR_model), the
    model's own AVAR (weighting by the measured one favours points that came out low),
    re-solved three times.  Returns (N^2, C, K^2, index array used).
    """
    from scipy.optimize import nnls
    idx = np.flatnonzero(rel <= MAX_REL_ERROR)
    idx = idx[idx >= lo]
    if len(idx) < 3:
        return None
    t, avar, r = tau[idx], adev[idx] ** 2, rel[idx]
    design = np.column_stack((1.0 / t, np.ones_like(t), t / 3.0))
    model = avar
    for _ in range(3):
        w = 1.0 / (2.0 * r * model)
        coef = nnls(design * w[:, None], avar * w)[0]
        model = np.maximum(design @ coef, 1e-300)
    return coef[0], coef[1], coef[2], idx


def fit_axis(tau, adev, rel, duration):
    """
    `AxisFit` of one axis' curve (tau, adev, rel from `core.allan.AllanResult`).

    N: the slope -1/2 line (`fit_white`).  B: the flat floor of the fitted model
    (`fit_model`), B = sqrt(C) / 0.664; its error is the curve's at the model's minimum.  K:
    the model's +1/2 term, reported when visible, that is when at the longest usable tau it
    lifts the curve above the floor by more than twice its error there.  tau_min: where the floor
    ends, tau = 3 C / K^2 with K visible, else the longest usable tau.
    """
    warnings = []
    if not np.all(np.isfinite(adev) & (adev > 0.0)):
        return AxisFit(NOT_FOUND, NOT_FOUND, NOT_FOUND, math.nan, math.nan,
                       ['no noise at some cluster times (a constant or quantised-flat '
                        'channel): no figure'])
    slopes = local_slopes(tau, adev)
    white = fit_white(tau, adev, rel, slopes)
    if not white.found:
        warnings.append('no slope -1/2 region at tau <= 10 s: random walk not found')
    elif white.tau_range[0] == white.tau_range[1]:
        warnings.append(f'random walk read off a single cluster time '
                        f'({white.tau_range[0]:.3g} s, +-{100 * white.rel_error:.0f} %)')
    lo = int(np.searchsorted(tau, white.tau_range[0])) if white.found else 0
    fit = fit_model(tau, adev, rel, lo)
    if fit is None:
        return AxisFit(white, NOT_FOUND, NOT_FOUND, math.nan, math.nan, warnings + [
            f'too short for the bias instability: fewer than 3 cluster times with an error '
            f'of {100 * MAX_REL_ERROR:.0f} % or better in {duration:.0f} s of data'])
    n2, c, k2, idx = fit
    t_lo, t_hi = float(tau[idx[0]]), float(tau[idx[-1]])
    rrw = NOT_FOUND
    # visible: at the longest usable tau the +1/2 term lifts the curve above the floor by more
    # than twice that point's relative error (else it is the scatter of the long clusters)
    # and at least 3 taus lie past the white/rate-random-walk crossing
    rel_hi = float(rel[idx[-1]])
    after = idx
    if k2 > 0.0:
        after = idx[tau[idx] >= math.sqrt(3.0 * n2 / k2)] if n2 > 0 else idx
    if k2 > 0.0 and len(after) >= 3 and \
            math.sqrt(1.0 + k2 * t_hi / 3.0 / max(c, 1e-300)) - 1.0 > 2.0 * rel_hi:
        rrw = Fit(math.sqrt(k2), float(rel[after].min()), (t_lo, t_hi))
        tau_min = min(3.0 * c / k2, t_hi) if c > 0 else math.sqrt(3.0 * n2 / k2)
    else:
        tau_min = t_hi
    if c <= 0.0 or n2 / t_hi > c:
        dominant = 'white noise still dominates' if n2 / t_hi > k2 * t_hi / 3.0 else \
            'rate random walk dominates'
        warnings.append(
            f'too short for the bias instability: at tau = {t_hi:.3g} s, the longest cluster '
            f'with a {100 * MAX_REL_ERROR:.0f} % error or better in {duration:.0f} s of data, '
            f'{dominant} and the Allan deviation shows no floor; the figure is an upper bound '
            f'(record 10 times the tau where it flattens)')
        c = max(c, n2 / t_hi)        # the floor is at most what is left at the end
    i_near = int(idx[np.argmin(np.abs(np.log(tau[idx] / tau_min)))])
    sigma_min = math.sqrt(c)
    bi = Fit(sigma_min / BI_FACTOR, float(rel[i_near]), (t_lo, t_hi))
    n2_white = white.value ** 2 if white.found else n2
    gm_sigma, gm_tau, at_bound = fit_gauss_markov(tau, adev, rel, n2_white, idx)
    if not gm_sigma > 0.0:
        # nothing above the white noise: the bias is below what the recording resolves, so
        # the filter gets the bound, the Gauss-Markov whose hump is the floor's upper bound
        # at the longest tau (never a zero process noise)
        gm_sigma, gm_tau = sigma_min / GM_PEAK, t_hi / GM_PEAK_TAU
    return AxisFit(white, bi, rrw, tau_min, sigma_min, warnings, gm_sigma, gm_tau, at_bound)


GM_GRID = 121               # correlation times searched, log-spaced
GM_T_MAX_FACTOR = 10.0       # up to this times the longest usable tau


def fit_gauss_markov(tau, adev, rel, n2, idx):
    """
    Fit the first-order Gauss-Markov bias that best matches the curve: (sigma_b, T_b, at_bound).

    The process is the one that, added to the white noise N^2 / tau, best matches the curve
    over tau[idx].

    For each T_b on a log grid from the longest usable tau / 1.8926 (the hump there: the
    filter's bias state also holds the turn-on bias, so it must not forget quickly) to
    GM_T_MAX_FACTOR times the longest usable tau, sigma_b^2 is the weighted least-squares
    solution of AVAR - N^2/tau = sigma_b^2 g(tau / T_b) (g = `gm_avar` with unit sigma;
    weights 1 / (2 rel AVAR_model), re-solved twice), and the T_b with the smallest sum of
    squared log-ratios, each over its relative error, wins.  This is the filter's own bias
    model fitted to the data, so: a Gauss-Markov IMU gets its (sigma, T) back where the hump
    is visible; a flicker floor gets the single Gauss-Markov that is closest to flat over the
    analysed taus; a curve that still rises at the end (rate random walk, or a hump beyond
    the recording) ends at the top of the grid with sigma_b^2 / T_b = K^2 / 2, which is what
    a drive shorter than T_b feels.
    """
    t, avar, r = tau[idx], adev[idx] ** 2, rel[idx]
    rest = avar - n2 / t
    best = (math.inf, math.nan, math.nan)
    # T_b no shorter than puts the hump at the longest analysed tau: the filter's one bias
    # state also carries the turn-on bias, which a short T_b would make it forget between
    # fixes (a flicker floor alone is fitted best by a T_b of seconds)
    t_low = t[-1] / GM_PEAK_TAU
    grid = np.logspace(math.log10(t_low), math.log10(GM_T_MAX_FACTOR * t[-1]), GM_GRID)
    for corr in grid:
        g = gm_avar(t, 1.0, corr)
        model = avar
        s2 = 0.0
        for _ in range(3):
            w2 = (1.0 / (2.0 * r * model)) ** 2
            s2 = max(float(np.sum(w2 * g * rest) / np.sum(w2 * g * g)), 0.0)
            model = np.maximum(n2 / t + s2 * g, 1e-300)
        cost = float(np.sum((np.log(model / avar) / (2.0 * r)) ** 2))
        if cost < best[0]:
            best = (cost, math.sqrt(s2), float(corr))
    return best[1], best[2], bool(best[2] >= grid[-1] * (1.0 - 1e-9))


def gauss_markov(axis_fit):
    """(sigma_b, T_b) of the filter's Gauss-Markov bias for one axis (`fit_gauss_markov`)."""
    return axis_fit.gm_sigma, axis_fit.gm_corr_time
