"""
Another node's INS solution (nav_msgs/Odometry) as the integrity monitor's prediction.

The monitor tests GNSS epochs against it: the navigation state and error covariance of the
core's models.

The Odometry is read as `fusion_node` writes it (REP-103/105, `odometry.ODOM_VALUES`):
pose in a local ENU frame about a datum, orientation quat_enu_flu, pose covariance (x, y, z,
rot x, rot y, rot z) in ENU; twist in the body frame FLU: velocity, the compensated angular
rate omega_ib, and the velocity covariance.  The error state is the core's
(`StateIndex.build(clock=True, n_isb=...)`, NED / FRD): P holds the POS, VEL and ATT blocks
and the position/attitude cross-covariance; an Odometry carries no velocity cross terms, no
biases and no clock (the monitor eliminates the clock, `integrity_monitor`).

No ROS import: the node decodes a message into the 85 values, `replay`-style tools and the
benchmarks pass the same values from `odometry.OdometryValues`.
"""

import dataclasses
import math

from gnss_ins_fusion.core.nav import earth, frames
from gnss_ins_fusion.core.nav.state import NavState
from gnss_ins_fusion.msgs.odometry import enu_frame, ODOM_VALUES, pose_index
import numpy as np

QUAT_NORM_TOL = 1e-3    # |q| - 1 beyond it: no orientation (all zeros: 'none' to many drivers)
# a pose covariance is symmetric: an asymmetric one (cov[1] 0.9, cov[6] 0) is no covariance,
# taken at OK (red-team rt16 N15); relative to the largest entry of the position block
SYMMETRY_TOL = 1e-6


def odometry_problem(values):
    """Return why the 85 Odometry values cannot be a prediction (a fixed reason), or None."""
    if not all(map(math.isfinite, values)):
        return 'non-finite values'
    qx, qy, qz, qw = values[ODOM_VALUES['quat_enu_flu_xyzw']]
    if abs(math.sqrt(qw * qw + qx * qx + qy * qy + qz * qz) - 1.0) > QUAT_NORM_TOL:
        return 'orientation not a unit quaternion'
    cov = np.asarray(values[ODOM_VALUES['pose_cov']], dtype=float).reshape(6, 6)
    scale = float(np.max(np.abs(cov)))
    if scale > 0.0 and float(np.max(np.abs(cov - cov.T))) > SYMMETRY_TOL * scale:
        return 'pose covariance not symmetric'
    return None


@dataclasses.dataclass
class Prediction:
    """``nav`` (`NavState` at ``nav.t``) and its error covariance ``P`` (``idx`` layout)."""

    nav: NavState
    P: np.ndarray
    idx: object

    def at(self, t, accel_sigma=1.0):
        """
        Return the prediction moved to time ``t`` [s] at constant velocity.

        r' = r + v dt, and P' = F P F^T + Q with F = [[I, dt I], [0, I]] on the position and
        velocity blocks and an acceleration of ``accel_sigma`` [m/s^2] (white) in Q
        [Groves eq. 9.148 form].
        """
        dt = float(t) - self.nav.t
        if dt == 0.0:
            return self
        nav = self.nav
        r_m, r_n = earth.radii(nav.lat)
        vn, ve, vd = (float(v) for v in nav.vel_ned)
        moved = dataclasses.replace(
            nav, t=float(t), lat=nav.lat + vn * dt / (r_m + nav.h),
            lon=nav.lon + ve * dt / ((r_n + nav.h) * math.cos(nav.lat)), h=nav.h - vd * dt)
        p, v = self.idx.POS, self.idx.VEL
        F = np.eye(self.idx.dim)
        F[p, v] = dt * np.eye(3)
        P = F @ self.P @ F.T
        q = accel_sigma * accel_sigma
        P[p, p] += np.eye(3) * q * dt ** 4 / 4.0
        P[v, v] += np.eye(3) * q * dt * dt
        P[p, v] += np.eye(3) * q * dt ** 3 / 2.0
        P[v, p] += np.eye(3) * q * dt ** 3 / 2.0
        return Prediction(moved, P, self.idx)


def from_odometry(t, values, datum, idx, lever_arm=(0.0, 0.0, 0.0)):
    """
    Make a `Prediction` from the 85 Odometry values (`odometry.ODOM_VALUES`) stamped ``t`` [s].

    With the ENU ``datum`` (lat, lon [rad], h [m]) and the error-state layout ``idx``; None
    when the values are not finite or the covariance is not usable.
    """
    v = np.asarray(values, dtype=float)
    if v.shape != (85,) or not np.isfinite(v).all():
        return None
    x0, rows = enu_frame(*datum)
    # r_e = r_e0 + C_ecef<-enu p_enu  (C_enu<-ecef's rows, transposed)
    r_e = np.asarray(x0) + np.array(rows).T @ v[ODOM_VALUES['position_enu']]
    lat, lon, h = (float(a) for a in earth.ecef_to_lla(r_e))
    qx, qy, qz, qw = v[ODOM_VALUES['quat_enu_flu_xyzw']]
    norm = math.sqrt(qw * qw + qx * qx + qy * qy + qz * qz)
    if not 0.5 < norm < 2.0:
        return None
    quat_nb = frames.quat_flip_ros(np.array([qw, qx, qy, qz]) / norm)
    nav0 = NavState(t=float(t), lat=lat, lon=lon, h=h, vel_ned=np.zeros(3), quat_nb=quat_nb)
    # v_FLU = diag(1, -1, -1) C_nb^T v_ned  ->  v_ned = C_nb diag(1, -1, -1) v_FLU
    m_n_flu = nav0.mat_nb @ frames.MAT_FRD_FLU
    vel_ned = m_n_flu @ v[ODOM_VALUES['twist_linear']]
    w = v[ODOM_VALUES['twist_angular']]
    P = np.zeros((idx.dim, idx.dim))
    pose_ix, pose_sign, _, _ = pose_index(idx)
    # the pose covariance in ROS order back to the NED blocks (the same index and signs
    # `odometry` writes it with)
    P[pose_ix] = v[ODOM_VALUES['pose_cov']].reshape(6, 6) * pose_sign
    tw = v[ODOM_VALUES['twist_cov']].reshape(6, 6)
    P[idx.VEL, idx.VEL] = m_n_flu @ tw[:3, :3] @ m_n_flu.T
    P = 0.5 * (P + P.T)
    if np.linalg.eigvalsh(P).min() < -1e-6 * max(1.0, float(np.trace(P))):
        return None
    nav = dataclasses.replace(nav0, vel_ned=vel_ned, lever_arm=np.asarray(lever_arm, float),
                              omega_ib_b=frames.flu_to_frd(w),
                              isb=np.zeros(idx.ISB.stop - idx.ISB.start if idx.ISB else 0))
    return Prediction(nav, P, idx)
