"""
Ground truth from free velocity and attitude histories (attitude not tied to the velocity).

`trajectory.generate_truth` points the car's body x along its velocity.  A skid-steer rover on
rough ground does not: it slips sideways in turns, climbs and rolls with the terrain.  Here
the velocity (NED) and the Euler angles are given at control times, interpolated by cubic
splines (C2: the acceleration and the Euler rates are their exact, continuous derivatives),
and the ideal IMU outputs follow from the same strapdown equations as in `trajectory`:

    f_ib_b     = C_n^b (dv_n/dt + (2 w_ie_n + w_en_n) x v_n - g_n)      [Groves eq. 5.54]
    omega_ib_b = omega_nb_b + C_n^b (w_ie_n + w_en_n)                  [Groves Sec. 5.4]

The position integrates `kinematics.position_rates` of the spline velocity (trapezoid on
``substeps`` sub-intervals per sample, 3 Picard iterations for the latitude dependence of the
radii), so position, velocity and IMU outputs are consistent to well below a millimetre.
"""

from gnss_ins_fusion.core.nav import earth
from gnss_ins_fusion.sim.kinematics import position_rates, radii_vec
from gnss_ins_fusion.sim.trajectory import truth_from_kinematics
import numpy as np
from scipy.interpolate import CubicSpline


def earth_terms(lat, h, vel):
    """
    Array forms of omega_ie_n, omega_en_n and g_n (N,3) [Groves eqs. 5.41, 5.44, 2.140].

    omega_ie_n = w_ie (cos lat, 0, -sin lat);
    omega_en_n = (v_E/(R_N+h), -v_N/(R_M+h), -v_E tan(lat)/(R_N+h)); g_n = (0, 0, g(lat, h)).
    """
    r_m, r_n = radii_vec(lat)
    zeros = np.zeros(len(lat))
    w_ie = earth.OMEGA_IE * np.stack([np.cos(lat), zeros, -np.sin(lat)], axis=1)
    w_en = np.stack([vel[:, 1] / (r_n + h), -vel[:, 0] / (r_m + h),
                     -vel[:, 1] * np.tan(lat) / (r_n + h)], axis=1)
    g = np.array([earth.gravity(la, hh) for la, hh in zip(lat.tolist(), h.tolist())])
    return w_ie, w_en, np.stack([zeros, zeros, g], axis=1)


def _cumtrapz(f, tf, y0):
    out = np.empty(len(tf))
    out[0] = y0
    out[1:] = y0 + np.cumsum(0.5 * (f[1:] + f[:-1]) * np.diff(tf))
    return out


def truth_from_motion(t, t_ctrl, vel_ned_ctrl, euler_ctrl, lat0, lon0, h0, vehicle='rover',
                      substeps=4):
    """
    Sample a trajectory given by control points and compute its ideal IMU outputs.

    Parameters
    ----------
    t : (N,) array
        Strictly increasing sample times [s] inside [t_ctrl[0], t_ctrl[-1]].
    t_ctrl : (K,) array
        Control times [s].
    vel_ned_ctrl : (K,3) array
        Velocity of the body (IMU) origin, NED [m/s].
    euler_ctrl : (K,3) array
        Body attitude (roll, pitch, yaw) [rad]; yaw is unwrapped before interpolation.
    lat0, lon0, h0 : float
        Position at t[0] [rad, rad, m].
    vehicle : str
        Label stored in the `Truth`.
    substeps : int
        Trapezoid sub-intervals per sample interval for the position.

    Returns
    -------
    Truth

    """
    t = np.asarray(t, dtype=float)
    vel_sp = CubicSpline(t_ctrl, np.asarray(vel_ned_ctrl, dtype=float), axis=0)
    eul_sp = CubicSpline(t_ctrl, np.unwrap(np.asarray(euler_ctrl, dtype=float), axis=0), axis=0)
    vel, acc = vel_sp(t), vel_sp(t, 1)
    euler, euler_rate = eul_sp(t), eul_sp(t, 1)
    frac = np.arange(substeps) / substeps
    tf = np.concatenate([(t[:-1, None] + np.diff(t)[:, None] * frac).ravel(), t[-1:]])
    velf = vel_sp(tf)
    h = _cumtrapz(-velf[:, 2], tf, h0)
    lat = np.full(len(tf), float(lat0))
    for _ in range(3):
        lat = _cumtrapz(position_rates(lat, h, velf)[:, 0], tf, lat0)
    lon = _cumtrapz(position_rates(lat, h, velf)[:, 1], tf, lon0)
    lat, lon, h = lat[::substeps], lon[::substeps], h[::substeps]
    return truth_from_kinematics(t.copy(), lat, lon, h, vel, acc, euler, euler_rate, vehicle,
                                 earth_terms)
