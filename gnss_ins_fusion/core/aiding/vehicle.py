"""
Vehicle-motion aiding: non-holonomic constraints, ZUPT, ZARU and wheel odometry.

Conventions as in `gnss_ins_fusion.core.filter.measurement` (z = predicted - measured, H on
the error state, error = estimate - truth, phi-angle attitude error).  NHC and wheel odometry
hold in the vehicle frame v (FRD, x along the direction of travel): a body-frame velocity is
rotated by the mounting estimate ``nav.mat_vb`` (`gnss_ins_fusion.core.nav.state`),
    v_p^v = C_v^b,est v_p^b,   C_v^b,est = (I - [m x]) C_v^b   ->   dv_p^v/dm = [v_p^v x],
so a misaligned IMU no longer reads the forward speed as lateral or vertical velocity, and
the MOUNT error states (when laid out) are observed by the constraints.  ZUPT (v^n = 0) and
ZARU (a body rate) do not depend on the vehicle frame.  ``lever_arm`` arguments are points of
the vehicle relative to the IMU, in the vehicle frame v, FRD [m] (measured on the vehicle,
as ``nhc.lever_arm`` and ``odom.lever_arm`` are given): l^b = C_v^b^T l^v, so that with the
arm fixed in v (`point_velocity_vehicle`)
    v_p^v = C_v^b C_n^b v^n + (C_v^b omega_nb^b) x l^v
    ->  dv_p^v/dm = [(C_v^b C_n^b v^n) x] - [l^v x][(C_v^b omega_nb^b) x].

Rates
    ``omega = nav.omega_ib_b`` is the compensated gyro rate of the estimate; its derivatives
    w.r.t. BG and SG are `gnss_ins_fusion.core.aiding.gnss.gyro_rate_jacobians`.  The body
    rate relative to the local-level frame is [Groves Sec. 5.4; Shin Ch. 2]
        omega_nb^b = omega_ib^b - C_n^b (omega_ie^n + omega_en^n)
    and the Earth-relative velocity of a body point at l^b, resolved in b, is
        v_p^b = C_n^b v^n + omega_nb^b x l^b.
    The dependence on position via omega_ie(lat), omega_en(lat, h) is below 1e-10 per metre
    and left out of H.

Sign conventions (FRD)
    Forward speed is positive along body x (forward).  Yaw rate is the rate about body z
    (down): positive clockwise seen from above (a right turn).  A ROS (REP-103, FLU)
    ``twist.angular.z`` is about up, positive counter-clockwise, so
    ``yaw_rate_frd = -yaw_rate_flu``; a FLU lever arm (x, y, z) is (x, -y, -z) in FRD.  The
    conversions are done at the ROS edge (`gnss_ins_fusion.core.nav.frames`), not here.
"""

from gnss_ins_fusion.core.aiding.gnss import gyro_rate_jacobians, transport_rate_vel_jacobian
from gnss_ins_fusion.core.filter.measurement import EYE3, Measurement
from gnss_ins_fusion.core.nav import earth
from gnss_ins_fusion.core.nav.attitude import cross3, skew
import numpy as np


def _sigma_vec(sigma, n, name):
    """(n,) standard deviations from a scalar or an (n,) array; must be positive."""
    if type(sigma) is float or (type(sigma) is list and len(sigma) == n
                                and all(type(v) is float for v in sigma)):
        # Python floats (what the constraints give, at their rate): tested as floats
        values = [sigma] * n if type(sigma) is float else sigma
        if not all(v > 0.0 for v in values):
            raise ValueError(f'{name} must be positive')
        return np.array(values)
    s = np.array(sigma, dtype=float)
    if s.shape != (n,):
        # a scalar (or a broadcastable shape) for every component
        s = np.broadcast_to(s, (n,)).copy()
    if not (s > 0.0).all():
        raise ValueError(f'{name} must be positive')
    return s


