"""Strapdown INS mechanization in the local-level NED frame.

One step propagates position, velocity and attitude over one IMU interval from the
compensated angular and velocity increments of this interval and the previous one, using
Savage's two-sample algorithms as laid out by Shin (2005, Sec. 2.2):

* velocity:  dv_f^b = dv_k + 1/2 dth_k x dv_k                          (rotation term)
                    + 1/12 (dth_{k-1} x dv_k + dv_{k-1} x dth_k)         (sculling)
             v_k = v_{k-1} + (I - 1/2 [zeta x]) C_b^n(k-1) dv_f^b
                   + (g^n - (2 w_ie^n + w_en^n) x v^n)_(k-1/2) dt      [Shin eq. 2.48-2.52]
* position:  trapezoidal integration of lat, lon, h with mid-point radii  [Shin eq. 2.53-2.55]
* attitude:  phi_k = dth_k + 1/12 dth_{k-1} x dth_k                     (two-sample coning)
             q_nb(k) = q(-zeta) * q_nb(k-1) * q(phi_k),  zeta = w_in^n(k-1/2) dt
                                                                        [Shin eq. 2.40-2.46]

The step is written with plain floats on purpose: at IMU rate in Python, scalar arithmetic
on a few dozen numbers is several times faster than numpy on 3-vectors.  A navigation state
is the tuple ``PVA = (lat, lon, h, v_n, v_e, v_d, q_w, q_x, q_y, q_z)``.
"""

import math

from gnss_ins_fusion.core.earth import E2, A, OMEGA_IE, gravity

_SQ = math.sqrt
_SIN = math.sin
_COS = math.cos


def _radii(lat):
    """(R_M, R_N) [Groves eq. 2.105-2.106], inlined for the hot loop."""
    s = _SIN(lat)
    w = 1.0 - E2 * s * s
    r_n = A / _SQ(w)
    return r_n * (1.0 - E2) / w, r_n


def rates_to_increments(dt, w0, w1):
    """Trapezoidal increment of a rate sampled at both ends of an interval: (w0 + w1) dt / 2.

    sensor_msgs/Imu carries instantaneous rates; the mechanization wants increments.
    """
    h = 0.5 * dt
    return ((w0[0] + w1[0]) * h, (w0[1] + w1[1]) * h, (w0[2] + w1[2]) * h)


def step(pva, vel_prev, dth_prev, dv_prev, dth, dv, dt):
    """Propagate ``pva`` over one interval of length ``dt`` [s].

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

    # --- mid-interval extrapolation of position and velocity [Shin Sec. 2.2.2] ---
    r_m, r_n = _radii(lat)
    vn_m = 1.5 * vn - 0.5 * vel_prev[0]
    ve_m = 1.5 * ve - 0.5 * vel_prev[1]
    vd_m = 1.5 * vd - 0.5 * vel_prev[2]
    h_m = h - 0.5 * vd * dt
    lat_m = lat + 0.5 * vn * dt / (r_m + h_m)
    sl, cl = _SIN(lat_m), _COS(lat_m)
    r_m, r_n = _radii(lat_m)
    rnh = r_n + h_m
    rmh = r_m + h_m
    # w_ie^n = W (cos lat, 0, -sin lat);  w_en^n = (v_e/(R_N+h), -v_n/(R_M+h), -v_e tan/(R_N+h))
    wie_n, wie_d = OMEGA_IE * cl, -OMEGA_IE * sl
    wen_n, wen_e, wen_d = ve_m / rnh, -vn_m / rmh, -ve_m * sl / (cl * rnh)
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
    # gravity/Coriolis: (g - (2 w_ie + w_en) x v) dt at mid-interval
    g = gravity(lat_m, h_m)
    cx, cy, cz = 2.0 * wie_n + wen_n, wen_e, 2.0 * wie_d + wen_d
    vn1 = vn + dvn - (cy * vd_m - cz * ve_m) * dt
    ve1 = ve + dve - (cz * vn_m - cx * vd_m) * dt
    vd1 = vd + dvd + (g - (cx * ve_m - cy * vn_m)) * dt

    # --- position update (trapezoidal; R_M at the extrapolated mid-latitude) ---
    h1 = h - 0.5 * (vd + vd1) * dt
    h_mid = 0.5 * (h + h1)
    lat1 = lat + 0.5 * (vn + vn1) * dt / (r_m + h_mid)
    lat_mid = 0.5 * (lat + lat1)
    r_m, r_n = _radii(lat_mid)
    sl, cl = _SIN(lat_mid), _COS(lat_mid)
    lon1 = lon + 0.5 * (ve + ve1) * dt / ((r_n + h_mid) * cl)

    # --- attitude update ---
    # zeta recomputed at the mid-point of the updated interval
    rnh = r_n + h_mid
    rmh = r_m + h_mid
    vn_m, ve_m = 0.5 * (vn + vn1), 0.5 * (ve + ve1)
    zx = (OMEGA_IE * cl + ve_m / rnh) * dt
    zy = (-vn_m / rmh) * dt
    zz = (-OMEGA_IE * sl - ve_m * sl / (cl * rnh)) * dt
    # phi = dth + 1/12 dth_prev x dth   (two-sample coning)
    rx = ax + (py * az - pz * ay) / 12.0
    ry = ay + (pz * ax - px * az) / 12.0
    rz = az + (px * ay - py * ax) / 12.0
    bw, bx_, by_, bz_ = rotvec_quat(rx, ry, rz)
    nw, nx, ny, nz = rotvec_quat(-zx, -zy, -zz)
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
