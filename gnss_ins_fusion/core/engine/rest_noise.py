"""
The IMU's white noise as mounted, measured at rest: a floor under the configured ARW and VRW.

A datasheet (or bench Allan) figure is the sensor alone.  Mounted in a vehicle with its engine
running, the vibration aliased by the sampling adds white noise of its own: on the real car
(gnss_imu_car/drive_0708, a consumer ICM-45686 at 100 Hz, parked with the engine on) the
Allan deviation at 0.5 s gives an angle random walk of 2.8, 3.9, 0.45 deg/sqrt(h) per axis
against the consumer preset's 0.3, and a velocity random walk of 0.28-0.41 m/s/sqrt(h)
against 0.1.  With the preset the attitude sigma stayed at 0.03-0.08 deg while one bump
integrated to a 1.3 deg pitch error; a 30 s outage then drifted 73 m with a predicted
position sigma of 2 m, and the fixes after it were rejected for 10 s (12.7 m RMSE with GNSS).

`RestNoise` takes every sample in blocks of `TAU` seconds and keeps a block when, at its end,
the engine's solution (navigating or heading-free) is slower than `REST_SPEED` and the
block's mean rate is below `MAX_STATIC_RATE` (rest by the solution, not by the stationary
detector, whose thresholds this car's vibration at rest exceeds: it found 1.5 s of rest in
the first 38 s, at the start of motion).  Per axis, the Allan variance at TAU from the
differences of consecutive kept block means [IEEE Std 952-1997, Annex C]:

    AVAR(tau) = 1/2 E[(m_k+1 - m_k)^2],   white density^2 = AVAR(tau) tau

(a constant bias and gravity cancel in the differences; for white noise the estimate is its
density at any tau).  E[d^2] is the mean of the d^2 at most `OUTLIER` x their median (a
Gaussian d exceeds that with probability 1e-6): blocks where motion begins are not rest.
The densities of the three axes are averaged in variance (the filter's noise model is
isotropic).  From `MIN_PAIRS` pairs on (5.5 s of rest) the engine raises its white-noise
densities to at least these (`Propagator.set_white_psd`), never below the configuration.
All rests are pooled (the last `MAX_PAIRS` pairs).  Cost: in motion one comparison per
sample and the solution's speed every `TAU`; at rest six additions per sample; the medians
once per kept block.
"""

import collections
import math

from gnss_ins_fusion.core.init.quiet_level import MAX_STATIC_RATE

TAU = 0.5              # [s] block length (the Allan tau)
MIN_PAIRS = 10         # pairs of consecutive blocks before the estimate is used
MAX_GAP = 0.05         # [s] a longer interval between samples ends the chain of blocks
MAX_PAIRS = 1200       # pairs kept (10 min of rest)
OUTLIER = 25.0         # a d^2 above this x the median of its axis is motion, not rest
# [m/s] below this (and zupt.max_speed) the solution is at rest: a slow rover is in motion
# (the Husky bag's blocks below 0.5 m/s gave 16-19 deg/sqrt(h); none below 0.3)
REST_SPEED = 0.3


class RestNoise:
    """Allan variance at `TAU` of gyro and accelerometer at rest (module docstring)."""

    __slots__ = ('t_block', 't_last', 'n', 'sums', 'prev', 'pairs', 'changes', 't_skip')

    def __init__(self):
        # (sample time, densities) of the engine's recent changes: a replay of the history
        # (a late measurement) makes them again at the same samples
        self.changes = collections.deque(maxlen=64)
        # squared differences of consecutive block means, gyro x y z then accel x y z
        self.pairs = collections.deque(maxlen=MAX_PAIRS)
        self.t_last = None
        self.prev = None                # the previous kept block's mean
        self.t_skip = -math.inf         # no sample is needed before (the caller tests it)
        self.restart()

    def restart(self):
        """Start a new block."""
        self.t_block = None
        self.n = 0
        self.sums = [0.0] * 6

    def add(self, t, w, f, is_slow):
        """
        Add one sample: t [s], rates [rad/s], specific force [m/s^2].

        ``is_slow()`` is asked at the start and at the end of each block; a block that does
        not start slow is skipped: the caller need not call before ``t_skip``.  Returns True
        when the estimate changed and is usable (`psd`).
        """
        if self.t_last is not None and not 0.0 < t - self.t_last <= MAX_GAP:
            self.restart()
            self.prev = None
        self.t_last = t
        if self.t_block is None:
            if not is_slow():
                self.t_skip = t + TAU
                self.t_last = self.prev = None
                return False
            self.t_block = t
        s = self.sums
        s[0] += w[0]
        s[1] += w[1]
        s[2] += w[2]
        s[3] += f[0]
        s[4] += f[1]
        s[5] += f[2]
        self.n += 1
        if t - self.t_block < TAU - 1e-9:
            return False
        n = self.n
        mean = [x / n for x in s]
        self.restart()
        prev = self.prev
        if (mean[0] * mean[0] + mean[1] * mean[1] + mean[2] * mean[2]
                >= MAX_STATIC_RATE * MAX_STATIC_RATE or not is_slow()):
            self.prev = None
            return False
        self.prev = mean
        if prev is None:
            return False
        self.pairs.append(tuple((mean[k] - prev[k]) ** 2 for k in range(6)))
        return len(self.pairs) >= MIN_PAIRS

    def psd(self):
        """Return (accel [m^2/s^3], gyro [rad^2/s]) white densities, or None before enough."""
        n = len(self.pairs)
        if n < MIN_PAIRS:
            return None
        avar_tau = []
        for k in range(6):
            d2 = sorted(p[k] for p in self.pairs)
            limit = OUTLIER * 0.5 * (d2[(n - 1) // 2] + d2[n // 2])
            kept = [x for x in d2 if x <= limit]
            avar_tau.append(0.5 * sum(kept) / len(kept) * TAU)
        # the three axes averaged in variance (the filter's noise is isotropic)
        return (sum(avar_tau[3:]) / 3.0, sum(avar_tau[:3]) / 3.0)

    @staticmethod
    def density_units(psd):
        """Return (VRW [m/s/sqrt(h)], ARW [deg/sqrt(h)]) of ``psd`` (for reports)."""
        return 60.0 * math.sqrt(psd[0]), 60.0 * math.degrees(math.sqrt(psd[1]))
