"""
Engine timing edge cases (regressions found in review).

Late fixes between samples, history bounds, gaps, clock jumps, resets during replays,
and the start time.
"""

import math

from gnss_ins_fusion.core.aiding.gnss import GnssPosition
from gnss_ins_fusion.core.config import engine_config
from gnss_ins_fusion.core.engine import imu_guard, runner
from gnss_ins_fusion.core.engine.ins_engine import InsEngine
from gnss_ins_fusion.core.nav import earth
from gnss_ins_fusion.core.nav.imu_grades import preset
from gnss_ins_fusion.core.nav.state import NavState
from gnss_ins_fusion.sim import scenarios
from gnss_ins_fusion.sim.experiment import gnss_measurements
from gnss_ins_fusion.sim.gnss_sim import GnssConfig, simulate_gnss
from gnss_ins_fusion.sim.imu_sim import simulate_imu
import numpy as np
import pytest
from sim_helpers import run_from_truth


@pytest.fixture(scope='module')
def static():
    truth = scenarios.static(duration=20.0, rate=100.0)
    return truth, simulate_imu(truth, preset('perfect'), seed=0)


def _engine(truth, imu, params=None, vel=(0.0, 0.0, 0.0)):
    # no NHC/ZUPT unless asked: the innovations counted are the measurements' own
    p = {'imu.grade': 'industrial', 'vehicle.kind': 'free'}
    p.update(params or {})
    e = InsEngine(engine_config(p))
    nav = NavState(t=float(imu.t[0]), lat=truth.lat[0], lon=truth.lon[0], h=truth.h[0],
                   vel_ned=np.array(vel, float), quat_nb=truth.quat_nb[0])
    e.add_imu(imu.t[0], imu.gyro[0], imu.accel[0])
    e.initialize(nav, np.eye(e.idx.dim) * 1e-2)
    return e


def _fix(truth, t, dn=0.0, var=1.0):
    r_m, _ = earth.radii(truth.lat[0])
    return GnssPosition(t, truth.lat[0] + dn / (r_m + truth.h[0]), truth.lon[0], truth.h[0],
                        np.eye(3) * var)


@pytest.mark.parametrize('tm', [1.000, 1.005])
def test_late_fix_on_or_between_samples_is_counted_once(static, tm):
    truth, imu = static
    e = _engine(truth, imu)
    seen = []
    e.on_innovation = seen.append
    for k in range(1, 200):
        if abs(imu.t[k] - 1.2) < 1e-9:
            e.add_measurement(_fix(truth, tm, dn=0.5))        # 0.2 s late
        e.add_imu(imu.t[k], imu.gyro[k], imu.accel[k])
    assert e.counters['replays'] == 1
    assert e.counters['gnss_pos_accepted'] == 1
    assert len(seen) == 1 and seen[0].time == pytest.approx(tm)


def test_history_stays_bounded_with_fast_aiding(static):
    """Aiding faster than the covariance interval must not stop the checkpoints."""
    truth, imu = static
    e = _engine(truth, imu, {'nhc.enable': True, 'nhc.interval': 0.02})
    sizes = []
    for k in range(1, len(imu.t)):
        e.add_imu(imu.t[k], imu.gyro[k], imu.accel[k])
        if k % 500 == 0:
            sizes.append(len(e.timeline.log))
    assert max(sizes) < 200 and max(sizes) - min(sizes) < 20
    assert imu.t[-1] - e.timeline.checkpoints[0].t < 1.5


def test_late_fixes_with_constraints_equal_on_time():
    """With NHC and ZUPT the late run still reproduces the on-time run exactly."""
    truth = scenarios.car_drive(duration=80.0, rate=100.0)
    imu = simulate_imu(truth, preset('industrial'), seed=2, misalignment=False)
    # the online time-offset estimate solves at each GNSS velocity's arrival and its
    # uncertainty enters the fixes' R (`TimeOffset.inflate`): off here (8.8 mm otherwise);
    # so is the fix-error share's estimator, which takes the fixes as they arrive (0.7 mm;
    # test_fix_error bounds late runs with it)
    sols = [run_from_truth(truth, imu, 2500, GnssConfig(rate=5.0, latency=latency),
                           {'nhc.enable': True, 'zupt.enable': True,
                            'gnss.time_offset_estimate': 'off',
                            'fixcorr.states': 'never'}, seed=3)[::-1]
            for latency in (0.0, 0.25)]
    (s0, e0), (s1, e1) = sols
    assert e1.counters['replays'] > 100 and e0.counters['nhc_accepted'] > 100
    d = earth.lla_to_ned(s1.lat[-1], s1.lon[-1], s1.h[-1], s0.lat[-1], s0.lon[-1], s0.h[-1])
    assert np.linalg.norm(d) < 1e-6
    np.testing.assert_allclose(s1.P[-1], s0.P[-1], rtol=1e-6, atol=1e-12)


