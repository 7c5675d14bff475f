"""The one place that touches ROS message fields: messages <-> core types.

Works on any object with the standard field names, so the same code serves rclpy messages
(the node) and rosbags messages (replay).  Every input conversion returns either a value or a
reason string for rejecting it; the caller counts and reports rejections.

Frames (REP-103/105): sensor_msgs/Imu in the IMU's own frame, converted to the body frame by
the mounting rotation ``mat_flu_imu`` (body FLU <- IMU frame) and then to the core's FRD;
NavSatFix covariance in ENU [m^2] (per the message definition); velocities in ENU; nav_msgs/
Odometry output with the pose in a local ENU frame about a datum and the twist in the body
frame (FLU, child_frame_id).
"""

import functools
import math

import numpy as np

from gnss_ins_fusion.core.nav import earth, frames
from gnss_ins_fusion.core.aiding.gnss import GnssPosition, GnssVelocity
from gnss_ins_fusion.core.aiding.vehicle import WheelOdometry
from gnss_ins_fusion.core.nav.attitude import mat_to_quat, quat_to_mat

# sensor_msgs/NavSatStatus.STATUS_NO_FIX and NavSatFix.COVARIANCE_TYPE_UNKNOWN / _KNOWN
STATUS_NO_FIX = -1
COVARIANCE_TYPE_UNKNOWN = 0
COVARIANCE_TYPE_KNOWN = 3
_SQRT_HALF = math.sqrt(0.5)
MAX_SPEED = 1000.0     # [m/s] a velocity or odometry speed above this is not a vehicle's
_NO_RATES = 'no angular velocity or acceleration (covariance[0] = -1)'


def stamp_to_sec(stamp):
    """builtin_interfaces/Time (ROS 2: sec/nanosec; rosbags ROS 1: sec/nanosec too) -> s."""
    return stamp.sec + stamp.nanosec * 1e-9


def sec_to_stamp(t):
    """Seconds -> (sec, nanosec), nanosec in [0, 1e9)."""
    sec = math.floor(t)
    nsec = int(round((t - sec) * 1e9))
    if nsec >= 1_000_000_000:
        sec, nsec = sec + 1, nsec - 1_000_000_000
    return int(sec), nsec


def sec_to_stamp_many(t):
    """`sec_to_stamp` for an array of times: (sec, nanosec) int arrays, the same values."""
    t = np.asarray(t, dtype=float)
    sec = np.floor(t)
    nsec = np.round((t - sec) * 1e9)
    carry = nsec >= 1_000_000_000
    sec, nsec = sec + carry, nsec - carry * 1_000_000_000
    return sec.astype(np.int64), nsec.astype(np.int64)


def _vec3(v):
    return np.array([v.x, v.y, v.z], dtype=float)


def imu_mount(rpy_deg):
    """The mounting rotation ``mat_flu_imu`` (body FLU <- IMU frame) from the IMU's roll,
    pitch and yaw in the body frame [deg], as nested tuples for the per-sample scalar code;
    None for None or an IMU along the body axes (0, 0, 0)."""
    if rpy_deg is None or not any(rpy_deg):
        return None
    from gnss_ins_fusion.core.nav.attitude import euler_to_mat
    return tuple(map(tuple, euler_to_mat(*(math.radians(a) for a in rpy_deg)).tolist()))


def imu_sample(msg, mat_flu_imu=None):
    """sensor_msgs/Imu -> (t, gyro_frd, accel_frd) in SI, or (None, reason).

    ``mat_flu_imu`` (3x3) rotates vectors from the IMU's frame into the vehicle body frame
    (FLU); None means the IMU is mounted along the body axes.
    """
    w, f = msg.angular_velocity, msg.linear_acceleration
    return imu_values(stamp_to_sec(msg.header.stamp), (w.x, w.y, w.z), (f.x, f.y, f.z),
                      mat_flu_imu)


