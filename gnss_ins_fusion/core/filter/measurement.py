"""
One interface for every aiding source, and the innovation record every update returns.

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

# the identity block of the models' Jacobians (copied into H: read-only, never one's own)
EYE3 = np.eye(3)
EYE3.flags.writeable = False


def neg_diag3(values):
    """Return -np.diag(values) of three floats (-0.0 off the diagonal too), at a third the cost."""
    a, b, c = values
    return np.array([[-a, -0.0, -0.0], [-0.0, -b, -0.0], [-0.0, -0.0, -c]])


class Linearization:
    """
    One measurement linearised about one state.

    What the clock check, the monitor and the update share.

    ``z``, ``H``, ``R`` as `Measurement.model`; ``R_epoch`` the noise of this one epoch (a
    raw epoch's R without the correlation inflation of its atmosphere errors, for the
    integrity tests; R otherwise); ``slow_variance`` (m,) the slowly varying share of each
    row's variance, or None; ``groups`` {satellite: row indices} for the integrity monitor,
    or None (not monitored); ``n_code`` the number of code rows (first), whose common
    offset is a receiver clock jump (0: none).
    """

    __slots__ = ('z', 'H', 'R', 'R_epoch', 'slow_variance', 'groups', 'n_code')

    def __init__(self, z, H, R, R_epoch=None, slow_variance=None, groups=None, n_code=0):
        self.z, self.H, self.R = z, H, R
        self.R_epoch = R if R_epoch is None else R_epoch
        self.slow_variance, self.groups, self.n_code = slow_variance, groups, n_code

    def code_offset(self):
        """
        Return (median code innovation [m], its median absolute spread [m], code rows).

        A clock jump moves every pseudorange by the same amount.
        """
        zc = self.z[:self.n_code]
        if zc.size == 0:
            return 0.0, math.inf, 0
        med = float(np.median(zc))
        return med, float(np.median(np.abs(zc - med))), zc.size

    def shift_code(self, offset):
        """Add ``offset`` [m] to every code innovation (the clock bias moved by it)."""
        self.z = self.z.copy()
        self.z[:self.n_code] += offset

    def without(self, excluded):
        """Return the rows of the groups not in ``excluded`` (satellites left out)."""
        out = set(excluded)
        groups = {s: r for s, r in self.groups.items() if s not in out}
        keep = sorted(j for rows in groups.values() for j in rows)
        pos = {k: i for i, k in enumerate(keep)}
        ix = np.ix_(keep, keep)
        return Linearization(
            self.z[keep], self.H[keep], self.R[ix], self.R_epoch[ix],
            None if self.slow_variance is None else self.slow_variance[keep],
            {s: [pos[j] for j in rows] for s, rows in groups.items()},
            sum(1 for j in keep if j < self.n_code))


class Measurement:
    """
    Base class: subclasses set ``kind`` and implement ``model``.

    ``time`` is the measurement's own time of validity [s].  The other methods have
    neutral defaults, which a subclass overrides where it has more to say: the engine never
    asks what kind of measurement it holds.
    """

    kind = 'measurement'
    # an absolute fix (position): its sustained rejection means the solution is lost
    absolute = False
    # the integrity monitor's verdict, once tested (kept so that a replay applies the same)
    integrity = None

    def __init__(self, time):
        self.time = float(time)

    def model(self, nav, idx):
        """Return (z, H, R) linearised about ``nav`` (a `NavState`) for layout ``idx``."""
        raise NotImplementedError

    def linearize(self, nav, idx):
        """
        Return the `Linearization` about ``nav``.

        One evaluation of the model, shared by everything that needs the innovation of this
        measurement.
        """
        z, H, R = self.model(nav, idx)
        return Linearization(z, H, R)

    def check(self):
        """
        Return an empty string when the measurement is usable, else the reason it is not.

        The engine counts it and drops the measurement.  Subclasses add their own physical limits.
        """
        return '' if math.isfinite(self.time) else 'non-finite time'

    def rows_dropped(self):
        """{reason: rows} left out on construction as no sensor can produce them."""
        return {}

    def startup_measurements(self):
        """
        Return what stands for this measurement before navigation starts.

        Itself; a raw GNSS epoch gives its single-point fixes instead.
        """
        return (self,)

    def reset_fix(self):
        """Return the position fix (`GnssPosition`) a watchdog position reset moves to, or None."""
        return None

    def fix_lla(self):
        """(lat [rad], lon [rad], h [m]) this measurement carries as a fix, or None."""
        return None

    def __repr__(self):
        return f'{type(self).__name__}(t={self.time:.3f})'


@dataclasses.dataclass
class InnovationRecord:
    """
    What one update did: the innovation, its covariance and the test applied to it.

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
