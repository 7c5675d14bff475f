"""A time-offset correction without a restart: the solution moves with the clock; the R."""

import types

from gnss_ins_fusion.analysis import evaluation
from gnss_ins_fusion.core.aiding.gnss import GnssPosition, GnssVelocity
from gnss_ins_fusion.core.config import engine_config
from gnss_ins_fusion.core.engine import runner
from gnss_ins_fusion.core.engine.ins_engine import InsEngine
from gnss_ins_fusion.core.engine.time_offset import MOVE_LIMIT, REFINE_FLOOR, TimeOffset
from gnss_ins_fusion.core.nav import earth
from gnss_ins_fusion.core.nav.attitude import euler_to_quat
from gnss_ins_fusion.core.nav.state import NavState
from gnss_ins_fusion.sim import scenario_set
import numpy as np
import pytest


def _navigating(t=10.0):
    """Return an engine navigating north at 10 m/s, accelerating at 2 m/s^2 (its history)."""
    eng = InsEngine(engine_config({'imu.grade': 'industrial'}))
    nav = NavState(t=t, lat=0.8, lon=0.15, h=400.0, vel_ned=np.array([10.0, 0.0, 0.0]),
                   quat_nb=euler_to_quat(0.0, 0.0, 0.0))
    eng.initialize(nav, np.eye(eng.idx.dim) * 0.01)
    eng.time_offset.nav_vel = [(t - 1.0, 8.0, 0.0, 0.0), (t, 10.0, 0.0, 0.0)]
    return eng


def test_a_correction_moves_the_solution_and_its_covariance():
    eng = _navigating()
    before = eng.nav_state()
    P0 = eng.covariance()
    fix = GnssPosition(10.2, before.lat, before.lon, before.h, np.eye(3))
    eng.time_offset.correct(fix)
    eng.timeline.queue(fix)                  # waiting for the IMU: it moves with the clock
    tau, var = 0.3, 0.02 ** 2
    assert eng.time_offset._follow(tau, var) is False
    after = eng.nav_state()
    # the state at t + tau back to t: p - (v - a tau / 2) tau, v - a tau
    d = earth.lla_to_ned(after.lat, after.lon, after.h, before.lat, before.lon, before.h)
    np.testing.assert_allclose(d, [-(10.0 - 0.5 * 2.0 * tau) * tau, 0.0, 0.0], atol=1e-6)
    np.testing.assert_allclose(after.vel_ned, [10.0 - 2.0 * tau, 0.0, 0.0], atol=1e-12)
    P1, idx = eng.covariance(), eng.idx
    n, vn = idx.POS.start, idx.VEL.start
    # P += var J J^T, J = (v, a) on (POS, VEL), v the moved one
    v = 10.0 - 2.0 * tau
    assert P1[n, n] - P0[n, n] == pytest.approx(var * v ** 2, rel=1e-6)
    assert P1[vn, vn] - P0[vn, vn] == pytest.approx(var * 2.0 ** 2, rel=1e-6)
    assert P1[n, vn] - P0[n, vn] == pytest.approx(var * v * 2.0, rel=1e-6)
    assert P1[idx.POS.start + 1, idx.POS.start + 1] == pytest.approx(P0[n + 1, n + 1])
    # the queued fix is on the new clock; the history restarts here (no replay across it)
    assert eng.timeline.pending[0][2] is fix and fix.time == pytest.approx(10.2)
    assert len(eng.timeline.checkpoints) == 1
    assert eng.timeline.checkpoints[0].t == eng.time


def test_seconds_still_restart_and_before_navigation_the_initializer_moves():
    eng = _navigating()
    assert eng.time_offset._follow(MOVE_LIMIT + 0.1, 1e-4) is True
    cold = InsEngine(engine_config({'imu.grade': 'industrial'}))
    moved = []
    cold.initializer.shift_gnss_clock = moved.append
    assert cold.time_offset._follow(0.3, 1e-4) is False and moved == [0.3]


def test_refinements_after_the_first_correction():
    """The first needs 0.15 s (noise can read as an offset); what is left, REFINE_FLOOR."""
    tof = TimeOffset(engine_config({}))
    small = (0.05, 0.01, 5.0, 60)
    assert not tof._confident(small)
    tof.n_applied = 1
    assert tof._confident(small)
    assert not tof._confident((0.9 * REFINE_FLOOR, 0.001, 5.0, 60))
    assert not tof._confident((0.03, 0.01, 5.0, 60))        # within 4 sigma


