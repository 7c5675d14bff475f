"""
Loosely coupled GNSS aiding: antenna position and velocity fixes with lever-arm handling.

Both models follow `gnss_ins_fusion.core.filter.measurement`: ``z = h(x_est) - z_measured`` in NED
and ``H = dz / d(error state)`` for the error dx = estimate - truth, with the phi-angle
attitude error ``mat_nb_est = (I - [phi x]) mat_nb_true``.

Lever arm
    ``l^b`` is the antenna position relative to the IMU in the body frame (FRD) [m].  Which
    value is used (the first rule that applies wins):

    1. the layout has a LEVER slice (lever arm estimated): ``nav.lever_arm``, in the body
       frame, and H gets the LEVER block;
    2. the measurement was built with ``lever_arm``: that value (fixed, no LEVER block);
    3. otherwise ``nav.lever_arm`` (the configured arm the filter keeps in the state).

    The fixed arm of rules 2 and 3 is the configured ``gnss.lever_arm``, which a user
    measures on the vehicle: it is given in the vehicle frame v (FRD, `core.nav.state`) and
    turned into the body frame by the mounting estimate, l^b = C_v^b^T l^v (``mat_vb.T``).
    With mat_vb_est = (I - [m x]) mat_vb, l^b_est = l^b - [l^b x] mat_vb^T m, so each model
    gets H_MOUNT = -(dz/dl^b) [l^b x] mat_vb^T (the MOUNT states, when laid out): the
    mounting's uncertainty enters the antenna's (10 deg of an unknown pitch move a 1.84 m
    arm by 0.32 m).  With an identity mounting l^b = l^v, as before.

Gyro compensation
    The rate-dependent terms use ``nav.omega_ib_b``, the compensated rate of the estimate.
    With the sensor model of `gnss_ins_fusion.core.nav.state` (raw = (1 + s) true + b) the
    compensation is ``omega = (raw - b_g) / (1 + s_g)``, hence
    ``d omega / d(dBG) = -diag(1 / (1 + s_g))`` and ``d omega / d(dSG) = -diag(omega / (1 + s_g))``
    (both exact for that form, -I and -diag(omega) to first order).

Time offset (the ``TOFF`` state, when laid out)
    A measurement stamped t (on the IMU clock, after the offset in force) holds the antenna
    at t + tau, tau = ``nav.time_offset`` the offset left.  To first order in tau (second
    for the position), like a receiver clock state [Li & Mourikis 2014, online temporal
    calibration]:
        position  h = r_ant(t) + v_ant tau,   H_TOFF = v_ant (NED) [m/s]  (+ a tau^2 / 2)
        velocity  h = v_ant(t) + a tau,       H_TOFF = a = C_b^n f^b + g^n - (2 w_ie + w_en) x v
    The position rows take tau times the velocity model's H for their v_ant tau term.  The
    engine gives a low-passed (0.2 s) acceleration, ``nav.accel_ned``: one sample's specific
    force carries the vibration, which the INS velocity integrates too, and that
    correlation of H with z biased the offset by -0.05 s in simulation.  Without it the
    models take a from the specific force, with its attitude and velocity terms in H
    (tau [(C_b^n f^b) x], tau^2 / 2 for the position).  The antenna's own rotation terms in a
    (omega^2 l, below 0.1 m/s^2 for a car) and a's dependence on the sensor errors are left
    out.

Correlated fix error (the ``GPOS`` states, when laid out, `core.filter.fix_error`)
    A fix whose ``fix_error_share`` s > 0 (set by the engine) measures the antenna plus the
    slow error b: h = r_ant + b_est, H_GPOS = I, R = w R_reported (w: ``fix_error_white``).
"""

import math

from gnss_ins_fusion.core.filter.measurement import EYE3, Measurement, neg_diag3
from gnss_ins_fusion.core.nav import earth
from gnss_ins_fusion.core.nav.attitude import cross3, skew, wrap_angle_float
import numpy as np