def test_reset_inside_pending_loop_with_constraints(static):
    truth, imu = static
    # (reset_confirm_time 0: a streak of one fix may move the position, the old rule; the
    # default holds a jump the INS did not make until the following fixes confirm it)
    e = _engine(truth, imu, {'filter.reset_after_rejections': 1, 'nhc.enable': True,
                             'nhc.interval': 0.001, 'filter.reset_confirm_time': 0.0})
    for k in range(1, 300):
        if k in (150, 160):
            # the first moves the position to it, the second (as far the other way) is a
            # second rejection in a row: the engine aligns again, inside the pending loop
            e.add_measurement(_fix(truth, imu.t[k + 1], dn=500.0 if k == 150 else -500.0,
                                   var=0.01))
        e.add_imu(imu.t[k], imu.gyro[k], imu.accel[k])
    assert e.counters['watchdog_position_resets'] == 1
    assert e.counters['resets'] == 1 and e.counters['gnss_pos_rejected'] == 2


def test_late_rejections_still_trigger_the_position_reset():
    truth = scenarios.car_drive(duration=200.0, rate=50.0)
    imu = simulate_imu(truth, preset('industrial'), seed=5)
    cfg = GnssConfig(rate=1.0, latency=0.2, steps=((100.0, 200.0, (300.0, 0.0, 0.0)),))
    e = InsEngine(engine_config({'imu.grade': 'industrial'}))
    runner.run(e, imu.t, imu.gyro, imu.accel, gnss_measurements(simulate_gnss(truth, cfg, 6)))
    assert e.counters['replays'] > 100
    # late (0.2 s) fixes, re-applied in replays: the streak is still counted once per fix;
    # the step is a jump the INS did not make, so the reset waits until the fixes agreed
    # for filter.reset_confirm_time (20 s at 1 Hz: the 21st fix), no longer the 10th
    assert e.counters['watchdog_position_resets'] == 1 and e.counters['resets'] == 0
    assert e.counters['gnss_pos_rejected'] == 21
    assert e.counters['watchdog_position_reset_refused'] == 1


def test_imu_gap_is_bridged_then_resets_when_too_long(static):
    truth, imu = static
    for gap, want_reset in ((99, False), (700, True)):       # 0.99 s and 7 s without IMU
        e = _engine(truth, imu, vel=(20.0, 0.0, 0.0))
        last = None
        for k in range(1, 1000):
            if 100 < k < 100 + gap:
                continue
            e.add_imu(imu.t[k], imu.gyro[k], imu.accel[k])
            if k == 100 + gap:
                # held until the next sample confirms the stamp (`imu_guard`)
                assert e.counters['imu_gap'] == 0
            if k == 101 + gap:
                last = k
                break
        # a dropout is a gap, not a clock jump (main counted it as both)
        assert e.counters['imu_gap'] == 1 and e.counters.get('imu_time_jumps', 0) == 0
        assert (e.counters['resets'] == 1) is want_reset
        if not want_reset:
            n = e.nav_state()
            d = earth.lla_to_ned(n.lat, n.lon, n.h, truth.lat[0], truth.lon[0], truth.h[0])
            # 20 m/s north, no acceleration: the gap is dead-reckoned, not frozen
            assert d[0] == pytest.approx(20.0 * (imu.t[last] - imu.t[0]), abs=0.05)


@pytest.mark.parametrize('gap', [99, 30])
def test_gap_adds_the_motion_the_rates_miss(static, gap):
    # a 0.99 s gap bridged with the last rates, a 0.3 s one integrated (one rule for both):
    # the velocity and attitude variances grow by (BRIDGE_ACCEL dt)^2 and (BRIDGE_RATE dt)^2
    # over the same run without the gap
    truth, imu = static
    assert bool(imu.t[100 + gap] - imu.t[100] > 0.5) is (gap == 99)     # filter.max_imu_gap
    var = []
    for skip in (0, gap):
        e = _engine(truth, imu)
        for k in range(1, 300):
            if not 100 < k < 100 + skip:
                e.add_imu(imu.t[k], imu.gyro[k], imu.accel[k])
        e.flush_covariance()
        d = np.diag(e.kf.P)
        var.append((d[e.idx.VEL], d[e.idx.ATT]))
    dt = imu.t[100 + gap] - imu.t[100]
    grown_v, grown_a = var[1][0] - var[0][0], var[1][1] - var[0][1]
    assert np.all(grown_v > 0.9 * (imu_guard.BRIDGE_ACCEL * dt) ** 2)
    assert np.all(grown_a > 0.9 * (imu_guard.BRIDGE_RATE * dt) ** 2)
    # the vertical velocity, which no tilt error couples to (f x phi is horizontal at rest),
    # by no more than that
    assert grown_v[2] < 1.2 * (imu_guard.BRIDGE_ACCEL * dt) ** 2