def test_the_unknown_offset_is_in_the_effective_r():
    tof = TimeOffset(engine_config({}))
    nav = types.SimpleNamespace(vel_ned=np.array([10.0, 0.0, 0.0]))
    lin = types.SimpleNamespace(R=np.eye(3))
    fix = GnssPosition(1.0, 0.8, 0.15, 400.0, np.eye(3))
    # no GNSS velocity yet: nothing can estimate the offset, the configured one is taken
    tof.inflate(fix, nav, lin)
    np.testing.assert_allclose(lin.R, np.eye(3))
    tof.add_gnss(GnssVelocity(0.5, [10.0, 0.0, 0.0], np.eye(3) * 0.01))
    # nothing known yet: gnss.time_offset_sigma (0.2 s) times the speed, along the track
    tof.inflate(fix, nav, lin)
    np.testing.assert_allclose(lin.R, np.diag([1.0 + 0.04 * 100.0, 1.0, 1.0]))
    # an estimate: its tau^2 + sigma^2
    tof.estimate = (0.05, 0.01, 5.0, 60)
    assert tof.variance() == pytest.approx(0.05 ** 2 + 0.01 ** 2)
    lin = types.SimpleNamespace(R=np.eye(3))
    tof.inflate(fix, nav, lin)
    assert lin.R[0, 0] == pytest.approx(1.0 + 0.0026 * 100.0)
    # one with no distinct minimum says nothing: the good one before stands (the offset
    # has not moved on this clock); after a shift (a new clock) the prior again
    tof.estimate = (0.05, 0.01, 1.0, 60)
    assert tof.variance() == pytest.approx(0.05 ** 2 + 0.01 ** 2)
    tof.shift(0.1)
    tof.estimate = (0.05, 0.01, 1.0, 60)
    assert tof.variance() == pytest.approx(0.04)
    # a velocity takes the acceleration (none known here: unchanged); 'off': nothing
    vel = GnssVelocity(1.0, [10.0, 0.0, 0.0], np.eye(3) * 0.01)
    lin = types.SimpleNamespace(R=np.eye(3) * 0.01)
    tof.inflate(vel, nav, lin)
    np.testing.assert_allclose(lin.R, np.eye(3) * 0.01)
    off = TimeOffset(engine_config({'gnss.time_offset_estimate': 'off'}))
    assert off.variance() == 0.0


def test_car_time_offset_is_corrected_without_a_restart():
    """
    Scenario car_time_offset (IMU clock 0.3 s ahead, 5 Hz GNSS), seed 0: no restart.

    Measured: 0.333 s applied at 15.2 s, no reset; RMSE (IMU point) from 20 s on 0.250 m,
    NEES/3 1.32, where the restart after the correction gave 0.289 m, 1.61.  With the GPOS
    share adapted (``fixcorr.states: adapt``, the default since session 12) 0.276 m: its
    prior (0.2) holds until the fixes are shown white (about 40 s at 5 Hz).
    """
    sc = scenario_set.build('car_time_offset', 0)
    eng = InsEngine(engine_config({'imu.grade': sc.grade,
                                   'gnss.lever_arm': [float(x) for x in sc.lever_arm]}))
    sol = runner.run(eng, sc.imu.t, sc.imu.gyro, sc.imu.accel, sc.measurements, interval=0.1)
    assert eng.counters['resets'] == 0
    assert eng.time_offset.n_applied >= 1
    assert abs(eng.time_offset.applied - sc.clock_offset) < 0.05
    est = {'t': sol.t - sc.clock_offset, 'lat': sol.lat, 'lon': sol.lon, 'h': sol.h,
           'vel_ned': sol.vel_ned, 'quat_nb': sol.quat_nb}
    m = evaluation.evaluate(est, sc.truth, P=sol.P, t_start=20.0)
    assert m.horiz_rmse_m < 0.28
    assert 0.5 < m.nees_pos_mean / 3.0 < 1.5


def test_with_the_toff_state_the_move_is_what_the_state_had_not_taken():
    """
    The state held s: the fixes were r = delta - s off; the state starts again at 0.

    Its variance is the correction's, correlated with the position and velocity along
    J = (v, a, -1) (a start's relation, `TimeOffsetState.start`).
    """
    eng = InsEngine(engine_config({'imu.grade': 'industrial', 'states.time_offset': True}))
    nav = NavState(t=10.0, lat=0.8, lon=0.15, h=400.0, vel_ned=np.array([10.0, 0.0, 0.0]),
                   quat_nb=euler_to_quat(0.0, 0.0, 0.0))
    eng.initialize(nav, np.eye(eng.idx.dim) * 0.01)
    eng.time_offset.nav_vel = [(9.0, 10.0, 0.0, 0.0), (10.0, 10.0, 0.0, 0.0)]
    eng.propagator.nominal.time_offset = 0.05
    before = eng.nav_state()
    eng.time_offset._follow(0.3, 1e-4)
    after = eng.nav_state()
    d = earth.lla_to_ned(after.lat, after.lon, after.h, before.lat, before.lon, before.h)
    np.testing.assert_allclose(d, [-10.0 * 0.25, 0.0, 0.0], atol=1e-6)
    k = eng.idx.TOFF.start
    P = eng.covariance()
    assert after.time_offset == 0.0 and P[k, k] == pytest.approx(1e-4)
    # the position's north error and the state's are opposite: v x the residual
    pos = eng.idx.POS.start
    assert P[k, pos] == pytest.approx(-1e-4 * 10.0)
