"""
Inbound sensor_msgs/Imu -> the core's IMU sample (FRD, SI) and AHRS attitude aiding.

Works on any object with the standard field names (rclpy or rosbags messages) and on the
values `cdr.decode_imu` reads.  The Imu is in the IMU's own frame, rotated into the body
frame by the mounting rotation ``mat_flu_imu`` (body FLU <- IMU frame), then to the core's
FRD (REP-103/145).  Each function returns a value or (None, reason); the caller counts and
reports rejections.
"""

import math

from gnss_ins_fusion.core.aiding.ahrs import ahrs_aiding
from gnss_ins_fusion.core.nav import frames
from gnss_ins_fusion.core.nav.attitude import euler_to_mat, mat_to_quat, quat_to_mat
from gnss_ins_fusion.msgs.stamps import stamp_to_sec
import numpy as np

_NO_RATES = 'no angular velocity or acceleration (covariance[0] = -1)'


def imu_mount(rpy_deg):
    """
    Return the mounting rotation ``mat_flu_imu`` (body FLU <- IMU frame).

    From the IMU's roll, pitch and yaw in the body frame [deg], as nested tuples for the
    per-sample scalar code; None for None or an IMU along the body axes (0, 0, 0).
    """
    if rpy_deg is None or not any(rpy_deg):
        return None
    return tuple(map(tuple, euler_to_mat(*(math.radians(a) for a in rpy_deg)).tolist()))


def imu_sample(msg, mat_flu_imu=None):
    """
    sensor_msgs/Imu -> (t, gyro_frd, accel_frd) in SI, or (None, reason).

    ``mat_flu_imu`` (3x3) rotates vectors from the IMU's frame into the vehicle body frame
    (FLU); None means the IMU is mounted along the body axes.
    """
    w, f = msg.angular_velocity, msg.linear_acceleration
    return imu_values(stamp_to_sec(msg.header.stamp), (w.x, w.y, w.z), (f.x, f.y, f.z),
                      mat_flu_imu)


def imu_inputs(fast, msg, mat_flu_imu=None):
    """
    Convert an Imu decoded directly or the message object itself.

    ``fast`` is the `cdr.decode_imu` output; when that is None, the message object ``msg``
    is used.  Returns (sample or None, why, orientation values x, y, z, w, covariance 9) with
    the sample as `imu_sample` gives it.  A rate or specific-force covariance[0] of -1 means
    "no such data" (sensor_msgs/Imu definition): rejected.  The covariances are not used
    otherwise; the noise model comes from the imu.* parameters.
    """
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
    """
    Apply `imu_sample` on plain values.

    Rates ``w`` [rad/s] and specific force ``f`` [m/s^2] in the IMU frame -> (t, gyro_frd,
    accel_frd) as float tuples, or (None, reason).
    """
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
    """
    Return the driver's orientation as (quat_nb FRD->NED, 3x3 covariance [rad^2]), or (None, why).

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
    # finite and no component of 1.5 or more before the norm (a huge value would overflow)
    if not np.isfinite(quat).all() or np.abs(quat).max() >= 1.5:
        return None, 'orientation not a finite unit quaternion'
    n = np.linalg.norm(quat)
    if not 0.5 < n < 1.5:
        return None, 'orientation not a finite unit quaternion'
    mat_enu_imu = quat_to_mat(quat / n)
    mat_enu_flu = mat_enu_imu if mat_flu_imu is None else mat_enu_imu @ np.asarray(
        mat_flu_imu, dtype=float).T
    # rotation-angle covariance: body-axis angles FLU -> FRD flips the y and z signs only
    cov_frd = frames.MAT_FRD_FLU @ cov @ frames.MAT_FRD_FLU.T
    return (mat_to_quat(frames.mat_enu_flu_to_nb(mat_enu_flu)), cov_frd), ''


def ahrs_measurement(t, quat_xyzw, cov9, mat_flu_imu, cfg):
    """Return an Imu message's own orientation as an `AttitudeAiding` at ``t``, or (None, why)."""
    o, why = imu_orientation_values(quat_xyzw, cov9, mat_flu_imu)
    if o is None:
        return None, why
    return ahrs_aiding(t, o[0], o[1], cfg)
