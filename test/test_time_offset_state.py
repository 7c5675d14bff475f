"""The IMU-GNSS time-offset error state (TOFF): layout, start, convergence and consistency."""

from gnss_ins_fusion.analysis import evaluation
from gnss_ins_fusion.core.config import engine_config
from gnss_ins_fusion.core.engine import runner
from gnss_ins_fusion.core.engine.ins_engine import InsEngine
from gnss_ins_fusion.core.engine.nominal import Nominal
from gnss_ins_fusion.core.engine.time_offset import TimeOffset
from gnss_ins_fusion.core.nav.attitude import euler_to_quat
from gnss_ins_fusion.core.nav.imu_grades import preset
from gnss_ins_fusion.core.nav.state import (correct, error_between, NavState, perturb,
                                            StateIndex)
from gnss_ins_fusion.sim.experiment import gnss_measurements
from gnss_ins_fusion.sim.gnss_sim import GnssConfig, simulate_gnss
from gnss_ins_fusion.sim.imu_sim import simulate_imu
from gnss_ins_fusion.sim.scenarios import car_drive
import numpy as np
import pytest


def _nav(**kw):
    return NavState(t=0.0, lat=0.8, lon=0.15, h=400.0, vel_ned=np.array([8.0, 6.0, 0.0]),
                    quat_nb=euler_to_quat(0.0, 0.0, 0.6), **kw)


def test_layout_toff_is_the_last_block():
    idx = StateIndex.build(time_offset=True)
    assert idx.dim == 16 and idx.TOFF == slice(15, 16) and idx.names()[-1] == 'TOFF0'
    idx = StateIndex.build(scale_factors=True, lever_arm=True, mounting=2, time_offset=True)
    assert idx.MOUNT == slice(24, 26) and idx.TOFF == slice(26, 27) and idx.dim == 27
    assert StateIndex.build().TOFF is None
    # laid out by default only seeded (frozen until the online estimate's first correction,
    # `toff_state`); loose coupling only (the tight model has no TOFF rows), and not with
    # the lever-arm states
    on = {'states.time_offset': True}
    cfg = engine_config({})
    assert InsEngine(cfg).idx.TOFF is not None and cfg.time_offset_seeded
    assert InsEngine(engine_config({'gnss.time_offset_seed_state': False})).idx.TOFF is None
    assert InsEngine(engine_config({'gnss.time_offset_estimate': 'report'})).idx.TOFF is None
    assert not engine_config(on).time_offset_seeded
    assert InsEngine(engine_config(on)).idx.TOFF is not None
    assert InsEngine(engine_config({**on, 'gnss.mode': 'tight'})).idx.TOFF is None
    assert InsEngine(engine_config({**on, 'states.lever_arm': True})).idx.TOFF is None


def test_toff_error_convention_and_injection():
    """Error = estimate - truth; the correction (state and `Nominal`) removes it."""
    idx = StateIndex.build(mounting=2, time_offset=True)
    truth = _nav(time_offset=0.3)
    dx = np.zeros(idx.dim)
    dx[idx.TOFF] = -0.05
    est = perturb(truth, dx, idx)
    assert est.time_offset == pytest.approx(0.25)
    np.testing.assert_allclose(error_between(est, truth, idx), dx, atol=1e-12)
    assert correct(est, dx, idx).time_offset == pytest.approx(0.3)
    nom = Nominal(est)
    nom.inject(dx, idx)
    assert nom.time_offset == pytest.approx(0.3)
    assert nom.nav_state(0.0).time_offset == pytest.approx(0.3)


def test_start_correlates_the_offset_with_position_and_velocity():
    """A start built from GNSS on its own clock: x_err = (-v, -a, 1) dtau, P0 says so."""
    # (the state from the start, ``states.time_offset``: the default's is seeded, `test_toff_seed`)
    cfg = engine_config({'gnss.time_offset_sigma': 0.2, 'states.time_offset': True})
    idx = StateIndex.build(time_offset=True)
    tof = TimeOffset(cfg)
    nav = _nav()
    f_b = np.array([1.0, 0.5, -9.80665])          # accelerating, level
    P0 = np.eye(idx.dim - 1)                      # a layout without the TOFF row
    nav1, P = tof.start(nav, P0, idx, f_b)
    k = idx.TOFF.start
    assert P.shape == (idx.dim, idx.dim) and P[k, k] == pytest.approx(0.04)
    np.testing.assert_allclose(P[idx.POS, k], -0.04 * nav.vel_ned)
    acc = nav.mat_nb @ f_b + [0.0, 0.0, 9.80665]
    np.testing.assert_allclose(P[idx.VEL, k], -0.04 * acc, atol=2e-3)
    np.testing.assert_allclose(P[idx.POS, idx.POS], np.eye(3) + 0.04 * np.outer(
        nav.vel_ned, nav.vel_ned))
    assert np.all(np.linalg.eigvalsh(P) > 0.0)
    assert nav1.time_offset == 0.0
    # a carried estimate moves the start back by it
    tof.carry = (0.1, 1e-4)
    nav2, P = tof.start(nav, P0, idx, f_b)
    assert nav2.time_offset == 0.1 and P[k, k] == pytest.approx(1e-4)
    assert nav2.vel_ned == pytest.approx(nav.vel_ned - 0.1 * acc, abs=1e-3)
    # without the state: unchanged
    base = StateIndex.build()
    assert tof.start(nav, np.eye(15), base, f_b)[1].shape == (15, 15)


