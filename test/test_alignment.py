"""Tests of coarse levelling, gyrocompassing, the static aligner and motion heading."""

import math

from gnss_ins_fusion.core.init.alignment import AlignmentStatus, StaticAligner
from gnss_ins_fusion.core.init.course import heading_from_velocity, heading_sigma_from_velocity
from gnss_ins_fusion.core.init.levelling import (expected_heading_sigma, gyrocompass,
                                                 level_from_specific_force)
from gnss_ins_fusion.core.nav import earth
from gnss_ins_fusion.core.nav.attitude import euler_to_mat, wrap_angle
from gnss_ins_fusion.core.nav.units import arw_to_si, deg_per_h_to_si, ug_to_si, vrw_to_si
import numpy as np
import pytest

LAT = math.radians(45.0)


def static_truth(roll, pitch, yaw, lat=LAT, h=0.0):
    """Noise-free static specific force and angular rate in FRD."""
    mat_bn = euler_to_mat(roll, pitch, yaw).T
    f_b = mat_bn @ np.array([0.0, 0.0, -earth.gravity(lat, h)])
    w_b = mat_bn @ earth.earth_rate_ned(lat)
    return f_b, w_b


def test_levelling_exact_for_random_attitudes():
    rng = np.random.default_rng(1)
    lim = math.radians(85.0)
    for _ in range(500):
        roll = rng.uniform(-math.pi, math.pi)
        pitch = rng.uniform(-lim, lim)
        yaw = rng.uniform(-math.pi, math.pi)
        f_b, _ = static_truth(roll, pitch, yaw)
        r, p = level_from_specific_force(f_b)
        assert abs(wrap_angle(r - roll)) < 1e-12
        assert abs(p - pitch) < 1e-12


@pytest.mark.parametrize('roll,pitch', [(0.0, 0.0), (0.3, -0.6), (-1.2, -1.4), (2.9, 0.2)])
def test_levelling_signs(roll, pitch):
    f_b, _ = static_truth(roll, pitch, 0.7)
    # Level: f = (0, 0, -g).  Nose up (pitch > 0): gravity reaction has +x.
    assert np.sign(f_b[0]) == np.sign(pitch) or pitch == 0.0
    r, p = level_from_specific_force(f_b)
    assert r == pytest.approx(roll, abs=1e-12)
    assert p == pytest.approx(pitch, abs=1e-12)


def test_gyrocompass_noise_free():
    rng = np.random.default_rng(2)
    for _ in range(100):
        roll, pitch = rng.uniform(-0.5, 0.5, 2)
        yaw = rng.uniform(-math.pi, math.pi)
        f_b, w_b = static_truth(roll, pitch, yaw)
        assert abs(wrap_angle(gyrocompass(f_b, w_b, roll, pitch) - yaw)) < 1e-9
        assert abs(wrap_angle(gyrocompass(f_b, w_b, None, None) - yaw)) < 1e-9


def test_gyrocompass_within_theoretical_sigma_navigation_grade():
    """Noisy 100 Hz samples for 300 s at 45 deg latitude; |error| < 4 sigma every trial."""
    rng = np.random.default_rng(3)
    rate, dur = 100.0, 300.0
    n = int(rate * dur)
    arw, bias_g = arw_to_si(0.002), deg_per_h_to_si(0.01)
    vrw, bias_a = vrw_to_si(0.002), ug_to_si(25.0)
    tilt = bias_a / 9.8
    sigma = expected_heading_sigma(bias_g, arw, dur, LAT, tilt)
    # ~0.05 deg for this grade: bias/(Omega cos L) dominates.
    assert math.radians(0.02) < sigma < math.radians(0.1)
    errs = []
    for _ in range(20):
        roll, pitch = rng.uniform(-0.1, 0.1, 2)
        yaw = rng.uniform(-math.pi, math.pi)
        f_b, w_b = static_truth(roll, pitch, yaw)
        f = f_b + bias_a * rng.standard_normal(3) + vrw * math.sqrt(rate) * \
            rng.standard_normal((n, 3))
        w = w_b + bias_g * rng.standard_normal(3) + arw * math.sqrt(rate) * \
            rng.standard_normal((n, 3))
        f_m, w_m = f.mean(axis=0), w.mean(axis=0)
        r, p = level_from_specific_force(f_m)
        errs.append(wrap_angle(gyrocompass(f_m, w_m, r, p) - yaw))
    errs = np.array(errs)
    assert np.all(np.abs(errs) < 4.0 * sigma)
    assert np.sqrt(np.mean(errs ** 2)) < 2.0 * sigma


def test_expected_heading_sigma_grades():
    # A consumer gyro (200 deg/h) cannot gyrocompass: sigma is radians, not degrees.
    assert expected_heading_sigma(deg_per_h_to_si(200.0), 0.0, 60.0, LAT) > 1.0
    assert expected_heading_sigma(1e-8, 0.0, 60.0, math.pi / 2) == math.inf
    # Pure bias term.
    b = 1e-7
    assert expected_heading_sigma(b, 0.0, 1.0, 0.0) == pytest.approx(b / earth.OMEGA_IE)


def feed_static(al, t0, dur, roll, pitch, yaw, rng, rate=100.0, f_std=2e-3, w_std=1e-4):
    f_b, w_b = static_truth(roll, pitch, yaw)
    status = None
    for k in range(int(dur * rate)):
        status = al.add(t0 + k / rate, f_b + f_std * rng.standard_normal(3),
                        w_b + w_std * rng.standard_normal(3))
    return status, t0 + int(dur * rate) / rate


