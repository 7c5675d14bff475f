"""
Start-up (core/initializer.py through core/engine.py) on short seeded simulations.

Each test feeds IMU samples and GNSS fixes in arrival order (as `core.runner.run` does) and
stops at the moment navigation starts, so the state and covariance handed to the filter are
inspected before any measurement update has touched them.
"""

import math

from gnss_ins_fusion.core.config import engine_config
from gnss_ins_fusion.core.engine import runner
from gnss_ins_fusion.core.engine.ins_engine import InsEngine
from gnss_ins_fusion.core.init.alignment import AlignmentStatus
from gnss_ins_fusion.core.init.initializer import NOT_OBSERVABLE
from gnss_ins_fusion.core.nav import earth
from gnss_ins_fusion.core.nav.attitude import quat_to_euler, wrap_angle
from gnss_ins_fusion.core.nav.imu_grades import preset
from gnss_ins_fusion.sim import scenarios
from gnss_ins_fusion.sim.experiment import gnss_measurements
from gnss_ins_fusion.sim.gnss_sim import GnssConfig, simulate_gnss
from gnss_ins_fusion.sim.imu_sim import simulate_imu
from gnss_ins_fusion.sim.trajectory import generate_truth, Segment
import numpy as np
import pytest
from sim_helpers import start_from

RATE = 50.0                                  # [Hz] IMU rate: low, for speed
DEG_H = math.pi / 180.0 / 3600.0             # 1 deg/h in rad/s
YAW = 8                                      # index of the yaw (down) attitude error


def _static_then_drive(static_s, heading, speed=10.0):
    """Car at rest for ``static_s`` seconds, then straight acceleration to ``speed``."""
    segs = [Segment('cruise', static_s), Segment('accelerate', 10.0, speed=speed),
            Segment('cruise', 5.0)]
    return generate_truth(segs, 'car', rate=RATE, heading0=heading)


def _sample(truth, t):
    return int(np.searchsorted(truth.t, t - 1e-9))


# ---------------------------------------------------------------- (a) gyrocompassing
@pytest.mark.parametrize('heading_deg', [30.0, -135.0])
def test_navigation_grade_gyrocompasses_while_static(heading_deg):
    heading = math.radians(heading_deg)
    truth = scenarios.static(duration=60.0, rate=RATE, lat=math.radians(45.0), heading=heading)
    imu = simulate_imu(truth, preset('navigation'), seed=3)
    gnss = simulate_gnss(truth, GnssConfig(rate=1.0), seed=4)
    eng = InsEngine(engine_config({'imu.grade': 'navigation'}))
    # positions only: no velocity information at all, so the heading cannot come from motion
    nav, P0, t_fix = start_from(eng, imu, gnss_measurements(gnss, velocity=False))
    assert nav is not None
    assert eng.status is AlignmentStatus.NAVIGATING
    assert eng.initializer.reason == 'started'
    assert eng.counters['starts'] == 1
    # started after the static levelling window, long before the data ends, at rest
    cfg = eng.cfg
    assert cfg.static_duration <= nav.t < cfg.static_duration + 2.0
    assert np.all(truth.vel_ned == 0.0)
    # the velocity of the heading-free filter held at zero by the rest (zero-velocity updates)
    assert np.linalg.norm(nav.vel_ned) < 0.01
    assert eng.initializer.aligner.ready and not eng.initializer.aligner.frozen
    # heading from the Earth rate: within 1 deg, with the gyrocompass sigma (below the
    # auto limit of 2 deg, and not the 3 deg of a heading from GNSS velocity)
    roll, pitch, yaw = quat_to_euler(nav.quat_nb)
    assert abs(math.degrees(wrap_angle(yaw - heading))) < 1.0
    yaw_sigma = math.sqrt(P0[YAW, YAW])
    assert yaw_sigma < cfg.gyrocompass_max_sigma
    assert yaw_sigma != pytest.approx(cfg.heading_sigma)
    # the gyrocompass sigma by hand, ARW N over T s at latitude L: N / sqrt(T) / (Omega cos L)
    # (the navigation-grade bias and tilt terms are much smaller)
    n_dens = 0.002 * math.pi / 180.0 / 60.0
    t_win = eng.initializer.aligner.duration
    by_hand = n_dens / math.sqrt(t_win) / (earth.OMEGA_IE * math.cos(math.radians(45.0)))
    assert yaw_sigma == pytest.approx(by_hand, rel=0.1)
    # levelled: roll and pitch near zero
    assert abs(roll) < 1e-3 and abs(pitch) < 1e-3