@pytest.fixture(scope='module')
def drive():
    truth = car_drive(duration=120.0, rate=50.0)
    gnss = simulate_gnss(truth, GnssConfig(rate=1.0, sigma_h=1.5, sigma_v=3.0, sigma_vel=0.1),
                         seed=11)
    imu = simulate_imu(truth, preset('industrial'), seed=3)
    return truth, imu, gnss


def _run(drive, offset, params=None):
    """Run with the GNSS clock ``offset`` behind the IMU's, the coarse search off."""
    truth, imu, gnss = drive
    meas = gnss_measurements(gnss)
    for _, m in meas:
        m.time -= offset
    eng = InsEngine(engine_config(dict({'imu.grade': 'industrial', 'states.time_offset': True,
                                        'gnss.time_offset_estimate': 'off'}, **(params or {}))))
    log = []

    def screen(engine, m):
        state = engine.time_offset.state()
        if state is not None and m.kind == 'gnss_pos':
            log.append((engine.time, *state))
        return m
    sol = runner.run(eng, imu.t, imu.gyro, imu.accel, meas, interval=0.1, screen=screen)
    return eng, np.array(log), evaluation.evaluate(sol, truth, t_start=30.0).horiz_rmse_m


@pytest.mark.parametrize('offset', [0.3, -0.2])
def test_state_converges_with_an_honest_sigma(drive, offset):
    """
    0.3 s and -0.2 s offsets, no coarse search: found within the first turns, 3-sigma honest.

    Measured (0.3 s): 0.228 +- 0.064 s at 27 s (13 s after the start), 0.308 +- 0.042 at
    40 s, 0.299 +- 0.013 at the end; RMSE 0.48 m against 0.40 m without an offset.
    """
    eng, log, rmse = _run(drive, offset)
    t, est, sigma = log[:, 0], log[:, 1], log[:, 2]
    err = est - offset
    assert eng.counters['resets'] == 0
    assert abs(err[-1]) < 3.0 * sigma[-1] and sigma[-1] < 0.03
    late = t > 40.0
    assert np.all(np.abs(err[late]) < 0.08)               # within seconds of the turns
    assert np.mean((err[late] / sigma[late]) ** 2) < 3.0  # the sigma is honest
    est_r, sigma_r, source = eng.time_offset.report()
    assert source == 'filter' and est_r == pytest.approx(est[-1], abs=0.01)
    _, _, base = _run(drive, 0.0)
    # with vehicle.kind ground's NHC/ZUPT the base is 0.37 m and the 0.3 s run 0.52 m (the
    # offset and an along-track error look alike in steady acceleration)
    assert rmse < 1.5 * base


def test_without_the_state_the_offset_stays_an_error(drive):
    """The same 0.3 s with the state off: metres (what the state is for)."""
    eng, log, rmse = _run(drive, 0.3, {'states.time_offset': False})
    _, _, with_state = _run(drive, 0.3)
    assert eng.idx.TOFF is None and len(log) == 0
    assert eng.time_offset.report()[2] == 'configured'
    assert rmse > 3.0 * with_state


def test_carried_over_a_reset_but_not_over_a_correction(drive):
    eng, log, _ = _run(drive, 0.3)
    tau, sigma = eng.time_offset.state()
    eng.reset('test')
    assert eng.time_offset.carry == (tau, sigma ** 2)
    idx = eng.idx
    nav, P = eng.time_offset.start(_nav(), np.eye(idx.TOFF.start), idx)
    assert nav.time_offset == tau and P[idx.TOFF, idx.TOFF] == pytest.approx(sigma ** 2)
    # a correction of the offset in force restarts the state from the start sigma
    tof = TimeOffset(engine_config({'states.time_offset': True}))
    tof.carry = False                 # what `solve` leaves when it applies an estimate
    tof.keep()
    nav, P = tof.start(_nav(), np.eye(idx.TOFF.start), idx)
    assert nav.time_offset == 0.0 and P[idx.TOFF, idx.TOFF] == pytest.approx(0.2 ** 2)


def test_seconds_are_the_coarse_search_s_then_the_state_s(drive):
    """
    4.6 s: the coarse search applies it (one restart), the state takes what is left.

    ``filter.max_lead`` above the offset: else the clock realignment takes the fixes that
    stay 4.6 s behind first (`test_time_offset.test_fixes_that_stay_behind_realign_the_clock`).
    """
    eng, log, _ = _run(drive, 4.6, {'gnss.time_offset_estimate': 'apply',
                                    'filter.max_lead': 10.0})
    est, sigma, source = eng.time_offset.report()
    assert source == 'applied' and eng.time_offset.n_applied == 1
    assert eng.counters['resets'] == 1
    assert abs(est - 4.6) < max(3.0 * sigma, 0.01) and sigma < 0.05
    # the state restarted from 0 after the correction, not from the state before it
    assert abs(log[-1, 1]) < 0.1
