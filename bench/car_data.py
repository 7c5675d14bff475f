"""
The real car (gnss_imu_car/drive_0708) as the product sees it: read, aligned, degraded, bagged.

The converter of `real_car` (its scores and report) and `fix_correlation`.

Recording (../shared/data/gnss_imu_car/README and drive_0708/): a TDK ICM-45686 MEMS IMU at
100 Hz (`imu_1934.csv`: ax, ay, az [g], gx, gy, gz [deg/s], tick [ms since IMU power-up]) and
a u-blox RTK solution at 4 Hz (`gnss_1934_sf.pos`, RTKLIB).

Time (all stamps GPST seconds since 1970, GPS time scale, as RTKLIB's time tags)
    The IMU time-tag file (`imu_1934.csv.tag`: a 60-byte header, uint32 "tick frequency" (in
    this file the host's tick at opening), uint32 GPST seconds, float64 fraction, then
    (uint32 tick [ms since opening], uint32 file position) records; the positions count a
    CR-LF stream, one byte per line more than the CSV) gives the GPST of the first sample.
    The samples follow by their own IMU tick at the host clock's rate (the tags' span over
    the ticks' span: 18 ppm), then the README's logging delay ``IMU_TIME_OFFSET`` = -0.125 s
    is added.  Checked on the data (`time_alignment`): the gyro yaw rate correlates with the
    RTK course rate at r = 0.998, best lag -0.01 s overall and within -0.03..0.00 s in each
    100 s window.  Spreading the samples from the header time to the last tag's time, as
    the recording's own converter does, stretches them by 257 ppm (the first sample is
    written 0.131 s after the file opens): its lag drifts from 0.01 to 0.10 s over the drive.
    The .pos time is GPST; its velocity is the mean over the epoch before (`read_pos`).
Frames
    The CSV is the IMU's own axes.  The README: IMU orientation roll 180, pitch 0, yaw 180
    relative to the vehicle's FRD, i.e. IMU x = backward, y = right, z = up; then a residual
    misalignment roll 0, pitch -6.79, yaw 5.35 deg.  Confirmed on the data (`axes_check`):
    at rest az = +0.99 g (z up: specific force points up), and in the nominally rotated
    frame the yaw rate has the sign of the RTK course rate (a right turn is +z FRD), slope
    0.995 (1.001 with the residual); that frame's x axis is 6.5 deg below the direction of
    travel (pitch, moving, road slope removed; 6.75 deg at rest) and 4.7-7.1 deg to the
    right of it (yaw, from the forward and the lateral accelerations), as the README says.
    The bag carries the IMU's own axes (SI) and the mounting goes to the product as
    ``input.imu_mount_rpy_deg`` (body FLU <- IMU): ``--mount nominal`` passes the 180/0/180
    part only ([0, 0, 180] in FLU) and leaves the residual to the engine: its body frame is
    then the IMU's 6.8 deg pitched and 5.4 deg yawed frame, which a pure INS with GNSS does
    not mind; with NHC the mounting states (``states.mounting``, on by default) estimate
    the vehicle frame in it; ``--mount full`` passes nominal and residual composed.
Reference and degraded GNSS (``degrade``)
    Truth: the RTK solution (2,189 of 2,197 epochs fixed, about 1 cm), at the antenna.
    Fixes: 1 Hz (the epochs on whole GPST seconds), truth + 2 m white + 1 m first-order
    Gauss-Markov (60 s) noise per horizontal axis, x1.5 vertically (3 m + 1.5 m), with the
    honest marginal covariance diag(5, 5, 11.25) m^2 in the NavSatFix.  GNSS velocity: the
    .pos velocity at the epoch + 0.1 m/s white per horizontal axis (0.15 m/s vertical),
    single-point Doppler level, covariance diag(0.01, 0.01, 0.0225) m^2/s^2.  Seeded
    (``--seed``).
Configuration (only what the README states)
    ``imu.grade: consumer`` (the README: "a consumer device's IMU"; an ICM-45686 phone-class
    part), ``gnss.lever_arm`` = antenna - IMU = [0, -0.05, 0] m FRD, the mounting above.
    ``--vehicle`` adds the drive benches' NHC, ZUPT and scale factors (not in the README).
"""

