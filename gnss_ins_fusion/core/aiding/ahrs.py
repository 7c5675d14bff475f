"""
Attitude aiding from an AHRS orientation (full attitude or heading only).

The measured orientation is ``quat_nb`` (FRD body to NED, [w, x, y, z]) already converted
at the ROS edge (`gnss_ins_fusion.core.nav.frames.quat_enu_flu_to_nb`) and referenced to true
north (see `apply_declination`).

Measurement error convention: the AHRS attitude error is a phi-angle in n exactly like the
state's, ``mat_nb_meas = (I - [psi x]) mat_nb_true``, and ``cov_att`` is the covariance of psi
[rad^2] (rotations about the fixed NED axes, which is what REP-145 prescribes for
``orientation_covariance`` once permuted from ENU to NED).

Derivations (error = estimate - truth, ``mat_nb_est = exp(-[phi x]) mat_nb_true``):

Full attitude
    z = -Log(C_est C_meas^T) [rad].  With C_meas = C_true, C_est C_meas^T = exp(-[phi x]),
    so z = phi and H_ATT = I.  For a nonzero residual z0 the exact linearisation follows
    from the BCH formula exp(d^) exp(b^) = exp((b + J_l^-1(b) d)^) [Barfoot, State
    Estimation for Robotics, 2017, Sec. 7.1]
    with b = -z0, d = -phi:  H_ATT = J_l^-1(-z0), which is I + O(|z0|).
Heading only
    yaw = atan2(C[1,0], C[0,0]) [Groves eq. 2.23]; dC = -[phi x] C gives
    dC[:,0] = c0 x phi, hence
    H_ATT = (C00 C20, C10 C20, -(C00^2 + C10^2)) / (C00^2 + C10^2)
          = (-cos(yaw) tan(pitch), -sin(yaw) tan(pitch), -1).
"""

import math

from gnss_ins_fusion.core.filter.measurement import Measurement
from gnss_ins_fusion.core.nav.attitude import (mat_to_rotvec, quat_mult, quat_normalize,
                                               quat_to_mat, skew, wrap_angle)
import numpy as np

# Smallest cos^2(pitch) used in the heading Jacobian (pitch within ~0.06 deg of +-90 deg).
_MIN_COS2_PITCH = 1e-6


def apply_declination(quat_nb, declination_rad, yaw_offset_rad=0.0):
    """
    Re-reference a magnetic-north orientation to true north.

    Parameters
    ----------
    quat_nb : array_like, shape (4,)
        Orientation FRD -> NED whose north axis is magnetic north, [w, x, y, z].
    declination_rad : float
        Magnetic declination [rad], positive when magnetic north lies east of true north
        (the WMM sign convention).
    yaw_offset_rad : float, optional
        Extra heading offset [rad] added the same way (e.g. a calibrated AHRS yaw bias).

    Returns
    -------
    ndarray, shape (4,)
        ``quat_z(dec + offset) * quat_nb``: yaw_true = yaw_mag + dec + offset, roll and pitch
        unchanged (a rotation of the navigation frame about Down) [Groves Sec. 6.1].

    """
    a = 0.5 * (float(declination_rad) + float(yaw_offset_rad))
    q_z = np.array([math.cos(a), 0.0, 0.0, math.sin(a)])
    return quat_normalize(quat_mult(q_z, quat_normalize(quat_nb)))


def inv_left_jacobian_so3(theta):
    """
    Inverse left Jacobian of SO(3), (3, 3) [Barfoot 2017, Sec. 7.1].

    J_l^-1(t) = I - [t x]/2 + (1/|t|^2 - (1 + cos|t|) / (2 |t| sin|t|)) [t x]^2,
    with the series 1/12 + |t|^2/720 of the last coefficient for small angles.
    """
    theta = np.asarray(theta, dtype=float)
    ang2 = float(theta @ theta)
    tx = skew(theta)
    if ang2 < 1e-6:
        coef = 1.0 / 12.0 + ang2 / 720.0
    else:
        ang = math.sqrt(ang2)
        coef = 1.0 / ang2 - (1.0 + math.cos(ang)) / (2.0 * ang * math.sin(ang))
    return np.eye(3) - 0.5 * tx + coef * (tx @ tx)


def heading_jacobian(mat_nb):
    """Return d yaw / d phi, shape (3,), for yaw = atan2(C[1,0], C[0,0]) (module docstring)."""
    c00, c10, c20 = mat_nb[0, 0], mat_nb[1, 0], mat_nb[2, 0]
    den = max(c00 * c00 + c10 * c10, _MIN_COS2_PITCH)
    return np.array([c00 * c20 / den, c10 * c20 / den, -1.0])


