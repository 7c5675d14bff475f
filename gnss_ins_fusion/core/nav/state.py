"""
The error-state layout (declared once, as named slices) and the navigation state.

Error state, error = estimate - truth [Shin Sec. 2.3]:

    POS    3  position error in NED [m]: ((R_M+h) dlat, (R_N+h) cos(lat) dlon, -dh)
    VEL    3  velocity error in NED [m/s]
    ATT    3  phi-angle attitude error in n [rad]: mat_nb_est = (I - [phi x]) mat_nb
    BG     3  gyro bias error [rad/s]
    BA     3  accelerometer bias error [m/s^2]
    SG     3  gyro scale-factor error [-]              (option ``scale_factors``)
    SA     3  accelerometer scale-factor error [-]     (option ``scale_factors``)
    LEVER  3  GNSS antenna lever-arm error, FRD [m]    (option ``lever_arm``)
    CLK    2  receiver clock bias [m] and drift [m/s]  (option ``clock``)
    ISB    k  inter-system biases [m], one per extra constellation (option ``n_isb``)
    MOUNT  2|3 IMU-to-vehicle mounting error [rad], vehicle frame (option ``mounting``):
              mat_vb_est = (I - [m x]) mat_vb, m = (0, pitch, yaw) with 2 states,
              (roll, pitch, yaw) with 3 (`MOUNT_AXES`)
    ODOSF  1  wheel-odometry scale-factor error [-] (option ``odo_scale``): the odometer
              reads (1 + k) times the forward speed at the wheel [Groves 2nd ed. Sec. 16.3]
    TOFF   1  IMU-GNSS time offset left after the one in force [s] (option ``time_offset``):
              a GNSS measurement stamped t (on the IMU clock) holds the antenna at
              t + offset (`gnss_ins_fusion.core.aiding.gnss`), like a receiver clock state
    GPOS   3  the time-correlated part of the GNSS position fix error, NED [m] (option
              ``fix_error``): a first-order Gauss-Markov process per axis; estimate minus
              truth like every other state (`gnss_ins_fusion.core.filter.fix_error`)

Sensor model for the options: measured = (1 + s) * true + b + noise, per axis.

The vehicle frame v (FRD: x along the direction of travel, z down through the floor) is where
the vehicle constraints hold (`gnss_ins_fusion.core.aiding.vehicle`); ``mat_vb`` rotates the
body (IMU) frame into it, ``v_v = mat_vb v_b``; its Euler angles are the IMU's roll, pitch
and yaw in the vehicle frame.
"""

import dataclasses
import math

from gnss_ins_fusion.core.nav import earth
from gnss_ins_fusion.core.nav.attitude import (quat_mult, quat_normalize, quat_to_mat,
                                               rotvec_to_quat)
import numpy as np


@dataclasses.dataclass(frozen=True)
class StateIndex:
    """Named slices of the error state. An option that is off has the slice ``None``."""

    POS: slice
    VEL: slice
    ATT: slice
    BG: slice
    BA: slice
    SG: slice = None
    SA: slice = None
    LEVER: slice = None
    CLK: slice = None
    ISB: slice = None
    MOUNT: slice = None
    ODOSF: slice = None
    TOFF: slice = None
    GPOS: slice = None
    dim: int = 15

    @staticmethod
    def build(scale_factors=False, lever_arm=False, clock=False, n_isb=0, mounting=0,
              time_offset=False, odo_scale=False, fix_error=False):
        """Lay out the error state for the chosen options, in the order of the table above."""
        blocks = [('POS', 3), ('VEL', 3), ('ATT', 3), ('BG', 3), ('BA', 3)]
        if scale_factors:
            blocks += [('SG', 3), ('SA', 3)]
        if lever_arm:
            blocks.append(('LEVER', 3))
        if clock:
            blocks.append(('CLK', 2))
        if n_isb:
            if not clock:
                raise ValueError('inter-system bias states need the clock states')
            blocks.append(('ISB', int(n_isb)))
        if mounting:
            if mounting not in (2, 3):
                raise ValueError('mounting states: 2 (pitch, yaw) or 3 (roll, pitch, yaw)')
            blocks.append(('MOUNT', int(mounting)))
        if odo_scale:
            blocks.append(('ODOSF', 1))
        if time_offset:
            blocks.append(('TOFF', 1))
        if fix_error:
            blocks.append(('GPOS', 3))
        slices = {}
        start = 0
        for name, size in blocks:
            slices[name] = slice(start, start + size)
            start += size
        return StateIndex(dim=start, **slices)

    def names(self):
        """Human-readable name of every error-state element, in order."""
        out = []
        for field in dataclasses.fields(self):
            sl = getattr(self, field.name)
            if isinstance(sl, slice):
                out += [f'{field.name}{k}' for k in range(sl.stop - sl.start)]
        return out

    def mount_axes(self):
        """Vehicle-frame axes (0 roll, 1 pitch, 2 yaw) of the MOUNT elements, () without."""
        return MOUNT_AXES.get(0 if self.MOUNT is None else self.MOUNT.stop - self.MOUNT.start)


