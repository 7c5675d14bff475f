"""
Start-up that always produces output (issue 15): heading-free mode, glitches, handover.

Engine-level, on short simulations at a low IMU rate; the faults are injected here.
"""

import math

from gnss_ins_fusion.core.aiding.gnss import GnssPosition, GnssVelocity
from gnss_ins_fusion.core.config import engine_config
from gnss_ins_fusion.core.engine import runner
from gnss_ins_fusion.core.engine.ins_engine import InsEngine
from gnss_ins_fusion.core.init.alignment import AlignmentStatus
from gnss_ins_fusion.core.init.course import BaselineCourse
from gnss_ins_fusion.core.init.quiet_level import MAX_STATIC_RATE, QuietLevel
from gnss_ins_fusion.core.init.stationary import StationaryDetector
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

RATE = 50.0


def _errors(sol, truth):
    """Horizontal position error [m] and speed error [m/s] of every output epoch."""
    k = np.searchsorted(truth.t, sol.t - 1e-9)
    r_sol = np.array(earth.lla_to_ned(sol.lat, sol.lon, sol.h, truth.lat[0], truth.lon[0],
                                      truth.h[0]))
    r_true = np.array(earth.lla_to_ned(truth.lat[k], truth.lon[k], truth.h[k], truth.lat[0],
                                       truth.lon[0], truth.h[0]))
    d = r_sol - r_true
    return np.hypot(d[:, 0], d[:, 1]), np.linalg.norm(sol.vel_ned - truth.vel_ned[k], axis=1)


def _run(truth, grade, meas, params=None, seed=3, imu=None):
    imu = imu if imu is not None else simulate_imu(truth, preset(grade), seed=seed)
    p = {'imu.grade': grade}
    p.update(params or {})
    eng = InsEngine(engine_config(p))
    sol = runner.run(eng, imu.t, imu.gyro, imu.accel, meas, interval=0.1)
    return eng, sol


def _parked(duration=60.0):
    return scenarios.static(duration=duration, rate=RATE, heading=0.7)


def test_parked_start_outputs_within_5_s_heading_free():
    truth = _parked()
    gnss = simulate_gnss(truth, GnssConfig(rate=1.0, sigma_vel=0.1), seed=4)
    eng, sol = _run(truth, 'consumer', gnss_measurements(gnss))
    assert len(sol.t) and sol.t[0] <= gnss.t[0] + 5.0
    assert sol.t[-1] >= truth.t[-1] - 0.5                 # to the end
    assert eng.status is AlignmentStatus.HEADING_FREE and eng.kf is None
    assert eng.initializer.reason == 'heading-free: heading not yet observable'
    hz, dv = _errors(sol, truth)
    assert hz.max() < 5.0 and dv.max() < 0.3
    # honest: the yaw sigma is that of a uniform heading, the position sigma small
    P = eng.covariance()
    assert math.sqrt(P[8, 8]) == pytest.approx(math.pi / math.sqrt(3.0))
    assert 0.1 < math.sqrt(P[0, 0]) < 5.0
    # levelled from the rest
    roll, pitch, _ = quat_to_euler(sol.quat_nb[-1])
    assert abs(roll) < 0.02 and abs(pitch) < 0.02     # consumer accelerometer bias / g


def _spiked(gnss, k, offset_ned):
    """Measurements with fix ``k`` moved by ``offset_ned`` [m] (a GNSS spike)."""
    out = []
    for a, m in gnss_measurements(gnss):
        if isinstance(m, GnssPosition) and abs(m.time - gnss.t[k]) < 1e-9:
            lat, lon, h = earth.ned_to_lla(np.asarray(offset_ned, float), m.lat, m.lon, m.h)
            m = GnssPosition(m.time, float(lat), float(lon), float(h), m.cov_ned)
        out.append((a, m))
    return out


@pytest.mark.parametrize('k', [0, 1, 2, 10])
def test_a_707_m_spike_never_starts_nor_moves_the_solution(k):
    truth = _parked(30.0)
    gnss = simulate_gnss(truth, GnssConfig(rate=1.0, sigma_vel=0.1), seed=5)
    eng, sol = _run(truth, 'industrial', _spiked(gnss, k, [500.0, 500.0, 0.0]))
    assert sol.t[0] <= gnss.t[0] + 5.0
    hz, dv = _errors(sol, truth)
    assert hz.max() < 5.0 and dv.max() < 0.3             # no phantom velocity


def test_null_island_fixes_are_refused_and_never_start():
    truth = _parked(30.0)
    gnss = simulate_gnss(truth, GnssConfig(rate=1.0, sigma_vel=0.1), seed=6)
    meas = [(a, GnssPosition(m.time, 0.0, 0.0, 0.0, m.cov_ned)
             if isinstance(m, GnssPosition) and m.time < 8.0 else m)
            for a, m in gnss_measurements(gnss)]
    eng, sol = _run(truth, 'industrial', meas)
    assert eng.counters['gnss_pos_implausible'] >= 7
    assert sol.t[0] > 8.0 and sol.t[0] < 8.0 + 5.0
    hz, _ = _errors(sol, truth)
    assert hz.max() < 5.0


