"""
comma2k19/seg40 as the product sees it: read, time-aligned, checked, bagged.

The converter of `real_comma` (its runs, scores and report).

Recording (../shared/data/comma2k19/seg40, numpy arrays; every stream has a ``t`` on one
boot clock [s]): the device's IMU at 104 Hz, the u-blox fixes at 10 Hz, CAN wheel speeds at
89 Hz, comma's global pose at 20 Hz (ECEF; post-processed from this receiver's raw data,
the IMU and the camera: a good reference, not an independent one).

Frames
    ``processed_log/IMU`` is forward-right-down (README).  Checked (`axes_check`): the
    accelerometer z is -9.66 m/s^2 on average, x follows the pose's forward acceleration
    (r 0.87), y its lateral v * course rate (r 0.76): already the FRD specific force (at
    rest z = -g), not its negative; the gyro z follows the yaw rate of the pose's orientation
    (r 0.94, slope 0.92: a right turn is +z).  The gyro is comma's calibrated one (a constant
    -0.010, -0.035, 0.068 rad/s taken out; against the pose's yaw 122 deg/h remain).  The
    bag's Imu carries these axes; ``input.imu_mount_rpy_deg`` = [180, 0, 0] (FRD in the body
    FLU).  In the device frame the pose's velocity points 3.8 deg up and 0.8 deg right (the
    mounting, which the engine's mounting states estimate: pitch 4.1 deg after 60 s).  No
    misalignment or lever arm is stated, so none is configured.
Time
    IMU, CAN and the pose are stamped on the boot clock ``t``.  A fix's ``t`` is its arrival;
    its validity is its UTC time (ms, always x.x99: the 10 Hz epochs) + 18 s (GPS - UTC in
    2018), mapped to the boot clock by `gps_to_boot`: a line through the raw u-blox epochs
    (``raw_gnss_ublox``: receive time of week and boot ``t``, 600 epochs on it within
    0.2 us).  The pose's ``frame_gps_times`` (the README's tie) put the same GPS time 0.126 s
    earlier: with them the fixes' positions run 0.12 s ahead of every boot-stamped stream;
    with the raw tie they agree with all of them (`time_alignment`: lag of the second
    stream, the fixes' motion from their positions): CAN wheel speeds -0.013 s (+0.113 s with
    the frame tie), IMU forward acceleration -0.011 s (r 0.80), the pose +0.001 s; the pose
    agrees with the IMU (yaw rate +0.002 s, r 0.97) and the wheels (-0.013 s).  Latency
    (arrival - validity) 0.055-0.115 s (0.18-0.24 s with the frame tie, the fixes' RMSE 2.10
    m instead of 0.44, the engine's mounting pitch -11.9 deg instead of 3.9; the pose: 3.8
    with ``--velocity``); the fix is logged at its arrival.  The Doppler speed lags the
    fixes' own positions by 0.052 s (r 1.000): ``--velocity`` is stamped `VEL_LAG` before
    the fix.  Course rates of this straight road (0.004 rad/s RMS) give r 0.2: no lag.
Fixes' error (`fix_error_budget`, against the pose)
    0.44 m RMSE: bias -0.09 m north, -0.39 m east (84 % of the mean square; left of the
    track: a lever arm or the receiver, not stated), correlated 0.15 m north (along the
    track), 0.09 m east (autocorrelation 0.94 and 0.44 at 5 s: 16 %), white 6-9 mm (0.06 %).
    An ideal centred smoother over 1 s (5 s) would take 0.4322 m to 0.4319 m (0.4217 to
    0.4197 m): fused below the fixes leaves the engine a margin of millimetres.
GNSS sigma (no accuracy fields)
    0.5 m horizontal, 1.0 m vertical per axis: about the fixes' error against the pose.  The
    position NIS/dof is 0.09 with it: the fixes are smooth (the receiver's own filter) and
    agree with the prediction far better than with the pose.  ``--velocity``: speed and
    bearing as a horizontal velocity, 0.1 m/s per axis (0.08/0.09 m/s RMS against the pose;
    vertical variance 1e6, so its NIS/dof counts 3 dof for 2 measured).
Wheel odometry
    The mean of the four CAN wheel speeds (positive forward), decimated to 10 Hz, forward
    speed sigma 0.1 m/s (0.05 m/s RMS against the pose speed, scale 0.9919) plus the
    engine's default 2 %; ``input.use_wheel_odom: true``; odometry NIS/dof 0.13.
Configuration: ``imu.grade: consumer`` (README: "a consumer device's IMU"), FRD, wheels.
"""

import math
import pathlib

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
    week_tow, boot = ((_load(seg, 'processed_log/GNSS/raw_gnss_ublox/value')[:, 1:3],
                       _load(seg, 'processed_log/GNSS/raw_gnss_ublox/t')) if tie == 'raw' else
                      (_load(seg, 'global_pose/frame_gps_times'),
                       _load(seg, 'global_pose/frame_times')))
    gps = week_tow[:, 0] * 604800.0 + week_tow[:, 1]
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