class AttitudeAiding(Measurement):
    """
    AHRS orientation as an attitude (3 dof) or heading (1 dof) measurement.

    Parameters
    ----------
    time : float
        Time of validity [s].
    quat_nb_meas : array_like, shape (4,)
        Measured orientation FRD -> NED (true north), [w, x, y, z].
    cov_att : array_like, shape (3, 3) (or (3,) diagonal, or scalar)
        Covariance of the measurement's phi-angle error in n [rad^2].  With
        ``heading_only`` a scalar is taken as the yaw variance directly; a matrix is mapped
        to yaw by R = h cov h^T with h the heading Jacobian at the measured attitude.
    heading_only : bool
        Use only the yaw angle (roll/pitch of the AHRS ignored).

    Notes
    -----
    Full: z = -Log(C_est C_meas^T) (3,), H_ATT = J_l^-1(-z) (= I for small z).
    Heading: z = wrap(yaw_est - yaw_meas) (1,), H_ATT = heading_jacobian(C_est).

    """

    def __init__(self, time, quat_nb_meas, cov_att, heading_only=False):
        super().__init__(time)
        self.quat_nb_meas = quat_normalize(np.asarray(quat_nb_meas, dtype=float))
        self.heading_only = bool(heading_only)
        self.kind = 'heading' if self.heading_only else 'attitude'
        mat_meas = quat_to_mat(self.quat_nb_meas)
        self._mat_meas = mat_meas
        self.yaw_meas = math.atan2(mat_meas[1, 0], mat_meas[0, 0])
        cov = np.asarray(cov_att, dtype=float)
        if cov.ndim == 0:
            self.cov_att = float(cov) * np.eye(3)
            var_yaw = float(cov)
        else:
            if cov.shape == (3,):
                cov = np.diag(cov)
            if cov.shape != (3, 3):
                raise ValueError(f'cov_att must be (3, 3), (3,) or a scalar, got {cov.shape}')
            self.cov_att = 0.5 * (cov + cov.T)
            h_m = heading_jacobian(mat_meas)
            var_yaw = float(h_m @ self.cov_att @ h_m)
        self._r_heading = np.array([[var_yaw]])

    def model(self, nav, idx):
        """Return (z, H, R): (3,), (3, dim), (3, 3) or, heading only, (1,), (1, dim), (1, 1)."""
        mat_est = nav.mat_nb
        if self.heading_only:
            yaw_est = math.atan2(mat_est[1, 0], mat_est[0, 0])
            z = np.array([float(wrap_angle(yaw_est - self.yaw_meas))])
            H = np.zeros((1, idx.dim))
            # d yaw = H_ATT phi from dC = -[phi x] C  [Groves eq. 2.23 differentiated]
            H[0, idx.ATT] = heading_jacobian(mat_est)
            return z, H, self._r_heading.copy()
        # C_est C_meas^T = exp(-[z x])  ->  z = -Log(.)  (= phi when C_meas = C_true)
        z = -mat_to_rotvec(mat_est @ self._mat_meas.T)
        H = np.zeros((3, idx.dim))
        # exp(-phi^) exp(-z0^) = exp(-(z0 + J_l^-1(-z0) phi)^)  [Barfoot Sec. 7.1]
        H[:, idx.ATT] = inv_left_jacobian_so3(-z)
        return z, H, self.cov_att.copy()


def ahrs_aiding(time, quat_nb, cov_att, cfg):
    """
    Build an `AttitudeAiding` from an IMU driver's own orientation, or return (None, reason).

    ``quat_nb`` is the driver's orientation already converted to FRD -> NED (magnetic north
    when the AHRS uses a magnetometer) and ``cov_att`` its 3x3 covariance [rad^2] (roll, pitch,
    yaw about the NED axes, as sensor_msgs/Imu documents it in its own frame).  The
    orientation is used only when the covariance says it is valid: finite, positive on the
    diagonal, not flagged unknown (``cov[0, 0] == -1`` per the message definition) and with a
    sigma below ``cfg.ahrs_max_sigma`` on the axes used.  Declination and the yaw offset are
    applied here (`apply_declination`).
    """
    cov = np.asarray(cov_att, dtype=float).reshape(3, 3)
    if cov[0, 0] == -1.0:
        return None, 'orientation unknown (covariance[0] = -1)'
    if not (np.all(np.isfinite(cov)) and np.all(np.isfinite(quat_nb))):
        return None, 'orientation or covariance not finite'
    d = np.diag(cov)
    used = d[2:] if cfg.ahrs_heading_only else d
    if np.any(used <= 0.0):
        return None, 'orientation covariance not positive'
    if np.any(np.sqrt(used) > cfg.ahrs_max_sigma):
        return None, 'orientation sigma above ahrs.max_sigma_deg'
    q = apply_declination(quat_nb, cfg.ahrs_declination, cfg.ahrs_yaw_offset)
    return AttitudeAiding(time, q, cov, heading_only=cfg.ahrs_heading_only), ''