def imu_inputs(fast, msg, mat_flu_imu=None):
    """An Imu decoded directly (``fast``: `cdr.decode_imu` output) or, when that is None, the
    message object ``msg``: (sample or None, why, orientation values x, y, z, w, covariance 9)
    with the sample as `imu_sample` gives it.  A rate or specific-force covariance[0] of -1
    means "no such data" (sensor_msgs/Imu definition): rejected.  The covariances are not
    used otherwise; the noise model comes from the imu.* parameters."""
    if fast:
        v = fast[2]
        if v[16] == -1.0 or v[28] == -1.0:
            return None, _NO_RATES, v[0:13]
        s, why = imu_values(fast[0] + fast[1] * 1e-9, v[13:16], v[25:28], mat_flu_imu)
        return s, why, v[0:13]
    o = msg.orientation
    if (msg.angular_velocity_covariance[0] == -1.0
            or msg.linear_acceleration_covariance[0] == -1.0):
        return None, _NO_RATES, (o.x, o.y, o.z, o.w, *msg.orientation_covariance)
    s, why = imu_sample(msg, mat_flu_imu)
    return s, why, (o.x, o.y, o.z, o.w, *msg.orientation_covariance)


def imu_values(t, w, f, mat_flu_imu=None):
    """`imu_sample` on plain values: rates ``w`` [rad/s] and specific force ``f`` [m/s^2] in
    the IMU frame -> (t, gyro_frd, accel_frd) as float tuples, or (None, reason)."""
    x = t + w[0] + w[1] + w[2] + f[0] + f[1] + f[2]
    if x - x != 0.0:                       # NaN or Inf in any of the seven
        return None, 'non-finite IMU field'
    if mat_flu_imu is not None:
        m = mat_flu_imu
        w = (m[0][0] * w[0] + m[0][1] * w[1] + m[0][2] * w[2],
             m[1][0] * w[0] + m[1][1] * w[1] + m[1][2] * w[2],
             m[2][0] * w[0] + m[2][1] * w[1] + m[2][2] * w[2])
        f = (m[0][0] * f[0] + m[0][1] * f[1] + m[0][2] * f[2],
             m[1][0] * f[0] + m[1][1] * f[1] + m[1][2] * f[2],
             m[2][0] * f[0] + m[2][1] * f[1] + m[2][2] * f[2])
    # FLU -> FRD: y and z change sign (frames.MAT_FRD_FLU)
    return (t, (float(w[0]), -float(w[1]), -float(w[2])),
            (float(f[0]), -float(f[1]), -float(f[2]))), ''


def imu_orientation(msg, mat_flu_imu=None):
    """The driver's orientation as (quat_nb FRD->NED, 3x3 covariance [rad^2]), or (None, why).

    sensor_msgs/Imu orientation is the IMU frame relative to an ENU world frame; a
    covariance[0] of -1 means "no orientation" per the message definition.
    """
    q = msg.orientation
    return imu_orientation_values((q.x, q.y, q.z, q.w), msg.orientation_covariance,
                                  mat_flu_imu)


def imu_orientation_values(quat_xyzw, cov9, mat_flu_imu=None):
    """`imu_orientation` on plain values (the message's x, y, z, w order)."""
    cov = np.asarray(cov9, dtype=float).reshape(3, 3)
    if cov[0, 0] == -1.0:
        return None, 'no orientation (covariance[0] = -1)'
    quat = np.array([quat_xyzw[3], quat_xyzw[0], quat_xyzw[1], quat_xyzw[2]], dtype=float)
    n = np.linalg.norm(quat)
    if not np.isfinite(quat).all() or not 0.5 < n < 1.5:
        return None, 'orientation not a finite unit quaternion'
    mat_enu_imu = quat_to_mat(quat / n)
    mat_enu_flu = mat_enu_imu if mat_flu_imu is None else mat_enu_imu @ np.asarray(
        mat_flu_imu, dtype=float).T
    # rotation-angle covariance: body-axis angles FLU -> FRD flips the y and z signs only
    cov_frd = frames.MAT_FRD_FLU @ cov @ frames.MAT_FRD_FLU.T
    return (mat_to_quat(frames.mat_enu_flu_to_nb(mat_enu_flu)), cov_frd), ''


