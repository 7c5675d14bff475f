"""
An estimate carried over a reset of the engine: kept at the reset, set at the next start.

A reset drops the solution, not what the vehicle and its sensors are: the mounting
(`mounting`), the wheel-odometry scale (`odo_scale`), the IMU's own errors over a gap reset
(`imu_guard`) and the TOFF state (`toff_state`) outlive it.  Each part keeps its estimate and
its covariance block in a `Carry` when the engine resets (`Carry.keep`), and its next start
reads it back (`Carry.take`, or the attributes where the value stays the part's own between
starts, the mounting) and writes the block into P0 with `set_block`: the carried states are
independent of the new start's position, velocity and attitude.  A block kept with its
process-noise rate grows by it over the time from the reset to the start,
    P(t) = P(t_kept) + diag(q_rate) (t - t_kept),
[the random walk's variance, Groves 2nd ed. Sec. 14.2.2].
"""

import numpy as np


class Carry:
    """One part's (value, covariance) kept over a reset, with its time and its growth rate."""

    __slots__ = ('value', 'cov', 't', 'q_rate')

    def __init__(self):
        self.drop()

    def drop(self):
        """Forget what was kept: the next start takes its prior."""
        self.value = self.cov = self.t = self.q_rate = None

    @property
    def held(self):
        """Whether an estimate is kept."""
        return self.value is not None

    def keep(self, value, cov, t=None, q_rate=None):
        """
        Keep ``value`` and its covariance ``cov`` (as given: the caller copies) for the next start.

        ``t`` [s] the time of the reset and ``q_rate`` the diagonal of its process noise per
        second, for a covariance that grows until the start (`take`); None: it does not.
        """
        if not (_finite(value) and _finite(cov)):
            # a broken state (NaN, inf) carried into every new start reset it again, forever
            # (a mounting of NaN: `state_guard`'s fuzz): the next start takes its prior
            return self.drop()
        self.value, self.cov, self.t, self.q_rate = value, cov, t, q_rate

    def peek(self, prior):
        """Return the kept (value, covariance), or ``prior`` when nothing is kept."""
        return prior if self.value is None else (self.value, self.cov)

    def take(self, t=None):
        """
        Return the kept (value, covariance) and forget it; None when nothing is kept.

        With a growth rate the covariance is the one at ``t`` [s] (module docstring), and a
        start before the reset (a clock that went back) takes nothing.
        """
        value, cov, t_kept, q_rate = self.value, self.cov, self.t, self.q_rate
        self.drop()
        if value is None:
            return None
        if q_rate is not None:
            if t < t_kept:
                return None
            cov = cov + np.diag(q_rate * (t - t_kept))
        return value, cov


def _finite(x):
    """Tell whether ``x`` (None, a number, an array, a tuple of them) has no NaN or inf."""
    if x is None:
        return True
    if isinstance(x, (tuple, list)):
        return all(_finite(e) for e in x)
    try:
        return bool(np.all(np.isfinite(np.asarray(x, dtype=float))))
    except (TypeError, ValueError):
        return True                       # not numbers: not ours to judge


def set_block(P0, ix, cov):
    """
    Set ``cov`` as the covariance of the error states ``ix`` in ``P0`` (in place).

    Their rows and columns are zeroed first: independent of the other states of the start.
    """
    for k in ix:
        P0[k, :] = 0.0
        P0[:, k] = 0.0
    P0[np.ix_(ix, ix)] = cov


def start_carried(engine, nav, P0, placed):
    """
    Return (nav, P0) of a start with what outlived the last reset set into them.

    In this order: the IMU's errors over a gap reset (`imu_guard`), the mounting (``placed``:
    the position is the antenna's moved with ``nav``'s attitude before it, `Mounting.start`),
    the time offset (`time_offset`), the odometry scale (`odo_scale`), the GPOS states'
    variance (`fix_error`).
    """
    last = engine.propagator.last
    nav, P0 = engine.imu_guard.carry_sensors(nav, P0)
    nav, P0 = engine.mounting.start(nav, P0, placed)
    nav, P0 = engine.time_offset.start(nav, P0, engine.idx, None if last is None else last[2])
    nav, P0 = engine.odo_scale.start(nav, P0)
    return nav, engine.fix_error.start(P0)


def keep_carried(engine):
    """Keep, at a reset, what outlives it: the mounting, the time offset, the odometry scale."""
    engine.mounting.keep()
    engine.time_offset.keep()
    engine.odo_scale.keep()
