"""The correlated share of the fix errors against the GNSS velocity (`core.filter.fix_share`)."""

import math

from gnss_ins_fusion.core.aiding.gnss import GnssPosition, GnssVelocity
from gnss_ins_fusion.core.filter import fix_share, whiteness
from gnss_ins_fusion.core.filter.fix_share import FixShare
from gnss_ins_fusion.core.filter.whiteness import FixCorrelation, FixCorrelationConfig
from gnss_ins_fusion.core.nav import earth
from gnss_ins_fusion.core.params import defaults
import numpy as np
import pytest

TAU = 60.0
LAT0, LON0, H0 = math.radians(47.0), math.radians(8.0), 400.0


def _feed(seed, rate, sigma_white, sigma_gm, marginal, duration, sigma_vel=0.1,
          velocity=True, vel_from_fixes=False):
    """Drive a 300 m circle at 15 m/s; return (FixShare, [(t, share)] every 10 s)."""
    rng = np.random.default_rng(seed)
    t = np.arange(0.0, duration, 1.0 / rate)
    w = 0.05
    pos = np.stack([300 * np.sin(w * t), 300 * (1 - np.cos(w * t)), 0 * t], 1)
    vel = np.stack([300 * w * np.cos(w * t), 300 * w * np.sin(w * t), 0 * t], 1)
    a = math.exp(-1.0 / rate / TAU)
    b = np.zeros((t.size, 3))
    b[0] = rng.standard_normal(3)
    for k in range(1, t.size):
        b[k] = a * b[k - 1] + math.sqrt(1 - a * a) * rng.standard_normal(3)
    err = sigma_white * rng.standard_normal((t.size, 3)) + sigma_gm * b
    R = (sigma_white ** 2 + (sigma_gm ** 2 if marginal else 0.0)) * np.eye(3)
    est = FixShare(TAU, 600.0, 10.0, 0.2, 0.1, 0.5)
    history = []
    for k in range(t.size):
        lat, lon, h = earth.ned_to_lla(pos[k] + err[k], LAT0, LON0, H0)
        est.add(GnssPosition(t[k], lat, lon, h, R))
        if velocity:
            v = ((pos[k] + err[k] - pos[k - 1] - err[k - 1]) * rate if vel_from_fixes and k
                 else vel[k] + sigma_vel * rng.standard_normal(3))
            est.add(GnssVelocity(t[k], v, (4.2 ** 2 if vel_from_fixes else sigma_vel ** 2)
                                 * np.eye(3)))
        if k % int(10 * rate) == 0:
            history.append((t[k], est.share))
    return est, history


@pytest.mark.parametrize('seed', [0, 1, 2])
def test_white_fixes_bring_the_share_to_zero_within_a_minute(seed):
    est, history = _feed(seed, 5.0, 1.5, 0.0, False, 120.0)
    # the prior's at first (white with probability 0.5, else about 0.2: 0.066), then what
    # the fixes show: white (measured: below 0.015 from 60 s, white with probability 0.99)
    assert history[0][1] == pytest.approx(est.prior_use) and 0.05 < est.prior_use < 0.08
    assert 0.08 < est.prior_mean < 0.12
    assert all(s < 0.05 for t, s in history if t >= 60.0)
    assert est.shown_white and not est.found and est.estimate < 0.02
    assert est.white == pytest.approx(1.0, abs=0.05)


def test_a_slow_fix_error_is_measured_and_kept_and_white_fixes_pay_little():
    # 1 Hz, 2 m white + 1 m Gauss-Markov (60 s) with the marginal covariance: B = 0.2, A =
    # 0.8, against the same fixes white, over 400 s. Measured over 6 seeds: the posterior
    # means 0.11-0.23 (mean 0.18), white with probability at most 0.31, shares in use
    # 0.09-0.22; white 0.003-0.031, white with probability at least 0.82, shares 0.001-0.018,
    # the share's mean over the run 0.016-0.079 (the variogram estimator before: two of
    # the six slow seeds taken as white, share 0; a white seed at 0.10 after 400 s, means
    # over the run 0.036-0.154)
    slow = [_feed(seed, 1.0, 2.0, 1.0, True, 400.0) for seed in range(6)]
    white = [_feed(seed, 1.0, 2.0, 0.0, False, 400.0) for seed in range(6)]
    assert np.mean([e.estimate for e, _ in slow]) == pytest.approx(0.2, abs=0.05)
    assert all(e.share > 0.08 and e.p_white < 0.5 for e, _ in slow)
    assert np.mean([e.white for e, _ in slow]) == pytest.approx(0.8, abs=0.05)
    assert np.mean([e.white for e, _ in white]) == pytest.approx(1.0, abs=0.05)
    assert all(e.share < 0.03 and e.p_white > 0.8 for e, _ in white)
    assert np.mean([np.mean([s for _, s in h]) for _, h in white]) < 0.05


def test_the_likelihood_prefers_the_share_the_fixes_have():
    # 1 Hz over 600 s, 1 m white + 1.5 m Gauss-Markov, white-part covariance: B = 2.25 of R
    # beyond the grid, the largest share wins; and 2 m white alone: share 0 wins
    est, _ = _feed(3, 1.0, 1.0, 1.5, False, 600.0)
    assert np.argmax(est.log_l) == est.grid.size - 1 and est.found
    est, _ = _feed(3, 1.0, 2.0, 0.0, False, 600.0)
    assert np.argmax(est.log_l) == 0 and est.shown_white


