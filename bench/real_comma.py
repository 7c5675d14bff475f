"""
Issue 15, Done 4 and 6: comma2k19/seg40 (60 s of highway) through the product's replay.

    python bench/real_comma.py [--velocity] [--no-wheel] [--keep DIR]

Recording (../shared/data/comma2k19/seg40, numpy arrays; every stream has a ``t`` on one
boot clock [s]): the device's IMU at 104 Hz, the u-blox fixes at 10 Hz, CAN wheel speeds at
89 Hz, comma's global pose at 20 Hz (ECEF; post-processed from this receiver's raw data,
the IMU and the camera: a good reference, not an independent one).

Frames
    ``processed_log/IMU`` is forward-right-down (README).  Checked on the data
    (`axes_check`): the accelerometer z is -9.66 m/s^2 on average, x correlates with the
    forward acceleration d|v|/dt of the pose (r = 0.87, positive) and y with the lateral
    v * course rate (r = 0.76, positive): this is already the specific force in FRD (at
    rest f = -g along down, so z = -9.8), not its negative; the gyro z follows the yaw rate
    of the pose's orientation (r = 0.94, slope 0.92: a right turn is +z); no sign changes.
    The pose's orientation, taken as ECEF <- device, has a yaw 0.9 deg left of the course.
    The gyro is comma's calibrated ``gyro`` = ``gyro_uncalibrated`` - ``gyro_bias`` (a
    constant -0.010, -0.035, 0.068 rad/s here, far beyond a consumer preset's turn-on
    sigma).
    The bag's Imu carries these FRD axes; ``input.imu_mount_rpy_deg`` = [180, 0, 0] (the
    FRD IMU in the body FLU) hands them to the engine as they are.  No misalignment, lever
    arm or wheel-point lever arm is stated, so none is configured.
Time
    IMU, CAN and the global pose are stamped on the boot clock ``t``.  A u-blox fix's ``t``
    is its arrival; its validity is its UTC time (ms, always x.x99: the 10 Hz epochs) + 18 s
    (GPS - UTC in 2018) mapped to the boot clock by `gps_to_boot`: a line through the raw
    u-blox epochs (``raw_gnss_ublox``: receive time of week and boot ``t``, 600 epochs on one
    line within 0.2 us).  The global pose's ``frame_gps_times`` (the README's tie) put the
    same GPS time 0.126 s earlier on the boot clock: with them the fixes' positions run
    0.12 s ahead of every boot-stamped stream, with the raw tie they agree with all of them
    (`time_alignment`, lag of the second stream; the fixes' motion from their positions):
    CAN wheel speeds -0.012 s (0.114 s with the frame tie), IMU forward acceleration
    -0.012 s (r 0.77), the pose's speed -0.006 s; the pose itself agrees with the IMU (yaw
    rate +0.002 s, r 0.97; acceleration -0.003 s) and the wheels (-0.013 s).  The fixes'
    latency (arrival - validity) is then 0.055-0.115 s (with the frame tie 0.18-0.24 s,
    and their horizontal RMSE against the pose 2.10 m instead of 0.44 m, 2 m along the
    track at 8-20 m/s).  The fix is logged at its arrival, so the engine sees the latency.
    The receiver's Doppler speed lags its own positions by 0.051 s (r 0.999): the
    ``--velocity`` message is stamped that much before the fix (`VEL_LAG`).  The course
    rates of this straight highway (0.004 rad/s RMS) correlate only weakly with the gyro
    (r 0.2) and give no lag.
Fixes' error (`fix_error_budget`, against the pose)
    0.44 m horizontal RMSE: a bias of -0.09 m north, -0.39 m east (84 % of the mean square:
    left of the track, a lever arm or the receiver; not stated, so not configured),
    correlated errors of 0.15 m north (along the track), 0.09 m east (autocorrelation 0.94
    and 0.44 at 5 s: 16 %), and white noise of 6-9 mm (std of the first differences / sqrt
    2: 0.06 %).  No filter averages the bias or the slow part away: fused below the fixes
    needs the IMU and wheels to carry the track between them better than the receiver's
    own filter does.
GNSS sigma (no accuracy fields)
    Horizontal 0.5 m, vertical 1.0 m per axis: about the fixes' error against the pose
    (0.16/0.40 m north/east RMS, a 1.1 m vertical offset).  The engine's position NIS/dof
    comes out near 0.03 with it: the u-blox fixes are smooth at 10 Hz (its own filter), so
    they agree with the prediction far better than with the pose.  With ``--velocity`` the
    receiver's speed and bearing as a horizontal GNSS velocity (0.1 m/s per axis: 0.08/0.09
    m/s RMS against the pose; vertical unknown, variance 1e6, so its NIS/dof counts 3 dof
    for 2 measured).
Wheel odometry
    The mean of the four CAN wheel speeds [m/s], decimated to 10 Hz, as nav_msgs/Odometry
    forward speed with sigma 0.1 m/s (0.06 m/s RMS against the pose speed, scale 0.986), the
    engine's default 2 % proportional sigma on top; ``input.use_wheel_odom: true``.
Configuration: ``imu.grade: consumer`` (a phone-class device IMU; README: "a consumer
device's IMU"), the mounting above, wheel odometry on.
"""

