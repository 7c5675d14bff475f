"""The harder simulator's effects are real, and the constant-velocity baseline works."""

import math

from gnss_ins_fusion.analysis.cv_baseline import chi2_quantile, ConstantVelocityFilter, run_cv
from gnss_ins_fusion.core.aiding.gnss import GnssVelocity
from gnss_ins_fusion.core.nav import earth, units
from gnss_ins_fusion.core.nav.imu_grades import preset
from gnss_ins_fusion.sim import glitches, scenario_set
from gnss_ins_fusion.sim.gnss_sim import GnssConfig, simulate_gnss
from gnss_ins_fusion.sim.imu_record import mount_matrix, record_imu
from gnss_ins_fusion.sim.rover import rover_truth, RoverConfig
from gnss_ins_fusion.sim.scenarios import static
from gnss_ins_fusion.sim.trajectory import generate_truth, Segment
from gnss_ins_fusion.sim.vibration import Vibration, vibration_samples
import numpy as np
import pytest
from test_sim_trajectory import _strapdown

IDEAL = {'bias': False, 'scale': False, 'misalignment': False, 'noise': False,
         'quantization': False}


def test_vibration_scales_with_speed_and_stays_in_its_band():
    rate, n = 100.0, 6000
    t = np.arange(n) / rate
    speed = np.where(t < 30.0, 0.0, 10.0)
    vib = Vibration(accel_idle=0.05, accel_per_speed=0.015, accel_max=0.3, gyro_idle=0.001,
                    gyro_per_speed=0.0005, gyro_max=0.01)
    gyro, accel = vibration_samples(t, speed, vib, np.random.default_rng(3))
    rest, move = t < 30.0, t >= 30.0
    assert np.std(accel[rest, 2]) == pytest.approx(0.05, rel=0.1)
    assert np.std(accel[move, 2]) == pytest.approx(0.20, rel=0.1)
    assert np.std(accel[move, 0]) == pytest.approx(0.6 * 0.20, rel=0.1)    # axis weight
    assert np.std(gyro[move, 2]) == pytest.approx(0.006, rel=0.1)
    # most of the power between 10 and 40 Hz; the velocity it adds stays tiny
    spec = np.abs(np.fft.rfft(accel[move, 2])) ** 2
    f = np.fft.rfftfreq(int(move.sum()), 1.0 / rate)
    assert spec[(f >= 9.0) & (f <= 41.0)].sum() > 0.9 * spec.sum()
    assert np.abs(np.cumsum(accel[move, 2]) / rate).max() < 0.05


def test_broadband_white_noise_rises_with_speed():
    rate, n = 100.0, 20000
    t = np.arange(n) / rate
    speed = np.where(t < 100.0, 0.0, 10.0)
    vib = Vibration(accel_per_speed=0.0, gyro_per_speed=0.0, white_gain_per_speed=0.3,
                    white_gain_max=4.0)
    gyro, accel = vibration_samples(t, speed, vib, np.random.default_rng(5),
                                    white_sigmas=(0.001, 0.01))
    rest, move = t < 100.0, t >= 100.0
    assert np.all(accel[rest] == 0.0) and np.all(gyro[rest] == 0.0)
    # total white = own x 4: the extra part has sigma sqrt(15) x own, white (1-s means too)
    assert np.std(accel[move]) == pytest.approx(0.01 * math.sqrt(15.0), rel=0.05)
    assert np.std(gyro[move]) == pytest.approx(0.001 * math.sqrt(15.0), rel=0.05)
    means = accel[move, 0].reshape(-1, 100).mean(axis=1)
    assert np.std(means) == pytest.approx(0.01 * math.sqrt(15.0) / 10.0, rel=0.2)


