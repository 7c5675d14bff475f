"""
A time series in bounded memory: rows of fixed-size float fields, at most ``capacity``.

When the record is full, every other row is dropped and the recording interval doubles, so
that it stays uniform in time and its memory constant however long the run (a 1 h replay at
1 kHz keeps the same few MB as a 10 min one).  The arrays are allocated once.
"""

import math

import numpy as np


class BoundedRecord:
    """
    A time series of at most ``capacity`` rows, thinned uniformly as it grows.

    ``fields``: {name: shape of one row}; ``interval`` [s]: the initial spacing of rows (0: every
    row offered); `due` says whether a row at ``t`` is to be kept.
    """

    def __init__(self, fields, capacity=8192, interval=0.0):
        self.capacity = int(capacity) // 2 * 2
        self.interval = float(interval)
        self.data = {k: np.empty((self.capacity,) + tuple(shape)) for k, shape in
                     fields.items()}
        self.t = np.empty(self.capacity)
        self.n = 0
        self.next_t = -math.inf

    def due(self, t):
        return t >= self.next_t

    def add(self, t, **row):
        """Keep a row at time ``t`` (call when `due`)."""
        if self.n == self.capacity:
            self._halve()
        k = self.n
        self.t[k] = t
        for name, value in row.items():
            self.data[name][k] = value
        self.n = k + 1
        self.next_t = t + self.interval

    def _halve(self):
        half = self.capacity // 2
        self.t[:half] = self.t[0::2]
        for arr in self.data.values():
            arr[:half] = arr[0::2]
        # the spacing doubles (with interval 0: the mean spacing of the rows kept)
        mean = (self.t[half - 1] - self.t[0]) / max(half - 1, 1)
        self.interval = max(2.0 * self.interval, mean)
        self.n = half
        self.next_t = self.t[half - 1] + self.interval

    def arrays(self):
        """{'t': ..., name: ...} of the rows kept, as copies."""
        out = {'t': self.t[:self.n].copy()}
        out.update({k: v[:self.n].copy() for k, v in self.data.items()})
        return out
