"""
Outbound nav_msgs/Odometry: the engine's solution as the 85 values after the frame ids.

The pose is in a local ENU frame about a datum, the twist in the body frame (FLU,
child_frame_id), the covariances in ROS order (x, y, z, rot x, rot y, rot z), REP-103/105.
The body is the vehicle's (base_link): the engine's output row carries the vehicle's
attitude and rate (`core.engine.mounting`: the mounting estimate removed), and the pose
covariance's rotation block is that attitude's, the mounting's uncertainty included
(`mounting.vehicle_covariance`, taken with the attitude of the epoch at which P changes).
The angular twist covariance is the gyro-bias block in the IMU's axes.
The formulas are written once (`_odometry_columns`), in elementwise arithmetic only, so the
same code runs on floats for one message (`OdometryValues`: the node at the IMU rate, the
simulator harness) and on numpy columns for many (`odometry_rows`: the replay's
batches; `rows_from_blocks`: the simulator's ground truth).  `prediction.from_odometry`
reads the values back.
"""

import functools
import math

from gnss_ins_fusion.core.engine.mounting import vehicle_covariance
from gnss_ins_fusion.core.nav import earth
from gnss_ins_fusion.core.nav.attitude import quat_to_mat
from gnss_ins_fusion.core.nav.strapdown import PVA_POS, PVA_QUAT, PVA_VEL
import numpy as np

# the 85 values of a nav_msgs/Odometry after its header and frame ids, in message order
# (`cdr.OdometryEncoder`): pose ENU about the datum, twist in the body frame FLU
ODOM_VALUES = {'position_enu': slice(0, 3), 'quat_enu_flu_xyzw': slice(3, 7),
               'pose_cov': slice(7, 43), 'twist_linear': slice(43, 46),
               'twist_angular': slice(46, 49), 'twist_cov': slice(49, 85)}
_SQRT_HALF = math.sqrt(0.5)
_ZEROS3 = (0.0, 0.0, 0.0)


@functools.lru_cache(maxsize=8)
def enu_frame(lat0, lon0, h0):
    """ECEF of the datum and the rows of C_enu<-ecef [Groves eq. 2.150, ENU order]."""
    x0 = earth.lla_to_ecef_scalar(lat0, lon0, h0)
    sl, cl, so, co = math.sin(lat0), math.cos(lat0), math.sin(lon0), math.cos(lon0)
    return x0, ((-so, co, 0.0), (-sl * co, -sl * so, cl), (cl * co, cl * so, sl))


def pose_index(idx):
    """
    Index P's POS and ATT blocks (NED) as the ROS pose covariance, and its BG block.

    Returns (pose index, pose signs, BG index, BG signs): the pose in ENU
    (v_enu = (v_n[1], v_n[0], -v_n[2])), the gyro-bias block in body FLU (y and z change sign).
    """
    return _pose_index_of(idx.POS.start, idx.ATT.start, idx.BG.start)


@functools.lru_cache(maxsize=8)
def _pose_index_of(p, a, g):
    ix = np.array([p + 1, p, p + 2, a + 1, a, a + 2])
    sign = np.array([1.0, 1.0, -1.0, 1.0, 1.0, -1.0])
    flu = np.array([1.0, -1.0, -1.0])
    return (np.ix_(ix, ix), np.outer(sign, sign), np.ix_(np.arange(g, g + 3), np.arange(g, g + 3)),
            np.outer(flu, flu))


def covariance_blocks(P, idx, quat_nv=None):
    """
    Take what the Odometry carries of ``P``: (pose cov (36,), P_vv (3, 3), BG block FLU).

    ``quat_nv``: the published (vehicle) attitude; with MOUNT states the rotation block is
    that frame's (`mounting.vehicle_covariance`).
    """
    if quat_nv is not None and idx.MOUNT is not None:
        P = vehicle_covariance(P, idx, quat_to_mat(quat_nv))
    pose_ix, pose_sign, bg_ix, bg_sign = pose_index(idx)
    return ((P[pose_ix] * pose_sign).ravel(), P[idx.VEL, idx.VEL], P[bg_ix] * bg_sign)


