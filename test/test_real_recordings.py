"""
Issue 15, Done 4 and 6 (short form): the real recordings' converters and regression bounds.

The converters are `bench/car_data.py` (gnss_imu_car/drive_0708, run and scored by
`bench/real_car.py`) and `bench/comma_data.py` (comma2k19/seg40, run and scored by
`bench/real_comma.py`); the full figures come from running those scripts.  Here: the
frames and the time alignment they state, checked on the data, and slices replayed through
the product's `replay` with the accuracy the engine already reaches as bounds.  Skipped
without ../shared/data, failed with GNSS_INS_REQUIRE_SHARED_DATA=1 (the ``shared_data``
fixture).
"""

import importlib
import math
import pathlib
import sys

import numpy as np
import pytest

BENCH = pathlib.Path(__file__).resolve().parent.parent / 'bench'
_CACHE = {}


def _bench(name):
    """Import a bench module (bench/ is not a package)."""
    if str(BENCH) not in sys.path:
        sys.path.insert(0, str(BENCH))
    return importlib.import_module(name)


def _car():
    """Return (real_car, imu, truth, degraded fixes), read once."""
    if 'car' not in _CACHE:
        car = _bench('real_car')
        imu, truth = car.read_imu(), car.read_pos()
        _CACHE['car'] = (car, imu, truth, car.degrade(truth, seed=1))
    return _CACHE['car']


def _comma():
    if 'comma' not in _CACHE:
        comma = _bench('real_comma')
        _CACHE['comma'] = (comma, comma.read_segment())
    return _CACHE['comma']


def test_car_frames_and_time_alignment(shared_data):
    """Gravity along +down after the mounting, yaw-rate sign, IMU-GNSS lag ~0, tag parsing."""
    car, imu, truth, fixes = _car()
    assert imu['dropped'] == 0 and len(imu['t']) >= 54858
    assert np.all(np.diff(imu['t']) > 0.005) and np.all(np.diff(imu['t']) < 0.015)
    # the IMU starts 3.23 s after the RTK solution; both GPST
    assert 3.0 < imu['t'][0] - truth['t'][0] < 3.5
    for full in (False, True):
        f = np.array(car.axes_check(imu, truth, full)['rest_accel_frd'])
        # specific force at rest = -gravity: -9.8 along down, so gravity is along +down
        assert -10.1 < f[2] < -9.6, f
    nominal = car.axes_check(imu, truth, False)['rest_accel_frd']
    full = car.axes_check(imu, truth, True)['rest_accel_frd']
    # the nominal frame is pitched by the README's residual -6.79 deg; the full one level
    assert math.degrees(math.asin(nominal[0] / 9.81)) == pytest.approx(-6.79, abs=0.5)
    assert abs(full[0]) < 0.2
    al = car.time_alignment(imu, truth)
    # right turns are +z FRD: the gyro yaw rate follows the RTK course rate, slope ~1
    assert al['r_at_0'] > 0.99 and 0.95 < al['slope'] < 1.05
    # with the README's -0.125 s delay the best lag is within the 4 Hz truth's resolution
    assert abs(al['lag_best_s']) <= 0.125 and al['r_best'] - al['r_at_0'] < 0.005
    assert _bench('car_data').mount_rpy_flu(False) == [0.0, 0.0, -180.0]
    assert all(car.moving_throughout(truth, car.OUTAGES + (car.GAP,)))


def test_car_degraded_fixes_are_honest(shared_data):
    """1 Hz fixes whose error matches the covariance they carry; velocity at 0.1 m/s."""
    car, _, truth, fixes = _car()
    assert np.allclose(np.diff(fixes['t']), 1.0, atol=0.01)
    lat0 = math.radians(truth['lat'][0])
    r_m, r_n = car.rc.earth.radii(lat0)
    k = np.searchsorted(truth['t'], fixes['t'])
    d_n = np.radians(fixes['lat'] - truth['lat'][k]) * r_m
    d_e = np.radians(fixes['lon'] - truth['lon'][k]) * r_n * math.cos(lat0)
    var = fixes['cov_enu'][0, 0]
    assert var == pytest.approx(5.0)
    for d in (d_n, d_e):
        assert 0.6 * var < np.mean(d ** 2) < 1.6 * var
    # correlated: the 60 s Gauss-Markov part survives 30 s means (white alone: 0.37 m)
    n = len(d_n) // 30 * 30
    means = np.concatenate([d[:n].reshape(-1, 30).mean(axis=1) for d in (d_n, d_e)])
    assert np.sqrt(np.mean(means ** 2)) > 0.55
    dv = fixes['vel_enu'] - truth['vel_enu'][k]
    assert np.std(dv[:, :2]) == pytest.approx(0.1, rel=0.2)


