"""
Attitude representations and conversions.

Quaternions are Hamilton, scalar first ``[w, x, y, z]``; ``quat_ab`` rotates frame-b vectors
into frame a, exactly as ``mat_ab`` does.  Rotation vectors are axis * angle [rad] with the
angle in [0, pi].  Euler angles are the aerospace ZYX sequence (yaw, pitch, roll) of the body
relative to the navigation frame: ``mat_nb = Rz(yaw) Ry(pitch) Rx(roll)`` [Groves eq. 2.22],
returned and accepted as ``(roll, pitch, yaw)`` [rad].
"""

import math

import numpy as np


def skew(v):
    """
    Return the skew-symmetric cross-product matrix [v x] of ``v``.

    So that skew(a) @ b == cross(a, b).
    """
    return np.array([[0.0, -v[2], v[1]], [v[2], 0.0, -v[0]], [-v[1], v[0], 0.0]])


def cross3(a, b):
    """Cross product of two 3-vectors (np.cross is slow for a single pair)."""
    return np.array([a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2],
                     a[0] * b[1] - a[1] * b[0]])


def quat_mult(p, q):
    """Hamilton product p * q (both scalar first)."""
    pw, px, py, pz = p
    qw, qx, qy, qz = q
    return np.array([
        pw * qw - px * qx - py * qy - pz * qz,
        pw * qx + px * qw + py * qz - pz * qy,
        pw * qy - px * qz + py * qw + pz * qx,
        pw * qz + px * qy - py * qx + pz * qw,
    ])


def quat_conj(q):
    """Conjugate (the inverse of a unit quaternion)."""
    return np.array([q[0], -q[1], -q[2], -q[3]])


def quat_normalize(q):
    """Return the unit quaternion with a non-negative scalar part (one canonical sign)."""
    q = np.asarray(q, dtype=float)
    q = q / np.linalg.norm(q)
    return -q if q[0] < 0.0 else q


def quat_to_mat(q):
    """Convert the unit quaternion quat_ab to the rotation matrix mat_ab [Groves eq. 2.34]."""
    if type(q) is np.ndarray and q.shape == (4,):
        q = q.tolist()      # float arithmetic, the same values, several times faster
    w, x, y, z = q
    # (one flat tuple reshaped: numpy parses a nested list more slowly; the same values)
    return np.array((
        w * w + x * x - y * y - z * z, 2.0 * (x * y - w * z), 2.0 * (x * z + w * y),
        2.0 * (x * y + w * z), w * w - x * x + y * y - z * z, 2.0 * (y * z - w * x),
        2.0 * (x * z - w * y), 2.0 * (y * z + w * x), w * w - x * x - y * y + z * z,
    )).reshape(3, 3)


def mat_to_quat(m):
    """Rotation matrix to unit quaternion, Shepperd's method (numerically safe everywhere)."""
    m = np.asarray(m, dtype=float)
    tr = m[0, 0] + m[1, 1] + m[2, 2]
    k = int(np.argmax([tr, m[0, 0], m[1, 1], m[2, 2]]))
    if k == 0:
        s = 2.0 * math.sqrt(1.0 + tr)
        q = [0.25 * s, (m[2, 1] - m[1, 2]) / s, (m[0, 2] - m[2, 0]) / s, (m[1, 0] - m[0, 1]) / s]
    elif k == 1:
        s = 2.0 * math.sqrt(1.0 + m[0, 0] - m[1, 1] - m[2, 2])
        q = [(m[2, 1] - m[1, 2]) / s, 0.25 * s, (m[0, 1] + m[1, 0]) / s, (m[0, 2] + m[2, 0]) / s]
    elif k == 2:
        s = 2.0 * math.sqrt(1.0 - m[0, 0] + m[1, 1] - m[2, 2])
        q = [(m[0, 2] - m[2, 0]) / s, (m[0, 1] + m[1, 0]) / s, 0.25 * s, (m[1, 2] + m[2, 1]) / s]
    else:
        s = 2.0 * math.sqrt(1.0 - m[0, 0] - m[1, 1] + m[2, 2])
        q = [(m[1, 0] - m[0, 1]) / s, (m[0, 2] + m[2, 0]) / s, (m[1, 2] + m[2, 1]) / s, 0.25 * s]
    return quat_normalize(q)


