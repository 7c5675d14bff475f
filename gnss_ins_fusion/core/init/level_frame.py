"""
Attitude in a level frame of unknown heading, and the heading from velocity matching.

`LevelFrame` carries the body attitude in a frame n' that is level but whose yaw relative to
north is unknown: levelled once (from rest, or from the mean specific force in motion), then
propagated with the gyros (the Earth rate, 15 deg/h at most, is left out: this bridges
seconds to minutes before the INS starts).  Roll and pitch in n' are those in n.  It also
integrates the specific force in n', dv' = integral C_b^n' f^b dt, so that over a window

    v^n(t_k) - v^n(t_0) = R(psi) (dv'(t_k) - dv'(t_0)) + c (t_k - t_0) + g^n (t_k - t_0)

where psi is the yaw of n' relative to n (the unknown heading) and c a constant horizontal
acceleration error in n (the gravity that a tilt error leaks in n', which is constant there,
and the accelerometer bias).  `velocity_match` solves this for psi over a window of GNSS
velocities: after projecting the linear term out, a 2-D orthogonal Procrustes problem whose
closed form (psi = atan2(sum a x b, sum a . b)) is global: no +-180 deg ambiguity, at any
speed, reversing included, as long as the vehicle accelerates or turns [the in-motion
alignment of Groves Sec. 14.4.3; ArduPilot's EKF-GSF solves the same problem with a bank of
yaw hypotheses].
"""

import collections
import math

from gnss_ins_fusion.core.nav.attitude import euler_to_quat, quat_to_euler
import numpy as np

MATCH_WINDOW = 10.0      # [s] velocity-matching window
MATCH_MIN_EPOCHS = 5     # GNSS epochs in the window
_HISTORY = 12.0          # [s] dv' kept for interpolation at the GNSS epochs


