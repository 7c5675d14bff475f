"""
Course alignment: heading from the velocity over ground and its uncertainty.

A vehicle that drives forwards without sideslip points along its velocity, so the course over
ground (from GNSS velocity) gives the heading once the speed is well above the velocity noise
[Groves Sec. 5.6.3].  Gyros too poor to gyrocompass are aligned this way.
"""

import math

import numpy as np


def heading_from_velocity(vel_ned, min_speed):
    """
    Course over ground [rad] as the heading of a vehicle moving forward, or ``None``.

    Parameters
    ----------
    vel_ned : array_like, shape (3,)
        Velocity in NED [m/s].
    min_speed : float
        Minimum horizontal speed [m/s]; below it the course is meaningless.

    Returns
    -------
    float or None
        yaw = atan2(v_E, v_N) in (-pi, pi], or ``None`` when too slow.  Equals the heading only
        without sideslip and when driving forwards (reversing gives yaw + pi).

    """
    v_n, v_e = float(vel_ned[0]), float(vel_ned[1])
    speed = math.hypot(v_n, v_e)
    if speed < min_speed or speed == 0.0:
        return None
    return math.atan2(v_e, v_n)


def heading_sigma_from_velocity(vel_ned, vel_cov):
    """
    One-sigma error [rad] of `heading_from_velocity` from the velocity covariance.

    Parameters
    ----------
    vel_ned : array_like, shape (3,)
        Velocity in NED [m/s].
    vel_cov : float or array_like, shape (2, 2) or (3, 3)
        A scalar per-axis sigma [m/s], or the NE (or NED) velocity covariance [m^2/s^2].

    Returns
    -------
    float
        sigma_yaw [rad]; sigma_v / speed for an isotropic scalar sigma, ``inf`` at rest.

    Notes
    -----
    d yaw = (v_N d v_E - v_E d v_N) / s^2, so sigma^2 = g^T P_NE g with g = (-v_E, v_N) / s^2.

    """
    v_n, v_e = float(vel_ned[0]), float(vel_ned[1])
    s2 = v_n * v_n + v_e * v_e
    if s2 == 0.0:
        return math.inf
    cov = np.asarray(vel_cov, dtype=float)
    if cov.ndim == 0:
        return float(cov) / math.sqrt(s2)
    g = np.array([-v_e, v_n]) / s2
    return math.sqrt(max(float(g @ cov[:2, :2] @ g), 0.0))