# the vehicle-frame rotation axis of each mounting error element, by the number of states
MOUNT_AXES = {0: (), 2: (1, 2), 3: (0, 1, 2)}


def pad_covariance(P, dim):
    """
    Return the n x n ``P`` (n <= ``dim``) as the top-left block of a ``dim`` x ``dim`` matrix.

    The blocks a start adds after the ones ``P`` has (`StateIndex`: optional blocks come
    last) start at zero: each part sets its own.  ``P`` itself when it is that size already.
    """
    n = P.shape[0]
    if n >= dim:
        return P
    big = np.zeros((dim, dim))
    big[:n, :n] = P
    return big


def mount_vector(dx, idx):
    """Return the mounting error (3,) in the vehicle frame from the error state (zeros without)."""
    m = np.zeros(3)
    if idx.MOUNT is not None:
        m[list(idx.mount_axes())] = dx[idx.MOUNT]
    return m


@dataclasses.dataclass
class NavState:
    """
    Whole-state navigation solution (the 'nominal' state the error state corrects).

    lat, lon [rad], h [m] above the ellipsoid; vel_ned [m/s]; quat_nb [w, x, y, z] (FRD to
    NED); sensor errors in SI; lever_arm is the GNSS antenna position in the body frame (FRD)
    relative to the IMU [m]; clock bias [m] and drift [m/s]; quat_vb the body (IMU) to
    vehicle-frame mounting rotation [w, x, y, z] (identity: IMU along the vehicle axes);
    time_offset the IMU-GNSS time offset left after the one in force [s] (``TOFF``);
    odo_scale the wheel-odometry scale-factor error k [-] (``ODOSF``);
    fix_error the correlated GNSS position fix error estimate, NED [m] (``GPOS``);
    accel_ned the engine's low-passed acceleration dv/dt in NED [m/s^2], or None (then the
    models take C_b^n f_ib_b + g - Coriolis).
    omega_ib_b and f_ib_b are the
    latest compensated angular rate [rad/s] and specific force [m/s^2] (for lever-arm and
    constraint models).
    """

    t: float
    lat: float
    lon: float
    h: float
    vel_ned: np.ndarray
    quat_nb: np.ndarray
    gyro_bias: np.ndarray = dataclasses.field(default_factory=lambda: np.zeros(3))
    accel_bias: np.ndarray = dataclasses.field(default_factory=lambda: np.zeros(3))
    gyro_scale: np.ndarray = dataclasses.field(default_factory=lambda: np.zeros(3))
    accel_scale: np.ndarray = dataclasses.field(default_factory=lambda: np.zeros(3))
    lever_arm: np.ndarray = dataclasses.field(default_factory=lambda: np.zeros(3))
    clock_bias: float = 0.0
    clock_drift: float = 0.0
    isb: np.ndarray = dataclasses.field(default_factory=lambda: np.zeros(0))
    quat_vb: np.ndarray = dataclasses.field(
        default_factory=lambda: np.array([1.0, 0.0, 0.0, 0.0]))
    omega_ib_b: np.ndarray = dataclasses.field(default_factory=lambda: np.zeros(3))
    f_ib_b: np.ndarray = dataclasses.field(default_factory=lambda: np.zeros(3))
    time_offset: float = 0.0
    accel_ned: np.ndarray = None
    odo_scale: float = 0.0
    fix_error: np.ndarray = dataclasses.field(default_factory=lambda: np.zeros(3))

    @property
    def mat_nb(self):
        """Rotation matrix FRD body to NED."""
        return quat_to_mat(self.quat_nb)

    @property
    def mat_vb(self):
        """Rotation matrix body (IMU) to vehicle frame."""
        return quat_to_mat(self.quat_vb)

    def copy(self):
        """Return a deep copy, arrays included."""
        return dataclasses.replace(
            self, **{f.name: np.array(getattr(self, f.name), dtype=float)
                     for f in dataclasses.fields(self)
                     if isinstance(getattr(self, f.name), np.ndarray)})