def test_gyrocompass_off_blocks_the_static_start():
    truth = scenarios.static(duration=20.0, rate=RATE, heading=0.5)
    imu = simulate_imu(truth, preset('navigation'), seed=3)
    gnss = simulate_gnss(truth, GnssConfig(rate=1.0), seed=4)
    eng = InsEngine(engine_config({'imu.grade': 'navigation', 'init.gyrocompass': 'off'}))
    nav, _, _ = start_from(eng, imu, gnss_measurements(gnss))
    assert nav is None and eng.kf is None
    # no INS, but output: heading-free, with an unknown heading
    assert eng.status is AlignmentStatus.HEADING_FREE
    assert eng.initializer.reason == NOT_OBSERVABLE
    assert eng.has_output and eng.nav_state() is not None
    P = eng.covariance()
    assert math.sqrt(P[YAW, YAW]) == pytest.approx(math.pi / math.sqrt(3.0))
    assert math.sqrt(P[0, 0]) < 5.0


# ---------------------------------------------------------------- (b) heading from motion
def test_industrial_heading_free_at_rest_then_heading_from_motion():
    """
    At rest: heading-free output from the third fix on; moving: the heading, at any speed.

    (Was: the start waited for init.min_speed = 3 m/s.  Now the position is output at once
    and the heading comes from velocity matching or a course of small sigma, not a speed.)
    """
    heading = math.radians(60.0)
    truth = _static_then_drive(20.0, heading)
    imu = simulate_imu(truth, preset('industrial'), seed=5)
    gnss = simulate_gnss(truth, GnssConfig(rate=1.0, sigma_vel=0.1), seed=6)
    eng = InsEngine(engine_config({'imu.grade': 'industrial'}))
    seen = []

    def probe(engine, t):
        if abs(t - round(t)) < 1e-6:
            seen.append((t, engine.status, engine.initializer.reason))

    nav, P0, t_fix = start_from(eng, imu, gnss_measurements(gnss), probe)
    assert nav is not None and eng.status is AlignmentStatus.NAVIGATING
    assert seen[0][1] is AlignmentStatus.WAITING
    # heading-free from the third 1 Hz fix (a consistent cluster), through the whole rest
    free = [t for t, st, _ in seen if st is AlignmentStatus.HEADING_FREE]
    assert free and free[0] <= gnss.t[0] + 3.0
    assert all(r == NOT_OBSERVABLE for t, st, r in seen
               if st is AlignmentStatus.HEADING_FREE and 7.0 <= t <= 19.0)
    # the INS starts once the car moves (1 m/s^2 from rest, 1 Hz GNSS: a few epochs in)
    assert 20.0 < t_fix < 26.0
    k = _sample(truth, nav.t)
    assert 0.1 < np.hypot(*truth.vel_ned[k, :2])
    yaw = quat_to_euler(nav.quat_nb)[2]
    assert abs(wrap_angle(yaw - heading)) < 3.0 * math.sqrt(P0[YAW, YAW])
    assert math.sqrt(P0[YAW, YAW]) < math.radians(10.0)
    # velocity from the heading-free filter: within a few sigma of the truth
    err = nav.vel_ned - truth.vel_ned[k]
    assert np.all(np.abs(err) < 4.0 * np.sqrt(np.diag(P0[3:6, 3:6])) + 0.05)


# ---------------------------------------------------------------- (c) configured heading
@pytest.mark.parametrize('grade,true_deg,given_deg', [('industrial', 123.0, 123.0),
                                                      ('navigation', 30.0, 40.0)])
def test_configured_heading_starts_while_static(grade, true_deg, given_deg):
    truth = scenarios.static(duration=15.0, rate=RATE, heading=math.radians(true_deg))
    imu = simulate_imu(truth, preset(grade), seed=9)
    gnss = simulate_gnss(truth, GnssConfig(rate=1.0), seed=10)
    eng = InsEngine(engine_config({'imu.grade': grade, 'init.heading_deg': given_deg,
                                   'init.heading_sigma_deg': 0.5,
                                   'init.static_duration': 2.0}))
    nav, P0, _ = start_from(eng, imu, gnss_measurements(gnss))
    assert nav is not None and eng.status is AlignmentStatus.NAVIGATING
    assert nav.t < 5.0                                      # at rest
    assert np.all(truth.vel_ned == 0.0)
    # the configured heading is used as given (it even outranks gyrocompassing)
    yaw = quat_to_euler(nav.quat_nb)[2]
    assert yaw == pytest.approx(math.radians(given_deg), abs=1e-12)
    assert math.sqrt(P0[YAW, YAW]) == pytest.approx(math.radians(0.5), rel=1e-12)