def body_rate_nb(nav):
    """
    omega_nb^b [rad/s] and its Jacobian blocks.

    Returns
    -------
    omega_nb : ndarray, shape (3,)
        omega_ib^b - C_n^b omega_in^n [Groves Sec. 5.4].
    jac : dict
        ``'VEL'``, ``'ATT'``, ``'BG'``, ``'SG'`` -> (3, 3) derivative blocks.
    omega_in : ndarray, shape (3,)
        omega_ie^n + omega_en^n [rad/s].

    """
    c_bn = nav.mat_nb.T
    vel = np.asarray(nav.vel_ned, dtype=float)
    omega = np.asarray(nav.omega_ib_b, dtype=float)
    omega_in = earth.earth_rate_ned(nav.lat) + earth.transport_rate_ned(nav.lat, nav.h, vel)
    omega_nb = omega - c_bn @ omega_in
    d_bg, d_sg = gyro_rate_jacobians(nav)
    # C_n^b,est a = C_n^b (I + [phi x]) a = C_n^b a - C_n^b [a x] phi
    jac = {
        'VEL': -c_bn @ transport_rate_vel_jacobian(nav.lat, nav.h),
        'ATT': c_bn @ skew(omega_in),
        'BG': d_bg,
        'SG': d_sg,
    }
    return omega_nb, jac, omega_in


def point_velocity_body(nav, lever_arm):
    """
    Earth-relative velocity of the body point ``lever_arm`` resolved in b, and Jacobians.

    Parameters
    ----------
    nav : NavState
        The navigation state (velocity, attitude, compensated rate, gyro errors).
    lever_arm : array_like, shape (3,)
        The point relative to the IMU, FRD [m].

    Returns
    -------
    v_p : ndarray, shape (3,)
        v_p^b = C_n^b v^n + omega_nb^b x l^b [m/s] [Shin, NHC/odometry lever-arm model].
    jac : dict
        ``'VEL'``, ``'ATT'``, ``'BG'``, ``'SG'`` -> (3, 3) derivative blocks (at the IMU
        point itself BG and SG, zero, are absent).

    """
    lever = np.asarray(lever_arm, dtype=float)
    c_bn = nav.mat_nb.T
    vel = np.asarray(nav.vel_ned, dtype=float)
    if not any(lever.tolist()):
        # the IMU point itself: no rotation terms (the common case, and a hot path); the
        # BG and SG blocks are zero and left out (`_fill` leaves H zero there)
        return c_bn @ vel, {'VEL': c_bn, 'ATT': -c_bn @ skew(vel)}
    omega_nb, jw, _ = body_rate_nb(nav)
    # v_p = C_n^b v + w_nb x l = C_n^b v - [l x] w_nb
    v_p = c_bn @ vel + cross3(omega_nb, lever)
    lx = skew(lever)
    jac = {
        'VEL': c_bn - lx @ jw['VEL'],
        'ATT': -c_bn @ skew(vel) - lx @ jw['ATT'],
        'BG': -lx @ jw['BG'],
        'SG': -lx @ jw['SG'],
    }
    return v_p, jac


def to_vehicle(nav, vec_b, jac):
    """
    Rotate a body-frame vector and its Jacobian blocks into the vehicle frame.

    Returns (vec_v = C_v^b vec_b, jac with every block premultiplied by C_v^b and the
    ``'MOUNT'`` block [vec_v x] (3, 3), the derivative w.r.t. the vehicle-frame mounting
    error m of `gnss_ins_fusion.core.nav.state`).
    """
    mat_vb = nav.mat_vb
    vec_v = mat_vb @ vec_b
    out = {k: mat_vb @ blk for k, blk in jac.items()}
    # (I - [m x]) v = v + [v x] m
    out['MOUNT'] = skew(vec_v)
    return vec_v, out


def point_velocity_vehicle(nav, lever_arm):
    """
    Earth-relative velocity of the vehicle point ``lever_arm`` (v frame) resolved in v.

    Returns (v_p^v, Jacobian blocks VEL, ATT, BG, SG, MOUNT), the module docstring's model
    (the arm fixed in the vehicle frame, turned into the body by the mounting estimate).
    """
    lever = np.asarray(lever_arm, dtype=float)
    if not any(lever.tolist()):     # (as floats: a hot path)
        return to_vehicle(nav, *point_velocity_body(nav, lever))
    mat_vb = nav.mat_vb
    vec_v, jac = to_vehicle(nav, *point_velocity_body(nav, mat_vb.T @ lever))
    # to_vehicle's [v_p^v x] = [u x] + [(a x l) x] (u = C_v^b C_n^b v, a = C_v^b omega_nb^b)
    # turns the arm with the mounting; fixed in v it is [u x] - [l x][a x], and
    # [(a x l) x] = [a x][l x] - [l x][a x] leaves the difference -[a x][l x]
    omega_nb = body_rate_nb(nav)[0]
    jac['MOUNT'] = jac['MOUNT'] - skew(mat_vb @ omega_nb) @ skew(lever)
    return vec_v, jac


