"""Noise terms read off an Allan deviation curve, and their mapping to the filter's model.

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
with steady-state sigma_b and correlation time T_b).  A Gauss-Markov process's Allan deviation
has a single hump, 0.6174 sigma_b at tau = 1.8926 T_b (`sim.static_imu.gm_avar`, maximised
numerically).  The filter's process is placed with that hump on the measured floor:

    sigma_b = sigma_min / 0.6174  (= 1.0755 B),    T_b = tau_min / 1.8926

so that the model's Allan deviation touches the measured one at its minimum and stays at or
below it for shorter clusters, where white noise dominates.  Rate random walk has no separate
state: over tau << T_b the Gauss-Markov rises as K = sigma_b sqrt(2 / T_b), which the report
gives beside the measured K.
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


@dataclasses.dataclass
class Fit:
    """value in SI units (rate * sqrt(s) for N, rate for B, rate / sqrt(s) for K), NaN when
    not found; rel_error: relative 1-sigma error; tau_range (lo, hi) [s] of the fit."""

    value: float
    rel_error: float
    tau_range: tuple

    @property
    def found(self):
        return math.isfinite(self.value)


NOT_FOUND = Fit(math.nan, math.nan, (math.nan, math.nan))


@dataclasses.dataclass
class AxisFit:
    """The fits of one axis, the minimum's (tau, sigma), and warnings (text)."""

    white: Fit
    bias_instability: Fit
    rate_random_walk: Fit
    tau_min: float
    sigma_min: float
    warnings: list


def local_slopes(tau, adev):
    """d log sigma / d log tau at each tau, over +-2 neighbours (smooths the long-tau noise)."""
    lt, la = np.log(tau), np.log(adev)
    n = len(tau)
    out = np.full(n, np.nan)
    for i in range(n):
        lo, hi = max(0, i - 2), min(n, i + 3)
        if hi - lo >= 2:
            out[i] = np.polyfit(lt[lo:hi], la[lo:hi], 1)[0]
    return out


def _run_around(mask, start):
    """The contiguous run of True in ``mask`` that contains index ``start``."""
    lo = hi = start
    while lo > 0 and mask[lo - 1]:
        lo -= 1
    while hi < len(mask) - 1 and mask[hi + 1]:
        hi += 1
    return lo, hi


def fit_white(tau, adev, rel, slopes):
    """N of the slope -1/2 line: sigma sqrt(tau) averaged in log over the run of slope
    -1/2 +- SLOPE_TOL (tau <= MAX_WHITE_TAU) nearest to tau = 1 s."""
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
    """Weighted non-negative least squares of AVAR = N^2 / tau + C + K^2 tau / 3 over
    tau[lo:] where rel <= MAX_REL_ERROR: the white, flicker-floor and rate-random-walk terms
    of the curve added as variances [IEEE Std 952-1997, Eq. C.12 (the terms are independent);
    the regression of El-Sheimy et al. 2008, Sec. III].  Weights 1 / (2 rel AVAR_model), the
    model's own AVAR (weighting by the measured one favours points that came out low),
    re-solved three times.  Returns (N^2, C, K^2, index array used)."""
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
    """`AxisFit` of one axis' curve (tau, adev, rel from `core.allan.AllanResult`).

    N: the slope -1/2 line (`fit_white`).  B: the flat floor of the fitted model
    (`fit_model`), B = sqrt(C) / 0.664; its error is the curve's at the model's minimum.  K:
    the model's +1/2 term, reported when visible, that is when at the longest usable tau it
    lifts the curve above the floor by more than twice its error there.  tau_min: where the floor
    ends, tau = 3 C / K^2 with K visible, else the longest usable tau."""
    warnings = []
    slopes = local_slopes(tau, adev)
    white = fit_white(tau, adev, rel, slopes)
    if not white.found:
        warnings.append('no slope -1/2 region at tau <= 10 s: random walk not found')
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
        warnings.append(
            f'too short for the bias instability: at tau = {t_hi:.3g} s, the longest cluster '
            f'with a {100 * MAX_REL_ERROR:.0f} % error or better in {duration:.0f} s of data, '
            f'white noise still dominates the Allan deviation, which has not reached its floor; '
            f'the figure is an upper bound (record 10 times the tau where it flattens)')
        c = max(c, n2 / t_hi)        # the floor is at most what is left at the end
    i_near = int(idx[np.argmin(np.abs(np.log(tau[idx] / tau_min)))])
    sigma_min = math.sqrt(c)
    bi = Fit(sigma_min / BI_FACTOR, float(rel[i_near]), (t_lo, t_hi))
    return AxisFit(white, bi, rrw, tau_min, sigma_min, warnings)


def gauss_markov(axis_fit):
    """(sigma_b, T_b) of the filter's Gauss-Markov bias for one axis (module docstring)."""
    if not math.isfinite(axis_fit.sigma_min):
        return math.nan, math.nan
    return axis_fit.sigma_min / GM_PEAK, axis_fit.tau_min / GM_PEAK_TAU
