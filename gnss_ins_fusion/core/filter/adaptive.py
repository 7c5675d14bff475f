"""
Innovation-based adaptive process noise: windowed NIS per kind and a bounded Q scale.

Vibration in motion makes the effective white noise of a real IMU several times the static
(datasheet, Allan) figure, so a filter run with the static figure is overconfident: its
innovations are several times their predicted sigma and the chi-square gate rejects good
measurements.  Innovation-based adaptive estimation [Mehra 1972; Mohamed & Schwarz 1999]
corrects Q from the innovations; here in its simplest bounded form, one scale factor:

    Qc_white = lambda * Qc_white(configured),   1 <= lambda <= ``adapt.max_scale``

applied to the accelerometer (VRW) and gyro (ARW) white-noise densities together.

The statistic is the windowed NIS per degree of freedom of each measurement kind,

    r_kind = sum_i min(nis_i, gate_i) / sum_i dof_i    over the last ``adapt.window`` seconds

(every tested measurement, rejected ones too, each NIS clipped at its gate: an overconfident
filter whose good measurements are rejected still shows).  For a consistent filter r ~ 1.
That is what ``nis_window`` reports; the control law below uses each NIS clipped further,
at `ROBUST_CLIP` x dof, so that outliers (one in ten) cannot drive lambda.

The control law, evaluated at most once per ``adapt.interval`` seconds, on the driving kinds
(``adapt.drivers``) that have at least ``adapt.min_samples`` in the window and a quarter of
that since the last change of lambda and its settling time (one interval: the measurements
that judge a new lambda are those made with it); r_max, r_min their largest and smallest r:
* up, when r_max > ``adapt.nis_high`` and r_min >= ``adapt.nis_low``:
  lambda <- lambda * min(r_max, 2 ** (dt / adapt.doubling_time));
* down towards 1, when r_max < ``adapt.nis_low``:
  lambda <- lambda * max(r_max, 2 ** (-dt / adapt.doubling_time));
* slowly down towards 1, when r_max < `RELAX` (and r_min >= ``adapt.nis_low``):
  lambda <- lambda * 2 ** (-RELAX_RATE dt / adapt.doubling_time), so that random
  excursions of a consistent filter above the high bound do not ratchet lambda up;
* held otherwise: inside the dead band (no limit cycle on a consistent filter), or when one
  kind says overconfident and another underconfident (a measurement covariance is wrong,
  which no Q cures).
dt is the time since the last evaluation.  The settling, the rate limit and the bounds keep
this loop from running away when the cause is not Q (measurement covariances that are too
small): lambda then stops at its bound, which is counted (``adapt_at_bound``), and the NIS
window reports the inconsistency.  Cost: one deque append per measurement and a pass over
the window every interval; nothing per IMU sample (`Propagator.set_q_scale` rewrites six
diagonal entries of G Qc G^T when lambda changes).

Blind where R dominates S.  The NIS sees Q only through H P H^T, its share of S: with fixes
far noisier than the INS's prediction it is a few per cent, and a Q several times too small
moves r by less than the dead band.  car_logging_gap (1.5 m fixes, 0.1 m/s velocities at
5 Hz, an industrial IMU): sqrt(S) 1.509 m and 0.102 m/s against sqrt(R) 1.5 and 0.1, an
H P H^T share of 1.2 % and 4 %; a true H P H^T four times the predicted one would give
r = 1.04 and 1.12, inside [``adapt.nis_low``, ``adapt.nis_high``]; lambda stayed at 1 (the
windowed r 0.87-1.09).  Such a filter is consistent as far as its measurements can tell.

Reference: Mehra R.K. (1972) Approaches to adaptive filtering, IEEE TAC 17(5):693-698;
Mohamed A.H., Schwarz K.P. (1999) Adaptive Kalman filtering for INS/GPS, J. Geodesy 73:193-203.
"""

import collections
import dataclasses
import math

# the kinds each ``adapt.drivers`` choice lets drive lambda
# NIS/dof at which one measurement's share of the adaptation statistic is clipped: a
# consistent filter exceeds it rarely (chi2(3) > 9: 3 %), an outlier counts as no more
ROBUST_CLIP = 3.0
# below this NIS/dof (inside the dead band) lambda relaxes toward 1 at RELAX_RATE of its rate
# limit: random excursions above adapt.nis_high must not ratchet it up over hours
RELAX = 1.1
RELAX_RATE = 0.25
DRIVERS = {'gnss': ('gnss_pos', 'gnss_vel', 'gnss_raw'), 'gnss_vel': ('gnss_vel',),
           'gnss_nhc': ('gnss_pos', 'gnss_vel', 'gnss_raw', 'nhc')}