def test_clock_jump_back_resets_small_steps_are_rejected(static):
    truth, imu = static
    e = _engine(truth, imu)
    for k in range(1, 200):
        e.add_imu(imu.t[k], imu.gyro[k], imu.accel[k])
    assert not e.add_imu(imu.t[199] - 0.3, imu.gyro[0], imu.accel[0])   # out of order
    assert e.counters['imu_time_not_increasing'] == 1 and e.counters['resets'] == 0
    assert e.add_imu(imu.t[10], imu.gyro[0], imu.accel[0])               # clock restarted?
    assert e.counters['resets'] == 0            # held: the next sample decides
    assert e.add_imu(imu.t[11], imu.gyro[0], imu.accel[0])               # it did
    assert e.counters['resets'] == 1 and e.counters['imu_time_jumps'] == 1
    assert e.status.name == 'ALIGNING' and e.degraded[0].startswith('time jumped back')


def _exact_gnss_drive(duration):
    """
    Make a car drive: a perfect IMU, (almost) exact GNSS, an engine told the initial heading.

    Return (truth, imu, measurements in arrival order, engine).
    """
    truth = scenarios.car_drive(duration=duration, rate=20.0)
    imu = simulate_imu(truth, preset('perfect'), seed=1)
    gnss = simulate_gnss(truth, GnssConfig(rate=1.0, sigma_h=1e-6, sigma_v=1e-6,
                                           sigma_vel=1e-6), seed=3)
    e = InsEngine(engine_config({'imu.grade': 'industrial',
                                 'init.heading_deg': math.degrees(truth.euler[0, 2])}))
    return truth, imu, gnss_measurements(gnss), e


def test_start_at_the_fix_stamp_when_the_fix_comes_first():
    """
    Start at the fix stamp when the fix comes first.

    A fix usually arrives before the IMU sample at its stamp: the state built at the fix
    time must be labelled with the fix time, not the previous sample's.
    """
    truth, imu, meas, e = _exact_gnss_drive(120.0)
    t_start = None
    j = 0
    for k in range(len(imu.t)):
        while j < len(meas) and meas[j][0] <= imu.t[k]:
            e.add_measurement(meas[j][1])
            j += 1
        e.add_imu(imu.t[k], imu.gyro[k], imu.accel[k])
        if e.kf is not None and t_start is None:
            t_start = e.startup.t_start
            break
    i = np.argmin(np.abs(truth.t - t_start))
    assert abs(truth.t[i] - t_start) < 1e-9
    n = e.nav_state()
    d = earth.lla_to_ned(n.lat, n.lon, n.h, truth.lat[i], truth.lon[i], truth.h[i])
    assert np.linalg.norm(d) < 0.05


def test_fix_ahead_of_the_imu_defers_the_start_and_loses_no_sample():
    """
    Defer the start for a fix ahead of the IMU, and lose no sample.

    A fix can arrive before IMU samples stamped earlier than it (two drivers, two
    latencies, a DDS executor's order): the start waits for the IMU to reach the fix time
    instead of dropping those samples as 'not increasing'.
    """
    truth, imu, meas, e = _exact_gnss_drive(60.0)
    j = 0
    t_start = None
    for k in range(len(imu.t)):
        # each fix arrives 3 IMU samples (0.15 s) before the sample at its stamp
        while j < len(meas) and meas[j][0] <= imu.t[k] + 0.15 + 1e-9:
            e.add_measurement(meas[j][1])
            j += 1
        assert e.add_imu(imu.t[k], imu.gyro[k], imu.accel[k])
        if e.kf is not None and t_start is None:
            t_start = e.startup.t_start
    assert e.counters['imu_time_not_increasing'] == 0
    assert e.counters['imu'] == len(imu.t) and e.counters['starts'] == 1
    i = int(np.argmin(np.abs(truth.t - t_start)))
    assert abs(truth.t[i] - t_start) < 1e-9            # started at a fix stamp
    n = e.nav_state()
    d = earth.lla_to_ned(n.lat, n.lon, n.h, truth.lat[-1], truth.lon[-1], truth.h[-1])
    assert np.linalg.norm(d) < 0.05


def test_the_solution_record_skips_the_slots_of_a_gap(static):
    """After a gap the runner samples every interval again, not every sample to catch up."""
    truth, imu = static
    e = _engine(truth, imu)
    keep = (imu.t < 5.0) | (imu.t > 8.0)           # a 3 s gap: bridged, no reset
    sol = runner.run(e, imu.t[1:][keep[1:]], imu.gyro[1:][keep[1:]], imu.accel[1:][keep[1:]],
                     interval=0.1)
    assert e.counters['imu_gap_bridged'] == 1 and e.counters['resets'] == 0
    steps = np.diff(sol.t)
    # on the grid of the start (one shorter step after the gap); a burst of 0.01 s before
    assert steps.min() > 0.05
    assert steps.max() == pytest.approx(3.0, abs=0.2)
    assert len(sol.t) == pytest.approx((imu.t[-1] - imu.t[1] - 3.0) / 0.1, abs=2)