def test_no_usable_velocity_takes_the_fixes_as_reported():
    est, history = _feed(0, 1.0, 2.0, 1.0, False, 200.0, velocity=False)
    assert est.share == 0.0 and not est.informative and not est.found
    assert 'not measured' in est.values()['gnss_pos_gm_share']
    # a velocity from fix differences (4.2 m/s sigma) integrates to more than a fix's noise
    est, history = _feed(0, 1.0, 3.0, 0.0, False, 200.0, vel_from_fixes=True)
    assert not est.informative and all(s == 0.0 for _, s in history)
    # fixes alone for ten windows: those waiting for a velocity stay within the window
    est = FixShare(TAU, 60.0, 10.0, 0.2, 0.1, 0.5)
    for t in range(600):
        est.add(GnssPosition(float(t), LAT0, LON0, H0, 4.0))
    assert len(est.pending) == len(est.fixes) == 60


def _correlation(states='adapt'):
    return FixCorrelation(FixCorrelationConfig.from_params(
        dict(defaults(), **{'fixcorr.states': states})))


def test_correlated_innovations_with_white_fixes_do_not_blame_the_fixes():
    # the innovations fail the whiteness test (the INS's own unmodelled error, as on the
    # real car with white fixes), the fixes against the velocity are white
    fc = _correlation()
    fc.q_ratio, fc.rho1 = 3.0, 0.3
    fs = fc.fix_share
    fs.informative, fs.n_used, fs.estimate, fs.p_white = True, 300, 0.01, 0.99
    assert fc.correlated and fc.fix_share.shown_white
    assert fc.warning == whiteness.INNOVATIONS_CORRELATED
    assert 'errors correlated' not in fc.warning
    # the fixes shown correlated and taken as white: the fixes are named
    fs.estimate, fs.p_white = 0.2, 0.001
    assert fc.fix_share.found and fc.warning == whiteness.FIXES_CORRELATED
    # modelled by the states: no claim about the fixes
    fc.modelled = True
    assert fc.warning == whiteness.INNOVATIONS_CORRELATED
    fc.q_ratio = 0.5
    assert fc.warning is None


def test_default_adapts_and_the_estimator_outlives_an_engine_reset():
    from gnss_ins_fusion.core.config import engine_config
    from gnss_ins_fusion.core.engine.ins_engine import InsEngine
    eng = InsEngine(engine_config({}))
    assert eng.cfg.fixcorr.states == 'adapt' and eng.idx.GPOS is not None
    fs = eng.fix_correlation.fix_share
    assert eng.fix_error.estimator is fs
    fs.share = 0.13
    eng.reset('test')
    assert eng.fix_correlation.fix_share is fs and eng.fix_error.share == 0.13


SPACING = fix_share.FIX_SPACING
FILTER = FixShare._filter


def _steps(monkeypatch, spacing, rate, sigma_gm):
    """Return (FixShare, the fixes of each filter step) of a feed, groups of ``spacing``."""
    monkeypatch.setattr(fix_share, 'FIX_SPACING', spacing)
    steps = []
    step = FILTER
    monkeypatch.setattr(FixShare, '_filter', lambda self, *a: (steps.append(a[0][2]),
                                                               step(self, *a)))
    est, _ = _feed(3, rate, 1.5, sigma_gm, True, 120.0)
    return est, steps


@pytest.mark.parametrize('rate', [1.0, 2.0])
def test_groups_of_fixes_leave_fixes_at_two_hz_or_slower_as_they_were(monkeypatch, rate):
    # every fix its own group: bit for bit the filters stepping on every fix (spacing 0)
    one, steps = _steps(monkeypatch, 0.0, rate, 1.0)
    grouped, steps_grouped = _steps(monkeypatch, SPACING, rate, 1.0)
    assert set(steps) == set(steps_grouped) == {1}
    np.testing.assert_array_equal(grouped.log_l, one.log_l)
    assert (grouped.estimate, grouped.white, grouped.share, grouped.n_used) == (
        one.estimate, one.white, one.share, one.n_used)


@pytest.mark.parametrize('sigma_gm', [0.0, 1.0])
def test_ten_hz_fixes_step_the_filters_on_groups_of_five_and_tell_the_same(
        monkeypatch, sigma_gm):
    # measured (seed 3, 120 s): white 0.0004 per fix vs 0.0003 grouped, Gauss-Markov share
    # 0.31 (marginal R): 0.254 vs 0.246; the white share 1.023 / 0.711 both ways
    one, _ = _steps(monkeypatch, 0.0, 10.0, sigma_gm)
    grouped, steps = _steps(monkeypatch, SPACING, 10.0, sigma_gm)
    assert steps[0] == 1 and set(steps[1:-1]) == {5} and len(steps) < 0.21 * one.n_used
    # every fix counted but those of the last group, still open (at most four)
    assert sum(steps) == grouped.n_used + 1 and one.n_used - 4 <= grouped.n_used <= one.n_used
    assert grouped.estimate == pytest.approx(one.estimate, abs=0.03)
    assert grouped.white == pytest.approx(one.white, abs=1e-3)
    assert grouped.shown_white == one.shown_white and grouped.found == one.found