def ahrs_measurement(t, quat_xyzw, cov9, mat_flu_imu, cfg):
    """An Imu message's own orientation as an `AttitudeAiding` at ``t``, or (None, why)."""
    from gnss_ins_fusion.core.aiding.ahrs import ahrs_aiding
    o, why = imu_orientation_values(quat_xyzw, cov9, mat_flu_imu)
    if o is None:
        return None, why
    return ahrs_aiding(t, o[0], o[1], cfg)


def navsatfix_measurement(msg, lever_arm=None, default_sigma=(5.0, 10.0)):
    """sensor_msgs/NavSatFix -> `GnssPosition` (antenna), or (None, reason).

    Rejected: status NO_FIX; non-finite or out-of-range latitude/longitude/altitude; a known
    covariance that is not positive definite.  An unknown covariance (type 0, or all zeros) is
    replaced by ``default_sigma`` = (horizontal, vertical) [m] and reported as such.
    """
    t = stamp_to_sec(msg.header.stamp)
    if msg.status.status == STATUS_NO_FIX:
        return None, 'status NO_FIX'
    lat, lon, alt = float(msg.latitude), float(msg.longitude), float(msg.altitude)
    if not all(map(math.isfinite, (t, lat, lon, alt))):
        return None, 'non-finite fix'
    if abs(lat) > 90.0 or abs(lon) > 180.0 or not -1e4 < alt < 1e6:
        return None, 'fix off the Earth'
    cov_enu = np.asarray(msg.position_covariance, dtype=float).reshape(3, 3)
    note = ''
    if msg.position_covariance_type == COVARIANCE_TYPE_UNKNOWN or not np.any(cov_enu):
        sh, sv = default_sigma
        cov_enu = np.diag([sh * sh, sh * sh, sv * sv])
        note = 'unknown covariance: default used'
    elif not np.isfinite(cov_enu).all():
        return None, 'non-finite covariance'
    else:
        # positive definiteness: meas.check() below, on the NED covariance the engine uses
        cov_enu = 0.5 * (cov_enu + cov_enu.T)
    meas = GnssPosition(t, math.radians(lat), math.radians(lon), alt,
                        frames.cov_enu_to_ned(cov_enu), lever_arm)
    why = meas.check()        # the engine's own test, on the covariance it will use
    return (None, why) if why else (meas, note)


def twist_velocity(msg, lever_arm=None):
    """geometry_msgs/TwistWithCovarianceStamped (ENU linear velocity) -> `GnssVelocity`, or
    (None, reason): non-finite values, a speed above `MAX_SPEED`, a covariance that is all
    zeros (unknown) or not positive definite."""
    t = stamp_to_sec(msg.header.stamp)
    v_enu = _vec3(msg.twist.twist.linear)
    cov = np.asarray(msg.twist.covariance, dtype=float).reshape(6, 6)[:3, :3]
    if not (math.isfinite(t) and np.isfinite(v_enu).all() and np.isfinite(cov).all()):
        return None, 'non-finite velocity'
    if float(v_enu @ v_enu) > MAX_SPEED ** 2:
        return None, f'velocity above {MAX_SPEED:.0f} m/s'
    if not np.any(cov):
        return None, 'velocity covariance unknown (all zeros)'
    cov = 0.5 * (cov + cov.T)           # positive definite: meas.check() below
    meas = GnssVelocity(t, frames.enu_to_ned(v_enu), frames.cov_enu_to_ned(cov), lever_arm)
    why = meas.check()
    return (None, why) if why else (meas, '')


