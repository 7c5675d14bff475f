"""
Heading from the shape of the GNSS track of a slow ground vehicle (fixes only).

At 0.4 m/s one fix difference (3 m fixes) says nothing about the course, but tens of seconds
of fixes draw the track.  A ground vehicle moves along its body x axis (the non-holonomic
constraints, NHC), so the level frame n' (`level_frame`, yaw from the gyros, unknown offset
to north) knows the track's shape up to a rotation and a scale:

    U(t) = integral of u(t') dt',   u = the horizontal part of C_b^n' (1, 0, 0)

and the fixes follow p_k = p0 + s R(psi) U(t_k), with s the speed (taken constant over the
window) and psi the yaw of n' relative to north.  The level frame's yaw drifts with the
residual gyro bias b: the true direction is R(psi - b tau) u with tau = t - t_ref, to first
order R(psi) (u - b tau J u), J the rotation by +90 deg, so

    p_k = p0 + M(a, c) U_k + M(e, f) W_k,   M(a, c) = [[a, -c], [c, a]],
    W_k = integral of tau J u dt,  (a, c) = s (cos psi, sin psi),  (e, f) = -b (a, c)

is linear in (p0, a, c, e, f): weighted least squares with the prior (e, f) ~ N(0, (s
sigma_b)^2 I) [a rotation/scale fit of two point sets, Umeyama 1991, with a drift term].
The antenna's lever arm rotates with the vehicle: its horizontal part in n' (times
1 / s, from a first pass) is added to U.  psi = atan2(c, a), sigma^2 = g^T C g with
g = (-c, a) / s^2, scaled up by sqrt(chi^2 / dof) when the fixes scatter more than their
covariance; a chi-square gate (p 1.35e-3) refuses a window that does not fit one rigid
track (a reversal, a skid, a turn on the spot), and its lower tail one whose fixes scatter
far less than their covariance says: their errors are then correlated in time (SBAS, a
receiver's own filter) or the covariance is not theirs, and the white-noise sigma means
nothing (the Husky bag's SBAS fixes: chi^2 / dof 0.04, a 5 deg sigma from 10 s of fixes,
and the INS it started left the track by 6.7 m).  For the same reason the residuals must be
white: their lag-1 autocorrelation (normalised, both axes) at most 3 / sqrt(n) (its sigma
is 1 / sqrt(n) for white residuals; the Husky bag's fixes, once chi^2 entered the gate in a
turn 36 s in, started an INS that rejected 27 fixes and stepped 7.65 m; the simulated rover
stays below 0.2 / sqrt(n)).  U stops while the IMU says the vehicle
is at rest (the track does not move then either).  Over 60 s at 0.4 m/s (24 m) with 3 m
fixes: a few degrees.  Not for pedestrians (the caller asks only when the course is the
heading) nor without NHC.
"""

import collections
import math

from gnss_ins_fusion.core.filter.gating import chi2_threshold
import numpy as np

SAMPLE_INTERVAL = 0.1    # [s] level-frame samples of the integrated direction
MODEL_SIGMA = 0.5        # [m] per axis: the speed wander a constant-speed track misses
MIN_TRAVEL = 8.0         # [m] of track (s |U| span) before a fit is tried
FIX_CORRELATION = 1.0    # [s] fixes closer than this are not independent (`add_fix`)