import datetime
import math
import pathlib
import struct

from gnss_ins_fusion.core.nav.attitude import euler_to_mat, mat_to_euler
import numpy as np
import real_common as rc

CAR = rc.DATA / 'gnss_imu_car' / 'drive_0708'
G_CSV = 9.80665                              # [m/s^2] per g of the CSV
IMU_TIME_OFFSET = -0.125                     # [s] README: the IMU stamps lag by 0.125 s
MOUNT_NOMINAL_FRD = (180.0, 0.0, 180.0)      # [deg] IMU roll, pitch, yaw in vehicle FRD
MOUNT_RESIDUAL_FRD = (0.0, -6.79, 5.35)      # [deg] residual misalignment (README)
LEVER_ARM = [0.0, -0.05, 0.0]                # [m] antenna - IMU, vehicle FRD (README)
FIX_WHITE, FIX_GM, FIX_TAU, FIX_VERT = 2.0, 1.0, 60.0, 1.5   # [m], [m], [s], vertical factor
VEL_SIGMA = 0.1                              # [m/s] GNSS velocity noise per horizontal axis
VEL_POS_LAG = 0.125                          # [s] the .pos velocity lags its epoch (read_pos)
_MAT_FLU_FRD = np.diag([1.0, -1.0, -1.0])


def read_time_tag(path):
    """Return (GPST of the first sample [s], header tick, (N, 2) uint32 tick/position)."""
    raw = pathlib.Path(path).read_bytes()
    tick_f, sec, frac = struct.unpack_from('<IId', raw, 60)
    n = (len(raw) - 76) // 8
    tags = np.frombuffer(raw, dtype='<u4', count=2 * n, offset=76).reshape(n, 2)
    return sec + frac, tick_f, tags


def read_imu(directory=CAR, stem='imu_1934'):
    """
    Read the IMU CSV and its time tags: {t [s GPST], gyro [rad/s], accel [m/s^2]}, IMU axes.

    Rows that do not parse as seven numbers (the last line may be partial) are dropped and
    counted (``dropped``).  ``t`` includes ``IMU_TIME_OFFSET``.
    """
    directory = pathlib.Path(directory)
    t0, _, tags = read_time_tag(directory / f'{stem}.csv.tag')
    rows, dropped = [], 0
    for line in (directory / f'{stem}.csv').read_text().splitlines():
        parts = line.split(',')
        try:
            vals = [float(x) for x in parts]
        except ValueError:
            vals = []
        if len(vals) == 7:
            rows.append(vals)
        elif line.strip():
            dropped += 1
    d = np.array(rows)
    tick = d[:, 6] * 1e-3
    # IMU ticks at the host clock's rate: the tags' span over the ticks' span (18 ppm)
    rate = (tags[-1, 0] - tags[0, 0]) * 1e-3 / (tick[-1] - tick[0])
    t = t0 + (tick - tick[0]) * rate + IMU_TIME_OFFSET
    return {'t': t, 'accel': d[:, 0:3] * G_CSV, 'gyro': np.radians(d[:, 3:6]),
            'dropped': dropped}


def _gpst_seconds(day, clock):
    """'2025/07/08', '19:34:18.499' (GPST) -> seconds since 1970 on the GPS time scale."""
    dt = datetime.datetime.strptime(f'{day} {clock}', '%Y/%m/%d %H:%M:%S.%f')
    return dt.replace(tzinfo=datetime.timezone.utc).timestamp()