def odometry_speed(msg, cfg=None):
    """nav_msgs/Odometry (twist in the body frame, FLU) -> `WheelOdometry`, or (None, why).

    The forward speed is twist.linear.x; the yaw rate about body down (FRD) is -angular.z.
    Sigmas come from the message's twist covariance, or ``cfg.odom_sigma_speed`` when set;
    ``cfg.odom_sigma_speed_rel`` x |speed| is added in quadrature.  ``cfg`` (an
    `EngineConfig`) also gives ``odom_use_yaw_rate`` and ``odom_lever_arm`` (FRD).
    """
    t = stamp_to_sec(msg.header.stamp)
    lin, ang = msg.twist.twist.linear, msg.twist.twist.angular
    cov = np.asarray(msg.twist.covariance, dtype=float).reshape(6, 6)
    speed, yaw_rate = float(lin.x), -float(ang.z)
    if not all(map(math.isfinite, (t, speed, yaw_rate))):
        return None, 'non-finite odometry'
    if abs(speed) > MAX_SPEED or abs(yaw_rate) > 35.0:
        return None, 'odometry speed or yaw rate not physical'
    fixed = None if cfg is None else cfg.odom_sigma_speed
    s_v = fixed if fixed is not None else math.sqrt(max(cov[0, 0], 0.0))
    if not s_v > 0.0 or not math.isfinite(s_v):
        return None, 'odometry speed covariance not positive'
    rel = 0.0 if cfg is None else cfg.odom_sigma_speed_rel
    s_v = math.hypot(s_v, rel * speed)
    s_w = math.sqrt(max(cov[5, 5], 0.0))
    lever = (0.0, 0.0, 0.0) if cfg is None else cfg.odom_lever_arm
    use_yaw_rate = True if cfg is None else cfg.odom_use_yaw_rate
    if use_yaw_rate and 0.0 < s_w < 1e3:
        return WheelOdometry(t, speed, s_v, yaw_rate, s_w, lever), ''
    return WheelOdometry(t, speed, s_v, lever_arm=lever), ''


@functools.lru_cache(maxsize=8)
def _enu_frame(lat0, lon0, h0):
    """ECEF of the datum and the rows of C_enu<-ecef [Groves eq. 2.150, ENU order]."""
    x0 = earth.lla_to_ecef_scalar(lat0, lon0, h0)
    sl, cl, so, co = math.sin(lat0), math.cos(lat0), math.sin(lon0), math.cos(lon0)
    return x0, ((-so, co, 0.0), (-sl * co, -sl * so, cl), (cl * co, cl * so, sl))


def _pose_index(idx):
    """Indices and signs that turn P's POS and ATT blocks (NED) into the ROS pose covariance
    (x, y, z, rot x, rot y, rot z in ENU: v_enu = (v_n[1], v_n[0], -v_n[2])), and the BG
    block into body FLU (y and z change sign)."""
    return _pose_index_of(idx.POS.start, idx.ATT.start, idx.BG.start)


@functools.lru_cache(maxsize=8)
def _pose_index_of(p, a, g):
    ix = np.array([p + 1, p, p + 2, a + 1, a, a + 2])
    sign = np.array([1.0, 1.0, -1.0, 1.0, 1.0, -1.0])
    flu = np.array([1.0, -1.0, -1.0])
    return (np.ix_(ix, ix), np.outer(sign, sign), np.ix_(np.arange(g, g + 3), np.arange(g, g + 3)),
            np.outer(flu, flu))


# the 85 values of a nav_msgs/Odometry after its header and frame ids, in message order
# (`odometry_rows`, `OdometryValues`, `cdr.OdometryEncoder`): pose ENU about the datum, twist
# in the body frame FLU, covariances in ROS order (x, y, z, rot x, rot y, rot z)
ODOM_VALUES = {'position_enu': slice(0, 3), 'quat_enu_flu_xyzw': slice(3, 7),
               'pose_cov': slice(7, 43), 'twist_linear': slice(43, 46),
               'twist_angular': slice(46, 49), 'twist_cov': slice(49, 85)}