def _cov3(cov, name):
    """Return a (3, 3) covariance from a (3, 3) matrix, a (3,) diagonal or a scalar variance."""
    cov = np.asarray(cov, dtype=float)
    if cov.ndim == 0:
        return float(cov) * np.eye(3)
    if cov.shape == (3,):
        return np.diag(cov)
    if cov.shape != (3, 3):
        raise ValueError(f'{name} must be (3, 3), (3,) or a scalar, got {cov.shape}')
    return 0.5 * (cov + cov.T)


def _cov_problem(cov):
    """Empty for a finite, positive definite 3x3 covariance, else what is wrong with it."""
    (a, b, c), (b1, d, e), (c2, e2, f) = cov.tolist()
    x = a + b + c + b1 + d + e + c2 + e2 + f
    if x - x != 0.0 and not all(map(math.isfinite, (a, b, c, b1, d, e, c2, e2, f))):
        # (a finite sum: every element finite; else the elementwise test, for an overflow)
        return 'non-finite covariance'
    # Sylvester's criterion on the symmetric 3x3: every leading principal minor positive
    # (scalar code: an eigenvalue call cost 9 % of the engine at 10 Hz GNSS)
    if not (a > 0.0 and a * d - b * b > 0.0
            and a * (d * f - e * e) - b * (b * f - c * e) + c * (b * e - c * d) > 0.0):
        return 'covariance not positive definite'
    return ''


def select_lever_arm(nav, idx, lever_arm):
    """Lever arm [m] in the body frame (FRD) by the rule in the module docstring, (3,)."""
    if idx.LEVER is not None:
        return np.asarray(nav.lever_arm, dtype=float)
    arm = np.asarray(nav.lever_arm if lever_arm is None else lever_arm, dtype=float)
    if abs(nav.quat_vb[0]) >= 1.0 - 1e-12 or not any(arm.tolist()):
        return arm                  # identity mounting (the common case)
    # given in the vehicle frame: l^b = C_v^b^T l^v
    return nav.mat_vb.T @ arm


def add_mount_lever_jacobian(H, nav, idx, lever, d_lever):
    """
    Add the MOUNT block of a fixed vehicle-frame arm: H_MOUNT += -d_lever [l^b x] mat_vb^T.

    ``lever`` is the body-frame arm in use (`select_lever_arm`), ``d_lever`` (3, 3) the
    model's derivative w.r.t. it (module docstring, Lever arm).  No-op without MOUNT states,
    with the LEVER states (an arm of the body) or a zero arm.
    """
    if idx.MOUNT is None or idx.LEVER is not None or not any(lever.tolist()):
        return
    blk = -d_lever @ skew(lever) @ nav.mat_vb.T
    H[:, idx.MOUNT] += blk[:, list(idx.mount_axes())]


def gyro_rate_jacobians(nav):
    """
    Return the derivatives of the compensated rate nav.omega_ib_b w.r.t. the BG and SG errors.

    Returns
    -------
    d_bg, d_sg : ndarray, shape (3, 3)
        ``d omega / d(dBG) = -diag(1/(1+s_g))`` [-] and
        ``d omega / d(dSG) = -diag(omega/(1+s_g))`` [rad/s] for omega = (raw - b_g)/(1 + s_g).

    """
    inv = [1.0 / (1.0 + s) for s in np.asarray(nav.gyro_scale, dtype=float).tolist()]
    w = [o * i for o, i in zip(np.asarray(nav.omega_ib_b, dtype=float).tolist(), inv)]
    return neg_diag3(inv), neg_diag3(w)     # (as floats: the same values)


def transport_rate_vel_jacobian(lat, h):
    """Return d omega_en_n / d v_ned [1/m], the linear map of [Groves eq. 5.44]."""
    r_m, r_n = earth.radii(lat)
    return np.array([[0.0, 1.0 / (r_n + h), 0.0],
                     [-1.0 / (r_m + h), 0.0, 0.0],
                     [0.0, -math.tan(lat) / (r_n + h), 0.0]])


def antenna_lla(nav, lever_arm):
    """
    Geodetic position (lat, lon [rad], h [m]) of the point ``lever_arm`` (FRD, m).

    r_ant = r_imu + C_b^n l^b, the NED offset mapped to curvilinear coordinates with the radii
    of curvature at the IMU [Groves eq. 2.119, Sec. 14.2].
    """
    d_ned = nav.mat_nb @ np.asarray(lever_arm, dtype=float)
    r_m, r_n = earth.radii(nav.lat)
    lat = nav.lat + d_ned[0] / (r_m + nav.h)
    lon = nav.lon + d_ned[1] / ((r_n + nav.h) * math.cos(nav.lat))
    return lat, lon, nav.h - d_ned[2]


