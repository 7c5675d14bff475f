"""Correlated GNSS position errors as filter states (GPOS, `core.filter.fix_error`)."""

import math

from gnss_ins_fusion.core.aiding.gnss import antenna_lla, GnssPosition
from gnss_ins_fusion.core.config import engine_config
from gnss_ins_fusion.core.engine.ins_engine import InsEngine
from gnss_ins_fusion.core.filter import error_model
from gnss_ins_fusion.core.filter.fix_error import FixErrorStates
from gnss_ins_fusion.core.filter.whiteness import FixCorrelationConfig
from gnss_ins_fusion.core.nav import earth
from gnss_ins_fusion.core.nav.attitude import euler_to_quat
from gnss_ins_fusion.core.nav.imu_grades import preset
from gnss_ins_fusion.core.nav.state import error_between, NavState, perturb, StateIndex
from gnss_ins_fusion.core.nav.units import deg
from gnss_ins_fusion.core.params import defaults
from gnss_ins_fusion.sim.experiment import run_drive
from gnss_ins_fusion.sim.gnss_sim import GnssConfig
from gnss_ins_fusion.sim.imu_sim import simulate_imu
from gnss_ins_fusion.sim.scenarios import car_drive
from jacobian_check import check_fd, rate_est
import numpy as np
import pytest
from sim_helpers import run_from_truth

IDX = StateIndex.build(lever_arm=True, mounting=2, fix_error=True)
TAU = 60.0


def _cfg(**kw):
    p = dict(defaults(), **{'fixcorr.states': 'always'}, **kw)
    return FixCorrelationConfig.from_params(p)


def _nav():
    nav = NavState(t=10.0, lat=deg(47.4), lon=deg(8.55), h=420.0,
                   vel_ned=np.array([12.0, -5.0, 0.7]),
                   quat_nb=euler_to_quat(deg(6.0), deg(-9.0), deg(130.0)),
                   lever_arm=np.array([1.2, -0.4, -0.9]),
                   fix_error=np.array([0.7, -1.1, 0.4]))
    raw = np.array([0.15, -0.3, 0.45])
    nav.omega_ib_b = rate_est(nav, raw)
    return nav, raw


def test_layout_is_an_optional_last_block_and_round_trips():
    assert StateIndex.build().GPOS is None
    assert IDX.GPOS == slice(IDX.dim - 3, IDX.dim)
    assert IDX.names()[-3:] == ['GPOS0', 'GPOS1', 'GPOS2']
    nav, _ = _nav()
    dx = np.zeros(IDX.dim)
    dx[IDX.GPOS] = [0.3, -0.2, 0.5]
    np.testing.assert_allclose(error_between(perturb(nav, dx, IDX), nav, IDX)[IDX.GPOS],
                               dx[IDX.GPOS], atol=1e-12)


def test_dynamics_are_a_first_order_gauss_markov_process():
    var = (0.8, 0.8, 1.8)
    noise = error_model.ProcessNoise.from_spec(preset('consumer'), fix_error_tau=TAU)
    noise = error_model.ProcessNoise(**dict(noise.__dict__, fix_error_var=var))
    nav, _ = _nav()
    F = error_model.system_matrix(IDX, nav.lat, nav.h, nav.vel_ned, nav.quat_nb,
                                  np.array([0.0, 0.0, -9.8]), np.zeros(3), noise)
    g = IDX.GPOS
    np.testing.assert_allclose(F[g, g], -np.eye(3) / TAU)
    # nothing else drives the block, and it drives nothing
    assert not F[g, :g.start].any() and not F[:g.start, g].any()
    q = error_model.noise_rate(IDX, noise)
    np.testing.assert_allclose(np.diag(q)[g], 2.0 * np.array(var) / TAU)
    # the discretised steady state is the Gauss-Markov variance: P = Phi P Phi^T + Qd
    phi, qd = error_model.discretize(F, q, 1.0)
    p = np.diag(q)[g] * TAU / 2.0
    np.testing.assert_allclose(np.diag(phi)[g] ** 2 * p + np.diag(qd)[g], p, rtol=1e-4)


