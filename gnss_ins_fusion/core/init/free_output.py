"""
The heading-free output: the IMU's position, velocity and attitude and their covariance.

The heading-free filter (`heading_free`) estimates the antenna.  The output is the IMU's
point, r_imu = r_ant - C_b^n l^b [Groves eq. 14.118 inverted], where C_b^n = R_z(psi)
C_level(roll, pitch) and psi is unknown (uniform on the circle):

* down: (C_b^n l^b)_D = (C_level l^b)_D = -sin(theta) l_x + sin(phi) cos(theta) l_y
  + cos(phi) cos(theta) l_z does not depend on psi: it is applied; a tilt error
  (sigma_tilt per axis) moves it by up to |l_h| sigma_tilt, added to the down variance;
* horizontal: the lever's horizontal part of length |l_h| points anywhere: the mean offset
  is zero and its covariance is |l_h|^2 / 2 I_2 (a vector of fixed length, uniform
  direction), added to the antenna's covariance.

Before, the output was the antenna's position with |l|^2 added to the horizontal
variances: the vertical lever (e.g. 1.4 m on a car's roof) was an error of 7 sigma.
"""

import math

from gnss_ins_fusion.core.init.start_state import initial_covariance
from gnss_ins_fusion.core.nav.attitude import euler_to_quat
from gnss_ins_fusion.core.nav.state import NavState
from gnss_ins_fusion.core.nav.strapdown import make_pva
import numpy as np

YAW_SIGMA_FREE = math.pi / math.sqrt(3.0)   # [rad] uniform yaw on the circle


def lever_in_level(lever, roll, pitch, tilt_sigma):
    """
    Return (l_down, var_h, var_down) of the lever arm ``lever`` (FRD) with the heading unknown.

    l_down: (C_b^n l^b)_D [m]; var_h: |l_h|^2 / 2, the variance per horizontal axis of its
    horizontal part [m^2]; var_down: |l_h|^2 sigma_tilt^2 [m^2] (module docstring).
    """
    lx, ly, lz = (float(v) for v in lever)
    sr, cr = math.sin(roll), math.cos(roll)
    sp, cp = math.sin(pitch), math.cos(pitch)
    l_down = -sp * lx + sr * cp * ly + cr * cp * lz
    l_h2 = max(lx * lx + ly * ly + lz * lz - l_down * l_down, 0.0)
    return l_down, 0.5 * l_h2, l_h2 * tilt_sigma * tilt_sigma


def _attitude(ini):
    return ini.level.euler()[0:2] if ini.level.q is not None else (0.0, 0.0)


def _tilt_sigma(ini, t):
    return ini.level.tilt_sigma(t) if ini.level.q is not None else ini.cfg.tilt_sigma


def imu_state(ini, x, t):
    """Return the state ``x`` (antenna r_ned, v_ned) moved down to the IMU (a copy)."""
    roll, pitch = _attitude(ini)
    l_down = lever_in_level(ini.free.lever, roll, pitch, 0.0)[0]
    x = np.array(x, dtype=float)
    x[2] -= l_down            # r_imu = r_ant - C_b^n l^b, its down component
    return x


def nav_state(ini, t):
    """Return the heading-free `NavState` of the IMU at ``t`` (`Initializer.nav_state`)."""
    x = imu_state(ini, ini.free.predicted_state(t), t)
    roll, pitch = _attitude(ini)
    nav = NavState(
        t=t, lat=0.0, lon=0.0, h=0.0, vel_ned=np.array(x[3:6]),
        quat_nb=euler_to_quat(roll, pitch, ini.yaw_guess))
    nav.lat, nav.lon, nav.h = ini.free.lla(x)
    nav.gyro_bias = np.array(ini.level.bias)
    return nav


def output_row(ini, t):
    """Return (t, PVA tuple, compensated rate tuple) (`Initializer.output_row`)."""
    x = imu_state(ini, ini.free.predicted_state(t), t)
    roll, pitch = _attitude(ini)
    lat, lon, h = ini.free.lla(x)
    w, b = ini.last_imu[1], ini.level.bias
    return t, make_pva(lat, lon, h, x[3:6], euler_to_quat(roll, pitch, ini.yaw_guess)), (
        w[0] - b[0], w[1] - b[1], w[2] - b[2])


def covariance(ini, t):
    """Return the error-state covariance of the heading-free output at ``t``."""
    free = ini.free
    _, P = free.predicted(t)
    tilt = _tilt_sigma(ini, t)
    roll, pitch = _attitude(ini)
    _, var_h, var_down = lever_in_level(free.lever, roll, pitch, tilt)
    P0 = initial_covariance(ini.cfg, ini.idx, P, (tilt, tilt, YAW_SIGMA_FREE),
                            ini.cfg.gyro_bias_sigma0)
    P0[ini.idx.POS, ini.idx.POS] += np.diag([var_h, var_h, var_down])
    return P0
