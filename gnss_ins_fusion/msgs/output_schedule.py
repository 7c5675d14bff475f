"""
When the outputs are due: the one output schedule of `fusion_node` and `replay` (ROS-free).

After each IMU sample the engine took, `OutputSchedule.after_sample` says which outputs are
due, as bit flags: ``ODOMETRY`` (at most every ``odom_interval``; 0: every sample),
``FIX`` (the fused NavSatFix, only with an odometry message and at most every
``fix_interval``), ``SAMPLE`` (the replay's solution record and distance, every
``sample_interval``) and ``DIAGNOSTICS`` (every ``diag_interval``; the node reports on a
wall-clock timer instead).  An interval of None turns that output off.  Nothing is due for
a sample the engine holds (its stamp is off the stream) or while the engine has no state
(aligning, before the heading-free output); a stamp earlier than the last one (a bag loop,
a simulation reset) restarts every schedule.  Odometry and fix times are kept with a 1 ns
tolerance, so that a 100 Hz stream sampled at 10 Hz takes every 10th sample despite
rounding.
"""

import math

ODOMETRY, FIX, SAMPLE, DIAGNOSTICS = 1, 2, 4, 8
_TOLERANCE = 1e-9     # [s]


class OutputSchedule:
    """The next due time of each output (see the module docstring)."""

    __slots__ = ('odom_interval', 'fix_interval', 'sample_interval', 'diag_interval',
                 '_next_odom', '_next_fix', '_next_sample', '_next_diag', '_next_due', '_last')

    def __init__(self, odom_interval, fix_interval, sample_interval=None, diag_interval=None):
        self.odom_interval = odom_interval
        self.fix_interval = fix_interval
        self.sample_interval = sample_interval
        self.diag_interval = diag_interval
        self._last = -math.inf
        self.restart()

    @staticmethod
    def from_rate(rate):
        """Return the interval [s] of an output ``rate`` [Hz]; 0 for 0 (every sample)."""
        return 1.0 / rate if rate > 0.0 else 0.0

    def restart(self):
        """Make every enabled output due at the next sample."""
        off = math.inf
        self._next_odom = -math.inf if self.odom_interval is not None else off
        self._next_fix = -math.inf if self.fix_interval is not None else off
        self._next_sample = -math.inf if self.sample_interval is not None else off
        self._next_diag = -math.inf if self.diag_interval is not None else off
        self._next_due = -math.inf

    def after_sample(self, engine, t):
        """Return the outputs due after ``engine`` took the IMU sample stamped ``t`` (flags)."""
        if engine.time != t:
            return 0                      # held by the engine: its stamp is off the stream
        return self.step(t, engine.has_output)

    def step(self, t, ready=True):
        """Return the outputs due at ``t`` (flags); ``ready``: there is a state to output."""
        if t < self._last:
            self.restart()                # the clock went back
        self._last = t
        if t < self._next_due or not ready:
            return 0
        due = 0
        if t >= self._next_odom:
            due = ODOMETRY
            self._next_odom = t + self.odom_interval - _TOLERANCE
            if t >= self._next_fix:
                due |= FIX
                self._next_fix = t + self.fix_interval - _TOLERANCE
        if t >= self._next_sample:
            due |= SAMPLE
            self._next_sample = t + self.sample_interval
        if t >= self._next_diag:
            due |= DIAGNOSTICS
            self._next_diag = t + self.diag_interval
        self._next_due = min(self._next_odom, self._next_sample, self._next_diag)
        return due
