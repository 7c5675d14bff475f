"""
Strapdown INS mechanization in the local-level NED frame.

One step propagates position, velocity and attitude over one IMU interval from the
compensated angular and velocity increments of this interval and the previous one, using
Savage's two-sample algorithms as laid out by Shin (2005, Sec. 2.2):

* velocity:  dv_f^b = dv_k + 1/2 dth_k x dv_k                          (rotation term)
                    + 1/12 (dth_{k-1} x dv_k + dv_{k-1} x dth_k)         (sculling)
             v_k = v_{k-1} + (I - 1/2 [zeta x]) C_b^n(k-1) dv_f^b
                   + (g^n - (2 w_ie^n + w_en^n) x v^n)_(k-1/2) dt      [Shin eq. 2.48-2.52]
* position:  trapezoidal integration of lat, lon, h                      [Shin eq. 2.53-2.55]
* attitude:  phi_k = dth_k + 1/12 dth_{k-1} x dth_k                     (two-sample coning)
             q_nb(k) = q(-zeta) * q_nb(k-1) * q(phi_k),  zeta = w_in^n(k-1/2) dt
                                                                        [Shin eq. 2.40-2.46]

The Earth model (sin/cos of latitude, radii of curvature, normal gravity) is evaluated once
per interval, at the start latitude with sin/cos moved to the mid-interval latitude to first
order.  Over one IMU interval the latitude moves by less than 1e-6 rad (300 m/s at 50 Hz), so
the radii and gravity change by less than 1e-8 relative there; evaluating them again at each
sub-step, as the textbook layout does, changes the drive test by 0.1 um and costs a quarter of
the step.

The step is written with plain floats on purpose: at IMU rate in Python, scalar arithmetic
on a few dozen numbers is several times faster than numpy on 3-vectors.  A navigation state
is the tuple ``PVA = (lat, lon, h, v_n, v_e, v_d, q_w, q_x, q_y, q_z)``, laid out by
`PVA_POS`, `PVA_VEL` and `PVA_QUAT` (no other module indexes it by number).
"""

import math

from gnss_ins_fusion.core.nav.earth import A, E2, F, GAMMA_E, M_RATIO, OMEGA_IE, SOMIGLIANA_K

# The layout of the nominal PVA tuple, declared once: every reader uses these names
PVA_LAT, PVA_LON, PVA_HEIGHT = 0, 1, 2        # [rad, rad, m]
PVA_POS = slice(0, 3)                         # (lat, lon, h)
PVA_VEL = slice(3, 6)                         # (v_n, v_e, v_d) [m/s]
PVA_QUAT = slice(6, 10)                       # (q_w, q_x, q_y, q_z), FRD body to NED
PVA_SIZE = 10


def make_pva(lat, lon, h, vel_ned, quat_nb):
    """Return the nominal PVA tuple of plain floats, laid out by `PVA_POS`, `PVA_VEL`, ..."""
    return (float(lat), float(lon), float(h), *map(float, vel_ned), *map(float, quat_nb))


_SQ = math.sqrt
_SIN = math.sin
_COS = math.cos
# height terms of normal gravity: g = g0 (1 - (H1 - H2 sin^2 lat) h + H3 h^2)  [TR8350.2 4-3]
_G_H1 = 2.0 / A * (1.0 + F + M_RATIO)
_G_H2 = 4.0 * F / A
_G_H3 = 3.0 / (A * A)


def rates_to_increments(dt, w0, w1):
    """
    Trapezoidal increment of a rate sampled at both ends of an interval: (w0 + w1) dt / 2.

    sensor_msgs/Imu carries instantaneous rates; the mechanization wants increments.
    """
    h = 0.5 * dt
    return ((w0[0] + w1[0]) * h, (w0[1] + w1[1]) * h, (w0[2] + w1[2]) * h)


