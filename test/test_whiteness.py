"""Correlated GNSS position errors: whiteness test, correlated share, effective R, sim option."""

import math

from gnss_ins_fusion.core.config import engine_config
from gnss_ins_fusion.core.engine.ins_engine import InsEngine
from gnss_ins_fusion.core.filter import whiteness
from gnss_ins_fusion.core.filter.gating import chi2_threshold
from gnss_ins_fusion.core.filter.measurement import InnovationRecord
from gnss_ins_fusion.core.filter.whiteness import FixCorrelation, FixCorrelationConfig
from gnss_ins_fusion.core.nav.imu_grades import preset
from gnss_ins_fusion.core.params import defaults
from gnss_ins_fusion.msgs.health import engine_status, WARN
from gnss_ins_fusion.sim import scenarios
from gnss_ins_fusion.sim.experiment import gnss_measurements
from gnss_ins_fusion.sim.gnss_sim import GnssConfig, simulate_gnss
from gnss_ins_fusion.sim.imu_sim import simulate_imu
import numpy as np
import pytest

from sim_helpers import feed


def _ar1(rng, n, a):
    x = np.empty(n)
    x[0] = rng.standard_normal()
    for k in range(1, n):
        x[k] = a * x[k - 1] + math.sqrt(1.0 - a * a) * rng.standard_normal()
    return x


def test_portmanteau_tells_white_from_correlated():
    rng = np.random.default_rng(3)
    bound = chi2_threshold(10, whiteness.P_WHITE)
    white = [whiteness.portmanteau(rng.standard_normal(300), 10)[1] for _ in range(50)]
    # false alarms at about the test's 1e-3 (at most one of 50), the mean of a chi2(10)
    assert sum(q > bound for q in white) <= 1 and 8.0 < np.mean(white) < 12.0
    rho, q = whiteness.portmanteau(_ar1(rng, 300, 0.3), 10)
    assert q > bound and rho[0] == pytest.approx(0.3, abs=0.1)
    assert math.isnan(whiteness.portmanteau(np.ones(5), 10)[1])


def test_inflation_limits():
    tau, dt, share = 60.0, 1.0, 0.25
    a = math.exp(-dt / tau)
    # a gain near 1 (P >> R): the fix as it is, its marginal; a small gain: the integrated
    # autocorrelation 1 + 2 sum a^k = (1 + a) / (1 - a) of the correlated part
    near_one = whiteness.inflation(share, dt, tau, 1e9, 1.0, 1e4)
    assert near_one == pytest.approx(1.0 + share, rel=1e-6)
    assert whiteness.inflation(share, dt, tau, 0.0, 1.0, 1e4) == pytest.approx(
        1.0 + share * (1.0 + a) / (1.0 - a))
    assert whiteness.inflation(share, dt, tau, 0.0, 1.0, 5.0) == 5.0
    assert whiteness.inflation(0.0, dt, tau, 0.0, 1.0, 100.0) == 1.0


def test_inflation_makes_a_scalar_filter_consistent():
    # position known up to a random walk, fixes = 2 m white + 1 m 60 s Gauss-Markov with the
    # marginal variance reported: taken as white, NEES ~ 8; with the effective R ~ 1
    rng = np.random.default_rng(1)
    n, tau, q = 6000, 60.0, 0.03 ** 2
    gm = _ar1(rng, n, math.exp(-1.0 / tau))
    walk = np.cumsum(0.03 * rng.standard_normal(n))
    err = walk - (gm + 2.0 * rng.standard_normal(n))
    r = 5.0

    def nees(share):
        x, p, out = 0.0, 100.0, []
        for k in range(n):
            p += q
            f = whiteness.inflation(share, 1.0, tau, p, r, 1e4)
            s = p + f * r
            x += p / s * (err[k] - x)
            p *= 1.0 - p / s
            out.append((x - walk[k]) ** 2 / p)
        return np.mean(out[300:])

    assert nees(0.0) > 4.0
    assert 0.6 < nees(0.2) < 1.6


def _records(rng, n, gm_sigma, white_sigma, r_reported, dt=1.0, tau=60.0):
    """Innovations of a filter that follows nothing: y = -(fix error), S = R reported."""
    gm = gm_sigma * np.column_stack([_ar1(rng, n, math.exp(-dt / tau)) for _ in range(3)])
    y = -(gm + white_sigma * rng.standard_normal((n, 3)))
    S = np.eye(3) * r_reported
    return [InnovationRecord('gnss_pos', k * dt, y[k], S, float(y[k] @ y[k]) / r_reported, 3,
                             16.3, True) for k in range(n)]


def _feed(fc, recs, r_reported):
    R = np.eye(3) * r_reported
    for rec in recs:
        fc.add(rec, R, np.zeros(15), slice(0, 3), 0)


def _config(**kw):
    p = dict(defaults())
    p['fixcorr.enable'] = True
    p.update({f'fixcorr.{k}': v for k, v in kw.items()})
    return FixCorrelationConfig.from_params(p)


def test_white_fixes_are_left_alone():
    fc = FixCorrelation(_config())
    _feed(fc, _records(np.random.default_rng(5), 600, 0.0, 2.0, 4.0), 4.0)
    assert fc.n_used == 600 and fc.share == 0.0 and fc.warning is None
    assert fc.white == pytest.approx(1.0, abs=0.1) and fc.q_ratio < 1.0
    values = fc.values()
    assert values['gnss_pos_correlated_share'] == '0.000'
    assert values['gnss_pos_whiteness'].startswith('lag-1 autocorrelation')