def test_30_m_spike_after_an_imu_dropout_while_parked_gives_no_phantom_velocity():
    truth = _parked(30.0)
    imu = simulate_imu(truth, preset('consumer'), seed=7)
    keep = (imu.t < 10.0) | (imu.t > 11.0)                 # 1 s without IMU data
    imu.t, imu.gyro, imu.accel = imu.t[keep], imu.gyro[keep], imu.accel[keep]
    gnss = simulate_gnss(truth, GnssConfig(rate=1.0, sigma_vel=0.1), seed=8)
    k = int(np.searchsorted(gnss.t, 11.0))
    eng, sol = _run(truth, 'consumer', _spiked(gnss, k, [30.0, 0.0, 0.0]), imu=imu)
    hz, dv = _errors(sol, truth)
    assert hz.max() < 5.0 and dv.max() < 0.3


def test_a_start_without_gnss_velocity_needs_a_consistent_cluster():
    """Positions only: the first output is the third fix, with the fitted velocity (no spike)."""
    truth = _parked(20.0)
    gnss = simulate_gnss(truth, GnssConfig(rate=1.0), seed=9)
    meas = [(a, m) for a, m in _spiked(gnss, 1, [30.0, 0.0, 0.0])
            if isinstance(m, GnssPosition)]
    eng, sol = _run(truth, 'industrial', meas)
    assert not eng.initializer.vels
    hz, dv = _errors(sol, truth)
    assert hz.max() < 5.0 and dv.max() < 0.5


def _stand_then_drive(stand_s, heading, speed=8.0):
    segs = [Segment('cruise', stand_s), Segment('accelerate', 8.0, speed=speed),
            Segment('cruise', 10.0), Segment('turn', 6.0, yaw_rate=math.radians(15.0)),
            Segment('cruise', 10.0)]
    return generate_truth(segs, 'car', rate=RATE, heading0=heading)


def test_car_standing_2_minutes_then_driving_converges_and_hands_over_continuously():
    heading = math.radians(-100.0)
    truth = _stand_then_drive(120.0, heading)
    gnss = simulate_gnss(truth, GnssConfig(rate=1.0, sigma_vel=0.1), seed=10)
    eng, sol = _run(truth, 'consumer', gnss_measurements(gnss))
    assert sol.t[0] <= gnss.t[0] + 5.0
    assert eng.status is AlignmentStatus.NAVIGATING and eng.startup.t_start > 120.0
    hz, dv = _errors(sol, truth)
    assert hz.max() < 5.0
    # handover: no step (the output moves by what the vehicle moves, plus the fix update of
    # the epoch it happens at: 1 Hz fixes of 1.5 m sigma, accelerating at 1 m/s^2)
    i = int(np.searchsorted(sol.t, eng.startup.t_start))
    r = np.array(earth.lla_to_ned(sol.lat, sol.lon, sol.h, sol.lat[0], sol.lon[0], sol.h[0]))
    k = np.searchsorted(truth.t, sol.t - 1e-9)
    step = np.linalg.norm(r[i - 2:i + 3, :2] - r[i - 3:i + 2, :2], axis=1)
    moved = np.linalg.norm(truth.vel_ned[k[i - 2:i + 3], :2], axis=1) * 0.1
    assert np.all(step < moved + 1.0), (step, moved)
    assert hz[i:i + 20].max() < 1.5
    # heading within a few degrees once moving
    yaw = np.array([quat_to_euler(q)[2] for q in sol.quat_nb])
    err = np.degrees(np.abs(wrap_angle(yaw - truth.euler[k, 2])))
    assert err[sol.t > eng.startup.t_start + 10.0].max() < 5.0


def test_slow_rover_short_rest_consumer_gyro_bias():
    """0.4 m/s, 1 s of rest, 1000 deg/h gyro bias: output at once, heading after moving."""
    segs = [Segment('cruise', 1.0), Segment('accelerate', 2.0, speed=0.4),
            Segment('cruise', 20.0), Segment('turn', 10.0, yaw_rate=math.radians(9.0)),
            Segment('cruise', 30.0)]
    truth = generate_truth(segs, 'car', rate=RATE, heading0=math.radians(40.0))
    spec = preset('consumer').replace(gyro_bias_turn_on=1000.0)
    imu = simulate_imu(truth, spec, seed=11)
    gnss = simulate_gnss(truth, GnssConfig(rate=1.0, sigma_h=1.0, sigma_vel=0.05), seed=12)
    eng, sol = _run(truth, 'consumer', gnss_measurements(gnss), imu=imu)
    assert sol.t[0] <= gnss.t[0] + 5.0
    assert sol.t[-1] >= truth.t[-1] - 0.5
    assert eng.kf is not None
    hz, _ = _errors(sol, truth)
    assert hz.max() < 5.0