def test_car_slice_outage_and_gap_through_replay(shared_data, tmp_path):
    """
    40-115 s with a 30 s outage driving: the fused max error at most 0.5x holding the fix.

    Then 40-100 s with a 20 s logging gap (60-80 s, every topic dropped, driving):
    navigation resumes within 2 s of the data returning and continues to the end.  On main
    at 8154385: outage 52 m against 333 m; output 0.5 s after the gap, 1.3 m RMSE after it.
    """
    car, imu, truth, fixes = _car()
    params = car.car_params('nominal')
    outage = ((75.0, 105.0),)
    car.write_car_bag(tmp_path / 'out', imu, truth, fixes, outages=outage, t_start=40.0,
                      t_end=115.0)
    res = car.rc.run_replay(tmp_path / 'out', params)
    sol = {k: res.solution[k] for k in ('t', 'lat', 'lon')}
    s = car.score(sol, truth, fixes, outages=outage)
    assert s['first_output_s'] < 60.0
    o = s['outages'][0]
    assert o['hold_last_fix_max_m'] > 300.0
    assert o['ratio'] <= 0.5, s
    gap = (60.0, 80.0)
    car.write_car_bag(tmp_path / 'gap', imu, truth, fixes, gaps=(gap,), t_start=40.0,
                      t_end=100.0)
    res = car.rc.run_replay(tmp_path / 'gap', params)
    g = car.rc.score_gap({k: res.solution[k] for k in ('t', 'lat', 'lon')}, truth, gap)
    # the engine aligns again after a 20 s gap; the heading-free output resumes from the
    # third consistent fix (1 Hz here): measured 2.5 s
    assert g['output_after_gap'] and g['resumed_after_s'] < 3.5, g
    assert g['output_until_s'] > 99.0, g
    assert g['rmse_after_gap_m'] < 3.0, g


def test_car_fixes_accepted_after_an_outage_with_vehicle_constraints(shared_data, tmp_path):
    """
    0-215 s with NHC and ZUPT, the 150-180 s outage: the fixes after it are accepted.

    The consumer preset's white noise is 5-8x below this IMU's as mounted (engine vibration,
    measured at rest by `core/engine/rest_noise.py`); with the preset alone the outage
    ended 73 m off with a 2 m sigma and the fixes were rejected for 10 s (46 m RMSE in
    180-210 s).  Measured: 0 fixes rejected, outage max 30.6 m against 281 m holding the
    last fix (0.11), RMSE with GNSS 1.27 m against the fixes' 3.16 m (0.40); without the
    floor 10 rejected, 72.1 m (0.26), 17.4 m (5.5).
    """
    car, imu, truth, fixes = _car()
    params = car.car_params('full')
    params.update({'states.scale_factors': True, 'nhc.enable': True, 'zupt.enable': True})
    outage = ((150.0, 180.0),)
    car.write_car_bag(tmp_path / 'out', imu, truth, fixes, outages=outage, t_end=215.0)
    res = car.rc.run_replay(tmp_path / 'out', params)
    s = car.score({k: res.solution[k] for k in ('t', 'lat', 'lon')}, truth, fixes,
                  outages=outage)
    c = car.rc.counter_summary(res.counters)
    assert c.get('gnss_pos_rejected', 0) <= 2, c
    assert s['outages'][0]['ratio'] <= 0.2, s
    assert s['ratio'] <= 0.55, s


def test_comma_frames_and_time_alignment(shared_data):
    """
    FRD specific force as delivered; the fixes tied to the boot clock by the raw epochs.

    With the raw u-blox epochs' tie (not ``frame_gps_times``, 0.126 s apart) the fixes'
    motion agrees in time with the wheels and the IMU, and arrives after its validity.
    """
    comma, seg = _comma()
    ax = comma.axes_check(seg)
    assert -9.9 < ax['accel_mean'][2] < -9.4            # -g along down: FRD specific force
    assert ax['r_x_forward'] > 0.8 and ax['r_y_lateral'] > 0.6
    # a right turn is +z FRD: the gyro z follows the yaw rate of the pose's orientation
    assert ax['r_gyro_z_yaw_rate'] > 0.85 and 0.8 < ax['gyro_z_slope'] < 1.1
    al = comma.time_alignment(seg)
    # the README's frame tie puts the fixes 0.126 s early: their positions would lead
    assert al['frame_tie_minus_raw_tie_s'] == pytest.approx(-0.126, abs=0.005)
    # measured -0.013 s, -0.011 s (r 0.999, 0.80); the pose +0.001 s; IMU vs pose +0.002 s
    for key, r_min in (('fix_positions_vs_wheels', 0.99), ('fix_positions_vs_accel_x', 0.7),
                       ('fix_positions_vs_pose', 0.99), ('pose_yaw_rate_vs_gyro_z', 0.95)):
        lag, r = al[key]
        assert abs(lag) < 0.03 and r > r_min, (key, al[key])
    # the Doppler speed lags the positions (VEL_LAG): measured 0.052 s
    assert abs(al['fix_speed_vs_fix_positions'][0] - _bench('comma_data').VEL_LAG) < 0.02
    latency = seg['fix']['arrival'] - seg['fix']['t']
    assert 0.03 < latency.min() and latency.max() < 0.15       # measured 0.055-0.115 s
    # the fixes' error is mostly bias, hardly white (module doc of comma_data)
    budget = comma.fix_error_budget(seg)
    assert budget['mse_share']['bias'] > 0.7 and budget['mse_share']['white'] < 0.01
    assert budget['rmse'] < 0.6                            # 2.10 m with the frame tie