import argparse
import json
import math
import pathlib
import sys
import tempfile

from _common import write
from gnss_ins_fusion.core.nav import earth
from gnss_ins_fusion.core.nav.attitude import quat_to_mat
import numpy as np
import real_common as rc

SEG = rc.DATA / 'comma2k19' / 'seg40'
GPS_UTC_LEAP = 18.0           # [s] GPS - UTC in 2018
GPS_EPOCH_UNIX = 315964800.0  # [s] 1980-01-06 in Unix time
FIX_SIGMA_H, FIX_SIGMA_V = 0.5, 1.0      # [m]
VEL_SIGMA = 0.1                          # [m/s] per horizontal axis
VEL_LAG = 0.05                           # [s] Doppler speed behind the positions (doc)
WHEEL_SIGMA = 0.1                        # [m/s]
WHEEL_DECIMATE = 9                       # 89 Hz -> 10 Hz
LAGS = np.arange(-0.3, 0.3001, 0.005)     # [s] lags searched by `time_alignment`


def _load(seg, rel):
    return np.load(pathlib.Path(seg) / rel)


def gps_to_boot(seg=SEG, tie='raw'):
    """
    Return the (slope, offset) mapping GPS time [s since 1980] to the boot clock [s].

    ``tie='raw'``: a line through the raw u-blox epochs (receive time of week, boot stamp);
    ``tie='frames'``: through the global pose's ``frame_gps_times`` (0.126 s apart here:
    module doc, `time_alignment`).
    """
    if tie == 'raw':
        raw = _load(seg, 'processed_log/GNSS/raw_gnss_ublox/value')
        gps, boot = raw[:, 1] * 604800.0 + raw[:, 2], _load(
            seg, 'processed_log/GNSS/raw_gnss_ublox/t')
    else:
        w_tow = _load(seg, 'global_pose/frame_gps_times')
        gps, boot = w_tow[:, 0] * 604800.0 + w_tow[:, 1], _load(seg, 'global_pose/frame_times')
    slope, offset = np.polyfit(gps - gps[0], boot, 1)     # centred: 1e9 s of GPS time
    return np.array([slope, offset - slope * gps[0]])