def odometry_rows(pva, w_comp, P_stack, p_index, idx, datum):
    """The Odometry values (`ODOM_VALUES`) of many epochs at once, (N, 85), for
    `cdr.OdometryEncoder.encode_many` (the replay's batched path).  The twist covariance
    comes from the velocity block only; its angular part is the gyro-bias block (white
    sensor noise averaged over the output interval is not included).

    ``pva`` (N, 10): lat, lon, h, vel_ned, quat_nb per epoch (the engine's PVA tuples);
    ``w_comp`` (N, 3): compensated angular rate, FRD; ``P_stack`` (M, n, n): the distinct
    covariances, ``p_index`` (N,): which one each epoch carries.
    """
    from gnss_ins_fusion.analysis.evaluation import quat_to_mat_batch
    pva = np.asarray(pva, dtype=float)
    n = len(pva)
    out = np.empty((n, 85))
    out[:, 0:3] = earth.lla_to_enu(pva[:, 0], pva[:, 1], pva[:, 2], *datum)
    q = frames.quat_flip_ros(pva[:, 6:10])
    out[:, 3:6], out[:, 6] = q[:, 1:4], q[:, 0]
    pose_ix, pose_sign, bg_ix, bg_sign = _pose_index(idx)
    P_stack = np.asarray(P_stack, dtype=float)
    p_index = np.asarray(p_index)
    out[:, 7:43] = (P_stack[(slice(None),) + pose_ix] * pose_sign).reshape(-1, 36)[p_index]
    # twist in the body frame: v_b = C_n^b v_n, C_FLU<-NED = C_FLU<-FRD C_nb^T
    c_fn = np.swapaxes(quat_to_mat_batch(pva[:, 6:10]), 1, 2) * np.array(
        [1.0, -1.0, -1.0])[None, :, None]
    out[:, 43:46] = np.einsum('nij,nj->ni', c_fn, pva[:, 3:6])
    out[:, 46:49] = np.asarray(w_comp, dtype=float) * np.array([1.0, -1.0, -1.0])
    twist = np.zeros((n, 6, 6))
    p_vv = P_stack[:, idx.VEL, idx.VEL][p_index]
    twist[:, :3, :3] = c_fn @ p_vv @ np.swapaxes(c_fn, 1, 2)
    twist[:, 3:, 3:] = (P_stack[(slice(None),) + bg_ix] * bg_sign)[p_index]
    out[:, 49:85] = twist.reshape(n, 36)
    return out


class OdometryValues:
    """`odometry_rows` for one epoch at a time, in scalar code (the node's per-sample path):
    ``values(pva, w_comp, P)`` -> the 85 values.  What depends on the covariance alone is
    kept while ``P`` stays the same object (`InsEngine.covariance` with ``copy=False``)."""

    def __init__(self, idx, datum):
        self.idx = idx
        self.x0, self.rows = _enu_frame(*datum)
        self._P = None

    def values(self, pva, w, P):
        if P is not self._P:
            self._P = P
            pose_ix, pose_sign, bg_ix, bg_sign = _pose_index(self.idx)
            self._pose = (P[pose_ix] * pose_sign).ravel().tolist()
            self._pvv = P[self.idx.VEL, self.idx.VEL].tolist()
            self._bg = (P[bg_ix] * bg_sign).tolist()
        lat, lon, h, vn, ve, vd, qw, qx, qy, qz = pva
        # position: C_enu<-ecef (r_e - r_e0)
        r = earth.lla_to_ecef_scalar(lat, lon, h)
        x0 = self.x0
        d0, d1, d2 = r[0] - x0[0], r[1] - x0[1], r[2] - x0[2]
        a, b, c = self.rows
        pos = (a[0] * d0 + a[1] * d1 + a[2] * d2, b[0] * d0 + b[1] * d1 + b[2] * d2,
               c[0] * d0 + c[1] * d1 + c[2] * d2)
        # q_enu_flu (frames.quat_flip_ros), x, y, z, w order
        s = _SQRT_HALF
        rw, rx, ry, rz = -s * (qw + qz), -s * (qx + qy), s * (qy - qx), s * (qz - qw)
        if rw < 0.0:
            rw, rx, ry, rz = -rw, -rx, -ry, -rz
        # C_FLU<-NED = diag(1, -1, -1) C_nb^T, C_nb from the quaternion [Groves eq. 2.34]
        c00, c01, c02 = (qw * qw + qx * qx - qy * qy - qz * qz, 2 * (qx * qy + qw * qz),
                         2 * (qx * qz - qw * qy))
        c10, c11, c12 = (-2 * (qx * qy - qw * qz), -(qw * qw - qx * qx + qy * qy - qz * qz),
                         -2 * (qy * qz + qw * qx))
        c20, c21, c22 = (-2 * (qx * qz + qw * qy), -2 * (qy * qz - qw * qx),
                         -(qw * qw - qx * qx - qy * qy + qz * qz))
        m = ((c00, c01, c02), (c10, c11, c12), (c20, c21, c22))
        v = tuple(r0 * vn + r1 * ve + r2 * vd for r0, r1, r2 in m)
        # twist covariance: C P_vv C^T (body FLU), the gyro-bias block beside it
        p = self._pvv
        mp = [[r0 * p[0][j] + r1 * p[1][j] + r2 * p[2][j] for j in range(3)]
              for r0, r1, r2 in m]
        tv = [[q0 * r0 + q1 * r1 + q2 * r2 for r0, r1, r2 in m] for q0, q1, q2 in mp]
        g = self._bg
        twist = (*tv[0], 0.0, 0.0, 0.0, *tv[1], 0.0, 0.0, 0.0, *tv[2], 0.0, 0.0, 0.0,
                 0.0, 0.0, 0.0, *g[0], 0.0, 0.0, 0.0, *g[1], 0.0, 0.0, 0.0, *g[2])
        return (*pos, rx, ry, rz, rw, *self._pose, *v, w[0], -w[1], -w[2], *twist)