class TrackHeading:
    """Heading from a window of fixes and the level frame's track shape (module docstring)."""

    def __init__(self, window=60.0, min_fixes=15):
        self.window, self.min_fixes = float(window), int(min_fixes)
        self.samples = collections.deque()   # (t, yaw_level unwrapped, U_n, U_e, A_n, A_e, lev)
        self.fixes = collections.deque()     # (t, r_n, r_e, variance per axis)
        self._u = [0.0, 0.0]
        self._a = [0.0, 0.0]
        self._t0 = None                      # time origin of A = integral (t - t0) J u dt
        self._last = None                    # (t, u_n, u_e) of the previous sample

    def clear(self):
        """Forget the fixes (a new heading-free filter, another datum); the track goes on."""
        self.fixes.clear()

    def shift(self, delta):
        """Move the fixes' times by ``delta`` [s] (their clock was realigned); samples stay."""
        self.fixes = collections.deque((t + delta, *rest) for t, *rest in self.fixes)

    def add_imu(self, t, level, still, lever):
        """Sample the level frame every `SAMPLE_INTERVAL` (``still``: the IMU's rest verdict)."""
        if level.q is None or (self._last is not None and t - self._last[0] < SAMPLE_INTERVAL):
            return
        qw, qx, qy, qz = level.q
        u_n = qw * qw + qx * qx - qy * qy - qz * qz        # C_b^n' first column, horizontal
        u_e = 2.0 * (qx * qy + qw * qz)
        yaw = math.atan2(u_e, u_n)
        if self._t0 is None:
            self._t0 = t
        last = self._last
        if last is not None:
            dt = t - last[0]
            if not still and dt < 1.0:
                # trapezoid: U += u dt, A += (t - t0) J u dt, J u = (-u_e, u_n)
                mn, me = 0.5 * (u_n + last[1]), 0.5 * (u_e + last[2])
                tm = 0.5 * (t + last[0]) - self._t0
                self._u[0] += mn * dt
                self._u[1] += me * dt
                self._a[0] -= tm * me * dt
                self._a[1] += tm * mn * dt
            prev = self.samples[-1][1]
            yaw = prev + math.remainder(yaw - prev, 2.0 * math.pi)
        # the antenna's lever arm, horizontal in n': C_b^n' l
        lx, ly, lz = lever
        l_n = (u_n * lx + 2.0 * (qx * qy - qw * qz) * ly + 2.0 * (qx * qz + qw * qy) * lz)
        l_e = (u_e * lx + (qw * qw - qx * qx + qy * qy - qz * qz) * ly
               + 2.0 * (qy * qz - qw * qx) * lz)
        self.samples.append((t, yaw, self._u[0], self._u[1], self._a[0], self._a[1], l_n, l_e))
        self._last = (t, u_n, u_e)
        while t - self.samples[0][0] > 1.5 * self.window + 10.0:
            self.samples.popleft()

    def add_fix(self, t, r_ne, var_h):
        """
        Add an accepted fix: time, horizontal position (NED at the datum), variance per axis.

        Fixes closer than `FIX_CORRELATION` count as one per that time (the variance grows
        by FIX_CORRELATION / interval): a receiver's position errors are correlated over at
        least that (its own filter, SBAS, multipath), more fixes do not average them.
        """
        fx = self.fixes
        gap = t - fx[-1][0] if fx else math.inf
        if not gap > 0.0:
            return
        var_h = float(var_h) * max(1.0, FIX_CORRELATION / gap)
        fx.append((float(t), float(r_ne[0]), float(r_ne[1]), var_h))
        while t - fx[0][0] > self.window:
            fx.popleft()

    def _rows(self, t_ref):
        """Return (t, y (k, 2), var (k,), U, W, L, yaw) of the fixes inside the sample history."""
        s = np.array(self.samples)
        f = np.array(self.fixes)
        f = f[(f[:, 0] >= s[0, 0]) & (f[:, 0] <= s[-1, 0])]
        if len(f) == 0:
            return None
        cols = [np.interp(f[:, 0], s[:, 0], s[:, j]) for j in range(1, 8)]
        yaw, u_n, u_e, a_n, a_e, l_n, l_e = cols
        u = np.column_stack([u_n - u_n[0], u_e - u_e[0]])
        # W = integral (t - t_ref) J u dt = A - (t_ref - t0) J U (constants go into p0)
        k = t_ref - self._t0
        w = np.column_stack([a_n + k * u[:, 1], a_e - k * u[:, 0]])
        w -= w[0]
        return f[:, 0], f[:, 1:3], f[:, 3], u, w, np.column_stack([l_n, l_e]), yaw

    def yaw_level_at(self, t):
        """Return the level frame's (unwrapped) yaw at ``t`` from the samples, or None."""
        s = self.samples
        if not s or t < s[0][0] or t > s[-1][0] + 1.0:
            return None
        return float(np.interp(t, [e[0] for e in s], [e[1] for e in s]))

    def fit(self, t_ref, gyro_bias_sigma):
        """
        Fit the window: (psi [rad], sigma_psi^2 [rad^2], chi2, dof, speed [m/s]) or None.

        psi: the yaw of n' relative to north at ``t_ref``; sigma_psi^2 from the normal matrix
        (not scaled); None with too few fixes or too little travel.
        """
        if len(self.fixes) < self.min_fixes or len(self.samples) < 2:
            return None
        rows = self._rows(t_ref)
        if rows is None or len(rows[0]) < self.min_fixes:
            return None
        t, y, var, u, w, lev, _ = rows
        var = var + MODEL_SIGMA ** 2
        speed = 1.0
        for _ in range(2):
            # U + L / s: the lever arm's turn (with the speed of the previous pass)
            x = u + (lev - lev[0]) / max(speed, 0.05)
            sol = _solve(y, var, x, w, speed * max(gyro_bias_sigma, 1e-6))
            if sol is None:
                return None
            theta, cov, chi2, lag1 = sol
            a, c = theta[2], theta[3]
            speed = math.hypot(a, c)
        span = np.ptp(u[:, 0]) + np.ptp(u[:, 1])
        if speed * span < MIN_TRAVEL:
            return None
        g = np.array([-c, a]) / (speed * speed)
        dof = 2 * len(t) - 6 + 2                   # the prior on (e, f) counts twice
        return math.atan2(c, a), float(g @ cov[2:4, 2:4] @ g), chi2, dof, speed, lag1

    def heading(self, t_ref, gyro_bias_sigma, p_false_alarm=1.35e-3):
        """
        Return (yaw [rad], sigma [rad], speed [m/s]) at ``t_ref``, or None.

        None: too few fixes, too little travel, or a track that fits no rigid shape.
        """
        res = self.fit(t_ref, gyro_bias_sigma)
        y_ref = self.yaw_level_at(t_ref)
        if res is None or y_ref is None:
            return None
        psi, var, chi2, dof, speed, lag1 = res
        if lag1 > 3.0 / math.sqrt(len(self.fixes)):
            return None          # residuals not white: the sigma below would not hold
        if not chi2_threshold(dof, 1.0 - p_false_alarm) <= chi2 <= chi2_threshold(
                dof, p_false_alarm):
            return None          # no rigid track, or fixes far smoother than their covariance
        sigma = math.sqrt(max(1.0, chi2 / dof) * var)
        return math.remainder(y_ref + psi, 2.0 * math.pi), sigma, speed