def test_clock_offset_mounting_and_dropouts_of_the_recorded_imu():
    truth = static(duration=10.0, rate=100.0, heading=0.4)
    rec = record_imu(truth, preset('industrial'), 1, mount_rpy_deg=(0.0, 10.0, 0.0),
                     clock_offset=0.3, dropouts=((4.0, 5.0),), **IDEAL)
    assert np.allclose(rec.t - rec.t_true, 0.3)
    assert not np.any((rec.t_true >= 4.0) & (rec.t_true < 5.0))
    assert len(rec) == len(truth) - 100
    # a level vehicle, IMU pitched up 10 deg: gravity's reaction shows on the IMU's x axis
    g = np.linalg.norm(truth.f_ib_b[0])
    assert rec.accel[0] == pytest.approx([g * math.sin(units.deg(10.0)), 0.0,
                                          -g * math.cos(units.deg(10.0))], abs=1e-9)
    # rotating back with C_i^b gives the vehicle's outputs (gyro and accel)
    keep = ~((truth.t >= 4.0) & (truth.t < 5.0))
    assert np.allclose(rec.accel @ rec.mat_bi.T, truth.f_ib_b[keep], atol=1e-12)
    assert np.allclose(rec.gyro @ rec.mat_bi.T, truth.omega_ib_b[keep], atol=1e-15)


def test_a_yawed_imu_sees_forward_acceleration_on_its_y_axis():
    truth = generate_truth([Segment('accelerate', 10.0, accel=1.0)], 'car', rate=100.0)
    rec = record_imu(truth, preset('industrial'), 2, mount_rpy_deg=(0.0, 0.0, 5.0), **IDEAL)
    assert np.allclose(rec.mat_bi, mount_matrix((0, 0, 5)))
    k = 500                                          # mid plateau: 1 m/s^2 forward
    # IMU x axis yawed 5 deg to the right: forward acceleration has a -sin(5 deg) y part
    c, s = math.cos(units.deg(5.0)), math.sin(units.deg(5.0))
    f = truth.f_ib_b[k]
    assert rec.accel[k, :2] == pytest.approx([c * f[0] + s * f[1], -s * f[0] + c * f[1]],
                                             abs=1e-12)
    assert abs(rec.accel[k, 1]) > 0.08


def test_rover_slips_rolls_climbs_and_its_imu_integrates_to_its_path():
    truth, info = rover_truth(0, RoverConfig(duration=60.0), rate=100.0)
    vel_b = np.einsum('nji,nj->ni', truth.mat_nb, truth.vel_ned)
    moving = np.linalg.norm(truth.vel_ned, axis=1) > 0.2
    assert np.abs(vel_b[moving, 1]).max() > 0.015            # NHC violated: lateral velocity
    # the slip angle: from the body x axis (horizontal projection) to the horizontal velocity
    x_n = truth.mat_nb[:, :, 0]
    slip = np.degrees(np.arctan2(truth.vel_ned[:, 1], truth.vel_ned[:, 0])
                      - np.arctan2(x_n[:, 1], x_n[:, 0]))
    slip = (slip + 180.0) % 360.0 - 180.0
    assert np.allclose(slip[moving], info['slip_deg'][moving], atol=0.3)
    assert 2.0 < np.abs(info['slip_deg']).max() < 10.0
    assert np.abs(truth.vel_ned[:, 2]).max() > 0.02          # climbing with the terrain
    assert np.degrees(np.abs(truth.euler[:, :2]).max()) > 6.0
    assert np.all(np.linalg.norm(truth.vel_ned[truth.t < 1.0], axis=1) < 1e-5)  # 1 s rest
    speed = np.linalg.norm(truth.vel_ned[:, :2], axis=1)
    assert 0.25 < speed[moving].mean() < 0.55
    pos_err, vel_err, att_err = _strapdown(truth, 0, 2000)
    assert np.abs(pos_err).max() < 1e-4 and np.abs(vel_err).max() < 1e-6 and att_err < 1e-8


def _horiz(ned):
    return np.hypot(ned[..., 0], ned[..., 1])