def navsatfix_cdr(encoder, t, lat, lon, h, cov_ned, status=0):
    """A position (lat, lon [rad], h [m]) with its NED covariance [m^2] as sensor_msgs/
    NavSatFix CDR bytes (a `cdr.NavSatFixEncoder`; degrees, ENU covariance, KNOWN)."""
    return encoder.encode(*sec_to_stamp(t), status, math.degrees(lat), math.degrees(lon),
                          float(h), frames.cov_ned_to_enu(cov_ned).ravel().tolist(),
                          COVARIANCE_TYPE_KNOWN)


def fill_imu(msg, t, gyro_frd, accel_frd, frame_id='imu_link'):
    """Write an FRD rate sample into a sensor_msgs/Imu (FLU, no orientation)."""
    msg.header.stamp.sec, msg.header.stamp.nanosec = sec_to_stamp(t)
    msg.header.frame_id = frame_id
    w, a = frames.frd_to_flu(gyro_frd), frames.frd_to_flu(accel_frd)
    msg.angular_velocity.x, msg.angular_velocity.y, msg.angular_velocity.z = map(float, w)
    msg.linear_acceleration.x, msg.linear_acceleration.y, msg.linear_acceleration.z = map(
        float, a)
    msg.orientation_covariance[0] = -1.0
    return msg


def fill_navsatfix(msg, t, lat, lon, h, cov_ned, frame_id, status=0):
    """Write a position (lat, lon [rad], h [m]) with its NED covariance [m^2] into a
    sensor_msgs/NavSatFix (degrees, ENU covariance, COVARIANCE_TYPE_KNOWN)."""
    msg.header.stamp.sec, msg.header.stamp.nanosec = sec_to_stamp(t)
    msg.header.frame_id = frame_id
    msg.status.status = status
    msg.latitude, msg.longitude, msg.altitude = math.degrees(lat), math.degrees(lon), float(h)
    msg.position_covariance = [float(x) for x in frames.cov_ned_to_enu(cov_ned).ravel()]
    msg.position_covariance_type = COVARIANCE_TYPE_KNOWN
    return msg


# The GNSS observation table (`gnss_ins_fusion.core.gnss.obs_table`, the schema) as a
# sensor_msgs/PointCloud2: height 1, one point per satellite signal, little-endian, dense.

def obs_table_pointcloud2_values(table):
    """The PointCloud2 content of an observation table.

    Returns
    -------
    fields : list of (name, offset [bytes], PointField datatype, count)
    point_step : int   [bytes]
    data : bytes
    width : int   number of points (rows)
    """
    from gnss_ins_fusion.core.gnss import obs_table
    return obs_table.encode(table)