@pytest.mark.parametrize('enable', [False, True])
def test_correlated_fixes_with_their_marginal_covariance(enable):
    # 2 m white + 1 m Gauss-Markov, reported as 5 m^2: the scatter from fix to fix is 4/5
    fc = FixCorrelation(_config(enable=enable))
    _feed(fc, _records(np.random.default_rng(6), 600, 1.0, 2.0, 5.0), 5.0)
    assert fc.white == pytest.approx(0.8, abs=0.08)
    assert fc.share == pytest.approx(0.2, abs=0.08)
    assert fc.rho1 > 0.1 and fc.q_ratio > 1.0
    # the filter: the next fix gets the effective R (off: the reported one, and a warning)

    class Fix:
        time = 600.0
    H = np.zeros((3, 15))
    H[:, :3] = np.eye(3)
    R = np.eye(3) * 5.0
    R_eff = fc.effective_r(Fix(), H, np.eye(15) * 0.1, R)
    if enable:
        assert fc.factor > 10.0 and fc.warning is None
        np.testing.assert_allclose(R_eff, R * fc.factor)
    else:
        assert fc.factor == 1.0 and R_eff is R
        assert fc.warning == 'GNSS position errors correlated: the filter is overconfident'


def test_a_break_starts_a_new_segment():
    fc = FixCorrelation(_config())
    recs = _records(np.random.default_rng(7), 100, 0.0, 2.0, 4.0)
    R = np.eye(3) * 4.0
    for k, rec in enumerate(recs):
        fc.add(rec, R, np.zeros(15), slice(0, 3), int(k >= 50))
    segments = {row[1] for row in fc.buf}
    assert len(segments) == 2
    fc.reset()
    assert not fc.buf and fc.n_used == 0


def test_engine_config_and_diagnostics_key():
    cfg = engine_config()
    assert not cfg.fixcorr.enable and cfg.fixcorr.time_constant == 60.0
    assert cfg.fixcorr.prior_share == 0.0
    # (the fixes against the GNSS velocity, `fix_share`: nothing measured yet)
    assert FixCorrelation(cfg.fixcorr).values() == {
        'gnss_pos_whiteness': 'not enough fixes yet',
        'gnss_pos_gm_share': 'not measured (no usable GNSS velocity)'}


def test_sim_correlated_part_is_not_reported_and_changes_no_other_draw():
    still = scenarios.static(duration=3000.0, rate=2.0, heading=0.3)
    base = GnssConfig(rate=1.0, sigma_h=2.0, sigma_v=3.0, sigma_vel=0.1)
    corr = base.replace(gm_sigma_h=1.0, gm_sigma_v=1.5, gm_time=60.0)
    a, b = simulate_gnss(still, base, seed=4), simulate_gnss(still, corr, seed=4)
    np.testing.assert_array_equal(a.vel_ned, b.vel_ned)
    np.testing.assert_array_equal(a.pos_cov_ned, b.pos_cov_ned)       # the white part's
    assert a.pos_cov_ned[0][0, 0] == 4.0
    gm = b.pos_error_ned - a.pos_error_ned
    np.testing.assert_allclose(gm.std(axis=0), [1.0, 1.0, 1.5], rtol=0.25)
    lag1 = [np.corrcoef(gm[:-1, k], gm[1:, k])[0, 1] for k in range(3)]
    np.testing.assert_allclose(lag1, math.exp(-1.0 / 60.0), atol=0.01)


@pytest.fixture(scope='module')
def correlated_drive():
    truth = scenarios.car_drive(duration=120.0, rate=25.0)
    imu = simulate_imu(truth, preset('industrial'), seed=3)
    # 1 m white + 2 m Gauss-Markov with the marginal covariance: white share 0.2
    cfg = GnssConfig(rate=1.0, sigma_h=1.0, sigma_v=1.5, gm_sigma_h=2.0, gm_sigma_v=3.0,
                     gm_in_covariance=True)
    return imu, gnss_measurements(simulate_gnss(truth, cfg, seed=4))


def _run_engine(drive, enable):
    imu, meas = drive
    # the R inflation, for fixes taken as white (the GPOS states off: they would carry it)
    eng = InsEngine(engine_config({'imu.grade': 'industrial', 'fixcorr.enable': enable,
                                   'fixcorr.states': 'never'}))
    for _ in feed(eng, imu, meas):
        pass
    return eng


@pytest.mark.parametrize('enable', [False, True])
def test_engine_learns_the_share_and_reports_it(correlated_drive, enable):
    eng = _run_engine(correlated_drive, enable)
    fc = eng.fix_correlation
    assert fc.share == pytest.approx(0.8, abs=0.15)
    level, message, values = engine_status(eng, eng.time, last_fix_time=eng.time)
    assert float(values['gnss_pos_correlated_share']) == pytest.approx(fc.share, abs=1e-3)
    assert 'gnss_pos_whiteness' in values
    if enable:
        # the fixes count as fewer samples; no warning
        assert float(values['gnss_pos_r_inflation']) > 10.0
        assert message != fc.warning or fc.warning is None
    else:
        assert values['gnss_pos_r_inflation'] == '1.00'
        assert level == WARN and message == 'GNSS position errors correlated: the filter ' \
            'is overconfident'
