"""
Allan curve fit: white noise, bias instability, rate random walk and the Gauss-Markov map.

analysis.allan_fit on analytic curves.
"""

import decimal
import math

from gnss_ins_fusion.analysis import allan_fit
from gnss_ins_fusion.analysis.allan_fit import gm_avar
import numpy as np
import pytest
from scipy.optimize import minimize_scalar


# ---------------------------------------------------------------------------------------------
# core.allan_fit

N_ARW, B_INST = 4.36e-5, 9.7e-6        # industrial gyro: 0.15 deg/sqrt(h), 2 deg/h [rad]


def analytic_curve(n, b, k, duration, dt=0.0025, per_decade=10):
    tau = np.logspace(np.log10(dt), np.log10(duration / 2),
                      int(np.log10(duration / 2 / dt) * per_decade) + 1)
    adev = np.sqrt(n ** 2 / tau + (0.664 * b) ** 2 + k ** 2 * tau / 3.0)
    rel = 1.0 / np.sqrt(2.0 * (duration / tau - 1.0))
    return tau, adev, rel


@pytest.mark.parametrize('k_rrw', [3e-7, 1e-6])
def test_fit_axis_recovers_white_floor_and_rrw(k_rrw):
    fit = allan_fit.fit_axis(*analytic_curve(N_ARW, B_INST, k_rrw, 36000.0), 36000.0)
    assert fit.warnings == []
    assert fit.white.found and fit.bias_instability.found and fit.rate_random_walk.found
    assert fit.white.value == pytest.approx(N_ARW, rel=0.01)
    assert fit.bias_instability.value == pytest.approx(B_INST, rel=0.01)
    assert fit.rate_random_walk.value == pytest.approx(k_rrw, rel=0.01)
    assert fit.sigma_min == pytest.approx(0.664 * B_INST, rel=0.01)
    # the floor ends where the RRW term reaches it: K^2 tau / 3 = (0.664 B)^2
    assert fit.tau_min == pytest.approx(3.0 * (0.664 * B_INST) ** 2 / k_rrw ** 2, rel=0.02)
    assert fit.white.tau_range[1] <= allan_fit.MAX_WHITE_TAU
    for f in (fit.white, fit.bias_instability, fit.rate_random_walk):
        assert 0.0 < f.rel_error <= allan_fit.MAX_REL_ERROR


def test_fit_axis_without_rrw_reports_it_not_found():
    fit = allan_fit.fit_axis(*analytic_curve(N_ARW, B_INST, 0.0, 36000.0), 36000.0)
    assert not fit.rate_random_walk.found
    assert math.isnan(fit.rate_random_walk.value)
    assert fit.white.value == pytest.approx(N_ARW, rel=0.01)
    assert fit.bias_instability.value == pytest.approx(B_INST, rel=0.01)
    assert fit.tau_min == pytest.approx(fit.bias_instability.tau_range[1])
    assert fit.warnings == []


def test_fit_axis_warns_when_record_too_short():
    """60 s of a gyro whose white noise meets its floor near 46 s: the floor is not reached."""
    fit = allan_fit.fit_axis(*analytic_curve(N_ARW, B_INST, 0.0, 60.0), 60.0)
    assert any('too short' in w for w in fit.warnings)
    assert fit.white.value == pytest.approx(N_ARW, rel=0.01)
    assert fit.bias_instability.value >= B_INST          # an upper bound
    assert fit.tau_min < 60.0 / 4


def gm_curve(n, sigma, corr, duration, dt=0.0025, per_decade=10):
    """White + first-order Gauss-Markov: the filter's own model, analytic."""
    tau = np.logspace(np.log10(dt), np.log10(duration / 2),
                      int(np.log10(duration / 2 / dt) * per_decade) + 1)
    adev = np.sqrt(n ** 2 / tau + gm_avar(tau, sigma, corr))
    rel = 1.0 / np.sqrt(2.0 * (duration / tau - 1.0))
    return tau, adev, rel


def test_gauss_markov_fit_recovers_the_filters_own_model():
    """A Gauss-Markov bias whose hump lies inside a 10 h record: sigma_b and T_b back."""
    sigma, corr = 1e-5, 5000.0
    fit = allan_fit.fit_axis(*gm_curve(N_ARW, sigma, corr, 36000.0), 36000.0)
    sigma_b, t_b = allan_fit.gauss_markov(fit)
    assert sigma_b == pytest.approx(sigma, rel=0.05)
    assert t_b == pytest.approx(corr, rel=0.1)
    assert not fit.gm_at_bound