@dataclasses.dataclass(frozen=True)
class AdaptConfig:
    """The ``adapt.*`` settings (`from_params`); ``kinds`` the driving kinds."""

    enable: bool
    kinds: tuple
    max_scale: float
    window: float
    interval: float
    doubling_time: float
    min_samples: int
    nis_high: float
    nis_low: float

    @staticmethod
    def from_params(p):
        """Build from a merged parameter dictionary (`core.params`)."""
        return AdaptConfig(enable=bool(p['adapt.enable']), kinds=DRIVERS[p['adapt.drivers']],
                           max_scale=float(p['adapt.max_scale']),
                           window=float(p['adapt.window']),
                           interval=float(p['adapt.interval']),
                           doubling_time=float(p['adapt.doubling_time']),
                           min_samples=int(p['adapt.min_samples']),
                           nis_high=float(p['adapt.nis_high']),
                           nis_low=float(p['adapt.nis_low']))


class NisWindow:
    """Sliding time window of (time, clipped NIS, dof) per measurement kind."""

    __slots__ = ('span', 'data')

    def __init__(self, span):
        self.span = span                # [s]
        self.data = {}                  # kind -> deque of (t, nis, dof)

    def add(self, kind, t, nis, dof, gate):
        """
        Add one tested measurement: its NIS clipped at the gate ``gate``, and at `ROBUST_CLIP`.

        The first is reported (`summary`), the second drives the adaptation (`ratio` with
        ``robust``).
        """
        if not math.isfinite(nis) or dof <= 0:
            return
        q = self.data.get(kind)
        if q is None:
            q = self.data[kind] = collections.deque()
        if q and t < q[-1][0]:
            # a replay of the history (late measurement) went back in time: start over
            q.clear()
        clipped = min(nis, gate) if math.isfinite(gate) else nis
        q.append((t, clipped, min(clipped, ROBUST_CLIP * dof), dof))
        t0 = t - self.span
        while q[0][0] <= t0:
            q.popleft()

    def ratio(self, kind, since=-math.inf, robust=False, until=math.inf):
        """
        Return (sum NIS / sum dof, number) of ``kind`` in (since, until) ((nan, 0) if none).

        ``robust``: of the NIS clipped at `ROBUST_CLIP` per dof.
        """
        q = self.data.get(kind)
        nis = dof = 0.0
        n = 0
        j = 2 if robust else 1
        for x in reversed(q or ()):
            if x[0] >= until:
                continue
            if x[0] <= since:
                break
            nis += x[j]
            dof += x[3]
            n += 1
        return (nis / dof if n else math.nan), n

    def count(self, kind, until=math.inf):
        """
        Return the number of ``kind`` stamped before ``until`` (`ratio`'s number, not its sum).

        The window is in time order (`add` starts it again when time goes back): those after
        ``until`` are its newest, counted off from the end without a walk over the rest.
        """
        q = self.data.get(kind)
        if not q:
            return 0
        n = len(q)
        for x in reversed(q):
            if x[0] < until:
                break
            n -= 1
        return n

    def summary(self):
        """Return {kind: (nis_per_dof, n_in_window)} of every kind seen."""
        return {k: self.ratio(k) for k in sorted(self.data) if self.data[k]}

    def clear(self):
        """Forget everything (an engine reset)."""
        self.data.clear()


class QAdapter:
    """The bounded, rate-limited Q scale driven by the windowed NIS (module docstring)."""

    __slots__ = ('cfg', 'window', 'scale', 't_last', 't_change', 'at_bound')

    def __init__(self, cfg):
        self.cfg = cfg                  # `AdaptConfig`
        self.window = NisWindow(cfg.window)
        self.reset()

    def reset(self):
        """Start again from lambda = 1 (an engine reset)."""
        self.window.clear()
        self.scale = 1.0
        self.t_last = self.t_change = -math.inf
        self.at_bound = False

    def add(self, rec):
        """
        Add an innovation record; return True when the scale changed.

        Only the measurements after the last change (and its settling time, one
        ``adapt.interval``) judge the new scale.
        """
        c = self.cfg
        t = rec.time
        self.window.add(rec.kind, t, rec.nis, rec.dof, rec.threshold)
        if t < self.t_last:
            # a replay of the history went back in time
            self.t_last = self.t_change = t
        if not c.enable or t - self.t_last < c.interval:
            return False
        since = self.t_change + c.interval
        ratios = []
        for k in c.kinds:
            # the epochs before this one: every kind of an epoch counts, or none
            n_all = self.window.count(k, until=t)
            r, n = self.window.ratio(k, since, robust=True, until=t)
            if n_all >= c.min_samples and n >= max(c.min_samples // 4, 3):
                ratios.append(r)
        if not ratios:
            return False
        step = 2.0 ** ((t - self.t_last) / c.doubling_time)
        self.t_last = t
        r_max, r_min = max(ratios), min(ratios)
        old = self.scale
        if r_max > c.nis_high and r_min >= c.nis_low:
            new = old * min(r_max, step)
        elif r_max < c.nis_low:
            new = old * max(r_max, 1.0 / step)
        elif r_max < RELAX and r_min >= c.nis_low:
            new = old / step ** RELAX_RATE
        else:
            # one kind over-, another underconfident: not a matter of Q (held)
            return False
        new = min(max(new, 1.0), c.max_scale)
        self.at_bound = new >= c.max_scale and r_max > c.nis_high
        if new == old:
            return False
        self.scale = new
        self.t_change = t
        return True
