"""Inbound wheel odometry: nav_msgs/Odometry (twist in the body frame, FLU) -> `WheelOdometry`."""

import math

from gnss_ins_fusion.core.aiding.vehicle import WheelOdometry
from gnss_ins_fusion.msgs.gnss_in import MAX_SPEED
from gnss_ins_fusion.msgs.stamps import stamp_to_sec
import numpy as np


def odometry_speed(msg, cfg=None):
    """
    nav_msgs/Odometry (twist in the body frame, FLU) -> `WheelOdometry`, or (None, why).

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