def test_position_row_sees_the_fix_error_and_the_white_rest_of_r():
    nav, raw = _nav()
    lat, lon, h = antenna_lla(nav, nav.lever_arm)
    r_m, _ = earth.radii(nav.lat)
    meas = GnssPosition(10.0, lat + 2.0 / r_m, lon, h, np.diag([5.0, 5.0, 11.25]))
    z0, _, R0 = meas.model(nav, IDX)
    meas.fix_error_share = 0.2
    z, H, R = meas.model(nav, IDX)
    np.testing.assert_allclose(z - z0, nav.fix_error, atol=1e-9)
    np.testing.assert_allclose(R, 0.8 * R0)
    H = check_fd(meas, nav, IDX, raw)
    np.testing.assert_allclose(H[:, IDX.GPOS], np.eye(3))


def test_rtk_fixes_stay_white_and_single_point_fixes_get_the_share():
    fe = FixErrorStates(_cfg(), IDX, TAU, np.zeros((IDX.dim, IDX.dim)))
    rtk = GnssPosition(1.0, 0.8, 0.1, 400.0, np.diag([0.02 ** 2, 0.02 ** 2, 0.04 ** 2]))
    spp = GnssPosition(2.0, 0.8, 0.1, 400.0, np.diag([4.0, 4.0, 9.0]))
    assert fe.prepare(rtk) == 0.0 and fe.var is None
    assert fe.prepare(spp) == pytest.approx(0.2)
    g = IDX.GPOS.start
    np.testing.assert_allclose(np.diag(fe.gqg)[g:g + 3], 2.0 * 0.2 * np.array([4, 4, 9]) / TAU)
    # the share is kept on the fix (a replay applies the same model)
    fe.share = 0.5
    assert fe.prepare(spp) == pytest.approx(0.2)
    nav, _ = _nav()
    _, H, _ = rtk.model(nav, IDX)
    assert not H[:, IDX.GPOS].any()
    assert FixErrorStates(_cfg(), StateIndex.build(), TAU, None).share_for(spp.cov_ned) == 0.0


def test_start_couples_position_and_fix_error_and_keeps_the_fixes_confidence():
    fe = FixErrorStates(_cfg(), IDX, TAU, np.zeros((IDX.dim, IDX.dim)))
    fe.prepare(GnssPosition(2.0, 0.8, 0.1, 400.0, np.diag([4.0, 4.0, 9.0])))
    P0 = np.eye(IDX.dim) * 0.01
    P0[IDX.POS, IDX.POS] = np.diag([1.0, 1.0, 2.0])
    P0[IDX.GPOS, IDX.GPOS] = 0.0
    P = fe.start(P0)
    g, p = IDX.GPOS, IDX.POS
    np.testing.assert_allclose(np.diag(P)[g], [0.8, 0.8, 1.8])
    np.testing.assert_allclose(np.diag(P)[p], [1.8, 1.8, 3.8])
    np.testing.assert_allclose(np.diag(P[p, g]), [-0.8, -0.8, -1.8])
    # what the fixes see, position + fix error, keeps the start's variance; P stays PD
    T = np.zeros((3, IDX.dim))
    T[:, p], T[:, g] = np.eye(3), np.eye(3)
    np.testing.assert_allclose(T @ P @ T.T, P0[p, p], atol=1e-12)
    assert np.all(np.linalg.eigvalsh(P) > 0.0)
    # a P0 whose block is set is taken as it is
    np.testing.assert_array_equal(fe.start(P), P)


class _Share:
    """A stand-in for `fix_share.FixShare`: a share set by the test, no measured white."""

    share, white = 0.1, math.nan

    def add(self, meas):
        """Take nothing."""