def read_pos(path=CAR / 'gnss_1934_sf.pos'):
    """
    Read an RTKLIB .pos solution (GPST, lat/lon/height, velocity ENU columns).

    Returns {t [s], lat, lon [deg], h [m], q, sd_neu (N, 3) [m], vel_enu (N, 3) [m/s],
    vel_enu_reported, sd_vel_neu (N, 3)}.  RTKLIB's column order: GPST, lat, lon, height, Q,
    ns, sdn, sde, sdu, sdne, sdeu, sdun, age, ratio, vn, ve, vu, sdvn, sdve, sdvu, ...
    The reported velocity is the mean over the epoch interval before it: against the
    central difference of the positions it is 0.10 m/s RMS off at its epoch and 0.02 m/s
    half an epoch (``VEL_POS_LAG``) later.  ``vel_enu`` is therefore the reported velocity
    interpolated at t + 0.125 s (held at the last epoch), the velocity at t.
    """
    rows = []
    for line in pathlib.Path(path).read_text().splitlines():
        if line.startswith('%') or not line.strip():
            continue
        p = line.split()
        rows.append([_gpst_seconds(p[0], p[1])] + [float(x) for x in p[2:]])
    a = np.array(rows)
    t = a[:, 0]
    vel = a[:, [15, 14, 16]]
    # the velocity at t is the one reported half an epoch later (module docstring)
    vel_at_t = np.column_stack([np.interp(t + VEL_POS_LAG, t, v) for v in vel.T])
    return {'t': t, 'lat': a[:, 1], 'lon': a[:, 2], 'h': a[:, 3], 'q': a[:, 4],
            'sd_neu': a[:, 6:9], 'vel_enu': vel_at_t, 'vel_enu_reported': vel,
            'sd_vel_neu': a[:, 17:20]}


def mat_frd_imu(full):
    """Vehicle FRD <- IMU rotation: nominal (180/0/180), then the residual when ``full``."""
    m = euler_to_mat(*np.radians(MOUNT_NOMINAL_FRD))
    if full:
        m = euler_to_mat(*np.radians(MOUNT_RESIDUAL_FRD)) @ m
    return m


def mount_rpy_flu(full):
    """``input.imu_mount_rpy_deg`` (IMU roll, pitch, yaw in body FLU) [deg] for the mounting."""
    return [round(float(a), 6) + 0.0 for a in np.degrees(mat_to_euler(_MAT_FLU_FRD @ mat_frd_imu(
        full)))]


def car_params(mount='nominal'):
    """Return the replay parameters: only what the README states (grade, lever arm, mount)."""
    return {'imu.grade': 'consumer', 'gnss.lever_arm': list(LEVER_ARM),
            'input.imu_mount_rpy_deg': mount_rpy_flu(mount == 'full')}


def speed(truth):
    """Horizontal speed [m/s] of the truth."""
    return np.hypot(truth['vel_enu'][:, 0], truth['vel_enu'][:, 1])


def moving_throughout(truth, windows, min_speed=3.0):
    """Whether the truth moves faster than ``min_speed`` all through each window."""
    t = truth['t'] - truth['t'][0]
    sp = speed(truth)
    return [bool(np.all(sp[(t >= a) & (t <= b)] > min_speed)) for a, b in windows]


def degrade(truth, seed=1):
    """
    Make 1 Hz single-point-quality fixes and velocities from the truth (module docstring).

    Returns {t, lat, lon, h, cov_enu (3x3), vel_enu (N, 3), vel_cov_enu (3x3), white_enu,
    gm_enu (N, 3): the two parts of the position noise [m]}.
    """
    rng = np.random.default_rng(seed)
    t = truth['t']
    keep = np.abs(t - np.round(t)) < 0.01        # the epochs on whole seconds
    idx = np.flatnonzero(keep)
    n = idx.size
    white, gm = np.empty((n, 3)), np.empty((n, 3))   # E, N, U [m]
    for k in range(3):
        scale = FIX_VERT if k == 2 else 1.0
        white[:, k] = scale * FIX_WHITE * rng.standard_normal(n)
        gm[:, k] = scale * rc.gauss_markov(rng, n, 1.0, FIX_GM, FIX_TAU)
    noise = white + gm
    lat0 = math.radians(float(truth['lat'][0]))
    r_m, r_n = rc.earth.radii(lat0)
    var_h = FIX_WHITE ** 2 + FIX_GM ** 2
    vs = np.array([VEL_SIGMA, VEL_SIGMA, VEL_SIGMA * FIX_VERT])
    return {
        't': t[idx],
        'lat': truth['lat'][idx] + np.degrees(noise[:, 1] / r_m),
        'lon': truth['lon'][idx] + np.degrees(noise[:, 0] / (r_n * math.cos(lat0))),
        'h': truth['h'][idx] + noise[:, 2],
        'cov_enu': np.diag([var_h, var_h, var_h * FIX_VERT ** 2]),
        'vel_enu': truth['vel_enu'][idx] + rng.standard_normal((n, 3)) * vs,
        'vel_cov_enu': np.diag(vs ** 2), 'white_enu': white, 'gm_enu': gm}