GROUND = {'nhc.enable': True, 'zupt.enable': True, 'states.mounting': True}   # (--ground)


def comma_params(wheel=True, velocity=False, ground=False):
    """
    Return the replay parameters: grade, the FRD IMU's mounting, the inputs used.

    ``ground``: also the ground-vehicle constraints that are to become the defaults.
    """
    p = {'imu.grade': 'consumer', 'input.imu_mount_rpy_deg': [180.0, 0.0, 0.0],
         'input.use_wheel_odom': bool(wheel), 'input.use_gnss_velocity': bool(velocity)}
    if ground:
        p.update(GROUND)
    return p


def write_comma_bag(path, seg, t_end=None, wheel=True, velocity=False, fix_sigma=FIX_SIGMA_H):
    """
    Write /imu/data, /gnss/fix (/gnss/vel), /wheel/odom, /ground_truth/fix; counts.

    ``fix_sigma`` [m]: the fixes' horizontal sigma per axis.
    """
    b = rc.BagBuilder()
    imu, fix, ref = seg['imu'], seg['fix'], seg['ref']
    stop = math.inf if t_end is None else imu['t'][0] + t_end
    for t, w, f in zip(imu['t'], imu['gyro'], imu['accel']):
        if t <= stop:
            b.imu(t, w, f)
    cov = np.diag([fix_sigma ** 2, fix_sigma ** 2, FIX_SIGMA_V ** 2])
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
    sp = np.hypot(ref['vel_ned'][:, 0], ref['vel_ned'][:, 1])
    course_rate = np.gradient(np.unwrap(np.arctan2(ref['vel_ned'][:, 1], ref['vel_ned'][:, 0])),
                              ref['t'])
    a_fwd, a_lat = np.gradient(sp, ref['t']), sp * course_rate
    fx, fy = (np.interp(ref['t'], imu['t'], _box(imu['accel'][:, k], 20)) for k in (0, 1))
    m = slice(20, -20)
    # the pose's yaw rate: its orientation is ECEF <- device (the yaw then follows the course)
    yaw = pose_yaw(seg)
    yaw_rate = np.gradient(yaw, ref['t'])
    wz = np.interp(ref['t'], imu['t'], _box(imu['gyro'][:, 2], 10))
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
    curv = r[k - 1] - 2.0 * r[k] + r[k + 1] if 0 < k < len(r) - 1 else 0.0
    d = 0.5 * (r[k - 1] - r[k + 1]) / curv * (lags[1] - lags[0]) if curv < 0.0 else 0.0
    return round(float(lags[k] + d), 3), round(float(r[k]), 3)


def _fix_motion(fix):
    """Speed, forward acceleration and course rate from the fixes' positions (no Doppler)."""
    lat0 = math.radians(float(np.mean(fix['lat'])))
    r_m, r_n = earth.radii(lat0)
    dt, t_mid = np.diff(fix['t']), 0.5 * (fix['t'][1:] + fix['t'][:-1])
    v_n = np.diff(np.radians(fix['lat'])) * r_m / dt
    v_e = np.diff(np.radians(fix['lon'])) * r_n * math.cos(lat0) / dt
    speed = np.hypot(v_n, v_e)
    return (t_mid, speed, _box(np.gradient(speed, t_mid), 3),
            _box(np.gradient(np.unwrap(np.arctan2(v_e, v_n)), t_mid), 5))


def time_alignment(seg):
    """
    Lags between the streams on the boot clock (positive: the second stream is late).

    The fixes' motion from their position differences, not their Doppler speed (which is
    reported against them); course rates of a straight highway are weak (see r).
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

    Bias: the mean north/east error; white: the std of the first differences / sqrt(2);
    correlated: the rest (``mse_share``).  ``ideal_smoother_rmse``: [RMSE, RMSE of the
    error's centred 1 s (5 s) mean] on the same epochs: the best a smoother could leave.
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
    # the best any smoother over n fixes could do: the error's centred n-point mean is left
    ideal = {}
    for n in (11, 51):
        inner = slice(n, -n)
        low = np.column_stack([_box(x, n) for x in d.T])[inner]
        ideal[f'{n // 10}s'] = [rc.rms(np.hypot(*d[inner].T)), rc.rms(np.hypot(*low.T))]
    return {'rmse': math.sqrt(total), 'ideal_smoother_rmse': ideal,
            'bias_ne': [float(x) for x in bias],
            'white_ne': [float(x) for x in white], 'std_ne': [float(x) for x in d.std(axis=0)],
            'autocorr_1s_5s_ne': [round(x, 2) for x in acf],
            'mse_share': {k: round(v, 4) for k, v in share.items()}}
