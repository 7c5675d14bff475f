"""The time-offset state seeded by the online estimate's first correction (`toff_state`)."""

from gnss_ins_fusion.core.config import engine_config
from gnss_ins_fusion.core.engine import runner
from gnss_ins_fusion.core.engine.ins_engine import InsEngine
from gnss_ins_fusion.core.engine.time_offset import TimeOffset
from gnss_ins_fusion.core.engine.toff_state import FROZEN_VAR
from gnss_ins_fusion.core.nav.attitude import euler_to_quat
from gnss_ins_fusion.core.nav.state import NavState
from gnss_ins_fusion.sim import scenario_set
import numpy as np
import pytest


def _navigating(params=None):
    """Return an engine navigating north at 10 m/s, accelerating at 2 m/s^2 (15-state P0)."""
    eng = InsEngine(engine_config({'imu.grade': 'industrial', **(params or {})}))
    nav = NavState(t=10.0, lat=0.8, lon=0.15, h=400.0, vel_ned=np.array([10.0, 0.0, 0.0]),
                   quat_nb=euler_to_quat(0.0, 0.0, 0.0))
    eng.initialize(nav, np.eye(15) * 0.01)
    eng.time_offset.nav_vel = [(9.0, 8.0, 0.0, 0.0), (10.0, 10.0, 0.0, 0.0)]
    eng.time_offset.velocities = True
    return eng


def test_frozen_until_the_first_correction_then_seeded_with_its_variance():
    eng = _navigating()
    toff, k, n = eng.time_offset, eng.idx.TOFF.start, eng.idx.POS.start
    # frozen: no estimate, no variance, no random walk; the fixes' R carries the prior
    assert toff.state() is None and toff.filter.frozen
    assert eng.kf.P[k, k] == FROZEN_VAR and not eng.kf.P[k, :k].any()
    assert eng.propagator.gqg[k, k] == 0.0
    assert toff.variance() == pytest.approx(0.2 ** 2)
    assert toff.report()[2] == 'configured'
    var = 0.02 ** 2
    assert toff._follow(0.3, var) is False
    tau, sigma = toff.state()
    assert tau == 0.0 and sigma == pytest.approx(0.02)
    assert eng.propagator.gqg[k, k] == pytest.approx(1e-3 ** 2)
    P = eng.covariance()
    # J = (v, a, -1) on (POS, VEL, TOFF): the residual is what the correction missed
    assert P[k, n] == pytest.approx(-var * (10.0 - 2.0 * 0.3), rel=1e-6)
    assert toff.variance() == 0.0           # the state carries it now, not the R
    # carried over a reset, live again at the next start
    toff.keep()
    assert toff.carry == (0.0, pytest.approx(var))


def test_without_seeding_or_with_the_state_from_the_start():
    assert InsEngine(engine_config({'gnss.time_offset_seed_state': False})).idx.TOFF is None
    eng = _navigating({'states.time_offset': True})
    assert not eng.time_offset.filter.frozen
    assert eng.time_offset.state()[1] == pytest.approx(0.2)


def _first_correction(params):
    sc = scenario_set.build('car_time_offset', 1)
    eng = InsEngine(engine_config({'imu.grade': sc.grade,
                                   'gnss.lever_arm': [float(x) for x in sc.lever_arm],
                                   **params}))
    times = []
    shift = TimeOffset.shift

    def logged(self, delta):
        times.append((self.engine.time, delta))
        return shift(self, delta)
    TimeOffset.shift = logged
    try:
        runner.run(eng, sc.imu.t, sc.imu.gyro, sc.imu.accel, sc.measurements, interval=0.5)
    finally:
        TimeOffset.shift = shift
    return times, eng.time_offset.report()


def test_car_time_offset_one_solution_applies_and_the_state_refines_it():
    times, (est, sigma, source) = _first_correction({})
    # the drive-off's first confident solution (12.3 s) is applied: 0.30 s
    assert times[0][0] < 12.5 and times[0][1] == pytest.approx(0.3, abs=0.02)
    assert len(times) == 1 and source == 'applied'
    assert abs(est - 0.3) < 3.0 * sigma and sigma < 0.01
    # not seeded: two agreeing solutions, a second later
    old, _ = _first_correction({'gnss.time_offset_seed_state': False})
    assert old[0][0] > times[0][0] + 0.9


def test_a_start_after_a_correction_s_reset_is_frozen_again():
    tof = TimeOffset(engine_config({}))
    tof.carry = False                 # what `solve` leaves when it applies an estimate
    tof.keep()
    idx = InsEngine(engine_config({})).idx
    nav = NavState(t=0.0, lat=0.8, lon=0.15, h=400.0, vel_ned=np.array([8.0, 6.0, 0.0]),
                   quat_nb=euler_to_quat(0.0, 0.0, 0.6))
    nav, P = tof.start(nav, np.eye(idx.TOFF.start), idx)
    assert tof.filter.frozen and nav.time_offset == 0.0 and P[idx.TOFF, idx.TOFF] == FROZEN_VAR