def test_comma_fixes_cannot_be_beaten_by_tracking(shared_data):
    """
    A perfect INS filtering these fixes does no better than the fixes (bench/comma_budget).

    Their error against the pose is a bias and a slow drift: every Kalman filter of it
    (any R, any random-walk process noise) leaves at least the fixes' own RMSE, the running
    mean far more; an oracle FIR fitted in hindsight gains only millimetres.  The course
    spans about 1 deg, so an antenna offset and a receiver bias cannot be told apart; the
    wheels read 0.8 % low against the pose.
    """
    comma, seg = _comma()
    budget = _bench('comma_budget')
    b = budget.tracking_bound(seg)
    assert b['fixes_rmse'] == pytest.approx(0.438, abs=0.005)
    assert min(b['kalman'].values()) >= b['fixes_rmse'] - 0.0005, b['kalman']
    assert b['running_mean'] > b['fixes_rmse'] + 0.03           # measured 0.482
    for fixes, oracle in b['oracle_fir'].values():
        assert 0.0 < fixes - oracle < 0.006                     # measured 3.4, 3.9 mm
    span = b['course_span_deg']
    assert span[1] - span[0] < 2.0                              # measured 1.85-3.04 deg
    assert 0.985 < b['wheel_scale'] < 0.995                     # measured 0.9919
    # the fixes alone teach the same scale online (chord over wheel distance, after 50 m)
    learnt = budget.causal_wheel_scale(seg)
    assert learnt[0] == 1.0 and learnt[-1] * b['wheel_scale'] == pytest.approx(1.0, abs=0.002)


def test_comma_wheel_scale_explains_the_lag(shared_data, tmp_path):
    """
    The fused track lags its fixes along the track; the wheels' 0.8 % scale is most of it.

    With the wheel speeds scaled by the pose's 1/0.9919 (a diagnostic: no user knows it)
    the along-track lag behind the fixes shrinks from 0.2 m to under 0.1 m and the RMSE
    from 0.527 to 0.460 m (bench/real_comma.py ``--wheel-scale``).
    """
    comma, seg = _comma()
    budget = _bench('comma_budget')
    scaled = dict(seg, wheel=dict(seg['wheel'],
                                  speed=seg['wheel']['speed'] / budget.wheel_scale(seg)))
    out = comma.run(scaled, tmp_path, nis=False)
    lag, _ = out['vs_fixes']['fused_minus_fixes_along_mean_std']
    assert -0.1 < lag < 0.0, out['vs_fixes']                     # measured -0.068 m
    assert abs(out['vs_fixes']['fused_minus_fixes_cross_mean_std'][0]) < 0.05
    assert out['fused_rmse_m'] < 0.48, out                       # measured 0.460 m


@pytest.mark.xfail(strict=True, reason=(
    'issue 15 open, not reachable on this segment (bench/real_comma.py, comma_budget): '
    'fused 0.475 m with the wheel-odometry scale state (0.527 m without) against the '
    'fixes 0.439 m; a 0.5 m fix sigma averages fixes whose error drifts, and a perfect INS '
    'filtering these fixes (bias and slow drift, 0.06 % white) leaves at best their own '
    '0.4383 m'))
def test_comma_accuracy_through_replay(shared_data, tmp_path):
    """
    Whole 60 s segment with fixes and wheel speeds: the fused RMSE is below the fixes'.

    Horizontal RMSE against the global pose, both over the same span.
    """
    comma, seg = _comma()
    out = comma.run(seg, tmp_path, nis=False)
    assert out['first_output_s'] < 5.0
    assert out['fused_rmse_m'] < out['fixes_rmse_m'], out
    c = out['counters']
    assert c.get('gnss_pos_rejected', 0) < 0.05 * c['gnss_pos_accepted']
    assert c['odom_accepted'] > 500
