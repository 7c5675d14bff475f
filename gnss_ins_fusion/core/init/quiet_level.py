"""
Stationary-detector thresholds from the data's own quiet level.

A threshold set from the configured (datasheet or Allan) noise is wrong on real vehicles both
ways: engine vibration at rest gives an accelerometer std of 0.04-0.15 m/s^2, above a
threshold of 4x the white noise, so no rest is ever found; an honest noise figure from a
noisy consumer IMU gives a threshold that a slow turn passes.  `QuietLevel` tracks the
smallest windowed std the detector has seen over the recent past (the quiet level: rest, when
there was one) and sets the threshold at ``factor`` times it, bounded below by the configured
floor and above by a physical limit that no rest exceeds.  A steady turn has a small spread
but a large mean rate: the detector's mean-rate test (`MAX_STATIC_RATE`) rejects it whatever
the thresholds.

The minimum is kept per block of ``block_s`` over ``memory_s`` (a ring of block minima, their
minimum computed once per block): O(1) per sample.
"""

import collections
import math

# [rad/s] a mean angular rate above this is never rest, whatever the spread: 2.9 deg/s is
# ten times a consumer gyro's 1000 deg/h bias, and a third of a slow rover's 9.6 deg/s turn
MAX_STATIC_RATE = 0.05


class QuietLevel:
    """
    The recent quiet level of two windowed stds and the thresholds from it.

    Parameters
    ----------
    floor : (float, float)
        Lowest thresholds (accelerometer [m/s^2], gyro [rad/s]): the configured noise.
    cap : (float, float)
        Highest thresholds: the physical limit of rest (vibration, not motion).
    factor : float
        Threshold = factor x quiet level, within [floor, cap].
    block_s, memory_s : float
        Block of the running minimum and how far back the quiet level reaches [s].

    """

    __slots__ = ('floor', 'cap', 'factor', 'block_s', '_blocks', '_block_end', '_cur', '_old',
                 'quiet')

    def __init__(self, floor, cap, factor=3.0, block_s=2.0, memory_s=120.0):
        self.floor = (float(floor[0]), float(floor[1]))
        self.cap = (max(float(cap[0]), self.floor[0]), max(float(cap[1]), self.floor[1]))
        self.factor = float(factor)
        self.block_s = float(block_s)
        self._blocks = collections.deque(maxlen=max(1, int(round(memory_s / block_s))))
        self.reset()

    def reset(self):
        """Forget the quiet level (a new stream)."""
        self._blocks.clear()
        self._block_end = None
        self._cur = [math.inf, math.inf]
        self._old = (math.inf, math.inf)      # minimum over the completed blocks
        self.quiet = (math.inf, math.inf)

    def update(self, t, accel_std, gyro_std):
        """Take one window's stds at time ``t``; return the thresholds (accel, gyro)."""
        cur = self._cur
        if self._block_end is None:
            self._block_end = t + self.block_s
        elif t >= self._block_end:
            # a block ends: the minimum over the completed blocks is computed once per block
            self._blocks.append((cur[0], cur[1]))
            cur[0] = cur[1] = math.inf
            self._block_end = t + self.block_s
            self._old = (min(b[0] for b in self._blocks), min(b[1] for b in self._blocks))
        if accel_std < cur[0]:
            cur[0] = accel_std
        if gyro_std < cur[1]:
            cur[1] = gyro_std
        old = self._old
        # min(cur, old), the builtin's choice (the first unless the second is smaller)
        qa = old[0] if old[0] < cur[0] else cur[0]
        qg = old[1] if old[1] < cur[1] else cur[1]
        self.quiet = (qa, qg)
        return self._thresholds(qa, qg)

    def thresholds(self):
        """Return the thresholds of the current quiet level: accel [m/s^2], gyro [rad/s]."""
        return self._thresholds(*self.quiet)

    def _thresholds(self, qa, qg):
        """Return `thresholds` of the quiet levels ``qa``, ``qg``."""
        k = self.factor
        ta = self.cap[0] if qa == math.inf else min(max(k * qa, self.floor[0]), self.cap[0])
        tg = self.cap[1] if qg == math.inf else min(max(k * qg, self.floor[1]), self.cap[1])
        return ta, tg


def floor_thresholds(cfg, dt):
    """
    Lowest detector thresholds (vector std) from the configuration and the sample interval.

    The configured ``zupt.accel_std`` / ``zupt.gyro_std``, and at least 2x the vector std of
    the configured white noise per sample (sqrt(3 * psd / dt)): below that not even a perfect
    rest passes.
    """
    noise = cfg.noise
    dt = max(dt, 1e-4)
    return (max(cfg.zupt_accel_std, 2.0 * math.sqrt(3.0 * noise.accel_psd / dt)),
            max(cfg.zupt_gyro_std, 2.0 * math.sqrt(3.0 * noise.gyro_psd / dt)))


def quiet_level(cfg, dt):
    """Build the quiet level of the ``zupt.*`` configuration, samples ``dt`` apart [s]."""
    return QuietLevel(floor_thresholds(cfg, dt), (cfg.zupt_accel_std_max, cfg.zupt_gyro_std_max),
                      factor=cfg.zupt_quiet_factor)