def test_glitch_fixes_are_where_they_should_be():
    sc = scenario_set.build('parked_glitches', 0)
    g = sc.gnss
    err = _horiz(g.pos_error_ned)

    def at(t):
        return int(np.argmin(np.abs(g.t - t)))
    assert err[at(40.0)] == pytest.approx(707.1, abs=10.0)
    assert err[at(82.0)] == pytest.approx(30.0, abs=10.0)
    step = (g.t >= 110.0) & (g.t < 120.0)
    assert np.count_nonzero(step) == 10
    assert np.allclose(g.pos_error_ned[step, 1], 50.0, atol=10.0)
    null = (g.t >= 140.0) & (g.t < 155.0)
    assert np.count_nonzero(null) == 15
    assert np.all(g.lat[null] == 0.0) and np.all(g.lon[null] == 0.0) and np.all(g.h[null] == 0)
    assert np.all(g.fault == (step | null | (np.abs(g.t - 40.0) < 0.1)
                              | (np.abs(g.t - 82.0) < 0.1)))
    assert np.all(err[~g.fault] < 10.0)
    # the 1 s IMU dropout just before the 30 m spike; honest nominal covariances throughout
    assert not np.any((sc.imu.t_true >= 80.5) & (sc.imu.t_true < 81.5))
    assert np.allclose(g.pos_cov_ned[null], np.diag([1.5 ** 2, 1.5 ** 2, 3.0 ** 2]))


def test_velocity_from_fix_differences_and_the_rover_clock():
    sc = scenario_set.build('rover_offset', 1)
    g = sc.gnss
    assert not np.isfinite(g.vel_ned[0]).any()
    ned = earth.lla_to_ned(g.lat[5], g.lon[5], g.h[5], g.lat[4], g.lon[4], g.h[4])
    assert g.vel_ned[5] == pytest.approx(ned / (g.t[5] - g.t[4]), abs=1e-6)
    assert np.allclose(g.vel_cov_ned[5], 2.0 * g.pos_cov_ned[5])        # dt = 1 s
    err = g.vel_ned[1:] - g.true_vel_ned[1:]
    assert np.std(err[:, 0]) == pytest.approx(math.sqrt(2.0) * 3.0, rel=0.25)
    # IMU stamps 4.6 s ahead; the GNSS arrives on the IMU clock with its own stamps
    assert np.allclose(sc.imu.t - sc.imu.t_true, 4.6)
    arrivals = np.array([a - m.time for a, m in sc.measurements])
    assert np.allclose(arrivals, 4.6)
    assert sum(isinstance(m, GnssVelocity) for _, m in sc.measurements) == len(g.t) - 1


def test_the_scenario_set_is_seeded_and_covers_the_list():
    names = scenario_set.names()
    assert len(names) >= 8 and len(set(names)) == len(names)
    a, b = scenario_set.build('car_logging_gap', 4), scenario_set.build('car_logging_gap', 4)
    assert np.array_equal(a.imu.accel, b.imu.accel) and np.array_equal(a.gnss.lat, b.gnss.lat)
    c = scenario_set.build('car_logging_gap', 5)
    assert not np.array_equal(a.imu.accel, c.imu.accel)
    assert 60.0 <= a.truth.t[-1] <= 180.0
    # the logging gap: nothing at all in [75, 95)
    assert not np.any((a.imu.t_true >= 75.0) & (a.imu.t_true < 95.0))
    assert not np.any((a.gnss.t >= 75.0) & (a.gnss.t < 95.0))
    # after the gap the car drives below 3 m/s
    after = a.truth.t > 100.0
    assert np.linalg.norm(a.truth.vel_ned[after], axis=1).max() < 3.0
    with pytest.raises(ValueError, match='unknown scenario'):
        scenario_set.build('no_such_scenario')