def antenna_velocity(nav, lever_arm):
    """
    Earth-referenced velocity of the antenna at ``lever_arm`` (FRD, m), resolved in NED.

    r_ea^e = r_eb^e + C_b^e l^b differentiated in the ECEF frame, where a GNSS receiver
    measures velocity: d C_b^e / dt = C_b^e [omega_eb^b x], omega_eb^b = omega_ib^b -
    C_n^b omega_ie^n, hence, resolved in NED [Groves 2013, Sec. 14.2.1, the lever-arm
    velocity; Shin 2005, Sec. 4.1]:

        v_ant = v + C_b^n (omega_ib^b x l) - omega_ie^n x (C_b^n l)

    Only the Earth rate enters: the transport rate omega_en turns the NED axes, not the
    antenna relative to the Earth (test_aiding_gnss checks this against a finite
    difference of the antenna position on a simulated drive).  Returns (v_ant, C_b^n l,
    C_b^n (omega x l), omega_ib^b, omega_ie^n) for the Jacobians.
    """
    c_nb = nav.mat_nb
    lever = np.asarray(lever_arm, dtype=float)
    omega = np.asarray(nav.omega_ib_b, dtype=float)
    w_ie = earth.earth_rate_ned(nav.lat)
    c_l = c_nb @ lever
    c_wl = c_nb @ cross3(omega, lever)
    return np.asarray(nav.vel_ned, dtype=float) + c_wl - cross3(w_ie, c_l), c_l, c_wl, omega, w_ie


def antenna_velocity_jacobian(nav, idx, lever):
    """
    Return (v_ant (3,), H (3, idx.dim)): `antenna_velocity` and its error-state Jacobian.

    H blocks VEL, ATT, BG, SG (when present), LEVER (when estimated); no time-offset terms.
    """
    H = np.zeros((3, idx.dim))
    H[:, idx.VEL] = EYE3
    if idx.LEVER is None and not any(lever.tolist()):
        # antenna at the IMU: v_ant = v (the common case, and a hot path)
        return np.array(nav.vel_ned, dtype=float), H
    v_ant, c_l, c_wl, omega, w_ie = antenna_velocity(nav, lever)
    c_nb = nav.mat_nb
    # C_est a = C a + (C a) x phi  ->  [(C (w x l)) x] - [w_ie x][(C l) x]
    H[:, idx.ATT] = skew(c_wl) - skew(w_ie) @ skew(c_l)
    # C (w x l) = -C [l x] w  and  d w / d(dBG), d w / d(dSG)
    d_bg, d_sg = gyro_rate_jacobians(nav)
    c_lx = c_nb @ skew(lever)
    H[:, idx.BG] = -c_lx @ d_bg
    if idx.SG is not None:
        H[:, idx.SG] = -c_lx @ d_sg
    if idx.LEVER is not None or idx.MOUNT is not None:
        # d/dl: C [w x] - [w_ie x] C
        d_lever = c_nb @ skew(omega) - skew(w_ie) @ c_nb
        if idx.LEVER is not None:
            H[:, idx.LEVER] = d_lever
        add_mount_lever_jacobian(H, nav, idx, lever, d_lever)
    return v_ant, H


def acceleration_ned(nav):
    """
    Return the Earth-referenced acceleration dv/dt in NED [m/s^2] of the navigation equation.

    ``nav.accel_ned`` when set (the engine's low-passed one), else
    dv/dt = C_b^n f^b + g^n - (2 omega_ie^n + omega_en^n) x v  [Groves eq. 5.54] with the
    compensated specific force ``nav.f_ib_b``.
    """
    if nav.accel_ned is not None:
        return np.asarray(nav.accel_ned, dtype=float)
    vel = np.asarray(nav.vel_ned, dtype=float)
    return (nav.mat_nb @ np.asarray(nav.f_ib_b, dtype=float)
            + earth.gravity_ned(nav.lat, nav.h) - cross3(_coriolis_rate(nav), vel))


