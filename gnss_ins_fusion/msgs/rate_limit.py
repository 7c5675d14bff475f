"""
One rate limit for the nodes' warnings: a fixed key may be logged once every ``interval``.

On wall time (`time.monotonic`): a sim clock may stop or jump back.  Used by the input
checks (`input_guard`), the state log (`node_state.StateLog`) and the callback guard
(`callback_errors`).
"""

import math
import time


class RateLimit:
    """Tell whether a line of a fixed key may be logged now (once per ``interval`` [s])."""

    __slots__ = ('interval', '_next')

    def __init__(self, interval=5.0):
        self.interval = float(interval)
        self._next = {}                   # key -> wall time it may be logged again

    def allow(self, key, force=False):
        """Return True (and start the key's interval) when ``key`` may be logged now."""
        now = time.monotonic()
        if not force and now < self._next.get(key, -math.inf):
            return False
        self._next[key] = now + self.interval
        return True
