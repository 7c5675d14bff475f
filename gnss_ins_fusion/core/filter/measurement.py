"""One interface for every aiding source, and the innovation record every update returns.

A measurement knows its time and how to linearise itself about the current navigation state:

    z, H, R = meas.model(nav, idx)

with ``z = h(x_est) - z_measured`` (predicted minus measured, the error-state measurement, so
that ``z = H dx + v`` for the error dx = estimate - truth), ``H`` the (m, n) Jacobian of h with
respect to the error state laid out by ``idx`` (a `StateIndex`), and ``R`` the (m, m)
measurement noise covariance.  The filter never branches on the kind of sensor; the ``kind``
string only names counters, gating and robust-weighting settings.
"""

import dataclasses
import math

import numpy as np


class Measurement:
    """Base class: subclasses set ``kind`` and implement ``model``.

    ``time`` is the measurement's own time of validity [s].
    """

    kind = 'measurement'
    # an absolute fix (position): its sustained rejection means the solution is lost
    absolute = False

    def __init__(self, time):
        self.time = float(time)

    def model(self, nav, idx):
        """Return (z, H, R) linearised about ``nav`` (a `NavState`) for layout ``idx``."""
        raise NotImplementedError

    def check(self):
        """Empty when the measurement is usable, else the reason it is not (the engine counts
        it and drops the measurement).  Subclasses add their own physical limits."""
        return '' if math.isfinite(self.time) else 'non-finite time'


    def __repr__(self):
        return f'{type(self).__name__}(t={self.time:.3f})'


@dataclasses.dataclass
class InnovationRecord:
    """What one update did: the innovation, its covariance and the test applied to it.

    y       innovation (predicted minus measured) [measurement units]
    S       innovation covariance H P H^T + R (after any robust inflation of R)
    nis     normalised innovation squared y^T S^-1 y (with the nominal R)
    dof     degrees of freedom (the measurement dimension)
    threshold  chi-square gate applied to nis (inf when gating is off)
    accepted   whether the update was applied
    weight  robust down-weighting factor applied to R (1: none), per component
    """

    kind: str
    time: float
    y: np.ndarray
    S: np.ndarray
    nis: float
    dof: int
    threshold: float
    accepted: bool
    weight: np.ndarray = None
    reason: str = ''
