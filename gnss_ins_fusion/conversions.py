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

import math

import numpy as np

from gnss_ins_fusion.core import earth, frames
from gnss_ins_fusion.core.aiding_gnss import GnssPosition, GnssVelocity
from gnss_ins_fusion.core.aiding_vehicle import WheelOdometry
from gnss_ins_fusion.core.attitude import mat_to_quat, quat_to_mat

# sensor_msgs/NavSatStatus.STATUS_NO_FIX and NavSatFix.COVARIANCE_TYPE_UNKNOWN / _KNOWN
STATUS_NO_FIX = -1
COVARIANCE_TYPE_UNKNOWN = 0
COVARIANCE_TYPE_KNOWN = 3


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


def _vec3(v):
    return np.array([v.x, v.y, v.z], dtype=float)


def imu_sample(msg, mat_flu_imu=None):
    """sensor_msgs/Imu -> (t, gyro_frd, accel_frd) in SI, or (None, reason).

    ``mat_flu_imu`` (3x3) rotates vectors from the IMU's frame into the vehicle body frame
    (FLU); None means the IMU is mounted along the body axes.
    """
    t = stamp_to_sec(msg.header.stamp)
    w = _vec3(msg.angular_velocity)
    f = _vec3(msg.linear_acceleration)
    if not (math.isfinite(t) and np.isfinite(w).all() and np.isfinite(f).all()):
        return None, 'non-finite IMU field'
    if mat_flu_imu is not None:
        w = mat_flu_imu @ w
        f = mat_flu_imu @ f
    return (t, frames.flu_to_frd(w), frames.flu_to_frd(f)), ''


def imu_orientation(msg, mat_flu_imu=None):
    """The driver's orientation as (quat_nb FRD->NED, 3x3 covariance [rad^2]), or (None, why).

    sensor_msgs/Imu orientation is the IMU frame relative to an ENU world frame; a
    covariance[0] of -1 means "no orientation" per the message definition.
    """
    cov = np.asarray(msg.orientation_covariance, dtype=float).reshape(3, 3)
    if cov[0, 0] == -1.0:
        return None, 'no orientation (covariance[0] = -1)'
    q = msg.orientation
    quat = np.array([q.w, q.x, q.y, q.z], dtype=float)
    n = np.linalg.norm(quat)
    if not np.isfinite(quat).all() or not 0.5 < n < 1.5:
        return None, 'orientation not a finite unit quaternion'
    mat_enu_imu = quat_to_mat(quat / n)
    mat_enu_flu = mat_enu_imu if mat_flu_imu is None else mat_enu_imu @ mat_flu_imu.T
    # rotation-angle covariance: body-axis angles FLU -> FRD flips the y and z signs only
    cov_frd = frames.MAT_FRD_FLU @ cov @ frames.MAT_FRD_FLU.T
    return (mat_to_quat(frames.mat_enu_flu_to_nb(mat_enu_flu)), cov_frd), ''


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
        cov_enu = 0.5 * (cov_enu + cov_enu.T)
        if np.min(np.linalg.eigvalsh(cov_enu)) <= 0.0:
            return None, 'covariance not positive definite'
    meas = GnssPosition(t, math.radians(lat), math.radians(lon), alt,
                        frames.cov_enu_to_ned(cov_enu), lever_arm)
    return meas, note


def twist_velocity(msg, lever_arm=None):
    """geometry_msgs/TwistWithCovarianceStamped (ENU linear velocity) -> `GnssVelocity`."""
    t = stamp_to_sec(msg.header.stamp)
    v_enu = _vec3(msg.twist.twist.linear)
    cov = np.asarray(msg.twist.covariance, dtype=float).reshape(6, 6)[:3, :3]
    if not (math.isfinite(t) and np.isfinite(v_enu).all() and np.isfinite(cov).all()):
        return None, 'non-finite velocity'
    cov = 0.5 * (cov + cov.T)
    if np.min(np.linalg.eigvalsh(cov)) <= 0.0:
        return None, 'velocity covariance not positive definite'
    return GnssVelocity(t, frames.enu_to_ned(v_enu), frames.cov_enu_to_ned(cov), lever_arm), ''