def step(pva, vel_prev, dth_prev, dv_prev, dth, dv, dt):
    """
    Propagate ``pva`` over one interval of length ``dt`` [s].

    Parameters
    ----------
    pva : tuple of 10 floats
        (lat [rad], lon [rad], h [m], v_n, v_e, v_d [m/s], q_w, q_x, q_y, q_z) at t_{k-1}.
    vel_prev : tuple of 3 floats
        Velocity at t_{k-2} [m/s], for the mid-interval extrapolation (pass the current
        velocity on the first step).
    dth_prev, dv_prev : tuple of 3 floats
        Previous interval's increments [rad, m/s], already scaled to this interval's length.
    dth, dv : tuple of 3 floats
        This interval's compensated angular [rad] and velocity [m/s] increments, FRD.
    dt : float
        Interval length [s].

    Returns
    -------
    tuple of 10 floats
        The PVA at t_k.

    """
    lat, lon, h, vn, ve, vd, qw, qx, qy, qz = pva
    ax, ay, az = dth
    bx, by, bz = dv
    px, py, pz = dth_prev
    ux, uy, uz = dv_prev

    # --- Earth model, once per interval (see the module docstring) ---
    sl, cl = _SIN(lat), _COS(lat)
    # R_N = a / sqrt(1 - e^2 sin^2), R_M = R_N (1 - e^2) / (1 - e^2 sin^2)  [Groves eq. 2.105-6]
    w = 1.0 - E2 * sl * sl
    r_n = A / _SQ(w)
    r_m = r_n * (1.0 - E2) / w
    # --- mid-interval extrapolation of position and velocity [Shin Sec. 2.2.2] ---
    h_m = h - 0.5 * vd * dt
    rnh = r_n + h_m
    rmh = r_m + h_m
    # lat_m = lat + 1/2 v_N dt / (R_M + h): sin and cos moved there to first order
    dl = 0.5 * vn * dt / rmh
    sl, cl = sl + cl * dl, cl - sl * dl
    tl = sl / cl
    vn_m = 1.5 * vn - 0.5 * vel_prev[0]
    ve_m = 1.5 * ve - 0.5 * vel_prev[1]
    vd_m = 1.5 * vd - 0.5 * vel_prev[2]
    # w_ie^n = W (cos lat, 0, -sin lat);  w_en^n = (v_e/(R_N+h), -v_n/(R_M+h), -v_e tan/(R_N+h))
    wie_n, wie_d = OMEGA_IE * cl, -OMEGA_IE * sl
    wen_n, wen_e, wen_d = ve_m / rnh, -vn_m / rmh, -ve_m * tl / rnh
    zx, zy, zz = (wie_n + wen_n) * dt, wen_e * dt, (wie_d + wen_d) * dt

    # --- velocity update ---
    # dv_f^b = dv + 1/2 dth x dv + 1/12 (dth_prev x dv + dv_prev x dth)
    fx = bx + 0.5 * (ay * bz - az * by) + (py * bz - pz * by + uy * az - uz * ay) / 12.0
    fy = by + 0.5 * (az * bx - ax * bz) + (pz * bx - px * bz + uz * ax - ux * az) / 12.0
    fz = bz + 0.5 * (ax * by - ay * bx) + (px * by - py * bx + ux * ay - uy * ax) / 12.0
    # C_b^n(k-1) dv_f^b via the quaternion rotation matrix [Groves eq. 2.34]
    ww, xx, yy, zz2 = qw * qw, qx * qx, qy * qy, qz * qz
    xy, xz, yz = qx * qy, qx * qz, qy * qz
    wx, wy, wz = qw * qx, qw * qy, qw * qz
    gx = (ww + xx - yy - zz2) * fx + 2.0 * (xy - wz) * fy + 2.0 * (xz + wy) * fz
    gy = 2.0 * (xy + wz) * fx + (ww - xx + yy - zz2) * fy + 2.0 * (yz - wx) * fz
    gz = 2.0 * (xz - wy) * fx + 2.0 * (yz + wx) * fy + (ww - xx - yy + zz2) * fz
    # (I - 1/2 [zeta x]) applied: v - 1/2 zeta x v
    dvn = gx - 0.5 * (zy * gz - zz * gy)
    dve = gy - 0.5 * (zz * gx - zx * gz)
    dvd = gz - 0.5 * (zx * gy - zy * gx)
    # normal gravity at (lat_m, h_m) (`earth.gravity`, inlined) [TR8350.2 eq. 4-1, 4-3]
    s2 = sl * sl
    g = (GAMMA_E * (1.0 + SOMIGLIANA_K * s2) / _SQ(1.0 - E2 * s2)
         * (1.0 - (_G_H1 - _G_H2 * s2) * h_m + _G_H3 * h_m * h_m))
    # gravity/Coriolis: (g - (2 w_ie + w_en) x v) dt at mid-interval
    cx, cy, cz = 2.0 * wie_n + wen_n, wen_e, 2.0 * wie_d + wen_d
    vn1 = vn + dvn - (cy * vd_m - cz * ve_m) * dt
    ve1 = ve + dve - (cz * vn_m - cx * vd_m) * dt
    vd1 = vd + dvd + (g - (cx * ve_m - cy * vn_m)) * dt

    # --- position update (trapezoidal in velocity) [Shin eq. 2.53-2.55] ---
    h1 = h - 0.5 * (vd + vd1) * dt
    vn_m, ve_m = 0.5 * (vn + vn1), 0.5 * (ve + ve1)
    lat1 = lat + vn_m * dt / rmh
    lon1 = lon + ve_m * dt / (rnh * cl)

    # --- attitude update ---
    # zeta = w_in^n dt with the interval's mean velocity
    # (OMEGA_IE cos, -OMEGA_IE sin at the mid-interval latitude: wie_n, wie_d above)
    zx = (wie_n + ve_m / rnh) * dt
    zy = (-vn_m / rmh) * dt
    zz = (wie_d - ve_m * tl / rnh) * dt
    # phi = dth + 1/12 dth_prev x dth   (two-sample coning)
    rx = ax + (py * az - pz * ay) / 12.0
    ry = ay + (pz * ax - px * az) / 12.0
    rz = az + (px * ay - py * ax) / 12.0
    # q(phi) (`rotvec_quat`, inlined: the same expressions)
    a2 = rx * rx + ry * ry + rz * rz
    if a2 < 1e-4:
        a4 = a2 * a2
        k = 0.5 - a2 / 48.0 + a4 / 3840.0
        bw, bx_, by_, bz_ = 1.0 - a2 / 8.0 + a4 / 384.0, k * rx, k * ry, k * rz
    else:
        bw, bx_, by_, bz_ = rotvec_quat(rx, ry, rz)
    # q(-zeta): |zeta| < 1e-5 rad (Earth rate plus 300 m/s over R), so to below 1e-20
    # q(-zeta) = (1 - |zeta|^2 / 8, -zeta / 2)
    nw = 1.0 - (zx * zx + zy * zy + zz * zz) / 8.0
    nx, ny, nz = -0.5 * zx, -0.5 * zy, -0.5 * zz
    # q = q_nb * q_b
    tw = qw * bw - qx * bx_ - qy * by_ - qz * bz_
    tx = qw * bx_ + qx * bw + qy * bz_ - qz * by_
    ty = qw * by_ - qx * bz_ + qy * bw + qz * bx_
    tz = qw * bz_ + qx * by_ - qy * bx_ + qz * bw
    # q = q_n * q
    qw1 = nw * tw - nx * tx - ny * ty - nz * tz
    qx1 = nw * tx + nx * tw + ny * tz - nz * ty
    qy1 = nw * ty - nx * tz + ny * tw + nz * tx
    qz1 = nw * tz + nx * ty - ny * tx + nz * tw
    inv = 1.0 / _SQ(qw1 * qw1 + qx1 * qx1 + qy1 * qy1 + qz1 * qz1)
    return (lat1, lon1, h1, vn1, ve1, vd1, qw1 * inv, qx1 * inv, qy1 * inv, qz1 * inv)


def rotvec_quat(x, y, z):
    """Rotation vector to quaternion (cos(a/2), sin(a/2) r/a), series form for small a."""
    a2 = x * x + y * y + z * z
    if a2 < 1e-4:
        # series (error below 1e-17 for a < 0.01 rad, i.e. every IMU step up to ~2 rad/s at
        # 200 Hz): sin(a/2)/a = 1/2 - a^2/48 + a^4/3840;  cos(a/2) = 1 - a^2/8 + a^4/384
        a4 = a2 * a2
        k = 0.5 - a2 / 48.0 + a4 / 3840.0
        return (1.0 - a2 / 8.0 + a4 / 384.0, k * x, k * y, k * z)
    a = _SQ(a2)
    k = _SIN(0.5 * a) / a
    return (_COS(0.5 * a), k * x, k * y, k * z)
