"""
The engine's last guard: no numerical error escapes its input methods (`guarded`).

The watchdog (`watchdog.Health.watch`) checks the state and the covariance once a second;
between two checks a state that left every physical bound (a speed of 4e10 m/s, a sigma of
1e138 after a position reset, back-stamped IMU samples and a late fix) can raise from numpy
or the math module: `math domain error` out of the strapdown's gravity, numpy's LinAlgError,
an OverflowError.  `guarded` wraps `InsEngine.add_measurement` and `guarded_sample`
`InsEngine.add_imu` (the same guard): such an error resets the engine, and the engine aligns
again from the next good data, as after any reset (``degraded`` names the reason meanwhile,
the /diagnostics level is ERROR).  The call returns False (the sample or the measurement not
used).  The reset's reason is a FIXED text (`NUMERICAL_ERROR` and the method's name),
counted in ``counters['numerical_errors']``; the error itself is in ``last_event`` and in
``StateGuard.last_error``.  Raised during a replay of the history (a late measurement), the
error goes on up to the call that started the replay (the replay's own ``finally`` ends it),
which resets.  A reset that fails too (a state too broken to carry anything from it) builds
the engine anew from its configuration, the counters kept.

Only `GUARDED` is caught: a state out of bounds.  Any other exception (a TypeError, an
AttributeError: a programming error) is not hidden here; it goes on to the caller, where the
node's callback guard (`ros/guarded_node`) counts and reports it as ERROR and replay ends
with a traceback, so that tests fail on it.  The fix for such an error is its cause (red
team N1: a heading-free output row without an IMU sample, `Initializer.has_output`).
"""

import functools

import numpy as np

NUMERICAL_ERROR = 'numerical error in'     # the reset reason: '<this> add_imu'
# what a state out of bounds raises: ValueError covers `math domain error` and numpy's
# LinAlgError; ArithmeticError covers OverflowError, ZeroDivisionError, FloatingPointError
GUARDED = (ArithmeticError, ValueError, np.linalg.LinAlgError)


class StateGuard:
    """What the guard caught: ``caught`` errors in all, ``last_error`` (method, text)."""

    __slots__ = ('caught', 'last_error')

    def __init__(self):
        self.caught = 0
        self.last_error = None


def recover(eng, method, exc):
    """Reset ``eng`` after ``exc`` raised by its ``method`` (module docstring); return False."""
    guard = eng.__dict__.setdefault('state_guard', StateGuard())
    guard.caught += 1
    guard.last_error = (method, f'{type(exc).__name__}: {exc}')
    reason = f'{NUMERICAL_ERROR} {method}'
    try:
        eng.reset(reason)
    except GUARDED:
        counters = eng.counters
        eng.__init__(eng.cfg)               # nothing to carry from a state this broken
        eng.counters.update(counters)
        eng.state_guard = guard
        eng.reset(reason)
    eng.counters['numerical_errors'] += 1
    eng.last_event = f'reset: {reason} ({guard.last_error[1]})'
    return False


def guarded(method):
    """Wrap an engine input method: a `GUARDED` error resets the engine (module docstring)."""
    name = method.__name__

    @functools.wraps(method)
    def call(eng, *args, **kwargs):
        try:
            return method(eng, *args, **kwargs)
        except GUARDED as exc:
            if eng.timeline.replaying:
                raise                      # to the call that started the replay
            return recover(eng, name, exc)
    return call


def guarded_sample(method):
    """
    `guarded` for ``add_imu(t, gyro, accel, _stationary=None)``, its arguments written out.

    The same guard, without packing the arguments into a tuple and a dict at every IMU
    sample (0.25 us a call, a sixtieth of the sample's cost).
    """
    name = method.__name__

    @functools.wraps(method)
    def call(eng, t, gyro, accel, _stationary=None):
        try:
            return method(eng, t, gyro, accel, _stationary)
        except GUARDED as exc:
            if eng.timeline.replaying:
                raise                      # to the call that started the replay
            return recover(eng, name, exc)
    return call