def test_static_aligner_levels_and_restarts_on_motion():
    rng = np.random.default_rng(4)
    al = StaticAligner(min_duration_s=5.0, max_accel_std=0.01, max_gyro_std=5e-4,
                       accel_bias_sigma=1e-3)
    assert al.status is AlignmentStatus.WAITING
    roll, pitch, yaw = 0.05, -0.08, 1.0
    status, t = feed_static(al, 0.0, 2.0, roll, pitch, yaw, rng)
    assert status is AlignmentStatus.ALIGNING and al.n_restarts == 0
    # A bump: one sample with a 0.5 m/s^2 jolt.
    f_b, w_b = static_truth(roll, pitch, yaw)
    al.add(t, f_b + np.array([0.5, 0.0, 0.0]), w_b)
    assert al.n_restarts == 1 and al.last_restart_reason == 'spike'
    assert al.duration == 0.0
    # Rotation: gyro std grows -> restart again.
    for k in range(100):
        al.add(t + (k + 1) / 100.0, f_b, w_b + np.array([0.0, 0.0, 0.01 * math.sin(k / 5.0)]))
    assert al.n_restarts >= 2
    t += 1.01
    status, t = feed_static(al, t, 6.0, roll, pitch, yaw, rng)
    assert status is AlignmentStatus.NAVIGATING and al.ready
    sol = al.solution(lat=LAT, gyrocompass=False)
    assert sol.yaw is None and sol.duration >= 5.0
    assert abs(sol.roll - roll) < 1e-3 and abs(sol.pitch - pitch) < 1e-3
    # Tilt sigma ~ accel bias / g (noise of the mean is negligible here).
    assert sol.roll_sigma == pytest.approx(1e-3 / 9.8, rel=0.05)
    with pytest.raises(ValueError):
        sol.quat_nb()
    q = sol.quat_nb(yaw)
    assert q.shape == (4,)
    # The gyro bias guess with the true yaw is ~0 (noise only).
    assert np.all(np.abs(sol.gyro_bias(yaw, LAT)) < 1e-4)
    # Motion after completion freezes the solution instead of restarting.
    n = al.n
    al.add(t, f_b + 1.0, w_b)
    assert al.frozen and al.n == n and al.status is AlignmentStatus.NAVIGATING


def test_static_aligner_time_gap_restarts_and_gyrocompass_output():
    rng = np.random.default_rng(5)
    al = StaticAligner(2.0, 0.01, 5e-4, gyro_bias_sigma=deg_per_h_to_si(0.01))
    feed_static(al, 0.0, 1.0, 0.0, 0.0, 0.3, rng, w_std=0.0)
    al.add(10.0, [0.0, 0.0, -9.8], [0.0, 0.0, 0.0])
    assert al.last_restart_reason == 'time' and al.n == 1
    al.reset()
    feed_static(al, 0.0, 3.0, 0.02, 0.01, 0.3, rng, w_std=1e-7)
    sol = al.solution(lat=LAT, gyrocompass=True)
    assert sol.yaw_sigma > 0.0
    assert abs(wrap_angle(sol.yaw - 0.3)) < 3e-3
    with pytest.raises(ValueError):
        al.solution(gyrocompass=True)


def test_heading_from_velocity_cases():
    assert heading_from_velocity([1.0, 0.0, 0.0], 0.5) == pytest.approx(0.0)
    assert heading_from_velocity([0.0, 2.0, 0.3], 0.5) == pytest.approx(math.pi / 2)
    assert heading_from_velocity([-3.0, -1e-12, 0.0], 0.5) == pytest.approx(-math.pi)
    assert heading_from_velocity([-1.0, -1.0, 0.0], 0.5) == pytest.approx(-3 * math.pi / 4)
    assert heading_from_velocity([0.1, 0.1, 5.0], 0.5) is None   # vertical speed ignored
    assert heading_from_velocity([0.0, 0.0, 0.0], 0.0) is None
    # sigma_v / speed for isotropic noise, any direction.
    assert heading_sigma_from_velocity([3.0, 4.0, 0.0], 0.1) == pytest.approx(0.02)
    cov = np.diag([0.01, 0.01, 1.0])
    assert heading_sigma_from_velocity([3.0, 4.0, 0.0], cov) == pytest.approx(0.02)
    # Along-track noise does not affect heading.
    assert heading_sigma_from_velocity([5.0, 0.0, 0.0], np.diag([1.0, 0.0])) == 0.0
    assert heading_sigma_from_velocity([0.0, 0.0, 0.0], 0.1) == math.inf


def test_heading_sigma_matches_monte_carlo():
    rng = np.random.default_rng(6)
    v = np.array([4.0, -2.0, 0.0])
    cov = np.array([[0.04, 0.01], [0.01, 0.09]])
    draws = v[:2] + rng.multivariate_normal([0.0, 0.0], cov, 20000)
    yaw = np.arctan2(draws[:, 1], draws[:, 0])
    est = heading_sigma_from_velocity(v, cov)
    assert np.std(yaw) == pytest.approx(est, rel=0.05)


def test_static_aligner_interrupt_freezes_a_complete_window_else_empties_it():
    f_b, w_b = static_truth(0.1, -0.05, 1.0)
    al = StaticAligner(0.5, 1.0, 1.0)
    for k in range(20):
        al.add(0.01 * k, f_b, w_b)
    al.interrupt()
    assert al.n == 0 and al.n_restarts == 1 and not al.frozen      # 0.19 s: emptied
    for k in range(100):
        al.add(1.0 + 0.01 * k, f_b, w_b)
    al.interrupt()
    assert al.frozen and al.ready
    sol = al.solution()
    assert sol.roll == pytest.approx(0.1, abs=1e-9) and sol.pitch == pytest.approx(-0.05, abs=1e-9)