def write_car_bag(path, imu, truth, fixes, outages=(), gaps=(), t_start=None, t_end=None,
                  velocity=True):
    """
    Write the car's bag: /imu/data, /gnss/fix, /gnss/vel, /ground_truth/fix.

    ``outages`` drop the GNSS, ``gaps`` every topic (windows in seconds after the first
    truth epoch); ``t_start``, ``t_end`` [s after it] cut the recording.  Returns messages
    per topic.
    """
    b = rc.BagBuilder()
    t_ref = truth['t'][0]
    stop = math.inf if t_end is None else t_ref + t_end
    cut = [] if t_start is None else [(-math.inf, t_ref + t_start)]
    drop_all = [(t_ref + a, t_ref + c) for a, c in gaps] + cut
    drop_gnss = drop_all + [(t_ref + a, t_ref + c) for a, c in outages]
    keep = ~rc.inside_windows(imu['t'], drop_all) & (imu['t'] <= stop)
    for t, w, f in zip(imu['t'][keep], imu['gyro'][keep], imu['accel'][keep]):
        b.imu(t, w, f)
    keep = ~rc.inside_windows(fixes['t'], drop_gnss) & (fixes['t'] <= stop)
    for k in np.flatnonzero(keep):
        t = fixes['t'][k]
        b.fix(t, fixes['lat'][k], fixes['lon'][k], fixes['h'][k], fixes['cov_enu'])
        if velocity:
            b.velocity(t, fixes['vel_enu'][k], fixes['vel_cov_enu'])
    for k in np.flatnonzero((truth['t'] <= stop) & ~rc.inside_windows(truth['t'], cut)):
        b.truth(truth['t'][k], truth['lat'][k], truth['lon'][k], truth['h'][k])
    return b.write(path)


def time_alignment(imu, truth, full=False, lags=np.arange(-0.3, 0.301, 0.01)):
    """
    Correlate the gyro yaw rate (FRD, 0.25 s boxcar) with the truth course rate, >3 m/s.

    Returns {lag_best_s, r_best, r_at_0, slope}: the lag is added to the IMU stamps.
    """
    w = imu['gyro'] @ mat_frd_imu(full).T
    yaw = np.convolve(w[:, 2], np.ones(25) / 25, 'same')
    ve, vn = truth['vel_enu'][:, 0], truth['vel_enu'][:, 1]
    course_rate = np.gradient(np.unwrap(np.arctan2(ve, vn)), truth['t'])
    m = (speed(truth) > 3.0) & (truth['t'] > imu['t'][0] + 1) & (truth['t'] < imu['t'][-1] - 1)
    r = [np.corrcoef(np.interp(truth['t'][m] + lag, imu['t'], yaw), course_rate[m])[0, 1]
         for lag in lags]
    k = int(np.argmax(r))
    slope = np.polyfit(course_rate[m], np.interp(truth['t'][m], imu['t'], yaw), 1)[0]
    return {'lag_best_s': float(lags[k]), 'r_best': float(r[k]),
            'r_at_0': float(r[int(np.argmin(np.abs(lags)))]), 'slope': float(slope)}


def axes_check(imu, truth, full=False):
    """Return the mean specific force at rest (first 5 s), in FRD after the mounting [m/s^2]."""
    rest = imu['t'] < imu['t'][0] + 5.0
    f = imu['accel'][rest] @ mat_frd_imu(full).T
    return {'rest_accel_frd': [float(x) for x in f.mean(axis=0)],
            'rest_accel_imu': [float(x) for x in imu['accel'][rest].mean(axis=0)]}