# ---------------------------------------------------------------- (d) initial gyro bias
def test_initial_gyro_bias_from_static_window_consumer():
    heading = math.radians(-120.0)
    static_s = 30.0
    truth = _static_then_drive(static_s, heading)
    spec = preset('consumer')
    imu = simulate_imu(truth, spec, seed=11)
    gnss = simulate_gnss(truth, GnssConfig(rate=1.0), seed=12)
    eng = InsEngine(engine_config({'imu.grade': 'consumer'}))
    nav, P0, _ = start_from(eng, imu, gnss_measurements(gnss))
    assert nav is not None
    k = _sample(truth, nav.t)
    b_true = imu.gyro_bias[k]
    err = nav.gyro_bias - b_true
    # consumer turn-on bias is ~200 deg/h; the static window brings it to a few deg/h.
    # Expected per-axis sigma by hand: white noise of the mean N/sqrt(T), the Gauss-Markov
    # drift between the window mean and the start (variance 2 s^2/tau (T/3 + gap)), and the
    # Earth-rate error Omega cos(L) sigma_yaw from the heading uncertainty
    al = eng.initializer.aligner
    t_win = al.duration
    gap = nav.t - al.t_last
    noise = 0.3 * 60.0 / math.sqrt(t_win)                                   # [deg/h]
    drift = math.sqrt(2.0 * 10.0 ** 2 / 300.0 * (t_win / 3.0 + gap))       # [deg/h]
    earth_err = 15.041 * math.cos(truth.lat[0]) * math.sqrt(P0[YAW, YAW])   # [deg/h]
    sigma = math.hypot(math.hypot(noise, drift), earth_err)
    assert 3.0 < sigma < 6.0                       # "a few deg/h"
    assert np.all(np.abs(err) < 3.5 * sigma * DEG_H), err / DEG_H
    assert np.linalg.norm(err) < 0.2 * np.linalg.norm(b_true)
    # the start covariance admits the improvement (far below the 200 deg/h prior)
    bg_sigma = math.sqrt(P0[9, 9])
    assert bg_sigma < 0.2 * eng.cfg.gyro_bias_sigma0
    assert np.all(np.abs(err) < 3.0 * bg_sigma)

    # Sharper: against the sensor error actually present in the window (bias + noise +
    # scale/misalignment of the Earth rate), the only remaining error is the Earth rate
    # resolved with the initial attitude error: |d omega| <= Omega * |attitude error|
    w = (truth.t >= al.t0) & (truth.t <= al.t_last)
    assert np.count_nonzero(w) == al.n
    window_error = (imu.gyro[w] - truth.omega_ib_b[w]).mean(axis=0)
    eul_err = wrap_angle(quat_to_euler(nav.quat_nb) - truth.euler[k])
    bound = earth.OMEGA_IE * np.linalg.norm(eul_err) * 1.01 + 1e-3 * DEG_H
    assert np.all(np.abs(nav.gyro_bias - window_error) <= bound), \
        (nav.gyro_bias - window_error) / DEG_H


def test_runner_output_starts_with_the_initialized_state():
    """The same start through `core.runner.run` (the offline driver) on a static->drive run."""
    truth = _static_then_drive(10.0, math.radians(10.0))
    imu = simulate_imu(truth, preset('industrial'), seed=13)
    gnss = simulate_gnss(truth, GnssConfig(rate=2.0), seed=14)
    eng = InsEngine(engine_config({'imu.grade': 'industrial'}))
    sol = runner.run(eng, imu.t, imu.gyro, imu.accel, gnss_measurements(gnss), interval=0.5)
    assert eng.status is AlignmentStatus.NAVIGATING and eng.counters['starts'] == 1
    # output from the heading-free start (within 5 s of the first fix), INS after the rest
    assert sol.t[0] <= gnss.t[0] + 5.0
    assert eng.startup.t_start > 10.0
    k = _sample(truth, eng.startup.t_start)
    assert np.hypot(*truth.vel_ned[k, :2]) > 0.1
    i = int(np.searchsorted(sol.t, eng.startup.t_start)) + 1
    assert abs(math.degrees(wrap_angle(quat_to_euler(sol.quat_nb[i])[2] - math.radians(10.0)))) \
        < 10.0
