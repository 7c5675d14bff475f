"""
The INS start state and its covariance, from the heading-free filter and the attitude.

`start_nav` builds the `NavState` and P0 at the heading-free filter's latest update: its
position (the antenna's, moved to the IMU through the lever arm with the new attitude) and
velocity with their joint covariance, so that the output continues without a step;
`initial_covariance` lays a position/velocity covariance and attitude sigmas into the
engine's error-state layout (also the heading-free output's covariance).

The handover's covariance (`handover_covariance`), in the engine's error convention
(dr = r_est - r_true, mat_nb_true = (I + [phi x]) mat_nb_est, so phi_D = psi_true - psi_est):

* r_imu = r_ant - C_b^n l^b: dr_imu = dr_ant - [(C l) x] phi [Groves Sec. 14.2], so the
  attitude's sigmas reach the position through the lever arm and the two are correlated;
* a heading from the course of the filter's velocity, psi = atan2(v_E, v_N), has the error
  psi_est - psi_true = J dv, J = (-v_E, v_N, 0) / |v_h|^2, so phi_D = -J dv + n, where n
  carries what the configured heading sigma adds (sideslip): var n = sigma_psi^2 - J P_vv J^T
  (the model, checked by a Monte Carlo test; `start_nav` does not use it, see there).
"""

import math

from gnss_ins_fusion.core.nav import earth
from gnss_ins_fusion.core.nav.attitude import euler_to_mat, euler_to_quat, skew
from gnss_ins_fusion.core.nav.state import NavState
import numpy as np

PV_FLOOR = 1e-4          # [m^2, m^2/s^2] added to the position and velocity variances


def initial_covariance(cfg, idx, p_pv, att_sigma, bg_sigma):
    """Return P0 (idx.dim square): position/velocity ``p_pv`` (6, 6), attitude sigmas (3,)."""
    n = idx.dim
    P0 = np.zeros((n, n))
    pv = np.asarray(p_pv, float) + np.eye(6) * PV_FLOOR
    P0[idx.POS, idx.POS] = pv[0:3, 0:3]
    P0[idx.VEL, idx.VEL] = pv[3:6, 3:6]
    P0[idx.POS, idx.VEL] = pv[0:3, 3:6]
    P0[idx.VEL, idx.POS] = pv[3:6, 0:3]
    P0[idx.ATT, idx.ATT] = np.diag(np.asarray(att_sigma, float) ** 2)
    P0[idx.BG, idx.BG] = np.eye(3) * bg_sigma ** 2
    P0[idx.BA, idx.BA] = np.eye(3) * cfg.accel_bias_sigma0 ** 2
    if idx.SG is not None:
        P0[idx.SG, idx.SG] = np.eye(3) * max(cfg.noise.gyro_scale_sigma, 1e-6) ** 2
        P0[idx.SA, idx.SA] = np.eye(3) * max(cfg.noise.accel_scale_sigma, 1e-6) ** 2
    if idx.LEVER is not None:
        P0[idx.LEVER, idx.LEVER] = np.eye(3) * cfg.lever_arm_sigma ** 2
    if idx.CLK is not None:
        P0[idx.CLK, idx.CLK] = np.diag([1e4 ** 2, 1e2 ** 2])
    if idx.ISB is not None:
        P0[idx.ISB, idx.ISB] = np.eye(idx.ISB.stop - idx.ISB.start) * 1e2 ** 2
    return P0


