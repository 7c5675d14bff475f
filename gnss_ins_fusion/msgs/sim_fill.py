"""
Simulated data written into message objects (rclpy or rosbags).

These are the DDS tests' and the latency bench's publishers.
"""

import math

from gnss_ins_fusion.core.nav import frames
from gnss_ins_fusion.msgs.gnss_in import COVARIANCE_TYPE_KNOWN
from gnss_ins_fusion.msgs.stamps import sec_to_stamp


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
    """
    Write a position (lat, lon [rad], h [m]) with its NED covariance [m^2] into a NavSatFix.

    The sensor_msgs/NavSatFix gets degrees, ENU covariance, COVARIANCE_TYPE_KNOWN.
    """
    msg.header.stamp.sec, msg.header.stamp.nanosec = sec_to_stamp(t)
    msg.header.frame_id = frame_id
    msg.status.status = status
    msg.latitude, msg.longitude, msg.altitude = math.degrees(lat), math.degrees(lon), float(h)
    msg.position_covariance = [float(x) for x in frames.cov_ned_to_enu(cov_ned).ravel()]
    msg.position_covariance_type = COVARIANCE_TYPE_KNOWN
    return msg