class LevelFrame:
    """Body attitude in a level frame of unknown yaw (see the module docstring)."""

    def __init__(self):
        self.q = None                     # quat_n'b [w, x, y, z]
        self.t = None
        self.bias = (0.0, 0.0, 0.0)       # gyro bias removed before the integration [rad/s]
        self.bias_sigma = 0.0             # its sigma [rad/s]
        self.tilt_sigma0 = math.inf       # tilt sigma at the levelling [rad]
        self.t_level = None
        self.dv = [0.0, 0.0]              # horizontal integral of C_b^n' f dt [m/s]
        self.history = collections.deque()   # (t, dv_n', dv_e')

    def level(self, t, roll, pitch, tilt_sigma, bias=None, bias_sigma=None):
        """Set roll and pitch at ``t`` (yaw in n' kept, so dv' stays continuous)."""
        yaw = 0.0 if self.q is None else float(quat_to_euler(self.q)[2])
        self.q = [float(v) for v in euler_to_quat(roll, pitch, yaw)]
        self.t = self.t_level = float(t)
        self.tilt_sigma0 = float(tilt_sigma)
        if bias is not None:
            self.bias = tuple(float(b) for b in bias)
            self.bias_sigma = float(bias_sigma)

    def tilt_sigma(self, t):
        """Return the roll/pitch sigma at ``t`` [rad]: levelling plus the gyro-bias drift."""
        drift = self.bias_sigma * (t - self.t_level)
        return math.sqrt(self.tilt_sigma0 ** 2 + drift * drift)

    def euler(self):
        """Return (roll, pitch, yaw in n') [rad]."""
        r, p, y = quat_to_euler(self.q)
        return float(r), float(p), float(y)

    def add(self, t, w, f):
        """Integrate one IMU sample (rates [rad/s], specific force [m/s^2], FRD)."""
        if self.q is None:
            return
        dt = t - self.t
        self.t = t
        if dt <= 0.0 or dt > 1.0:
            return
        b = self.bias
        hx, hy, hz = 0.5 * (w[0] - b[0]) * dt, 0.5 * (w[1] - b[1]) * dt, 0.5 * (w[2] - b[2]) * dt
        qw, qx, qy, qz = self.q
        # q <- q * [1, h] (first order), normalised
        nw = qw - qx * hx - qy * hy - qz * hz
        nx = qx + qw * hx + qy * hz - qz * hy
        ny = qy + qw * hy + qz * hx - qx * hz
        nz = qz + qw * hz + qx * hy - qy * hx
        s = 1.0 / math.sqrt(nw * nw + nx * nx + ny * ny + nz * nz)
        qw, qx, qy, qz = nw * s, nx * s, ny * s, nz * s
        self.q = [qw, qx, qy, qz]
        fx, fy, fz = f
        an = ((qw * qw + qx * qx - qy * qy - qz * qz) * fx + 2.0 * (qx * qy - qw * qz) * fy
              + 2.0 * (qx * qz + qw * qy) * fz)
        ae = (2.0 * (qx * qy + qw * qz) * fx + (qw * qw - qx * qx + qy * qy - qz * qz) * fy
              + 2.0 * (qy * qz - qw * qx) * fz)
        dv = self.dv
        dv[0] += an * dt
        dv[1] += ae * dt
        hist = self.history
        hist.append((t, dv[0], dv[1]))
        while t - hist[0][0] > _HISTORY:
            hist.popleft()

    def entry_before(self, span):
        """
        Return the latest history entry at least ``span`` [s] before the last (else the first).

        A bisection (the entries are in time order, so t_last - t < span holds for a suffix).
        """
        hist = self.history
        t1 = hist[-1][0]
        lo, hi = 0, len(hist) - 1
        while lo < hi:
            mid = (lo + hi + 1) // 2
            if t1 - hist[mid][0] < span:
                hi = mid - 1
            else:
                lo = mid
        return hist[lo]

    def dv_at(self, t):
        """Return dv' (2,) interpolated at ``t``, or None outside the history."""
        hist = self.history
        if not hist or t > hist[-1][0] or t < hist[0][0]:
            return None
        lo, hi = 0, len(hist) - 1
        while hi - lo > 1:
            mid = (lo + hi) // 2
            if hist[mid][0] <= t:
                lo = mid
            else:
                hi = mid
        t0, a0, b0 = hist[lo]
        t1, a1, b1 = hist[hi]
        u = 0.0 if t1 <= t0 else (t - t0) / (t1 - t0)
        return np.array([a0 + u * (a1 - a0), b0 + u * (b1 - b0)])


def velocity_match(epochs, vel_sigma):
    """
    Yaw of n' relative to n [rad] and its sigma from (t, dv' (2,), v^n horizontal (2,)).

    Returns (psi, sigma) or None when the window is too short or gives no excitation.
    """
    if len(epochs) < MATCH_MIN_EPOCHS:
        return None
    t = np.array([e[0] for e in epochs])
    a = np.array([e[1] for e in epochs])
    b = np.array([e[2] for e in epochs])
    tau = t - t[0]
    a = a - a[0]
    b = b - b[0]
    tt = float(tau @ tau)
    if tt <= 0.0:
        return None
    # project the constant-acceleration term c tau out of both sides
    a = a - np.outer(tau, tau @ a / tt)
    b = b - np.outer(tau, tau @ b / tt)
    cross = float(np.sum(a[:, 0] * b[:, 1] - a[:, 1] * b[:, 0]))
    dot = float(np.sum(a[:, 0] * b[:, 0] + a[:, 1] * b[:, 1]))
    psi = math.atan2(cross, dot)
    c, s = math.cos(psi), math.sin(psi)
    e = b - a @ np.array([[c, s], [-s, c]])
    excitation = float(np.sum(a * a))
    if excitation <= 0.0:
        return None
    dof = max(2 * len(epochs) - 5, 1)
    var = max(float(np.sum(e * e)) / dof, 2.0 * vel_sigma ** 2)
    return psi, math.sqrt(var / excitation)