def test_a_rising_adapted_share_couples_its_increment_and_a_replay_repeats_it():
    cfg = FixCorrelationConfig.from_params(dict(defaults(), **{'fixcorr.states': 'adapt'}))
    est = _Share()
    fe = FixErrorStates(cfg, IDX, TAU, np.zeros((IDX.dim, IDX.dim)), est)
    R = np.diag([4.0, 4.0, 9.0])
    fe.prepare(GnssPosition(1.0, 0.8, 0.1, 400.0, R))
    P0 = np.eye(IDX.dim) * 0.01
    P0[IDX.POS, IDX.POS] = np.diag([1.0, 1.0, 2.0])
    P0[IDX.GPOS, IDX.GPOS] = 0.0
    P = fe.start(P0)
    g, p = IDX.GPOS, IDX.POS
    np.testing.assert_allclose(np.diag(P)[g], 0.1 * np.diag(R))
    # the share rises to 0.3: the position held the slow part the lower share left out
    est.share = 0.3
    fix = GnssPosition(2.0, 0.8, 0.1, 400.0, R)
    assert fe.prepare(fix) == pytest.approx(0.3)
    P2, dx = fe.cap(P, np.zeros(3), fix)
    assert dx is None
    np.testing.assert_allclose(np.diag(P2)[g], 0.3 * np.diag(R))
    np.testing.assert_allclose(np.diag(P2)[p] - np.diag(P)[p], 0.2 * np.diag(R))
    np.testing.assert_allclose(np.diag(P2[p, g] - P[p, g]), -0.2 * np.diag(R))
    # what the fixes see, position + fix error, keeps its confidence; P stays PD
    T = np.zeros((3, IDX.dim))
    T[:, p], T[:, g] = np.eye(3), np.eye(3)
    np.testing.assert_allclose(T @ P2 @ T.T, T @ P @ T.T, atol=1e-12)
    assert np.all(np.linalg.eigvalsh(P2) > 0.0)
    # a replay of the same fix raises the same; the next fix at the same share does not
    np.testing.assert_allclose(fe.cap(P, np.zeros(3), fix)[0], P2)
    fix3 = GnssPosition(3.0, 0.8, 0.1, 400.0, R)
    fe.prepare(fix3)
    np.testing.assert_array_equal(fe.cap(P2, np.zeros(3), fix3)[0], P2)


@pytest.fixture(scope='module')
def correlated_runs():
    # 2 m white + 1 m Gauss-Markov (60 s) with the marginal covariance: the share 0.2
    cfg = GnssConfig(rate=1.0, sigma_h=2.0, sigma_v=3.0, sigma_vel=0.1, gm_sigma_h=1.0,
                     gm_sigma_v=1.5, gm_time=60.0, gm_in_covariance=True)
    truth = car_drive(duration=300.0, rate=20.0)
    return {mode: run_drive('industrial', seed=1, truth=truth, gnss_config=cfg,
                            params={'fixcorr.states': mode}, eval_start=30.0)
            for mode in ('never', 'always', 'detect', 'adapt')}


def test_engine_with_the_states_is_honest_where_white_fixes_are_overconfident(
        correlated_runs):
    off, on = correlated_runs['never'], correlated_runs['always']
    assert off.engine.idx.GPOS is None and on.engine.idx.GPOS is not None
    # seed 1 (measured): NEES/3 5.3 taken as white, 0.90 with the states; RMSE 0.80 m both
    assert off.metrics.nees_pos_mean > 4.0
    assert 0.5 < on.metrics.nees_pos_mean < 2.0
    assert on.metrics.horiz_rmse_m < 1.2 * off.metrics.horiz_rmse_m
    assert on.engine.counters['gnss_pos_rejected'] <= 2      # a 1e-3 gate, 270 fixes
    # the states hold an estimate of the slow error, within its prior
    b = np.asarray(on.engine.nav_state().fix_error)
    assert 0.0 < np.linalg.norm(b) < 3.0 * math.sqrt(0.2 * 13.0)
    assert on.engine.fix_correlation.factor == 1.0       # no R inflation on top


def test_detect_switches_the_states_on_once_the_fixes_are_found_correlated(correlated_runs):
    off, det = correlated_runs['never'], correlated_runs['detect']
    # the variogram's share counts after about 250 fixes here (measured: 253 s), latched
    assert det.engine.counters['gnss_pos_error_states_on'] == 1
    assert det.engine.fix_error.active
    assert det.metrics.nees_pos_mean < off.metrics.nees_pos_mean
    assert np.any(np.asarray(det.engine.nav_state().fix_error) != 0.0)


def test_detect_leaves_white_fixes_alone():
    cfg = GnssConfig(rate=1.0, sigma_h=2.0, sigma_v=3.0, sigma_vel=0.1)
    run = run_drive('industrial', seed=2, truth=car_drive(duration=150.0, rate=20.0),
                    gnss_config=cfg, params={'fixcorr.states': 'detect'}, eval_start=30.0)
    eng = run.engine
    assert eng.idx.GPOS is not None and not eng.fix_error.active
    assert eng.counters['gnss_pos_error_states_on'] == 0
    # no fix saw the states, nothing couples them: their estimate stays exactly zero
    assert not np.asarray(eng.nav_state().fix_error).any()
    P = eng.covariance()
    assert not P[eng.idx.GPOS, :eng.idx.GPOS.start].any()


