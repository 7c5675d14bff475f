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
    is its arrival (0.11-0.24 s after the epoch); its validity comes from its UTC time
    (ms) + 18 s (GPS - UTC in 2018) mapped to the boot clock through the global pose's
    ``frame_gps_times``, the README's tie of the boot clock to GPS time; the fix is logged
    at its arrival, so the engine sees the latency.  Checked: the fix speed matches the CAN
    speed best at +0.01 s from that validity and the IMU forward acceleration matches the
    fix speed's derivative within 0.05 s of it.  The global pose's positions, however,
    match the fixes best 0.12 s later (0.43 m horizontal RMS there, 2.09 m at lag 0; the car
    drives north at 8-20 m/s, so that is along-track): the reference and the receiver
    disagree by 0.12 s, reported as ``reference_lag``.  Scores use the pose at the same
    boot time; the shifted figures are given beside them.
GNSS sigma (no accuracy fields)
    Horizontal 0.5 m, vertical 1.0 m per axis, from the fixes' scatter about the pose
    aligned in time: 0.17/0.40 m north/east RMS, a 1.1 m vertical offset (at the stamps the
    along-track disagreement is 2 m, the reference's 0.12 s).  The engine's position NIS/dof
    comes out near 0.15 with it: the u-blox fixes are smooth at 10 Hz (its own filter), so
    they agree with the prediction better than with the pose.  With ``--velocity`` the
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
WHEEL_SIGMA = 0.1                        # [m/s]
WHEEL_DECIMATE = 9                       # 89 Hz -> 10 Hz
REFERENCE_LAG = 0.12                     # [s] pose shift that best fits the fixes (module doc)


def _load(seg, rel):
    return np.load(pathlib.Path(seg) / rel)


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
    gps = _load(seg, 'global_pose/frame_gps_times')
    gps_s = gps[:, 0] * 604800.0 + gps[:, 1]
    fix_gps = u[:, 3] * 1e-3 - GPS_EPOCH_UNIX + GPS_UTC_LEAP
    fix_t = np.interp(fix_gps, gps_s, pose_t)
    lla = np.column_stack(earth.ecef_to_lla(_load(seg, 'global_pose/frame_positions')))
    vel_e = _load(seg, 'global_pose/frame_velocities')
    vel_ned = np.array([earth.mat_en(a, b).T @ v
                        for a, b, v in zip(lla[:, 0], lla[:, 1], vel_e)])
    w_t = _load(seg, 'processed_log/CAN/wheel_speed/t')
    w = _load(seg, 'processed_log/CAN/wheel_speed/value')
    return {
        'imu': {'t': imu_t, 'gyro': _load(seg, 'processed_log/IMU/gyro/value'),
                'accel': _load(seg, 'processed_log/IMU/accelerometer/value')},
        'fix': {'t': fix_t, 'arrival': u_t, 'lat': u[:, 0], 'lon': u[:, 1], 'h': u[:, 4],
                'speed': u[:, 2], 'bearing': u[:, 5]},
        'wheel': {'t': w_t, 'speed': w.mean(axis=1)},
        'ref': {'t': pose_t, 'lat': lla[:, 0], 'lon': lla[:, 1], 'h': lla[:, 2],
                'vel_ned': vel_ned}}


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
            b.velocity(t, (v * math.sin(brg), v * math.cos(brg), 0.0), vcov, arrival=arr)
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
    yaw = np.unwrap([math.atan2(c[1, 0], c[0, 0]) for c in (
        earth.mat_en(a, b).T @ quat_to_mat(q) for a, b, q in zip(
            ref['lat'], ref['lon'], _load(SEG, 'global_pose/frame_orientations')))])
    yaw_rate = np.gradient(yaw, ref['t'])
    wz = np.interp(ref['t'], imu['t'], np.convolve(imu['gyro'][:, 2], box[:10] * 2, 'same'))
    return {'accel_mean': [float(x) for x in imu['accel'].mean(axis=0)],
            'r_x_forward': float(np.corrcoef(fx[m], a_fwd[m])[0, 1]),
            'r_y_lateral': float(np.corrcoef(fy[m], a_lat[m])[0, 1]),
            'r_gyro_z_yaw_rate': float(np.corrcoef(wz[m], yaw_rate[m])[0, 1]),
            'gyro_z_slope': float(np.polyfit(yaw_rate[m], wz[m], 1)[0]),
            'pose_yaw_minus_course_deg': float(np.degrees(np.median(yaw - np.unwrap(
                np.arctan2(ref['vel_ned'][:, 1], ref['vel_ned'][:, 0])))))}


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
    out['reference_lag'] = {'lag_s': REFERENCE_LAG, **score(sol, seg, REFERENCE_LAG)}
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
    print(json.dumps(out['params']))
    print(f"comma: fused {out['fused_rmse_m']:.2f} m vs fixes {out['fixes_rmse_m']:.2f} m "
          f"(ratio {out['ratio']:.2f}, target < 1), first output {out['first_output_s']:.1f} s")
    r = out['reference_lag']
    print(f"  pose {r['lag_s']} s later: fused {r['fused_rmse_m']:.2f} m vs fixes "
          f"{r['fixes_rmse_m']:.2f} m")
    print('counters', out['counters'])
    print('windowed NIS/dof', json.dumps(out.get('nis')))
    name = f"real_comma{'_vel' if a.velocity else ''}{'_nowheel' if a.no_wheel else ''}"
    print(write(name, out))
    return out


if __name__ == '__main__':
    sys.exit(0 if main() else 1)