def read_segment(seg=SEG):
    """
    Read the segment: IMU (FRD), fixes (validity and arrival), wheel speeds, the pose.

    Returns {imu: {t, gyro, accel}, fix: {t, arrival, lat, lon [deg], h, speed, bearing},
    wheel: {t, speed}, ref: {t, lat, lon [rad], h, vel_ned}}.
    """
    imu_t = _load(seg, 'processed_log/IMU/accelerometer/t')
    gyro_t = _load(seg, 'processed_log/IMU/gyro/t')
    if not np.array_equal(imu_t, gyro_t):
        raise ValueError('accelerometer and gyro stamps differ')
    u_t = _load(seg, 'processed_log/GNSS/live_gnss_ublox/t')
    u = _load(seg, 'processed_log/GNSS/live_gnss_ublox/value')
    pose_t = _load(seg, 'global_pose/frame_times')
    fix_gps = u[:, 3] * 1e-3 - GPS_EPOCH_UNIX + GPS_UTC_LEAP
    fix_t = np.polyval(gps_to_boot(seg), fix_gps)
    lla = np.column_stack(earth.ecef_to_lla(_load(seg, 'global_pose/frame_positions')))
    vel_e = _load(seg, 'global_pose/frame_velocities')
    vel_ned = np.array([earth.mat_en(a, b).T @ v
                        for a, b, v in zip(lla[:, 0], lla[:, 1], vel_e)])
    w_t = _load(seg, 'processed_log/CAN/wheel_speed/t')
    w = _load(seg, 'processed_log/CAN/wheel_speed/value')
    return {
        'imu': {'t': imu_t, 'gyro': _load(seg, 'processed_log/IMU/gyro/value'),
                'accel': _load(seg, 'processed_log/IMU/accelerometer/value')},
        'fix': {'t': fix_t, 'gps': fix_gps, 'arrival': u_t, 'lat': u[:, 0], 'lon': u[:, 1],
                'h': u[:, 4], 'speed': u[:, 2], 'bearing': u[:, 5]},
        'wheel': {'t': w_t, 'speed': w.mean(axis=1)},
        'ref': {'t': pose_t, 'lat': lla[:, 0], 'lon': lla[:, 1], 'h': lla[:, 2],
                'vel_ned': vel_ned,
                'quat_ecef_device': _load(seg, 'global_pose/frame_orientations')}}


def comma_params(wheel=True, velocity=False):
    """Return the replay parameters: grade, the FRD IMU's mounting, the inputs used."""
    return {'imu.grade': 'consumer', 'input.imu_mount_rpy_deg': [180.0, 0.0, 0.0],
            'input.use_wheel_odom': bool(wheel), 'input.use_gnss_velocity': bool(velocity)}


def write_comma_bag(path, seg, t_end=None, wheel=True, velocity=False):
    """Write /imu/data, /gnss/fix (/gnss/vel), /wheel/odom, /ground_truth/fix; counts."""
    b = rc.BagBuilder()
    imu, fix, ref = seg['imu'], seg['fix'], seg['ref']
    stop = math.inf if t_end is None else imu['t'][0] + t_end
    for t, w, f in zip(imu['t'], imu['gyro'], imu['accel']):
        if t <= stop:
            b.imu(t, w, f)
    cov = np.diag([FIX_SIGMA_H ** 2, FIX_SIGMA_H ** 2, FIX_SIGMA_V ** 2])
    vcov = np.diag([VEL_SIGMA ** 2, VEL_SIGMA ** 2, rc.UNKNOWN_VAR])
    for k in np.flatnonzero(fix['arrival'] <= stop):
        t, arr = fix['t'][k], fix['arrival'][k]
        b.fix(t, fix['lat'][k], fix['lon'][k], fix['h'][k], cov, arrival=arr)
        if velocity:
            brg = math.radians(fix['bearing'][k])
            v = fix['speed'][k]
            b.velocity(t - VEL_LAG, (v * math.sin(brg), v * math.cos(brg), 0.0), vcov,
                       arrival=arr)
    if wheel:
        wt = seg['wheel']
        for k in range(0, len(wt['t']), WHEEL_DECIMATE):
            if wt['t'][k] <= stop:
                b.wheel_speed(wt['t'][k], wt['speed'][k], WHEEL_SIGMA)
    for k in np.flatnonzero(ref['t'] <= stop):
        b.truth(ref['t'][k], math.degrees(ref['lat'][k]), math.degrees(ref['lon'][k]),
                ref['h'][k])
    return b.write(path)