def _coriolis_rate(nav):
    """2 omega_ie^n + omega_en^n [rad/s]."""
    return 2.0 * earth.earth_rate_ned(nav.lat) + earth.transport_rate_ned(nav.lat, nav.h,
                                                                          nav.vel_ned)


def _acceleration_jacobian(H, nav, idx, k):
    """
    Add k d(a)/dx to H for the acceleration from the specific force (not the low-passed one).

    C_est f = C f + (C f) x phi: d(a)/d(phi) = [(C f) x]; the Coriolis term's d/dv =
    -[(2 w_ie + w_en) x].
    """
    if nav.accel_ned is None and k:
        H[:, idx.ATT] += k * skew(nav.mat_nb @ nav.f_ib_b)
        H[:, idx.VEL] -= k * skew(_coriolis_rate(nav))


def _time_offset_rows(z, H, idx, dz, rate):
    """Add the time-offset terms (module docstring): z += dz, H_TOFF = ``rate`` = dh/dtau."""
    z += dz
    H[:, idx.TOFF.start] = rate
    return z


class GnssPosition(Measurement):
    """
    GNSS antenna position fix (loosely coupled).

    Parameters
    ----------
    time : float
        Time of validity [s].
    lat, lon : float
        Measured antenna latitude and longitude [rad].
    h : float
        Measured antenna height above the WGS-84 ellipsoid [m].
    cov_ned : array_like, shape (3, 3) (or (3,) diagonal, or scalar)
        Position noise covariance in NED [m^2].
    lever_arm : array_like, shape (3,), optional
        Fixed antenna lever arm, FRD [m]; see the module docstring for which arm is used.

    Notes
    -----
    z [m] (NED, predicted minus measured), evaluated with the radii at the estimate:
        z = ((R_M+h)(lat_p - lat_m), (R_N+h) cos(lat)(lon_p - lon_m), -(h_p - h_m))
    H: POS = I, ATT = [(C_b^n l) x], LEVER = C_b^n (when estimated) [Groves Sec. 14.2;
    Shin, lever-arm model]; TOFF = v_ant and VEL += tau I with the time-offset state;
    GPOS = I with the correlated fix error (module docstring).

    """

    kind = 'gnss_pos'
    absolute = True
    # share of cov_ned carried by the GPOS states (`core.filter.fix_error`); None: not set
    fix_error_share = None
    fix_error_white = None          # the white part's share w of cov_ned (None: 1 - s)

    def __init__(self, time, lat, lon, h, cov_ned, lever_arm=None):
        super().__init__(time)
        self.lat = float(lat)
        self.lon = float(lon)
        self.h = float(h)
        self.cov_ned = _cov3(cov_ned, 'cov_ned')
        self.lever_arm = None if lever_arm is None else np.asarray(lever_arm, dtype=float)

    def check(self):
        """
        Check the fix: a position on the Earth and a positive definite covariance.

        On the Earth: |lat| <= 90 deg, -10 km < h < 1000 km.
        """
        if not all(map(math.isfinite, (self.time, self.lat, self.lon, self.h))):
            return 'non-finite position'
        if abs(self.lat) > 0.5 * math.pi or abs(self.lon) > 2.0 * math.pi or \
                not -1e4 < self.h < 1e6:
            return 'position off the Earth'
        return _cov_problem(self.cov_ned)

    def reset_fix(self):
        """Return the fix itself."""
        return self

    def fix_lla(self):
        """(lat, lon, h) of the fix."""
        return self.lat, self.lon, self.h

    def model(self, nav, idx):
        """Return (z (3,), H (3, idx.dim), R (3, 3)); see the class notes."""
        lever = select_lever_arm(nav, idx, self.lever_arm)
        c_nb = nav.mat_nb
        c_l = c_nb @ lever
        r_m, r_n = earth.radii(nav.lat)
        # dN = (R_M+h) dlat, dE = (R_N+h) cos(lat) dlon, dD = -dh  [Groves eq. 2.119];
        # r_ant = r_imu + C_b^n l^b  [Groves Sec. 14.2]
        z = np.array([
            (r_m + nav.h) * (nav.lat - self.lat),
            (r_n + nav.h) * math.cos(nav.lat) * wrap_angle_float(nav.lon - self.lon),
            -(nav.h - self.h),
        ]) + c_l
        H = np.zeros((3, idx.dim))
        H[:, idx.POS] = EYE3
        # C_est l = (I - [phi x]) C l = C l + (C l) x phi  ->  H_ATT = [(C l) x]
        H[:, idx.ATT] = skew(c_l)
        if idx.LEVER is not None:
            H[:, idx.LEVER] = c_nb
        add_mount_lever_jacobian(H, nav, idx, lever, c_nb)
        if idx.TOFF is not None:
            # r(t + tau) = r + v_ant tau + a tau^2 / 2: dh/dtau = v_ant + a tau, and the
            # v_ant tau term's own Jacobian (tau times the velocity model's)
            tau = float(nav.time_offset)
            v_ant, H_v = antenna_velocity_jacobian(nav, idx, lever)
            acc = acceleration_ned(nav)
            H += tau * H_v
            _acceleration_jacobian(H, nav, idx, 0.5 * tau * tau)
            z = _time_offset_rows(z, H, idx, (v_ant + 0.5 * tau * acc) * tau,
                                  v_ant + tau * acc)
        share = self.fix_error_share
        if idx.GPOS is not None and share:
            # the fix's slow error b: h = r_ant + b_est, the white rest w R (w = 1 - s)
            z += nav.fix_error
            H[:, idx.GPOS] = EYE3
            w = self.fix_error_white
            return z, H, ((1.0 - share) if w is None else w) * self.cov_ned
        return z, H, self.cov_ned.copy()