def rotvec_to_quat(rv):
    """
    Rotation vector [rad] to unit quaternion: (cos(|r|/2), sin(|r|/2) r/|r|) [Groves 2.40].

    Uses the Taylor series of sin(x/2)/x below 1e-4 rad so small angles keep full precision.
    """
    rv = np.asarray(rv, dtype=float)
    ang2 = float(rv @ rv)
    if ang2 < 1e-8:
        # sin(a/2)/a = 1/2 - a^2/48 + a^4/3840
        k = 0.5 - ang2 / 48.0 + ang2 * ang2 / 3840.0
        w = 1.0 - ang2 / 8.0 + ang2 * ang2 / 384.0
    else:
        ang = math.sqrt(ang2)
        k = math.sin(0.5 * ang) / ang
        w = math.cos(0.5 * ang)
    return np.array([w, k * rv[0], k * rv[1], k * rv[2]])


def quat_to_rotvec(q):
    """Convert a unit quaternion to a rotation vector [rad], angle in [0, pi]."""
    q = quat_normalize(q)
    vn = math.sqrt(q[1] * q[1] + q[2] * q[2] + q[3] * q[3])
    # angle = 2 atan2(|v|, w) is well conditioned for every angle.
    ang = 2.0 * math.atan2(vn, q[0])
    if vn < 1e-12:
        # ang/|v| -> 2 (1 + |v|^2/6) as |v| -> 0
        return 2.0 * q[1:] * (1.0 + vn * vn / 6.0)
    return q[1:] * (ang / vn)


def rotvec_to_mat(rv):
    """Rotation vector to rotation matrix (Rodrigues, via the quaternion)."""
    return quat_to_mat(rotvec_to_quat(rv))


def mat_to_rotvec(m):
    """Rotation matrix to rotation vector [rad]."""
    return quat_to_rotvec(mat_to_quat(m))


def euler_to_mat(roll, pitch, yaw):
    """ZYX Euler angles [rad] to mat_nb = Rz(yaw) Ry(pitch) Rx(roll) [Groves eq. 2.22]."""
    sr, cr = math.sin(roll), math.cos(roll)
    sp, cp = math.sin(pitch), math.cos(pitch)
    sy, cy = math.sin(yaw), math.cos(yaw)
    return np.array([
        [cp * cy, -cr * sy + sr * sp * cy, sr * sy + cr * sp * cy],
        [cp * sy, cr * cy + sr * sp * sy, -sr * cy + cr * sp * sy],
        [-sp, sr * cp, cr * cp],
    ])


def mat_to_euler(m):
    """
    mat_nb to ZYX Euler angles (roll, pitch, yaw) [rad] [Groves eq. 2.23].

    Pitch uses atan2 of the full vector so it stays accurate near +-90 deg; yaw in (-pi, pi].
    """
    pitch = math.atan2(-m[2, 0], math.hypot(m[2, 1], m[2, 2]))
    roll = math.atan2(m[2, 1], m[2, 2])
    yaw = math.atan2(m[1, 0], m[0, 0])
    return np.array([roll, pitch, yaw])


def euler_to_quat(roll, pitch, yaw):
    """ZYX Euler angles [rad] to quat_nb [Groves eq. 2.39]."""
    cr, sr = math.cos(0.5 * roll), math.sin(0.5 * roll)
    cp, sp = math.cos(0.5 * pitch), math.sin(0.5 * pitch)
    cy, sy = math.cos(0.5 * yaw), math.sin(0.5 * yaw)
    return quat_normalize([
        cr * cp * cy + sr * sp * sy,
        sr * cp * cy - cr * sp * sy,
        cr * sp * cy + sr * cp * sy,
        cr * cp * sy - sr * sp * cy,
    ])


def quat_to_euler(q):
    """quat_nb to ZYX Euler angles (roll, pitch, yaw) [rad]."""
    return mat_to_euler(quat_to_mat(q))


def wrap_angle(a):
    """Wrap an angle (or array) to (-pi, pi]."""
    return -((-np.asarray(a) + math.pi) % (2.0 * math.pi) - math.pi)


def wrap_angle_float(a):
    """
    `wrap_angle` of one float, as a float: the same value bit for bit.

    Python's float % is numpy's floor remainder (fmod, plus the divisor where the signs
    differ, a zero signed as the divisor), without the array.
    """
    return -((-a + math.pi) % (2.0 * math.pi) - math.pi)