def _odometry_columns(pva, w, pose, p_vv, bg, frame, sin, cos):
    """
    Compute the 85 Odometry values of `ODOM_VALUES` from one solution (one formula for both).

    Every argument is floats (one epoch) or numpy columns (many): ``pva`` the engine's
    lat, lon, h, vel_ned, quat_nb; ``w`` the compensated rate omega_ib (FRD); ``pose`` the 36
    pose covariance values, ``p_vv`` and ``bg`` 3x3 nested (`covariance_blocks`); ``frame``
    `enu_frame` of the datum; ``sin`` and ``cos`` math's or numpy's.
    """
    lat, lon, h = pva[PVA_POS]
    vn, ve, vd = pva[PVA_VEL]
    qw, qx, qy, qz = pva[PVA_QUAT]
    # position: C_enu<-ecef (r_e - r_e0), r_e [Groves eq. 2.112]
    sl, cl = sin(lat), cos(lat)
    r_n = earth.A / (1.0 - earth.E2 * sl * sl) ** 0.5
    x0, (a, b, c) = frame
    d0 = (r_n + h) * cl * cos(lon) - x0[0]
    d1 = (r_n + h) * cl * sin(lon) - x0[1]
    d2 = (r_n * (1.0 - earth.E2) + h) * sl - x0[2]
    pos = (a[0] * d0 + a[1] * d1 + a[2] * d2, b[0] * d0 + b[1] * d1 + b[2] * d2,
           c[0] * d0 + c[1] * d1 + c[2] * d2)
    # q_enu_flu (frames.quat_flip_ros), w >= 0, in x, y, z, w order
    s = _SQRT_HALF
    rw = -s * (qw + qz)
    sign = (rw >= 0.0) * 2.0 - 1.0
    quat = (-s * (qx + qy) * sign, s * (qy - qx) * sign, s * (qz - qw) * sign, rw * sign)
    # C_FLU<-NED = diag(1, -1, -1) C_nb^T, C_nb from the quaternion [Groves eq. 2.34]
    m = ((qw * qw + qx * qx - qy * qy - qz * qz, 2 * (qx * qy + qw * qz),
          2 * (qx * qz - qw * qy)),
         (-2 * (qx * qy - qw * qz), -(qw * qw - qx * qx + qy * qy - qz * qz),
          -2 * (qy * qz + qw * qx)),
         (-2 * (qx * qz + qw * qy), -2 * (qy * qz - qw * qx),
          -(qw * qw - qx * qx - qy * qy + qz * qz)))
    vel = tuple(r0 * vn + r1 * ve + r2 * vd for r0, r1, r2 in m)
    # twist covariance: C P_vv C^T (body FLU), the gyro-bias block beside it
    p = p_vv
    mp = [[r0 * p[0][j] + r1 * p[1][j] + r2 * p[2][j] for j in range(3)] for r0, r1, r2 in m]
    tv = [[q0 * r0 + q1 * r1 + q2 * r2 for r0, r1, r2 in m] for q0, q1, q2 in mp]
    g = bg
    return (*pos, *quat, *pose, *vel, w[0], -w[1], -w[2],
            *tv[0], *_ZEROS3, *tv[1], *_ZEROS3, *tv[2], *_ZEROS3,
            *_ZEROS3, *g[0], *_ZEROS3, *g[1], *_ZEROS3, *g[2])


class OdometryValues:
    """
    The Odometry values of one epoch at a time, in scalar code (the node's per-sample path).

    `values` gives the 85 values of one solution.  What depends on the covariance alone is
    kept while ``P`` stays the same object (`InsEngine.covariance` with ``copy=False``).
    """

    def __init__(self, idx, datum):
        self.idx = idx
        self.frame = enu_frame(*datum)
        self._P = None

    def values(self, pva, w, P):
        """Return the 85 values, a tuple of floats, of the solution ``pva``, ``w``, ``P``."""
        if P is not self._P:
            self._P = P
            pose, p_vv, bg = covariance_blocks(P, self.idx, pva[PVA_QUAT])
            self._cov = (pose.tolist(), p_vv.tolist(), bg.tolist())
        return _odometry_columns(pva, w, *self._cov, self.frame, math.sin, math.cos)


def odometry_rows(pva, w_comp, P_stack, p_index, idx, datum):
    """
    Compute the Odometry values (`ODOM_VALUES`) of many epochs at once, (N, 85).

    The same formulas as `OdometryValues`, on columns (the replay's batches for
    `cdr.OdometryEncoder.encode_many`).  ``pva`` (N, 10): lat, lon, h, vel_ned, quat_nb per
    epoch (the engine's PVA tuples); ``w_comp`` (N, 3): compensated angular rate, FRD;
    ``P_stack``: the M distinct covariances (n, n), ``p_index`` (N,): which one each epoch
    carries (with MOUNT states the rotation block is the vehicle's, `covariance_blocks`,
    at the attitude of the first epoch carrying it).  The twist covariance comes from the
    velocity block only; its angular part is the gyro-bias block (white sensor noise
    averaged over the output interval is not included).
    """
    p_index = np.asarray(p_index)
    pva = np.asarray(pva, dtype=float)
    # each covariance with the attitude of the first epoch carrying it
    first = {int(j): k for k, j in reversed(list(enumerate(p_index.tolist())))}
    blocks = [covariance_blocks(np.asarray(P, dtype=float), idx,
                                pva[first[i], PVA_QUAT] if i in first else None)
              for i, P in enumerate(P_stack)]
    pose = np.array([b[0] for b in blocks])[p_index]
    p_vv = np.array([b[1] for b in blocks])[p_index]
    bg = np.array([b[2] for b in blocks])[p_index]
    return rows_from_blocks(pva, w_comp, datum, pose, p_vv, bg)


def rows_from_blocks(pva, w, datum, pose=None, p_vv=None, bg=None):
    """
    Compute the Odometry values (`ODOM_VALUES`) of many epochs from covariance blocks, (N, 85).

    ``pva`` (N, 10) and ``w`` (N, 3, FRD) as in `odometry_rows`; ``pose`` (N, 36), ``p_vv``
    and ``bg`` (N, 3, 3) as `covariance_blocks` gives them; None: zero (an exact solution,
    the simulator's ground truth).
    """
    pva = np.asarray(pva, dtype=float)
    n = len(pva)
    zeros = np.zeros((n, 3, 3))
    pose = np.zeros((n, 36)) if pose is None else pose
    cols = _odometry_columns(pva.T, np.asarray(w, dtype=float).T, pose.T,
                             (zeros if p_vv is None else p_vv).transpose(1, 2, 0),
                             (zeros if bg is None else bg).transpose(1, 2, 0),
                             enu_frame(*datum), np.sin, np.cos)
    out = np.empty((n, 85))
    for j, col in enumerate(cols):
        out[:, j] = col
    return out
