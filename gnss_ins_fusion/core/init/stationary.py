"""
Stationary (zero-velocity) detection from raw IMU samples, O(1) per sample.

A sliding time window of length T holds the latest samples.  Its statistics, in physical
units, are the SHOE / GLRT-style energies of the deviations from the window means
[Skog, Handel, Nilsson, Rantakokko 2010, "Zero-velocity detection - an algorithm
evaluation", IEEE TBME 57(11); Groves Sec. 15.3]:

    accel_std = sqrt( 1/N sum_k |f_k - f_mean|^2 )        [m/s^2]
    gyro_std  = sqrt( 1/N sum_k |w_k - w_mean|^2 )        [rad/s]

(vector deviations: white noise of sigma per axis gives about sqrt(3) sigma).  Optional
extra tests reject motion that is smooth over the window:

    gyro_mean_thresh:  |w_mean| <= thresh  [rad/s]  (a steady turn; pass bias-compensated
                       rates, or set it above the gyro bias)
    gravity_tol:       | |f_mean| - g | <= tol  [m/s^2]  (a steady acceleration)

Decision with hysteresis: the detector enters 'stationary' once every test passes for
``min_static_s`` continuously, and leaves it once a test fails with the thresholds multiplied
by ``exit_factor`` for ``min_moving_s``.  A time step backwards or a gap above ``max_gap_s``
restarts the window (not stationary until it is full again).

Implementation: a deque ring buffer and running sums of (x - K) and (x - K)^2 with a shift K
(the window mean at the last re-summation), re-summed every ``RESUM_EVERY`` samples to stop
floating-point drift; plain Python floats only (no per-sample numpy allocation).
"""

import collections
import math

RESUM_EVERY = 4096
_SQRT = math.sqrt
STANDARD_GRAVITY = 9.80665