def test_gauss_markov_fit_of_a_flicker_floor_peaks_at_the_longest_tau_and_covers_it():
    """
    A flat floor keeps the Gauss-Markov long.

    Its hump no earlier than the longest analysed tau; with the white noise it does not fall
    far below the floor there.
    """
    tau, adev, rel = analytic_curve(N_ARW, B_INST, 0.0, 36000.0)
    fit = allan_fit.fit_axis(tau, adev, rel, 36000.0)
    sigma_b, t_b = allan_fit.gauss_markov(fit)
    t_hi = fit.bias_instability.tau_range[1]
    assert t_b >= t_hi / allan_fit.GM_PEAK_TAU * (1.0 - 1e-9)
    i = int(np.argmin(np.abs(tau - t_hi)))
    model = math.sqrt(N_ARW ** 2 / tau[i] + gm_avar(tau[i], sigma_b, t_b))
    assert model >= 0.9 * adev[i]
    # larger than the bias instability: its rise must reach the floor
    assert sigma_b > B_INST


def test_gauss_markov_fit_of_a_rate_random_walk_keeps_its_slope():
    """
    White + rate random walk only: T_b at the top of the range (a lower bound).

    With sigma_b^2 / T_b = K^2 / 2, the Gauss-Markov's own random walk for tau << T_b.
    """
    k = 1e-6
    fit = allan_fit.fit_axis(*analytic_curve(N_ARW, 0.0, k, 36000.0), 36000.0)
    sigma_b, t_b = allan_fit.gauss_markov(fit)
    assert fit.gm_at_bound
    assert sigma_b ** 2 / t_b == pytest.approx(k ** 2 / 2.0, rel=0.2)


def test_gauss_markov_mapping_of_a_failed_fit_is_nan():
    failed = allan_fit.AxisFit(allan_fit.NOT_FOUND, allan_fit.NOT_FOUND, allan_fit.NOT_FOUND,
                               math.nan, math.nan, [])
    assert all(math.isnan(v) for v in allan_fit.gauss_markov(failed))


def test_gm_avar_peak_is_0_6174_sigma_at_1_8926_corr_time():
    corr_time = 7.0
    res = minimize_scalar(lambda tau: -gm_avar(tau, 2.0, corr_time), bounds=(1.0, 50.0),
                          method='bounded', options={'xatol': 1e-9})
    assert res.x / corr_time == pytest.approx(allan_fit.GM_PEAK_TAU, abs=1e-4)
    assert math.sqrt(-res.fun) / 2.0 == pytest.approx(allan_fit.GM_PEAK, abs=1e-4)


def _gm_exact(u):
    """(2u - 3 + 4 e^-u - e^-2u) / u^2 in 50-digit decimal arithmetic."""
    with decimal.localcontext() as ctx:
        ctx.prec = 50
        d = decimal.Decimal(repr(float(u)))
        return float((2 * d - 3 + 4 * (-d).exp() - (-2 * d).exp()) / (d * d))


def test_gm_avar_small_u_series_matches_closed_form():
    for u in (1e-7, 1e-6, 1e-5, 5e-5, 9.9e-5, 9.9999e-5):
        assert gm_avar(u, 1.0, 1.0) == pytest.approx(_gm_exact(u), rel=1e-8)
    # continuous across the switch at u = 1e-2, and the rate random walk limit 2u/3
    below, above = gm_avar(0.99999e-2, 1.0, 1.0), gm_avar(1.00001e-2, 1.0, 1.0)
    assert above == pytest.approx(below, rel=1e-4)
    assert gm_avar(1e-6, 3.0, 1.0) == pytest.approx(9.0 * 2e-6 / 3.0, rel=1e-5)


def test_gm_avar_is_accurate_on_both_sides_of_the_series_switch():
    for u in (1.01e-4, 2e-4, 5e-4, 1e-3, 9.99e-3, 1.001e-2, 2e-2, 0.1):
        assert gm_avar(u, 1.0, 1.0) == pytest.approx(_gm_exact(u), rel=1e-6)


def test_white_noise_alone_still_gives_the_filter_a_bias_process():
    """
    Nothing above the white noise: the Gauss-Markov is the floor's upper bound.

    Never a zero process noise.
    """
    tau, adev, rel = analytic_curve(N_ARW, 0.0, 0.0, 600.0)
    fit = allan_fit.fit_axis(tau, adev, rel, 600.0)
    sigma_b, t_b = allan_fit.gauss_markov(fit)
    assert any('too short' in w for w in fit.warnings)
    assert sigma_b > 0.0 and math.isfinite(t_b) and t_b > 0.0