class GnssVelocity(Measurement):
    """
    GNSS antenna velocity (Earth-relative, resolved in NED).

    Parameters
    ----------
    time : float
        Time of validity [s].
    vel_ned : array_like, shape (3,)
        Measured antenna velocity in NED [m/s].
    cov_ned : array_like, shape (3, 3) (or (3,) diagonal, or scalar)
        Velocity noise covariance in NED [m^2/s^2].
    lever_arm : array_like, shape (3,), optional
        Fixed antenna lever arm, FRD [m]; see the module docstring.

    Notes
    -----
    Predicted antenna velocity, Earth-referenced (`antenna_velocity`, the same model as the
    tightly coupled pseudorange rates):
        v_ant = v + C_b^n (omega_ib^b x l) - omega_ie^n x (C_b^n l)
    H blocks: VEL, ATT, BG, SG (when present), LEVER (when estimated), TOFF = the
    acceleration (module docstring).  The dependence on
    position through omega_ie(lat) is below 1e-10 (m/s)/m and is left out.

    """

    kind = 'gnss_vel'

    def __init__(self, time, vel_ned, cov_ned, lever_arm=None):
        super().__init__(time)
        self.vel_ned = np.asarray(vel_ned, dtype=float).reshape(3)
        self.cov_ned = _cov3(cov_ned, 'cov_ned')
        self.lever_arm = None if lever_arm is None else np.asarray(lever_arm, dtype=float)

    def check(self):
        """Finite, at most 2 km/s, a positive definite covariance."""
        v = np.asarray(self.vel_ned, dtype=float).ravel().tolist()    # (floats: fast)
        if not (math.isfinite(self.time) and all(map(math.isfinite, v))):
            return 'non-finite velocity'
        if max(map(abs, v)) > 2000.0:
            return 'velocity above 2 km/s'
        return _cov_problem(self.cov_ned)

    def model(self, nav, idx):
        """Return (z (3,), H (3, idx.dim), R (3, 3)); see the class notes."""
        lever = select_lever_arm(nav, idx, self.lever_arm)
        v_ant, H = antenna_velocity_jacobian(nav, idx, lever)
        z = v_ant - self.vel_ned
        if idx.TOFF is not None:
            tau, acc = float(nav.time_offset), acceleration_ned(nav)
            z = _time_offset_rows(z, H, idx, acc * tau, acc)
            _acceleration_jacobian(H, nav, idx, tau)
        return z, H, self.cov_ned.copy()