def odometry_speed(msg, sigma_speed=None, lever_arm=(0.0, 0.0, 0.0), use_yaw_rate=True):
    """nav_msgs/Odometry (twist in the body frame, FLU) -> `WheelOdometry`, or (None, why).

    The forward speed is twist.linear.x; the yaw rate about body down (FRD) is -angular.z.
    Sigmas come from the message's twist covariance unless ``sigma_speed`` is given.
    """
    t = stamp_to_sec(msg.header.stamp)
    lin, ang = msg.twist.twist.linear, msg.twist.twist.angular
    cov = np.asarray(msg.twist.covariance, dtype=float).reshape(6, 6)
    speed, yaw_rate = float(lin.x), -float(ang.z)
    if not all(map(math.isfinite, (t, speed, yaw_rate))):
        return None, 'non-finite odometry'
    s_v = sigma_speed if sigma_speed is not None else math.sqrt(max(cov[0, 0], 0.0))
    s_w = math.sqrt(max(cov[5, 5], 0.0))
    if not s_v > 0.0:
        return None, 'odometry speed covariance not positive'
    lever_frd = frames.flu_to_frd(np.asarray(lever_arm, dtype=float))
    if use_yaw_rate and s_w > 0.0 and s_w < 1e3:
        return WheelOdometry(t, speed, s_v, yaw_rate, s_w, lever_frd), ''
    return WheelOdometry(t, speed, s_v, lever_arm=lever_frd), ''


def odometry_fields(nav, P, idx, datum):
    """Values of a nav_msgs/Odometry for ``nav`` (a `NavState`) and its covariance ``P``.

    Returns a dict: position_enu (3,) about ``datum`` = (lat0, lon0, h0); quat_enu_flu
    [w, x, y, z]; pose_cov (6x6, ROS order x, y, z, rot x, rot y, rot z, ENU); twist_linear
    (3,) and twist_angular (3,) in the body FLU frame; twist_cov (6x6, body FLU).
    """
    pos = earth.lla_to_enu(nav.lat, nav.lon, nav.h, *datum)
    mat_nb = nav.mat_nb
    quat_enu_flu = frames.quat_nb_to_enu_flu(nav.quat_nb)
    # pose covariance: position NED -> ENU; attitude phi (NED) -> ENU axes
    pose_cov = np.zeros((6, 6))
    m = frames.MAT_NED_ENU.T                      # v_enu = m @ v_ned
    pose_cov[:3, :3] = m @ P[idx.POS, idx.POS] @ m.T
    pose_cov[3:, 3:] = m @ P[idx.ATT, idx.ATT] @ m.T
    pose_cov[:3, 3:] = m @ P[idx.POS, idx.ATT] @ m.T
    pose_cov[3:, :3] = pose_cov[:3, 3:].T
    # twist in the body frame: v_b = C_n^b v_n; its covariance from the velocity block only
    c_fn = frames.MAT_FRD_FLU.T @ mat_nb.T        # FLU <- NED
    v_flu = c_fn @ nav.vel_ned
    w_flu = frames.frd_to_flu(np.asarray(nav.omega_ib_b, dtype=float))
    twist_cov = np.zeros((6, 6))
    twist_cov[:3, :3] = c_fn @ P[idx.VEL, idx.VEL] @ c_fn.T
    # angular rate: the compensated gyro's error is its bias estimate's error (white sensor
    # noise averaged over the output interval is not included)
    twist_cov[3:, 3:] = frames.MAT_FRD_FLU @ P[idx.BG, idx.BG] @ frames.MAT_FRD_FLU.T
    return {'position_enu': pos, 'quat_enu_flu': quat_enu_flu, 'pose_cov': pose_cov,
            'twist_linear': v_flu, 'twist_angular': w_flu, 'twist_cov': twist_cov}


def fill_odometry(msg, fields, t, frame_id, child_frame_id):
    """Write `odometry_fields` output into a nav_msgs/Odometry object (rclpy or rosbags)."""
    msg.header.stamp.sec, msg.header.stamp.nanosec = sec_to_stamp(t)
    msg.header.frame_id = frame_id
    msg.child_frame_id = child_frame_id
    p = msg.pose.pose.position
    p.x, p.y, p.z = (float(x) for x in fields['position_enu'])
    o = msg.pose.pose.orientation
    o.w, o.x, o.y, o.z = (float(x) for x in fields['quat_enu_flu'])
    msg.pose.covariance[:] = fields['pose_cov'].ravel()
    lin, ang = msg.twist.twist.linear, msg.twist.twist.angular
    lin.x, lin.y, lin.z = (float(x) for x in fields['twist_linear'])
    ang.x, ang.y, ang.z = (float(x) for x in fields['twist_angular'])
    msg.twist.covariance[:] = fields['twist_cov'].ravel()
    return msg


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
