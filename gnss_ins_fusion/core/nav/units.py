"""
Datasheet units to SI: the one place where unit conversions live.

Every function takes the datasheet value and returns SI (rad, m, s).  Random-walk
coefficients become the square root of a white-noise power spectral density:
    ARW [deg/sqrt(h)]  -> [rad/s/sqrt(Hz)] = [rad/sqrt(s)]   (divide by 60: sqrt(3600 s))
    VRW [m/s/sqrt(h)]  -> [m/s^2/sqrt(Hz)] = [m/s/sqrt(s)]
[Groves Sec. 4.4.3; IEEE Std 952-1997 Annex C].
"""

import math

DEG = math.pi / 180.0
G0 = 9.80665                     # standard gravity [m/s^2], for mg / ug only
SQRT_HOUR = 60.0                 # sqrt(3600 s)


def deg(x):
    """Degrees to radians."""
    return x * DEG


def arw_to_si(arw_deg_sqrt_h):
    """Angle random walk [deg/sqrt(h)] to gyro white-noise density [rad/s/sqrt(Hz)]."""
    return arw_deg_sqrt_h * DEG / SQRT_HOUR


def vrw_to_si(vrw_m_s_sqrt_h):
    """Velocity random walk [m/s/sqrt(h)] to accelerometer noise density [m/s^2/sqrt(Hz)]."""
    return vrw_m_s_sqrt_h / SQRT_HOUR


def deg_per_h_to_si(x):
    """Gyro bias [deg/h] to [rad/s]."""
    return x * DEG / 3600.0


def mg_to_si(x):
    """Accelerometer bias [mg] to [m/s^2]."""
    return x * 1e-3 * G0


def ug_to_si(x):
    """Accelerometer bias [ug] to [m/s^2]."""
    return x * 1e-6 * G0


def mrad_to_si(x):
    """Angle [mrad] to [rad]."""
    return x * 1e-3


def ppm_to_si(x):
    """Scale factor [ppm] to a dimensionless ratio."""
    return x * 1e-6