def _fill(H, rows, jac, idx):
    """Copy the rows ``rows`` (a slice) of the Jacobian blocks into H (skipping absent ones)."""
    for name, blk in jac.items():
        sl = getattr(idx, name)
        if sl is None:
            continue
        if name == 'MOUNT':
            # the MOUNT columns: consecutive vehicle axes (`state.MOUNT_AXES`)
            axes = idx.mount_axes()
            H[:, sl] = blk[rows, axes[0]:axes[-1] + 1]
        else:
            H[:, sl] = blk[rows]


class NonHolonomic(Measurement):
    """
    Non-holonomic constraint: zero lateral and vertical vehicle velocity at the contact point.

    Parameters
    ----------
    time : float
        Time of validity [s].
    sigma_lateral, sigma_vertical : float
        Standard deviations of the pseudo-measurements v_y = 0 and v_z = 0 [m/s].
    lever_arm : array_like, shape (3,)
        Ground contact point (e.g. rear-axle centre) relative to the IMU, vehicle frame FRD
        [m].

    Notes
    -----
    z = (v_p^v[1], v_p^v[2]) - 0 with v_p^v = C_v^b (C_n^b v + omega_nb^b x l^b) [Groves
    Sec. 15.4 motion constraints; Shin]; H blocks VEL, ATT, BG, SG, MOUNT.

    """

    kind = 'nhc'

    def __init__(self, time, sigma_lateral, sigma_vertical, lever_arm=(0.0, 0.0, 0.0)):
        super().__init__(time)
        self.sigma = _sigma_vec([sigma_lateral, sigma_vertical], 2, 'sigma')
        self.lever_arm = np.asarray(lever_arm, dtype=float).reshape(3)

    def model(self, nav, idx):
        """Return (z (2,), H (2, idx.dim), R (2, 2))."""
        v_p, jac = point_velocity_vehicle(nav, self.lever_arm)
        H = np.zeros((2, idx.dim))
        _fill(H, slice(1, 3), jac, idx)
        return v_p[1:3], H, np.diag(self.sigma ** 2)


class ZeroVelocity(Measurement):
    """
    Zero-velocity update (ZUPT): v^n = 0.

    Parameters
    ----------
    time : float
        Time of validity [s].
    sigma : float or array_like, shape (3,)
        Standard deviation per NED axis [m/s].

    Notes
    -----
    z = v^n - 0, H_VEL = I [Groves Sec. 15.3 zero updates].

    """

    kind = 'zupt'

    def __init__(self, time, sigma):
        super().__init__(time)
        self.sigma = _sigma_vec(sigma, 3, 'sigma')

    def model(self, nav, idx):
        """Return (z (3,), H (3, idx.dim), R (3, 3))."""
        H = np.zeros((3, idx.dim))
        H[:, idx.VEL] = EYE3
        return np.array(nav.vel_ned, dtype=float), H, np.diag(self.sigma ** 2)


class ZeroAngularRate(Measurement):
    """
    Zero angular-rate update (ZARU): a stationary body turns only with the Earth.

    Parameters
    ----------
    time : float
        Time of validity [s].
    sigma : float or array_like, shape (3,)
        Standard deviation per body axis [rad/s].

    Notes
    -----
    z = omega_ib^b - C_n^b omega_ie^n [rad/s] (omega_en = 0 at rest).  H blocks:
    ATT = C_n^b [omega_ie x], BG = -diag(1/(1+s_g)), SG = -diag(omega/(1+s_g)).

    """

    kind = 'zaru'

    def __init__(self, time, sigma):
        super().__init__(time)
        self.sigma = _sigma_vec(sigma, 3, 'sigma')

    def model(self, nav, idx):
        """Return (z (3,), H (3, idx.dim), R (3, 3))."""
        c_bn = nav.mat_nb.T
        omega_ie = earth.earth_rate_ned(nav.lat)
        # omega_ib^b = C_n^b omega_ie^n at rest  [Groves Sec. 5.4]
        z = np.asarray(nav.omega_ib_b, dtype=float) - c_bn @ omega_ie
        d_bg, d_sg = gyro_rate_jacobians(nav)
        H = np.zeros((3, idx.dim))
        # -C_n^b,est w = -C_n^b w + C_n^b [w x] phi
        H[:, idx.ATT] = c_bn @ skew(omega_ie)
        H[:, idx.BG] = d_bg
        if idx.SG is not None:
            H[:, idx.SG] = d_sg
        return z, H, np.diag(self.sigma ** 2)