def test_adapt_measures_the_share_and_is_honest_on_white_and_correlated_fixes(
        correlated_runs):
    # the default: the share from the fixes against the GNSS velocity (`fix_share`)
    assert defaults()['fixcorr.states'] == 'adapt'
    # 1 Hz, 2 m white + 1 m Gauss-Markov with the marginal covariance (share 0.2)
    # measured (seed 1, industrial IMU, no vibration): NEES/3 1.8 never, 0.9 always, 0.32
    # adapt (share 0.17, white share 0.81): no longer overconfident, but underconfident here
    # (not understood yet: the scenario bench's car_correlated_fixes gives 0.9 at 4 seeds)
    off, ada = correlated_runs['never'], correlated_runs['adapt']
    assert off.metrics.nees_pos_mean / 3.0 > 1.3
    assert 0.25 < ada.metrics.nees_pos_mean / 3.0 < 1.0
    assert ada.engine.fix_error.active and 0.1 < ada.engine.fix_error.share < 0.3
    assert ada.engine.fix_correlation.fix_share.white == pytest.approx(0.8, abs=0.1)
    assert ada.metrics.horiz_rmse_m < 1.2 * off.metrics.horiz_rmse_m
    # 5 Hz white fixes: the share falls to 0 within a minute, the NEES stays near 1
    white = GnssConfig(rate=5.0, sigma_h=1.5, sigma_v=3.0, sigma_vel=0.1)
    truth = car_drive(duration=150.0, rate=20.0)
    runs = {mode: run_drive('industrial', seed=2, truth=truth, gnss_config=white,
                            params={'fixcorr.states': mode}, eval_start=30.0)
            for mode in ('never', 'adapt', 'always')}
    nees = {m: r.metrics.nees_pos_mean / 3.0 for m, r in runs.items()}
    assert nees['always'] < 0.4            # a fixed share 0.2 of white fixes: underconfident
    assert 0.5 < nees['adapt'] < 2.0 and runs['adapt'].engine.fix_error.share < 0.02
    assert (runs['adapt'].metrics.horiz_rmse_m
            < 1.1 * runs['never'].metrics.horiz_rmse_m)


@pytest.mark.parametrize('mode', ['always', 'adapt'])
def test_late_fixes_equal_on_time_fixes_with_the_states(mode):
    # the replay of the history (checkpoints, the kept share, the nominal decay) is exact
    truth = car_drive(duration=40.0, rate=50.0)
    imu = simulate_imu(truth, preset('industrial'), seed=7)
    # (the time-offset estimate off, as in test_engine's late-fix tests: it solves when
    # each measurement arrives, so late fixes change what it finds)
    params = {'vehicle.kind': 'free', 'fixcorr.states': mode,
              'gnss.time_offset_estimate': 'off'}

    def run(latency):
        cfg = GnssConfig(rate=5.0, latency=latency, sigma_h=2.0, sigma_v=3.0, gm_sigma_h=1.0,
                         gm_sigma_v=1.5, gm_time=60.0, gm_in_covariance=True)
        return run_from_truth(truth, imu, 500, cfg, params)
    eng0, sol0 = run(0.0)
    eng1, sol1 = run(0.35)
    assert eng1.counters['replays'] > 50 and eng1.counters['gnss_pos_too_late'] == 0
    d = earth.lla_to_ned(sol1.lat[-1], sol1.lon[-1], sol1.h[-1], sol0.lat[-1], sol0.lon[-1],
                         sol0.h[-1])
    b0, b1 = eng0.nav_state().fix_error, eng1.nav_state().fix_error
    assert np.any(b0 != 0.0)
    if mode == 'adapt':
        # the switch-on (the first fix after the velocity tells) is latched, not in the
        # checkpoints: a replay does not couple again (measured: 4.3 mm after 40 s)
        assert np.linalg.norm(d) < 0.02
        np.testing.assert_allclose(b1, b0, atol=0.02)
        return
    assert np.linalg.norm(d) < 1e-6
    np.testing.assert_allclose(b1, b0, atol=1e-6)
    np.testing.assert_allclose(eng1.covariance(), eng0.covariance(), rtol=1e-6, atol=1e-12)


def test_tight_coupling_has_no_fix_error_states():
    cfg = engine_config({'fixcorr.states': 'always', 'gnss.mode': 'tight'})
    assert InsEngine(cfg).idx.GPOS is None