def _straight(seed, velocity):
    truth = generate_truth([Segment('cruise', 60.0)], 'car', rate=20.0, speed0=12.0,
                           heading0=0.7)
    g = simulate_gnss(truth, GnssConfig(rate=5.0, sigma_h=1.5, sigma_v=3.0, sigma_vel=0.1),
                      seed=seed)
    origin = (g.lat[0], g.lon[0], g.h[0])
    p = earth.lla_to_ned(g.lat, g.lon, g.h, *origin)
    fixes = list(zip(g.t, p, g.pos_cov_ned))
    vels = list(zip(g.t, g.vel_ned, g.vel_cov_ned)) if velocity else []
    t_out = np.arange(5.0, 60.0, 0.1)
    pos, _, valid, kf = run_cv(fixes, vels, t_out)
    tr = truth.interpolate(t_out)
    ref = earth.lla_to_ned(tr.lat, tr.lon, tr.h, *origin)
    raw = _horiz(g.pos_error_ned[g.t >= 5.0])
    return (math.sqrt(np.mean(_horiz(pos - ref) ** 2)), math.sqrt(np.mean(raw ** 2)), valid,
            kf)


@pytest.mark.parametrize('velocity,factor', [(True, 0.35), (False, 0.8)])
def test_cv_baseline_beats_raw_gnss_on_a_straight_drive(velocity, factor):
    cv, raw, valid, kf = _straight(3, velocity)
    assert valid.all()
    assert cv < factor * raw
    assert kf.counts['rejected'] <= 2 and kf.counts['resets'] == 0


def test_cv_baseline_rejects_a_spike_follows_a_step_and_ignores_null_island():
    kf = ConstantVelocityFilter()
    cov = np.diag([1.0, 1.0, 4.0])
    verdicts = {}
    far = earth.lla_to_ned(0.0, 0.0, 0.0, units.deg(45.0), units.deg(7.0), 300.0)
    for k in range(120):
        t = float(k)
        p = np.zeros(3)
        if k == 20:
            p = np.array([500.0, 500.0, 0.0])                 # a 707 m spike
        elif 40 <= k < 60:
            p = np.array([0.0, 50.0, 0.0])                    # a 50 m step for 20 s
        elif 80 <= k < 95:
            p = far                                           # (0, 0, 0) fixes
        verdicts[k] = kf.update_position(t, p, cov)
        kf.update_velocity(t, np.zeros(3), np.eye(3) * 0.01)
        if k in (20, 42, 50, 59, 90, 119):
            verdicts[f'pos{k}'] = kf.x[:3].copy()
    assert verdicts[20] == 'rejected' and np.linalg.norm(verdicts['pos20']) < 3.0
    assert verdicts[40] == 'rejected' and np.linalg.norm(verdicts['pos42']) < 3.0
    assert 'reset' in [verdicts[k] for k in range(41, 50)]
    assert verdicts['pos50'] == pytest.approx([0.0, 50.0, 0.0], abs=3.0)
    assert verdicts['pos59'] == pytest.approx([0.0, 50.0, 0.0], abs=3.0)
    assert all(verdicts[k] == 'rejected' for k in range(80, 95))
    assert np.linalg.norm(verdicts['pos90']) < 60.0
    assert np.linalg.norm(verdicts['pos119']) < 3.0


def test_chi2_quantile_approximation():
    # chi2.ppf(0.999, 3) = 16.266, (0.99, 3) = 11.345, (0.999, 24) = 51.179 (scipy)
    assert chi2_quantile(0.999, 3) == pytest.approx(16.266, rel=0.02)
    assert chi2_quantile(0.99, 3) == pytest.approx(11.345, rel=0.02)
    assert chi2_quantile(0.999, 24) == pytest.approx(51.179, rel=0.01)


def test_glitch_helpers():
    assert glitches.spike(40.0, (1, 2, 3), 5.0) == (39.95, 40.05, (1.0, 2.0, 3.0))
    assert glitches.step(10.0, 5.0, (0, 50, 0)) == (10.0, 15.0, (0.0, 50.0, 0.0))
