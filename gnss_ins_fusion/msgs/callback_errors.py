"""
Errors inside a node's callbacks: caught per callback, counted, reported, then a recovery.

An exception out of a ROS callback (a subscription's, a timer's) would end the node's
executor, and with it the node.  `CallbackErrors.wrap` runs a callback so that any
`Exception` it raises is caught: counted by callback name, warned about with a FIXED key
(`CALLBACK_ERROR` and the callback's name; the error's text apart) at most once every
``warn_interval`` seconds of wall time per (callback, error type), and followed by the node's
recovery (the fusion node: an engine reset, so that it aligns again from the next good
data; the monitor: a new session).  `status` turns the next report after an error into an
ERROR with the reason; `values` are the /diagnostics keys (``callback_errors``, the count;
``last_callback_error``, the callback, error type and text).  No ROS imports: the nodes'
`ros.guarded_node` wraps every callback it creates with this.
"""

import collections

from gnss_ins_fusion.msgs.rate_limit import RateLimit

CALLBACK_ERROR = 'callback error in'     # the fixed key: '<this> on_fix'
ERROR_LEVEL = 2                          # diagnostic_msgs/DiagnosticStatus ERROR


class CallbackErrors:
    """
    The errors caught in one node's callbacks (module docstring).

    ``warn``: a callable taking one line (a logger's error), or None; ``recover``: a callable
    taking the fixed reason, run after each error (its own error is counted, never raised).
    """

    def __init__(self, warn=None, recover=None, warn_interval=5.0):
        self.warn, self.recover = warn, recover
        self._limit = RateLimit(warn_interval)
        self.counts = collections.Counter()      # callback name -> errors
        self.last = None                         # (callback name, 'Type: text')
        self.unreported = None                   # the last error not yet in a report
        self.recovery_failures = 0

    def wrap(self, callback, name=None):
        """Return ``callback`` run under this guard (its name from ``__name__``)."""
        name = name or getattr(callback, '__name__', 'callback')

        def guarded(*args, **kwargs):
            try:
                return callback(*args, **kwargs)
            except Exception as exc:
                self.caught(name, exc)
        guarded.__name__ = name
        return guarded

    def caught(self, name, exc):
        """Count and report ``exc`` raised in callback ``name``; run the recovery."""
        key = f'{CALLBACK_ERROR} {name}'
        text = f'{type(exc).__name__}: {exc}'
        self.counts[name] += 1
        self.last = self.unreported = (name, text)
        if self.warn is not None and self._limit.allow((name, type(exc).__name__)):
            self.warn(f'{key} ({self.counts[name]} so far; recovering, see /diagnostics): '
                      f'{text}')
        if self.recover is not None:
            try:
                self.recover(key)
            except Exception as again:              # counted; the node goes on regardless
                self.recovery_failures += 1
                self.last = self.unreported = (name, f'{text}; recovery failed: '
                                                     f'{type(again).__name__}: {again}')

    @property
    def total(self):
        """Return the errors caught in all."""
        return sum(self.counts.values())

    def values(self):
        """Return the /diagnostics values: {} before the first error."""
        if not self.counts:
            return {}
        out = {'callback_errors': str(self.total),
               'last_callback_error': f'{self.last[0]}: {self.last[1]}'}
        if self.recovery_failures:
            out['callback_recovery_failures'] = str(self.recovery_failures)
        return out

    def status(self, level, message):
        """
        Return (level, message) of a report: ERROR with the reason after a new error.

        Once: the error is reported, the node's own state says the rest (a reset engine
        reports ERROR 'degraded' until it navigates again).
        """
        if self.unreported is None:
            return level, message
        name, text = self.unreported
        self.unreported = None
        return ERROR_LEVEL, f'{CALLBACK_ERROR} {name} ({text}); recovering'