def handover_covariance(p_free, c_l, tilt, yaw_sigma, vel=None):
    """
    Return the (9, 9) covariance of (dr_imu, dv, phi) at the handover (module docstring).

    ``p_free``: the heading-free filter's (6, 6) covariance (antenna position, velocity);
    ``c_l``: C_b^n l^b [m]; ``vel``: the velocity the heading is the course of, or None.
    """
    p_free = np.asarray(p_free, float)
    jac = np.zeros(3)
    if vel is not None:
        speed2 = float(vel[0] * vel[0] + vel[1] * vel[1])
        if speed2 > 0.0:
            jac = np.array([-vel[1], vel[0], 0.0]) / speed2
    var_n = max(yaw_sigma * yaw_sigma - float(jac @ p_free[3:6, 3:6] @ jac), 0.0)
    # independent parts (dr_ant, dv, n_roll, n_pitch, n_yaw) -> (dr_imu, dv, phi)
    base = np.zeros((9, 9))
    base[0:6, 0:6] = p_free + np.eye(6) * PV_FLOOR
    base[6:9, 6:9] = np.diag([tilt * tilt, tilt * tilt, var_n])
    a = np.eye(9)
    a[8, 3:6] = -jac                        # phi_D = -J dv + n_yaw
    a[0:3, :] -= skew(c_l) @ a[6:9, :]      # dr_imu = dr_ant - [(C l) x] phi
    return a @ base @ a.T


def start_nav(cfg, idx, free, roll, pitch, yaw, tilt, yaw_sigma, sol, noise, fix=None):
    """
    Return (NavState, P0) at ``free.t`` (see the module docstring).

    ``sol``: the static alignment (`StaticAlignment`) whose mean rate gives the gyro bias
    once the heading is known, or None.  The yaw is handed over uncorrelated with the
    velocity (`handover_covariance` without ``vel``): a course heading wholly correlated with
    it (no slip allowance) made the Husky bag reject 10 fixes with a 9.9 m step at 1 m/s.
    ``fix``: the latest fix; one that gives a least start position covariance
    (`aiding.raw_start.RawStartFix.start_cov_floor`, the tightly coupled start) raises the
    position block of P0 to at least that.
    """
    t = free.t
    lat0, lon0, h0 = free.lla(free.x)
    mat_nb = euler_to_mat(roll, pitch, yaw)
    lever = np.asarray(cfg.lever_arm, dtype=float)
    # r_imu = r_ant - C_b^n l^b
    d_ned = -mat_nb @ lever
    r_m, r_n = earth.radii(lat0)
    lat = lat0 + d_ned[0] / (r_m + h0)
    lon = lon0 + d_ned[1] / ((r_n + h0) * math.cos(lat0))
    h = h0 - d_ned[2]
    nav = NavState(t=t, lat=lat, lon=lon, h=h, vel_ned=np.array(free.x[3:6], dtype=float),
                   quat_nb=euler_to_quat(roll, pitch, yaw), lever_arm=lever.copy())
    bg_sigma = cfg.gyro_bias_sigma0
    if sol is not None:
        # static mean rate minus Earth rate; its error is the Earth-rate error from the
        # heading uncertainty plus the noise of the mean and the bias drift since
        guess = sol.gyro_bias(yaw, lat)
        noise_mean = math.sqrt(noise.gyro_psd / max(sol.duration, 1e-3))
        sigma = math.sqrt((earth.OMEGA_IE * yaw_sigma) ** 2 + noise_mean ** 2
                          + noise.gyro_bias_sigma ** 2)
        if sigma < bg_sigma:
            nav.gyro_bias = guess
            bg_sigma = sigma
    P0 = initial_covariance(cfg, idx, free.P, (tilt, tilt, yaw_sigma), bg_sigma)
    pva = handover_covariance(free.P, mat_nb @ lever, tilt, yaw_sigma)
    blocks = (idx.POS, idx.VEL, idx.ATT)
    for i, bi in enumerate(blocks):
        for j, bj in enumerate(blocks):
            P0[bi, bj] = pva[3 * i:3 * i + 3, 3 * j:3 * j + 3]
    floor = getattr(fix, 'start_cov_floor', None)
    floor = floor(idx) if floor is not None else None
    if floor is not None:
        # P + the positive part of (floor - P): at least P and at least the floor
        p_pos = P0[idx.POS, idx.POS]
        w, v = np.linalg.eigh(floor - p_pos)
        P0[idx.POS, idx.POS] = p_pos + (v * np.maximum(w, 0.0)) @ v.T
    return nav, P0
