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

(every tested measurement, rejected ones too, each NIS clipped at its gate: an outlier
counts as a gate's worth, so a single glitch cannot drive lambda, while an overconfident
filter whose good measurements are rejected still shows).  For a consistent filter r ~ 1.

The control law on log lambda, at most once per ``adapt.interval`` seconds:
* up, when r of the driving kinds (``adapt.kinds``, the largest of them) is above
  ``adapt.nis_high`` with at least ``adapt.min_samples`` in the window:
  lambda <- lambda * min(r, 2 ** (dt / adapt.doubling_time));
* down towards 1, when every driving kind is below ``adapt.nis_low``:
  lambda <- lambda * max(r_max, 2 ** (-dt / adapt.doubling_time));
* held in between (a dead band: no limit cycle on a consistent filter).
The window lag, the rate limit and the bounds keep this loop from running away when the
cause is not Q (measurement covariances that are too small): lambda then sits at its bound,
which is counted (``adapt_at_bound``) and the NIS window reports the inconsistency.

Reference: Mehra R.K. (1972) Approaches to adaptive filtering, IEEE TAC 17(5):693-698;
Mohamed A.H., Schwarz K.P. (1999) Adaptive Kalman filtering for INS/GPS, J. Geodesy 73:193-203.
"""

import collections
import dataclasses
import math

# the kinds each ``adapt.drivers`` choice lets drive lambda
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
        """Add one tested measurement (its NIS clipped at the gate ``gate``)."""
        if not math.isfinite(nis) or dof <= 0:
            return
        q = self.data.get(kind)
        if q is None:
            q = self.data[kind] = collections.deque()
        if q and t < q[-1][0]:
            # a replay of the history (late measurement) went back in time: start over
            q.clear()
        q.append((t, min(nis, gate) if math.isfinite(gate) else nis, dof))
        t0 = t - self.span
        while q[0][0] < t0:
            q.popleft()

    def ratio(self, kind, since=-math.inf):
        """Return (sum NIS / sum dof, number) of ``kind`` after ``since`` ((nan, 0) if none)."""
        q = self.data.get(kind)
        nis = dof = 0.0
        n = 0
        for t, a, b in reversed(q or ()):
            if t <= since:
                break
            nis += a
            dof += b
            n += 1
        return (nis / dof if n else math.nan), n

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
        ratios = [r for r, n in (self.window.ratio(k, since) for k in c.kinds)
                  if n >= c.min_samples]
        if not ratios:
            return False
        self.t_last = t
        r_max, r_min = max(ratios), min(ratios)
        step = 2.0 ** (c.interval / c.doubling_time)
        old = self.scale
        if r_max > c.nis_high and r_min >= c.nis_low:
            new = old * min(r_max, step)
        elif r_max < c.nis_low:
            new = old * max(r_max, 1.0 / step)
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