def _stamp_pair(stamp):
    """Float seconds, or an exact (sec, nanosec) pair, -> (sec, nanosec)."""
    if isinstance(stamp, tuple):
        return int(stamp[0]), int(stamp[1])
    return sec_to_stamp(stamp)


def obs_table_to_pointcloud2(msg, table, stamp_sec, frame_id='gnss_link', point_field=None):
    """Write an observation table into the sensor_msgs/PointCloud2 ``msg`` (rclpy or rosbags).

    Parameters
    ----------
    msg : sensor_msgs/PointCloud2
        An rclpy message (``sensor_msgs.msg.PointCloud2()``) or a rosbags one; its fields are
        replaced.
    table : numpy structured array of `obs_table.DTYPE`
    stamp_sec : float or (int, int)
        Header stamp: the measurement time on the robot's clock [s], or an exact
        (sec, nanosec) pair.
    frame_id : str
        The antenna frame.
    point_field : callable, optional
        The PointField class (keyword arguments name, offset, datatype, count); default
        rclpy's ``sensor_msgs.msg.PointField``.  Pass the typestore's for a rosbags message
        (or use `obs_table_pointcloud2_rosbags`).
    """
    fields, step, data, width = obs_table_pointcloud2_values(table)
    if point_field is None:
        import sensor_msgs.msg
        point_field = sensor_msgs.msg.PointField
    msg.header.stamp.sec, msg.header.stamp.nanosec = _stamp_pair(stamp_sec)
    msg.header.frame_id = frame_id
    msg.height, msg.width = 1, width
    msg.fields = [point_field(name=n, offset=o, datatype=d, count=c) for n, o, d, c in fields]
    msg.is_bigendian = False
    msg.point_step, msg.row_step = step, step * width
    if hasattr(msg, 'get_fields_and_field_types'):         # rclpy: uint8[] is array('B')
        import array
        msg.data = array.array('B', data)
    else:                                                  # rosbags: a numpy uint8 array
        msg.data = np.frombuffer(bytearray(data), dtype=np.uint8)
    msg.is_dense = True
    return msg


def obs_table_pointcloud2_rosbags(types, table, stamp_sec, frame_id='gnss_link'):
    """A new rosbags sensor_msgs/PointCloud2 holding the table (`obs_table_to_pointcloud2`);
    ``types`` is a rosbags typestore's ``types`` mapping (e.g. of ``Stores.ROS2_JAZZY``)."""
    stamp = types['builtin_interfaces/msg/Time'](sec=0, nanosec=0)
    msg = types['sensor_msgs/msg/PointCloud2'](
        header=types['std_msgs/msg/Header'](stamp=stamp, frame_id=frame_id), height=1,
        width=0, fields=[], is_bigendian=False, point_step=0, row_step=0,
        data=np.zeros(0, dtype=np.uint8), is_dense=True)
    return obs_table_to_pointcloud2(msg, table, stamp_sec, frame_id,
                                    types['sensor_msgs/msg/PointField'])


def obs_table_from_pointcloud2(msg):
    """sensor_msgs/PointCloud2 (rclpy or rosbags) -> (observation table, '') or (None, why).

    Decoded by `obs_table.decode` (fields found by name; unknown fields ignored, missing
    optional ones NaN).  Refused with a reason: big-endian data, a missing required field, a
    field of the wrong type (a float64 field sent as float32 included: it would lose metres
    of pseudorange), a data size that does not match, a newer schema version.  Zero points
    is a valid empty table.  Rows are not checked (a NaN pseudorange stays for the consumer).
    """
    from gnss_ins_fusion.core.gnss import obs_table
    fields = [(f.name, f.offset, f.datatype, f.count) for f in msg.fields]
    try:
        return obs_table.decode(fields, msg.point_step, msg.data, msg.width, msg.height,
                                msg.is_bigendian), ''
    except ValueError as exc:
        return None, str(exc)