def test_a_turning_vehicle_is_never_declared_static():
    """9.6 deg/s of turn with very little vibration: the mean-rate test refuses it."""
    rng = np.random.default_rng(1)
    det = StationaryDetector(0.5, 0.3, 0.02, gyro_mean_thresh=MAX_STATIC_RATE,
                             quiet=QuietLevel((0.01, 0.001), (0.3, 0.02)))
    n = int(60 * RATE)
    t = np.arange(n) / RATE
    w = np.column_stack([rng.normal(0, 0.002, n), rng.normal(0, 0.002, n),
                         math.radians(9.6) + rng.normal(0, 0.002, n)])
    f = np.array([0.0, 0.07, -9.81]) + rng.normal(0, 0.01, (n, 3))
    assert not any(det.update(t[k], w[k], f[k]) for k in range(n))


def test_engine_vibration_at_rest_is_rest_and_motion_is_not():
    """Rest with 0.12 m/s^2 of vibration (above the old 0.05 threshold), then driving."""
    rng = np.random.default_rng(2)
    det = StationaryDetector(0.5, 0.3, 0.02, gyro_mean_thresh=MAX_STATIC_RATE,
                             quiet=QuietLevel((0.05, 0.005), (0.3, 0.02)))
    n = int(20 * RATE)
    t = np.arange(2 * n) / RATE
    f = np.array([0.0, 0.0, -9.81]) + rng.normal(0, 0.07, (2 * n, 3))
    w = rng.normal(0, 0.003, (2 * n, 3))
    f[n:] += rng.normal(0, 0.6, (n, 3))                  # driving: road and manoeuvres
    w[n:, 2] += 0.1 * np.sin(t[n:])
    out = np.array([det.update(t[k], w[k], f[k]) for k in range(2 * n)])
    assert out[int(2 * RATE):n].mean() > 0.95
    assert not out[n + int(RATE):].any()


def test_gnss_velocity_is_used_at_start(monkeypatch):
    """A parked start with GNSS velocity 0 m/s: the start velocity is near zero, not a diff."""
    truth = _parked(10.0)
    gnss = simulate_gnss(truth, GnssConfig(rate=1.0, sigma_vel=0.05), seed=13)
    meas = list(gnss_measurements(gnss))
    assert any(isinstance(m, GnssVelocity) for _, m in meas)
    eng, sol = _run(truth, 'industrial', meas)
    assert np.abs(sol.vel_ned).max() < 0.2


def test_positions_only_car_accelerating_from_rest_is_followed_and_gets_its_heading():
    """No GNSS velocity, a smooth start (looks like rest to the IMU's spread tests)."""
    heading = math.radians(135.0)
    segs = [Segment('cruise', 2.0), Segment('accelerate', 4.0, speed=6.0),
            Segment('cruise', 20.0)]
    truth = generate_truth(segs, 'car', rate=RATE, heading0=heading)
    gnss = simulate_gnss(truth, GnssConfig(rate=1.0), seed=14)
    meas = [(a, m) for a, m in gnss_measurements(gnss) if isinstance(m, GnssPosition)]
    eng, sol = _run(truth, 'industrial', meas)
    # the level frame senses the acceleration: no rest, no fix rejected, no rebuild
    assert eng.counters['gnss_pos_rejected_heading_free'] == 0
    assert eng.kf is not None and eng.startup.t_start < 12.0
    hz, _ = _errors(sol, truth)
    # 1 Hz fixes of 1.5 m sigma and 1.5 m/s^2 from rest: the constant-velocity output lags
    # a little while the car accelerates (6 m at most here), then the INS follows
    assert hz.max() < 8.0 and hz[sol.t > 10.0].max() < 2.5
    k = int(np.searchsorted(truth.t, sol.t[-1] - 1e-9))
    yaw = quat_to_euler(sol.quat_nb[-1])[2]
    assert abs(math.degrees(wrap_angle(yaw - truth.euler[k, 2]))) < 5.0


def test_baseline_course_over_a_straight_stretch_and_not_over_a_turn():
    rng = np.random.default_rng(3)
    course = math.radians(-70.0)
    base = BaselineCourse(window=10.0)
    for k in range(11):
        r = k * 1.0 * np.array([math.cos(course), math.sin(course)]) + rng.normal(0, 0.5, 2)
        base.add(float(k), r, 0.25, 0.001 * k, True)
    first = base.epochs[0]
    dist = math.hypot(r[0] - first[1], r[1] - first[2])
    psi, sigma = base.course()
    # sqrt(2 (0.25 + 0.25) + (0.1 m/s x 10 s)^2) / |dr|
    assert sigma == pytest.approx(math.sqrt(2.0) / dist, rel=1e-9)
    assert abs(wrap_angle(psi - course)) < 3.0 * sigma
    # a turn of 10 deg in the level frame cuts the baseline to the straight part
    base.add(11.0, r + [0.0, 1.0], 0.25, math.radians(10.0), True)
    assert base.course() is None
    base.add(12.0, r + [0.0, 2.0], 0.25, math.radians(10.0), False)
    assert base.course() is None                       # at rest: no course