def score(sol, seg, lag=0.0):
    """
    Fused and fixes' horizontal RMSE against the pose (the pose taken ``lag`` s later).

    Both over the same span: from the first output to the end of the pose.
    """
    ref, fix = seg['ref'], seg['fix']
    t = np.asarray(sol['t'])
    err = rc.horizontal_errors(t + lag, sol['lat'], sol['lon'], ref['t'], ref['lat'],
                               ref['lon'])
    first = float(t[0]) if t.size else math.inf
    m = fix['t'] >= first
    fix_err = rc.horizontal_errors(fix['t'][m] + lag, np.radians(fix['lat'][m]),
                                   np.radians(fix['lon'][m]), ref['t'], ref['lat'],
                                   ref['lon'])
    out = {'first_output_s': first - seg['imu']['t'][0], 'fused_rmse_m': rc.rms(err),
           'fixes_rmse_m': rc.rms(fix_err), 'fused_max_m': float(np.nanmax(err))
           if t.size else math.nan}
    out['ratio'] = out['fused_rmse_m'] / out['fixes_rmse_m']
    return out


def pose_yaw(seg):
    """Return the unwrapped yaw [rad] of the pose's orientation (ECEF <- device) in NED."""
    ref = seg['ref']
    return np.unwrap([math.atan2(c[1, 0], c[0, 0]) for c in (
        earth.mat_en(a, b).T @ quat_to_mat(q) for a, b, q in zip(
            ref['lat'], ref['lon'], ref['quat_ecef_device']))])


def axes_check(seg):
    """
    Check the IMU axes against the pose: accelerations and yaw rate.

    The accelerometer x, y against the pose's forward and lateral accelerations, the gyro z
    against the yaw rate of the pose's orientation (FRD: positive turning right).
    """
    imu, ref = seg['imu'], seg['ref']
    box = np.ones(20) / 20
    sp = np.hypot(ref['vel_ned'][:, 0], ref['vel_ned'][:, 1])
    course_rate = np.gradient(np.unwrap(np.arctan2(ref['vel_ned'][:, 1], ref['vel_ned'][:, 0])),
                              ref['t'])
    a_fwd, a_lat = np.gradient(sp, ref['t']), sp * course_rate
    fx = np.interp(ref['t'], imu['t'], np.convolve(imu['accel'][:, 0], box, 'same'))
    fy = np.interp(ref['t'], imu['t'], np.convolve(imu['accel'][:, 1], box, 'same'))
    m = slice(20, -20)
    # the pose's yaw rate: its orientation is ECEF <- device (the yaw then follows the course)
    yaw = pose_yaw(seg)
    yaw_rate = np.gradient(yaw, ref['t'])
    wz = np.interp(ref['t'], imu['t'], np.convolve(imu['gyro'][:, 2], box[:10] * 2, 'same'))
    return {'accel_mean': [float(x) for x in imu['accel'].mean(axis=0)],
            'r_x_forward': float(np.corrcoef(fx[m], a_fwd[m])[0, 1]),
            'r_y_lateral': float(np.corrcoef(fy[m], a_lat[m])[0, 1]),
            'r_gyro_z_yaw_rate': float(np.corrcoef(wz[m], yaw_rate[m])[0, 1]),
            'gyro_z_slope': float(np.polyfit(yaw_rate[m], wz[m], 1)[0]),
            'pose_yaw_minus_course_deg': float(np.degrees(np.median(yaw - np.unwrap(
                np.arctan2(ref['vel_ned'][:, 1], ref['vel_ned'][:, 0])))))}


def _box(x, n):
    return np.convolve(x, np.ones(n) / n, 'same')


