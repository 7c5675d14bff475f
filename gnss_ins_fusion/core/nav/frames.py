"""
The only conversions between the core's frames (NED, FRD) and ROS's (ENU, FLU; REP-103).

Both permutations are their own inverse.  A body-frame vector in FLU maps to FRD by negating y
and z; a navigation-frame vector in ENU maps to NED by swapping x/y and negating z.
Orientations: quat_enu_flu = Q_ENU_NED * quat_ned_frd * Q_FRD_FLU.
"""

import math

from gnss_ins_fusion.core.nav.attitude import mat_to_quat, quat_to_mat
import numpy as np

# v_ned = MAT_NED_ENU @ v_enu
MAT_NED_ENU = np.array([[0.0, 1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, -1.0]])
# v_frd = MAT_FRD_FLU @ v_flu
MAT_FRD_FLU = np.diag([1.0, -1.0, -1.0])


def enu_to_ned(v):
    """ENU vector(s) (..., 3) to NED."""
    v = np.asarray(v, dtype=float)
    return np.stack([v[..., 1], v[..., 0], -v[..., 2]], axis=-1)


ned_to_enu = enu_to_ned


def flu_to_frd(v):
    """FLU body vector(s) (..., 3) to FRD."""
    v = np.asarray(v, dtype=float)
    return np.stack([v[..., 0], -v[..., 1], -v[..., 2]], axis=-1)


frd_to_flu = flu_to_frd


def cov_enu_to_ned(cov):
    """3x3 covariance in ENU to NED (the same permutation on both sides)."""
    return MAT_NED_ENU @ np.asarray(cov, dtype=float) @ MAT_NED_ENU.T


cov_ned_to_enu = cov_enu_to_ned


def mat_nb_to_enu_flu(mat_nb):
    """mat_nb (NED <- FRD) to mat_enu_flu (ENU <- FLU)."""
    return MAT_NED_ENU.T @ mat_nb @ MAT_FRD_FLU


def mat_enu_flu_to_nb(mat_enu_flu):
    """mat_enu_flu (ENU <- FLU) to mat_nb (NED <- FRD)."""
    return MAT_NED_ENU @ mat_enu_flu @ MAT_FRD_FLU.T


def quat_nb_to_enu_flu(quat_nb):
    """quat_nb [w, x, y, z] to the ROS orientation quat_enu_flu [w, x, y, z]."""
    return mat_to_quat(mat_nb_to_enu_flu(quat_to_mat(quat_nb)))


def quat_enu_flu_to_nb(quat_enu_flu):
    """ROS orientation quat_enu_flu [w, x, y, z] to quat_nb [w, x, y, z]."""
    return mat_to_quat(mat_enu_flu_to_nb(quat_to_mat(quat_enu_flu)))


def quat_flip_ros(q):
    """
    quat_nb <-> quat_enu_flu, both ways, for (4,) or (N, 4) arrays [w, x, y, z].

    q_enu_flu = q_enu<-ned * q_nb * q_frd<-flu with both fixed rotations by 180 deg (about
    (1, 1, 0)/sqrt 2 and about x), so the inverse is the same product (up to sign); multiplied
    out (Hamilton).  The result has w >= 0.
    """
    q = np.asarray(q, dtype=float)
    w, x, y, z = q[..., 0], q[..., 1], q[..., 2], q[..., 3]
    s = math.sqrt(0.5)
    out = np.stack([-s * (w + z), -s * (x + y), s * (y - x), s * (z - w)], axis=-1)
    return np.where(out[..., :1] < 0.0, -out, out)
