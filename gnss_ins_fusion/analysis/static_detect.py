"""
Static stretches of an IMU recording, from per-window statistics.

The recording is cut into windows of about ``window`` seconds; `WindowStats` keeps each
window's mean and standard deviation per channel (gyro x, y, z [rad/s], accel x, y, z
[m/s^2]), fed chunk by chunk (12 floats per window: 10 h in 1 s windows is 3 MB).

A window is moving when, on any channel:

- its standard deviation exceeds ``std_factor`` times the channel's quiet level (the larger of
  the 1st percentile of all windows' standard deviations and 5 % of their median, so that a
  recording that is mostly driving still finds its quiet level in its few stops): the
  vibration of driving, handling or an idling engine;
- its gyro mean is more than ``gyro_mean_tol`` from the median gyro mean of the recording (a
  steady turn, which a standard deviation does not show; at rest the gyros read only their
  bias and the Earth rate);
- its accelerometer mean differs from the previous window's by more than ``accel_step_tol``
  (a start, a stop, a change of tilt).

Static stretches are the runs of windows that are not moving, less one window at each end
that borders motion, at least ``min_stretch`` long.
"""

import dataclasses

import numpy as np

WINDOW = 1.0                 # [s]
STD_FACTOR = 3.0             # [-]
GYRO_MEAN_TOL = np.radians(0.2)   # [rad/s]
ACCEL_STEP_TOL = 0.1         # [m/s^2]
MIN_STRETCH = 5.0            # [s]


class WindowStats:
    """Per-window mean and std of (n, 6) samples, fed in chunks with their times."""

    def __init__(self, n_per_window):
        self.n = max(int(n_per_window), 4)
        self.carry_t = np.zeros(0)
        self.carry_x = np.zeros((0, 6))
        self.t0, self.t1, self.mean, self.std = [], [], [], []

    def add(self, t, x):
        t = np.concatenate((self.carry_t, t))
        x = np.concatenate((self.carry_x, x))
        k = len(t) // self.n * self.n
        if k:
            xs = x[:k].reshape(-1, self.n, 6)
            ts = t[:k].reshape(-1, self.n)
            # copies: a column view would keep the whole chunk's times alive
            self.t0.append(ts[:, 0].copy())
            self.t1.append(ts[:, -1].copy())
            self.mean.append(xs.mean(axis=1))
            self.std.append(xs.std(axis=1))
        self.carry_t, self.carry_x = t[k:].copy(), x[k:].copy()

    def break_window(self):
        """Drop the partial window (at a gap: a window never spans one)."""
        self.carry_t, self.carry_x = np.zeros(0), np.zeros((0, 6))

    def arrays(self):
        if not self.t0:
            return np.zeros(0), np.zeros(0), np.zeros((0, 6)), np.zeros((0, 6))
        return (np.concatenate(self.t0), np.concatenate(self.t1), np.concatenate(self.mean),
                np.concatenate(self.std))


@dataclasses.dataclass
class StaticResult:
    """
    The static stretches of a recording and why the other windows were moving.

    moving (W,) bool per window; stretches [(t_start, t_end)] [s]; short: the static runs
    dropped for being under min_stretch [(t_start, t_end)]; reasons: moving windows by cause.
    """

    moving: np.ndarray
    stretches: list
    short: list
    reasons: dict

    @property
    def static_time(self):
        return sum(b - a for a, b in self.stretches)


def find_static(stats, std_factor=STD_FACTOR, gyro_mean_tol=GYRO_MEAN_TOL,
                accel_step_tol=ACCEL_STEP_TOL, min_stretch=MIN_STRETCH):
    """`StaticResult` of a `WindowStats` (module docstring)."""
    t0, t1, mean, std = stats.arrays()
    w = len(t0)
    if not w:
        return StaticResult(np.zeros(0, bool), [], [], {})
    quiet = np.maximum(np.percentile(std, 1, axis=0), 0.05 * np.median(std, axis=0))
    quiet = np.maximum(quiet, 1e-12)
    noisy = np.any(std > std_factor * quiet, axis=1)
    turning = np.any(np.abs(mean[:, :3] - np.median(mean[:, :3], axis=0)) > gyro_mean_tol,
                     axis=1)
    step = np.zeros(w, bool)
    # a window that follows on (no gap) and whose accelerometer mean jumped
    follows = np.concatenate(([False], t0[1:] - t1[:-1] < 2.0 * (t1[0] - t0[0] + 1e-9)))
    jump = np.any(np.abs(np.diff(mean[:, 3:], axis=0)) > accel_step_tol, axis=1)
    step[1:] = jump & follows[1:]
    moving = noisy | turning | step
    reasons = {'vibration': int(noisy.sum()), 'turning': int(turning.sum()),
               'accel_step': int(step.sum())}
    stretches, short = [], []
    i = 0
    while i < w:
        if moving[i]:
            i += 1
            continue
        j = i
        while j + 1 < w and not moving[j + 1] and follows[j + 1]:
            j += 1
        lo = i + 1 if i > 0 and moving[i - 1] else i          # margin next to motion
        hi = j - 1 if j + 1 < w and moving[j + 1] else j
        if hi >= lo:
            span = (float(t0[lo]), float(t1[hi]))
            (stretches if span[1] - span[0] >= min_stretch else short).append(span)
        i = j + 1
    return StaticResult(moving, stretches, short, reasons)