def best_lag(ta, a, tb, b, lags=LAGS):
    """
    Return (lag [s], r) maximising corr(a(t), b(t + lag)) over ``a``'s stamps inside both.

    A positive lag: the second stream is stamped late against the first.  Parabolic
    refinement around the grid's best.
    """
    m = (ta > max(ta[0], tb[0]) + 1.0) & (ta < min(ta[-1], tb[-1]) - 1.0)
    r = np.array([np.corrcoef(a[m], np.interp(ta[m] + lag, tb, b))[0, 1] for lag in lags])
    k = int(np.argmax(r))
    d = 0.0
    if 0 < k < len(r) - 1 and r[k - 1] - 2.0 * r[k] + r[k + 1] < 0.0:
        d = 0.5 * (r[k - 1] - r[k + 1]) / (r[k - 1] - 2.0 * r[k] + r[k + 1]) * (lags[1] - lags[0])
    return round(float(lags[k] + d), 3), round(float(r[k]), 3)


def _fix_motion(fix):
    """Speed, forward acceleration and course rate from the fixes' positions (no Doppler)."""
    r_m, r_n = earth.radii(math.radians(float(np.mean(fix['lat']))))
    lat = np.radians(fix['lat'])
    north, east = lat * r_m, np.radians(fix['lon']) * r_n * np.cos(lat)
    dt = np.diff(fix['t'])
    t_mid = 0.5 * (fix['t'][1:] + fix['t'][:-1])
    v_n, v_e = np.diff(north) / dt, np.diff(east) / dt
    speed = np.hypot(v_n, v_e)
    return (t_mid, speed, _box(np.gradient(speed, t_mid), 3),
            _box(np.gradient(np.unwrap(np.arctan2(v_e, v_n)), t_mid), 5))


def time_alignment(seg):
    """
    Lags between the streams on the boot clock (positive: the second stream is late).

    The fixes' motion is taken from their positions (differences), not their Doppler speed,
    which is itself reported against them (``fix_speed_vs_fix_positions``).  The yaw rates
    of a straight highway are small (0.004 rad/s RMS): the course-rate correlations are
    weak and given with their r.
    """
    imu, fix, ref, wheel = seg['imu'], seg['fix'], seg['ref'], seg['wheel']
    t_mid, speed, accel, course_rate = _fix_motion(fix)
    ax, wz = _box(imu['accel'][:, 0], 26), _box(imu['gyro'][:, 2], 26)
    ref_speed = np.hypot(ref['vel_ned'][:, 0], ref['vel_ned'][:, 1])
    out = {
        'fix_positions_vs_wheels': best_lag(t_mid, speed, wheel['t'], wheel['speed']),
        'fix_positions_vs_accel_x': best_lag(t_mid, accel, imu['t'], ax),
        'fix_positions_vs_gyro_z': best_lag(t_mid, course_rate, imu['t'], wz),
        'fix_speed_vs_fix_positions': best_lag(t_mid, speed, fix['t'], fix['speed']),
        'pose_yaw_rate_vs_gyro_z': best_lag(ref['t'], _box(np.gradient(pose_yaw(seg),
                                                                       ref['t']), 5),
                                            imu['t'], wz),
        'pose_speed_vs_wheels': best_lag(ref['t'], ref_speed, wheel['t'], wheel['speed']),
        'pose_accel_vs_accel_x': best_lag(ref['t'], _box(np.gradient(ref_speed, ref['t']), 3),
                                          imu['t'], ax),
        'fix_positions_vs_pose': best_lag(t_mid, speed, ref['t'], ref_speed)}
    frames_minus_raw = float(np.polyval(gps_to_boot(tie='frames'), fix['gps'][0])
                             - np.polyval(gps_to_boot(), fix['gps'][0]))
    out['frame_tie_minus_raw_tie_s'] = round(frames_minus_raw, 4)
    return out


