"""
The IMU side of the time-offset estimate: the heading and speed series (`time_offset`).

psi, the heading integrated from the IMU's rate about the down direction, and U, the integral
of the forward specific force, stored at `STORE_RATE` in a ring buffer long enough for the
course window and the search (`toff_search`).  The per-sample work is a sum of the rate and
the specific force (`ImuSeries.add_imu`); the sums are integrated at `STORE_RATE`
(`ImuSeries._integrate`).  `time_offset.TimeOffset` is built on it (its ``mode``, ``engine``,
``speed``, ``course`` and ``speeds`` are read and cleared here).
"""

import math

import numpy as np

STORE_RATE = 50.0          # [Hz] IMU heading samples kept (the sums between integrated)
MAX_GAP = 0.5              # [s] an IMU gap longer than this restarts the series
LOWPASS_TAU = 1.0          # [s] low-pass of the specific force for the down direction
STORE_STEP = 1.0 / STORE_RATE


class ImuSeries:
    """The heading psi and the speed U of the IMU, over the last ``span`` s (docstring)."""

    def __init__(self, span):
        n = int(span * STORE_RATE)
        self.hist_t = np.full(n, np.nan)
        self.hist_psi = np.zeros(n)
        self.hist_u = np.zeros(n)
        self.hist_n = n             # the ring's length
        self.n_hist = 0
        self.psi = 0.0
        self.u = 0.0                # integral of the forward specific force [m/s]
        self.t_last = None
        self.t_store = -math.inf
        self.down = None            # low-passed specific force, FRD [m/s^2]
        # sums of w and f (IMU frame) and their count since t_sums, integrated at STORE_RATE
        # (attributes, not a list: fewer operations per sample)
        self._zero_sums()
        self.t_sums = None

    def add_imu(self, t, w, f, pva=None):
        """
        Sum the rate and the specific force of an IMU sample (scalar code: per sample).

        The sums are integrated at `STORE_RATE` (`_integrate`, their mean times the time
        since the last: 2.7 -> 1.5 us a call, where each sample was integrated, at 200 Hz
        with the navigation attitude; `test_time_offset_search`): the rate about the down
        direction and the forward force.  The samples a start replays (`startup`) were taken
        already; one before the latest means the clock went back: the history starts again;
        a gap restarts the series (`_restart`).
        """
        if self.mode == 'off':
            return
        eng = self.engine
        if eng is not None and eng.startup.replaying:
            return          # a start replays its buffer: samples taken already
        t_last = self.t_last
        if t_last is None or not 0.0 < t - t_last < MAX_GAP:
            self._restart(t, f)
            return
        self.t_last = t
        w0, w1, w2 = w
        f0, f1, f2 = f
        self.sum_w0 += w0
        self.sum_w1 += w1
        self.sum_w2 += w2
        self.sum_f0 += f0
        self.sum_f1 += f1
        self.sum_f2 += f2
        self.sum_n += 1.0
        if t >= self.t_store:
            self._integrate(t, pva)

    def _restart(self, t, f):
        """Start the series at the first sample, after a gap or a clock gone back."""
        if self.t_last is not None and t < self.t_last:
            # the clock went back: the history no longer matches the stamps
            self.n_hist, self.t_store = 0, -math.inf
        if self.t_last is not None:
            # the heading and speed series restart, and the samples before it go (one
            # constant would not fit across the turn and the speed change left out: a 1 s
            # IMU dropout read as 0.17 s)
            self.course, self.speeds = [], []
        self.down = [f[0], f[1], f[2]]
        self.t_last = self.t_sums = t
        self._zero_sums()

    def _zero_sums(self):
        """Empty the sums of the rates, the specific forces and their count."""
        self.sum_w0 = self.sum_w1 = self.sum_w2 = 0.0
        self.sum_f0 = self.sum_f1 = self.sum_f2 = 0.0
        self.sum_n = 0.0

    def _integrate(self, t, pva):
        """
        Integrate the sums since `t_sums` into the heading psi and the speed U; store them.

        ``pva`` (the navigation solution laid out by `strapdown.PVA_QUAT`, when there is
        one) gives the down direction from its attitude; without it the low-passed specific
        force does, less the centripetal acceleration of a forward speed (the latest GNSS
        speed): left in, its tilt, lagging the turn, read as a delay of some 0.05 s.  Over the
        1 / `STORE_RATE` s of the sums the down direction is taken as constant.
        """
        span = t - self.t_sums
        self.t_sums = t
        k = span / self.sum_n       # the samples' mean times the span: the integrals
        sw0, sw1, sw2 = self.sum_w0 * k, self.sum_w1 * k, self.sum_w2 * k
        sf0, sf1, sf2 = self.sum_f0 * k, self.sum_f1 * k, self.sum_f2 * k
        # (`_zero_sums`, inlined: at STORE_RATE)
        self.sum_w0 = self.sum_w1 = self.sum_w2 = 0.0
        self.sum_f0 = self.sum_f1 = self.sum_f2 = 0.0
        self.sum_n = 0.0
        d = self.down
        a = 1.0 / (LOWPASS_TAU + span)
        u = self.speed
        # f - w x (u, 0, 0): the specific force of gravity alone (means over the span)
        d[0] += a * (sf0 - span * d[0])
        d[1] += a * (sf1 - sw2 * u - span * d[1])
        d[2] += a * (sf2 + sw1 * u - span * d[2])
        self.u += sf0
        if pva is not None:
            # the third row of mat_nb: the down axis in the body frame
            qw, qx, qy, qz = pva[6], pva[7], pva[8], pva[9]
            self.psi += (2.0 * (qx * qz - qw * qy) * sw0 + 2.0 * (qy * qz + qw * qx) * sw1
                         + (qw * qw - qx * qx - qy * qy + qz * qz) * sw2)
        else:
            n = math.sqrt(d[0] * d[0] + d[1] * d[1] + d[2] * d[2])
            if n > 1.0:
                # the specific force points up: the rate about down is -w . f / |f|
                self.psi -= (sw0 * d[0] + sw1 * d[1] + sw2 * d[2]) / n
        self.t_store = t + STORE_STEP - 1e-9
        n = self.n_hist
        k = n % self.hist_n
        self.hist_t[k] = t
        self.hist_psi[k] = self.psi
        self.hist_u[k] = self.u
        self.n_hist = n + 1

    def _history(self):
        """Return the stored IMU series, oldest first, as (t, psi, U)."""
        n = min(self.n_hist, self.hist_t.size)
        k = self.n_hist % self.hist_t.size
        idx = np.arange(k - n, k) % self.hist_t.size
        return self.hist_t[idx], self.hist_psi[idx], self.hist_u[idx]
