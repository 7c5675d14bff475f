"""
Static alignment: coarse levelling, gyrocompassing and the heading error to expect.

Static alignment [Groves Sec. 5.6.2; Titterton Sec. 10.2]
    A stationary FRD IMU measures the reaction to gravity and the Earth rate only:
        f_ib_b     = C_n^b (0, 0, -g)                          (specific force points Up)
        omega_ib_b = C_n^b omega_ie_n,  omega_ie_n = Omega (cos L, 0, -sin L)
    Levelling solves the first for roll and pitch; gyrocompassing then resolves the mean angular
    rate in the levelled (yaw-free) frame and takes yaw from its horizontal part.  The
    horizontal Earth rate is Omega cos L ~ 15 deg/h at most, so only gyros whose bias is a small
    fraction of it (navigation / good tactical grade) can gyrocompass; `expected_heading_sigma`
    quantifies that so a caller can fall back to `course.heading_from_velocity` (motion
    alignment).
"""

import math

from gnss_ins_fusion.core.nav import earth


def level_from_specific_force(f_mean_b):
    """
    Coarse levelling of a static FRD IMU from its mean specific force.

    Parameters
    ----------
    f_mean_b : array_like, shape (3,)
        Mean specific force in the body frame [m/s^2] (about (0, 0, -g) when level).

    Returns
    -------
    roll, pitch : float
        ZYX Euler angles [rad] of body relative to NED.

    Notes
    -----
    With mat_nb = Rz(yaw) Ry(pitch) Rx(roll), f_b = C_n^b (0, 0, -g) expands to
    f_x = g sin(pitch), f_y = -g sin(roll) cos(pitch), f_z = -g cos(roll) cos(pitch), so
    [Groves eq. 5.101-5.102 analogue]:
        roll  = atan2(-f_y, -f_z)
        pitch = atan2(f_x, sqrt(f_y^2 + f_z^2))
    Exact for any |pitch| < 90 deg; roll is undefined at pitch = +-90 deg.

    """
    fx, fy, fz = (float(v) for v in f_mean_b)
    roll = math.atan2(-fy, -fz)
    pitch = math.atan2(fx, math.hypot(fy, fz))
    return roll, pitch


def gyrocompass(f_mean_b, omega_mean_b, roll, pitch):
    """
    Heading from the horizontal Earth rate after levelling (static IMU).

    Parameters
    ----------
    f_mean_b : array_like, shape (3,)
        Mean specific force [m/s^2] (unused when roll and pitch are given; kept so the call
        mirrors Groves eq. 5.103 and so ``roll``/``pitch`` may be ``None``).
    omega_mean_b : array_like, shape (3,)
        Mean angular rate omega_ib_b [rad/s].
    roll, pitch : float or None
        Levelling result [rad]; ``None`` levels from ``f_mean_b`` first.

    Returns
    -------
    yaw : float
        Heading [rad] in (-pi, pi].

    Notes
    -----
    Resolve the rate in the levelled frame L (C_b^L = Ry(pitch) Rx(roll)):
        omega_L = C_b^L omega_ib_b = Rz(yaw)^T omega_ie_n
                = (Omega cos L cos yaw, -Omega cos L sin yaw, -Omega sin L)
    so yaw = atan2(-omega_L_y, omega_L_x), which expands to [Groves eq. 5.103]
        yaw = atan2(-w_y cos r + w_z sin r,
                    w_x cos p + w_y sin r sin p + w_z cos r sin p).
    Latitude is not needed; it only sets the signal size Omega cos L.

    """
    if roll is None or pitch is None:
        roll, pitch = level_from_specific_force(f_mean_b)
    wx, wy, wz = (float(v) for v in omega_mean_b)
    sr, cr = math.sin(roll), math.cos(roll)
    sp, cp = math.sin(pitch), math.cos(pitch)
    num = -wy * cr + wz * sr
    den = wx * cp + wy * sr * sp + wz * cr * sp
    return math.atan2(num, den)


def expected_heading_sigma(gyro_bias_rad_s, gyro_noise_density, duration, lat, tilt_sigma=0.0):
    """
    One-sigma gyrocompass heading error [rad] to expect.

    Parameters
    ----------
    gyro_bias_rad_s : float
        Gyro bias sigma per axis [rad/s] (turn-on plus instability).
    gyro_noise_density : float
        Gyro white-noise density (ARW) [rad/s/sqrt(Hz)].
    duration : float
        Averaging time [s].
    lat : float
        Geodetic latitude [rad].
    tilt_sigma : float, optional
        Levelling error [rad]; couples the vertical Earth rate into the horizontal one.

    Returns
    -------
    float
        Heading sigma [rad]; ``inf`` at the poles.

    Notes
    -----
    An east-pointing rate error d_w rotates the sensed horizontal Earth rate by
    d_w / (Omega cos L) [Groves Sec. 5.6.2; Titterton Sec. 10.2.2]; the mean of white noise has
    sigma N / sqrt(T); a tilt d about north leaks Omega sin L d east, i.e. d tan L of heading:
        sigma_yaw^2 = (b^2 + N^2 / T) / (Omega cos L)^2 + (tilt tan L)^2

    """
    horiz = earth.OMEGA_IE * math.cos(lat)
    if horiz <= 1e-12 * earth.OMEGA_IE:
        return math.inf
    var_rate = gyro_bias_rad_s ** 2 + gyro_noise_density ** 2 / max(duration, 1e-9)
    return math.sqrt(var_rate / horiz ** 2 + (tilt_sigma * math.tan(lat)) ** 2)