def fix_error_budget(seg):
    """
    Split the fixes' horizontal error against the pose: bias, correlated, white [m].

    Bias: the mean north/east error; white: the std of the first differences / sqrt(2)
    (what a filter could average away); correlated: the rest.  ``mse_share`` of each.
    """
    fix, ref = seg['fix'], seg['ref']
    m = (fix['t'] > ref['t'][0] + 0.5) & (fix['t'] < ref['t'][-1] - 0.5)
    lat = np.interp(fix['t'][m], ref['t'], ref['lat'])
    lon = np.interp(fix['t'][m], ref['t'], ref['lon'])
    r_m, r_n = earth.radii(float(np.mean(lat)))
    d = np.column_stack([(np.radians(fix['lat'][m]) - lat) * r_m,
                         (np.radians(fix['lon'][m]) - lon) * r_n * np.cos(lat)])
    bias = d.mean(axis=0)
    white = np.std(np.diff(d, axis=0), axis=0) / math.sqrt(2.0)
    total = float(np.mean(np.sum(d * d, axis=1)))
    corr = max(total - float(bias @ bias) - float(white @ white), 0.0)
    share = {'bias': float(bias @ bias) / total, 'white': float(white @ white) / total,
             'correlated': corr / total}
    acf = [float(np.corrcoef(x[:-k], x[k:])[0, 1]) for x in (d - bias).T for k in (10, 50)]
    return {'rmse': math.sqrt(total), 'bias_ne': [float(x) for x in bias],
            'white_ne': [float(x) for x in white], 'std_ne': [float(x) for x in d.std(axis=0)],
            'autocorr_1s_5s_ne': [round(x, 2) for x in acf],
            'mse_share': {k: round(v, 4) for k, v in share.items()}}


def run(seg, tmp, wheel=True, velocity=False, nis=True, t_end=None):
    """Write the bag, replay it and score it (with ``nis`` the engine pass for NIS)."""
    bag = pathlib.Path(tmp) / f'comma_w{int(wheel)}_v{int(velocity)}'
    params = comma_params(wheel, velocity)
    counts = write_comma_bag(bag, seg, t_end=t_end, wheel=wheel, velocity=velocity)
    res = rc.run_replay(bag, params)
    sol = {k: res.solution[k] for k in ('t', 'lat', 'lon')}
    out = {'params': params, 'messages': counts, 'counters': rc.counter_summary(res.counters),
           'rejected_inputs': res.rejected_inputs, 'replay_elapsed_s': res.elapsed_s}
    out.update(score(sol, seg))
    if nis:
        _, records, _ = rc.engine_pass(bag, params)
        out['nis'] = {k: rc.windowed_nis(records, k, 10.0)
                      for k in ('gnss_pos', 'gnss_vel', 'odom')}
    return out


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split('\n')[1])
    ap.add_argument('--velocity', action='store_true', help='add the u-blox velocity')
    ap.add_argument('--no-wheel', action='store_true', help='no wheel odometry')
    ap.add_argument('--keep', help='write the bag into this directory (kept)')
    a = ap.parse_args(argv)
    rc.nice()
    rc.data_dir()
    seg = read_segment()
    with tempfile.TemporaryDirectory() as tmp:
        base = a.keep or tmp
        pathlib.Path(base).mkdir(parents=True, exist_ok=True)
        out = run(seg, base, wheel=not a.no_wheel, velocity=a.velocity)
    out['axes'] = axes_check(seg)
    out['time_alignment'] = time_alignment(seg)
    out['fix_error'] = fix_error_budget(seg)
    print(json.dumps(out['params']))
    print(f"comma: fused {out['fused_rmse_m']:.2f} m vs fixes {out['fixes_rmse_m']:.2f} m "
          f"(ratio {out['ratio']:.2f}, target < 1), first output {out['first_output_s']:.1f} s")
    print('time alignment (lag [s], r)', json.dumps(out['time_alignment']))
    print('fixes error budget [m]', json.dumps(out['fix_error']))
    print('counters', out['counters'])
    print('windowed NIS/dof', json.dumps(out.get('nis')))
    name = f"real_comma{'_vel' if a.velocity else ''}{'_nowheel' if a.no_wheel else ''}"
    print(write(name, out))
    return out


if __name__ == '__main__':
    sys.exit(0 if main() else 1)
