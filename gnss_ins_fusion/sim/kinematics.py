"""Array forms of the navigation kinematics the trajectory generator integrates (N samples)."""

from gnss_ins_fusion.core.nav import earth
import numpy as np


def position_rates(lat, h, vel_ned):
    """
    (dlat/dt, dlon/dt, dh/dt) (N,3) [rad/s, rad/s, m/s] [Groves Sec. 5.4, curvilinear].

    dlat/dt = v_N / (R_M + h), dlon/dt = v_E / ((R_N + h) cos lat), dh/dt = -v_D
    """
    r_m, r_n = radii_vec(lat)
    return np.stack([vel_ned[:, 0] / (r_m + h), vel_ned[:, 1] / ((r_n + h) * np.cos(lat)),
                     -vel_ned[:, 2]], axis=1)


def radii_vec(lat):
    """Array form of `earth.radii`: (R_M, R_N) [m] for lat (N,) [rad] [Groves eq. 2.105/106]."""
    w = 1.0 - earth.E2 * np.sin(lat) ** 2
    r_n = earth.A / np.sqrt(w)
    return r_n * (1.0 - earth.E2) / w, r_n


def euler_to_mat(euler):
    """Array form of `attitude.euler_to_mat`: (N,3) (roll, pitch, yaw) -> (N,3,3) C_b^n."""
    sr, cr = np.sin(euler[:, 0]), np.cos(euler[:, 0])
    sp, cp = np.sin(euler[:, 1]), np.cos(euler[:, 1])
    sy, cy = np.sin(euler[:, 2]), np.cos(euler[:, 2])
    # C_b^n = Rz(yaw) Ry(pitch) Rx(roll) [Groves eq. 2.22].
    return np.stack([
        np.stack([cp * cy, -cr * sy + sr * sp * cy, sr * sy + cr * sp * cy], -1),
        np.stack([cp * sy, cr * cy + sr * sp * sy, -sr * cy + cr * sp * sy], -1),
        np.stack([-sp, sr * cp, cr * cp], -1)], axis=1)


def euler_to_quat(euler):
    """Array form of `attitude.euler_to_quat`: (N,3) -> (N,4) quat_nb, w >= 0 [Groves 2.39]."""
    cr, sr = np.cos(0.5 * euler[:, 0]), np.sin(0.5 * euler[:, 0])
    cp, sp = np.cos(0.5 * euler[:, 1]), np.sin(0.5 * euler[:, 1])
    cy, sy = np.cos(0.5 * euler[:, 2]), np.sin(0.5 * euler[:, 2])
    q = np.stack([cr * cp * cy + sr * sp * sy, sr * cp * cy - cr * sp * sy,
                  cr * sp * cy + sr * cp * sy, cr * cp * sy - sr * sp * cy], axis=1)
    q /= np.linalg.norm(q, axis=1, keepdims=True)
    return np.where(q[:, :1] < 0.0, -q, q)


def euler_rates_to_omega_nb_b(euler, euler_rate):
    """
    Body rate omega_nb_b (N,3) [rad/s] from ZYX Euler angles and rates (Euler kinematics).

    omega_nb_b = (droll - dyaw sp, dpitch cr + dyaw sr cp, -dpitch sr + dyaw cr cp)
    """
    sr, cr = np.sin(euler[:, 0]), np.cos(euler[:, 0])
    sp, cp = np.sin(euler[:, 1]), np.cos(euler[:, 1])
    dr, dp, dy = euler_rate.T
    return np.stack([dr - dy * sp, dp * cr + dy * sr * cp, -dp * sr + dy * cr * cp], axis=1)