def _solve(y, var, u, w, prior_sigma):
    """Weighted least squares of the module docstring: (theta, cov, chi2, lag-1 r) or None."""
    n = len(y)
    h = np.zeros((2 * n, 6))
    h[0::2, 0] = 1.0
    h[1::2, 1] = 1.0
    h[0::2, 2], h[0::2, 3] = u[:, 0], -u[:, 1]          # M(a, c) U
    h[1::2, 2], h[1::2, 3] = u[:, 1], u[:, 0]
    h[0::2, 4], h[0::2, 5] = w[:, 0], -w[:, 1]          # M(e, f) W
    h[1::2, 4], h[1::2, 5] = w[:, 1], w[:, 0]
    wt = np.repeat(1.0 / var, 2)
    z = y.reshape(-1)
    normal = h.T @ (h * wt[:, None])
    normal[4, 4] += 1.0 / prior_sigma ** 2
    normal[5, 5] += 1.0 / prior_sigma ** 2
    try:
        cov = np.linalg.inv(normal)
    except np.linalg.LinAlgError:
        return None
    theta = cov @ (h.T @ (wt * z))
    res = z - h @ theta
    chi2 = float(wt @ (res * res)) + float(theta[4:6] @ theta[4:6]) / prior_sigma ** 2
    # lag-1 autocorrelation of the normalised residuals, per axis, then averaged
    e = (res * np.sqrt(wt)).reshape(-1, 2)
    den = float(np.sum(e * e))
    lag1 = float(np.sum(e[1:] * e[:-1])) / den if den > 0.0 else 0.0
    return theta, cov, chi2, lag1