class WheelOdometry(Measurement):
    """
    Wheel odometry: vehicle-frame forward speed at the wheel point, optionally the yaw rate.

    Parameters
    ----------
    time : float
        Time of validity [s].
    speed : float
        Measured forward speed along vehicle x at the wheel point [m/s] (negative reversing).
    sigma_speed : float
        Its standard deviation [m/s].
    yaw_rate : float, optional
        Measured yaw rate about vehicle z (down), FRD: positive clockwise seen from above
        [rad/s].  A ROS FLU ``angular.z`` maps with a minus sign (done at the edge).
    sigma_yaw_rate : float, optional
        Its standard deviation [rad/s]; required with ``yaw_rate``.
    lever_arm : array_like, shape (3,)
        Wheel (or axle-centre) point relative to the IMU, vehicle frame FRD [m].

    Notes
    -----
    z[0] = v_p^v[0] - speed, v_p^v = C_v^b (C_n^b v + omega_nb^b x l), or with the
    odometer scale-factor state (``ODOSF``, when laid out) z[0] = (1 + k) v_p^v[0] - speed;
    z[1] = omega_nb^v[2] - yaw_rate, omega_nb^v = C_v^b (omega_ib^b - C_n^b (omega_ie +
    omega_en)) (the compensated gyro minus the Earth and transport rate components, about
    the vehicle's z) [Groves Sec. 6.3 odometry].  H blocks VEL, ATT, BG, SG, MOUNT (and
    ODOSF = v_p^v[0]).

    """

    kind = 'odom'

    def __init__(self, time, speed, sigma_speed, yaw_rate=None, sigma_yaw_rate=None,
                 lever_arm=(0.0, 0.0, 0.0)):
        super().__init__(time)
        self.speed = float(speed)
        self.sigma_speed = float(_sigma_vec(sigma_speed, 1, 'sigma_speed')[0])
        self.yaw_rate = None if yaw_rate is None else float(yaw_rate)
        if self.yaw_rate is not None:
            if sigma_yaw_rate is None:
                raise ValueError('sigma_yaw_rate is required with yaw_rate')
            self.sigma_yaw_rate = float(_sigma_vec(sigma_yaw_rate, 1, 'sigma_yaw_rate')[0])
        else:
            self.sigma_yaw_rate = None
        self.lever_arm = np.asarray(lever_arm, dtype=float).reshape(3)

    def model(self, nav, idx):
        """Return (z (m,), H (m, idx.dim), R (m, m)), m = 1 or 2 (with yaw rate)."""
        v_p, jac = point_velocity_vehicle(nav, self.lever_arm)
        m = 1 if self.yaw_rate is None else 2
        z = np.zeros(m)
        H = np.zeros((m, idx.dim))
        sig = [self.sigma_speed]
        z[0] = v_p[0] - self.speed
        _fill(H[0:1], slice(0, 1), jac, idx)
        if idx.ODOSF is not None:
            # the odometer's scale factor k: speed = (1 + k) v_p^v[0]  [Groves 2nd ed.
            # Sec. 16.3]:  H = (1 + k) dv/dx on the motion states, H_ODOSF = v_p^v[0]
            scale = 1.0 + float(nav.odo_scale)
            z[0] = scale * v_p[0] - self.speed
            H[0] *= scale
            H[0, idx.ODOSF.start] = v_p[0]
        if m == 2:
            omega_nb, jw, _ = body_rate_nb(nav)
            omega_nb, jw = to_vehicle(nav, omega_nb, jw)
            z[1] = omega_nb[2] - self.yaw_rate
            _fill(H[1:2], slice(2, 3), jw, idx)
            sig.append(self.sigma_yaw_rate)
        return z, H, np.diag(np.square(sig))