def _apply(nav, dx, idx, sign):
    """Return nav with the error dx added (sign=+1: estimate from truth) or removed (sign=-1)."""
    dx = np.asarray(dx, dtype=float)
    out = nav.copy()
    r_m, r_n = earth.radii(nav.lat)
    d_pos = dx[idx.POS]
    # dN = (R_M+h) dlat, dE = (R_N+h) cos(lat) dlon, dD = -dh  [Groves eq. 2.119]
    out.lat = nav.lat + sign * d_pos[0] / (r_m + nav.h)
    out.lon = nav.lon + sign * d_pos[1] / ((r_n + nav.h) * math.cos(nav.lat))
    out.h = nav.h - sign * d_pos[2]
    out.vel_ned = nav.vel_ned + sign * dx[idx.VEL]
    # mat_nb_est = exp(-[phi x]) mat_nb_true  ->  quat_est = quat(-phi) * quat_true
    out.quat_nb = quat_normalize(quat_mult(rotvec_to_quat(-sign * dx[idx.ATT]), nav.quat_nb))
    out.gyro_bias = nav.gyro_bias + sign * dx[idx.BG]
    out.accel_bias = nav.accel_bias + sign * dx[idx.BA]
    if idx.SG is not None:
        out.gyro_scale = nav.gyro_scale + sign * dx[idx.SG]
        out.accel_scale = nav.accel_scale + sign * dx[idx.SA]
    if idx.LEVER is not None:
        out.lever_arm = nav.lever_arm + sign * dx[idx.LEVER]
    if idx.CLK is not None:
        out.clock_bias = nav.clock_bias + sign * dx[idx.CLK][0]
        out.clock_drift = nav.clock_drift + sign * dx[idx.CLK][1]
    if idx.ISB is not None:
        out.isb = nav.isb + sign * dx[idx.ISB]
    if idx.MOUNT is not None:
        # mat_vb_est = exp(-[m x]) mat_vb_true, as the attitude
        out.quat_vb = quat_normalize(quat_mult(rotvec_to_quat(-sign * mount_vector(dx, idx)),
                                               nav.quat_vb))
    if idx.ODOSF is not None:
        out.odo_scale = nav.odo_scale + sign * float(dx[idx.ODOSF.start])
    if idx.TOFF is not None:
        out.time_offset = nav.time_offset + sign * float(dx[idx.TOFF.start])
    if idx.GPOS is not None:
        out.fix_error = nav.fix_error + sign * dx[idx.GPOS]
    return out


def perturb(nav_true, dx, idx):
    """Return the estimate whose error relative to ``nav_true`` is ``dx`` (tests, Jacobians)."""
    return _apply(nav_true, dx, idx, +1.0)


def correct(nav_est, dx, idx):
    """Closed-loop correction: remove the estimated error ``dx`` from ``nav_est``."""
    return _apply(nav_est, dx, idx, -1.0)


def error_between(nav_est, nav_true, idx):
    """Error state (estimate - truth) between two navigation states, for NEES and tests."""
    dx = np.zeros(idx.dim)
    r_m, r_n = earth.radii(nav_true.lat)
    dx[idx.POS] = [(nav_est.lat - nav_true.lat) * (r_m + nav_true.h),
                   (nav_est.lon - nav_true.lon) * (r_n + nav_true.h) * math.cos(nav_true.lat),
                   -(nav_est.h - nav_true.h)]
    dx[idx.VEL] = nav_est.vel_ned - nav_true.vel_ned
    # I - [phi x] = mat_est mat_true^T  ->  phi from the skew part (small-angle, exact enough)
    m = quat_to_mat(nav_est.quat_nb) @ quat_to_mat(nav_true.quat_nb).T
    dx[idx.ATT] = 0.5 * np.array([m[1, 2] - m[2, 1], m[2, 0] - m[0, 2], m[0, 1] - m[1, 0]])
    dx[idx.BG] = nav_est.gyro_bias - nav_true.gyro_bias
    dx[idx.BA] = nav_est.accel_bias - nav_true.accel_bias
    if idx.SG is not None:
        dx[idx.SG] = nav_est.gyro_scale - nav_true.gyro_scale
        dx[idx.SA] = nav_est.accel_scale - nav_true.accel_scale
    if idx.LEVER is not None:
        dx[idx.LEVER] = nav_est.lever_arm - nav_true.lever_arm
    if idx.CLK is not None:
        dx[idx.CLK] = [nav_est.clock_bias - nav_true.clock_bias,
                       nav_est.clock_drift - nav_true.clock_drift]
    if idx.ISB is not None:
        dx[idx.ISB] = nav_est.isb - nav_true.isb
    if idx.MOUNT is not None:
        m = quat_to_mat(nav_est.quat_vb) @ quat_to_mat(nav_true.quat_vb).T
        mv = 0.5 * np.array([m[1, 2] - m[2, 1], m[2, 0] - m[0, 2], m[0, 1] - m[1, 0]])
        dx[idx.MOUNT] = mv[list(idx.mount_axes())]
    if idx.ODOSF is not None:
        dx[idx.ODOSF.start] = nav_est.odo_scale - nav_true.odo_scale
    if idx.TOFF is not None:
        dx[idx.TOFF.start] = nav_est.time_offset - nav_true.time_offset
    if idx.GPOS is not None:
        dx[idx.GPOS] = nav_est.fix_error - nav_true.fix_error
    return dx