class StationaryDetector:
    """
    Sliding-window zero-velocity detector.

    Parameters
    ----------
    window_s : float
        Window length T [s] (e.g. 0.5).
    accel_std_thresh : float
        Threshold on accel_std [m/s^2].
    gyro_std_thresh : float
        Threshold on gyro_std [rad/s].
    gyro_mean_thresh : float, optional
        Threshold on |mean gyro rate| [rad/s]; None disables the test.
    gravity_tol : float, optional
        Tolerance on | |mean specific force| - gravity | [m/s^2]; None disables the test.
    gravity : float
        Local gravity magnitude for ``gravity_tol`` [m/s^2].
    min_static_s : float
        Time all tests must pass before declaring stationary [s].
    min_moving_s : float
        Time the exit tests must fail before declaring moving [s] (0: at once).
    exit_factor : float
        Hysteresis: thresholds are multiplied by this (>= 1) while stationary.
    max_gap_s : float, optional
        Largest sample gap before the window restarts [s]; default ``window_s``.
    min_samples : int
        Fewest samples in a full window for a decision.
    quiet : QuietLevel, optional
        Adaptive thresholds: each window's stds update it and the two std thresholds become
        its thresholds (`quiet_level`); the given ones are used until the first full window.

    """

    def __init__(self, window_s, accel_std_thresh, gyro_std_thresh, gyro_mean_thresh=None,
                 gravity_tol=None, gravity=STANDARD_GRAVITY, min_static_s=0.0,
                 min_moving_s=0.0, exit_factor=1.5, max_gap_s=None, min_samples=5,
                 quiet=None):
        if window_s <= 0.0 or accel_std_thresh <= 0.0 or gyro_std_thresh <= 0.0:
            raise ValueError('window_s and the thresholds must be positive')
        if exit_factor < 1.0:
            raise ValueError('exit_factor must be >= 1')
        self.window_s = float(window_s)
        self.accel_std_thresh = float(accel_std_thresh)
        self.gyro_std_thresh = float(gyro_std_thresh)
        self.gyro_mean_thresh = None if gyro_mean_thresh is None else float(gyro_mean_thresh)
        self.gravity_tol = None if gravity_tol is None else float(gravity_tol)
        self.gravity = float(gravity)
        self.min_static_s = float(min_static_s)
        self.min_moving_s = float(min_moving_s)
        self.exit_factor = float(exit_factor)
        self.max_gap_s = self.window_s if max_gap_s is None else float(max_gap_s)
        self.min_samples = max(2, int(min_samples))
        self.quiet = quiet
        self.reset()

    # ------------------------------------------------------------------ state
    def reset(self):
        """Empty the window and return to 'moving'."""
        self._buf = collections.deque()
        self._k = [0.0] * 6            # shift K: gyro xyz, accel xyz
        self._s1 = [0.0] * 6           # sum (x - K)
        self._s2 = [0.0] * 6           # sum (x - K)^2
        self._n_since_resum = 0
        self._t_start = None
        self._t_last = None
        self._stationary = False
        self._cand_since = None
        self._fail_since = None
        self.stationary_since = None
        self.accel_std = math.inf
        self.gyro_std = math.inf
        self.gyro_mean_norm = math.inf
        self.accel_mean_norm = math.nan
        self.ready = False

    @property
    def is_stationary(self):
        """Latest decision (bool)."""
        return self._stationary

    @property
    def statistic(self):
        """Return the SHOE-style normalised value (accel_std/thr)^2 + (gyro_std/thr)^2 [-]."""
        return ((self.accel_std / self.accel_std_thresh) ** 2
                + (self.gyro_std / self.gyro_std_thresh) ** 2)

    # ------------------------------------------------------------- internals
    def _resum(self):
        """Recompute the running sums from the buffer with K = the current window mean."""
        n = len(self._buf)
        k = [sum(s[j + 1] for s in self._buf) / n for j in range(6)]
        self._k = k
        self._s1 = [sum(s[j + 1] - k[j] for s in self._buf) for j in range(6)]
        self._s2 = [sum((s[j + 1] - k[j]) ** 2 for s in self._buf) for j in range(6)]
        self._n_since_resum = 0

    def _tests_pass(self, scale):
        if self.accel_std > scale * self.accel_std_thresh:
            return False
        if self.gyro_std > scale * self.gyro_std_thresh:
            return False
        if self.gyro_mean_thresh is not None and \
                self.gyro_mean_norm > scale * self.gyro_mean_thresh:
            return False
        if self.gravity_tol is not None and \
                abs(self.accel_mean_norm - self.gravity) > scale * self.gravity_tol:
            return False
        return True

    # ------------------------------------------------------------------- API
    def update(self, t, gyro, accel):
        """
        Add one IMU sample and return the decision.

        Parameters
        ----------
        t : float
            Sample time [s].
        gyro : sequence of 3 floats
            Angular rate, body frame [rad/s].
        accel : sequence of 3 floats
            Specific force, body frame [m/s^2].

        Returns
        -------
        bool
            True while stationary.

        """
        t = float(t)
        t_last = self._t_last
        if t_last is not None and (t < t_last or t - t_last > self.max_gap_s):
            self.reset()
        if self._t_start is None:
            self._t_start = t
        self._t_last = t
        # the sums below, unrolled and inlined (this runs at `DETECTOR_RATE` per stream): add
        # the sample's (x - K) and (x - K)^2, remove those of the samples older than T
        g0, g1, g2 = float(gyro[0]), float(gyro[1]), float(gyro[2])
        a0, a1, a2 = float(accel[0]), float(accel[1]), float(accel[2])
        buf = self._buf
        if not buf:
            self._k = [g0, g1, g2, a0, a1, a2]
            self._s1 = [0.0] * 6
            self._s2 = [0.0] * 6
        buf.append((t, g0, g1, g2, a0, a1, a2))
        # the sums as local floats (fewer operations than in-place list entries), stored back
        k0, k1, k2, k3, k4, k5 = self._k
        p0, p1, p2, p3, p4, p5 = self._s1
        q0, q1, q2, q3, q4, q5 = self._s2
        g0 -= k0
        g1 -= k1
        g2 -= k2
        a0 -= k3
        a1 -= k4
        a2 -= k5
        p0 += g0
        p1 += g1
        p2 += g2
        p3 += a0
        p4 += a1
        p5 += a2
        q0 += g0 * g0
        q1 += g1 * g1
        q2 += g2 * g2
        q3 += a0 * a0
        q4 += a1 * a1
        q5 += a2 * a2
        # keep the samples in (t - T, t]
        t_min = t - self.window_s
        while buf[0][0] <= t_min:
            _, g0, g1, g2, a0, a1, a2 = buf.popleft()
            g0 -= k0
            g1 -= k1
            g2 -= k2
            a0 -= k3
            a1 -= k4
            a2 -= k5
            p0 -= g0
            p1 -= g1
            p2 -= g2
            p3 -= a0
            p4 -= a1
            p5 -= a2
            q0 -= g0 * g0
            q1 -= g1 * g1
            q2 -= g2 * g2
            q3 -= a0 * a0
            q4 -= a1 * a1
            q5 -= a2 * a2
            if not buf:
                break
        self._s1 = [p0, p1, p2, p3, p4, p5]
        self._s2 = [q0, q1, q2, q3, q4, q5]
        self._n_since_resum += 1
        if self._n_since_resum >= RESUM_EVERY:
            self._resum()
            k0, k1, k2, k3, k4, k5 = self._k
            p0, p1, p2, p3, p4, p5 = self._s1
            q0, q1, q2, q3, q4, q5 = self._s2
        n = len(buf)
        self.ready = (t - self._t_start >= self.window_s * (1.0 - 1e-9)
                      and n >= self.min_samples)
        if not self.ready:
            self._stationary = False
            self._cand_since = None
            return False
        # the window's statistics: var = E[(x-K)^2] - (E[x-K])^2, clipped at 0 against
        # round-off (max(0, v), the builtin's choice written out); the vector stds and the
        # norms of the means
        inv = 1.0 / n
        m0, m1, m2, m3, m4, m5 = p0 * inv, p1 * inv, p2 * inv, p3 * inv, p4 * inv, p5 * inv
        v0, v1, v2 = q0 * inv - m0 * m0, q1 * inv - m1 * m1, q2 * inv - m2 * m2
        v3, v4, v5 = q3 * inv - m3 * m3, q4 * inv - m4 * m4, q5 * inv - m5 * m5
        vg = ((v0 if v0 > 0.0 else 0.0) + (v1 if v1 > 0.0 else 0.0)
              + (v2 if v2 > 0.0 else 0.0))
        va = ((v3 if v3 > 0.0 else 0.0) + (v4 if v4 > 0.0 else 0.0)
              + (v5 if v5 > 0.0 else 0.0))
        g0, g1, g2 = k0 + m0, k1 + m1, k2 + m2
        a0, a1, a2 = k3 + m3, k4 + m4, k5 + m5
        self.accel_std = accel_std = _SQRT(va)
        self.gyro_std = gyro_std = _SQRT(vg)
        self.gyro_mean_norm = _SQRT(g0 * g0 + g1 * g1 + g2 * g2)
        self.accel_mean_norm = _SQRT(a0 * a0 + a1 * a1 + a2 * a2)
        if self.quiet is not None:
            self.accel_std_thresh, self.gyro_std_thresh = self.quiet.update(
                t, accel_std, gyro_std)

        if not self._stationary:
            if self._tests_pass(1.0):
                if self._cand_since is None:
                    self._cand_since = t
                if t - self._cand_since >= self.min_static_s:
                    self._stationary = True
                    self.stationary_since = t
                    self._fail_since = None
            else:
                self._cand_since = None
        else:
            if self._tests_pass(self.exit_factor):
                self._fail_since = None
            else:
                if self._fail_since is None:
                    self._fail_since = t
                if t - self._fail_since >= self.min_moving_s:
                    self._stationary = False
                    self._cand_since = None
                    self.stationary_since = None
        return self._stationary
