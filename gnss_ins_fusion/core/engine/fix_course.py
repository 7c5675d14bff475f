"""
The IMU-GNSS time offset from position fixes alone (no GNSS velocity): chords of fixes.

Without a GNSS velocity topic the course search (`toff_search`) has no course: one fix
difference at 1 Hz with 2 m fixes is tens of degrees.  The chord between two fixes T seconds
apart (`SPAN`), d = r_k - r_j, is the integral of the velocity over [t_j, t_k]; its direction

    chi = atan2(d_E, d_N),   sigma_chi^2 = g^T (P_j + P_k) g,  g = (-d_E, d_N) / |d|^2

(the first-order form of `course.heading_sigma_from_velocity`).  Stamped tau off, it is the
direction of the vehicle's chord over [t_j + tau, t_k + tau], which the IMU gives up to its
unknown heading c and gyro drift b: with psi the heading integrated from the gyros
(`time_offset.TimeOffset` keeps it at 50 Hz) and the speed taken as constant over the span
(the integrated forward specific force carries a mounting pitch's share of gravity, 1.2 m/s^2
on the real car: no speed profile),

    chi_k = arg( integral over [t_j + tau, t_k + tau] of exp(i psi) dt ) + c + b t_k + e_k

For each candidate tau on a grid over +-`HALF` (then a finer one and a parabola) c and b are
removed by weighted least squares and the capped residual cost J(tau) is evaluated; the
minimum's sigma is the Gauss-Newton one, s^2 / sum w g^2 with s^2 = J_min / (N - 3) and g the
chord direction's derivative in tau (the free terms removed), and the quality is the least
J at least `HALF` / 2 away over J_min, as in `toff_search.search`.  A chord ends at a new fix
at most every `CHORD_INTERVAL` (a receiver's fix errors are correlated over about a second:
closer chords would not be independent), from the oldest fix within `SPAN`: two chords share
at most one fix.  A gap or a change of the offset in force starts again.  It feeds
`TimeOffset.solve` (its apply rules) only while no GNSS velocity came.  The red team's
drive_0708 slice with 1 Hz fixes of 2 m + 1 m correlated, stamped 0.3 s late: -0.1 to -0.5 s
with sigmas 0.09-0.15 s (too wide to apply: the data hold little more, about 0.05 s over the
whole 220 s with ideal chords); simulated 0.5 m fixes: 0.27 +- 0.03 s, applied
(`test/test_fix_course.py`).
"""

import collections
import math

from gnss_ins_fusion.core.engine.toff_search import grid_minimum
from gnss_ins_fusion.core.nav import earth
import numpy as np

SPAN = 5.0               # [s] of a chord
MAX_SIGMA = math.radians(8.0)   # chords less certain than this are left out
MODEL_SIGMA = math.radians(1.0)  # chord-to-IMU model error (slip, speed profile)
CAP = math.radians(20.0)  # residuals capped here (a glitch, reversing)
HALF = 1.0               # [s] offsets searched (seconds: `clock_lead` realigns)
EDGE = 0.3               # [s] IMU history a chord needs past its span
COARSE_STEP = 0.1        # [s]
GRID_STEP = 0.02         # [s]
POINTS = 21              # samples of the IMU's chord
MIN_CHORDS = 20
SOLVE_EVERY = 1.0        # [s] of fixes between two solutions
MAX_GAP = 2.5            # [s] fixes further apart than this start a new chord
MIN_INTERVAL = 0.19      # [s] fixes kept at most at 5 Hz
CHORD_INTERVAL = 0.99    # [s] chords end at most every this
MIN_SPEED = 0.5          # [m/s] chords slower than this carry no course
MAX_WAIT = 10.0          # [s] a chord waits this long for the IMU to pass its end


class FixCourse:
    """The chords of fixes and the offset they give (module docstring)."""

    __slots__ = ('fixes', 'origin', 'applied', 'pending', 'chords', 't_chord')

    def __init__(self):
        self.fixes = collections.deque()   # (t, r_N, r_E, cov NE (2, 2)) on one clock
        self.origin = None                 # (lat, lon, R_M + h, (R_N + h) cos lat)
        self.applied = None                # the offset in force the fixes' times carry
        self.pending = []                  # chords (t0, t1, chi, var, speed) for the IMU
        self.chords = collections.deque()  # those the IMU history has passed
        self.t_chord = -math.inf           # end of the latest chord

    def clear(self):
        """Forget the fixes and the chords waiting (another clock, a gap)."""
        self.fixes.clear()
        self.origin = None
        self.pending = []
        self.chords.clear()
        self.t_chord = -math.inf

    def take(self, toff, meas):
        """Take a GNSS measurement of `time_offset.TimeOffset` ``toff``; solve when due."""
        if (meas.kind == 'gnss_pos' and not meas.check()
                and self.add(meas, toff.applied, toff._history) and meas.time >= toff.t_solve):
            toff.t_solve = meas.time + SOLVE_EVERY
            toff.solve()

    def add(self, meas, applied, hist):
        """
        Take a fix (its time on the IMU clock with the offset ``applied`` in force).

        ``hist``: a callable giving the IMU series (t, psi, ...) (`TimeOffset._history`).
        Returns the number of chords kept for `estimate` (a chord waits until the IMU history
        has passed its span: a fix stamped ahead of the IMU waits for it).
        """
        t = float(meas.time)
        fx = self.fixes
        if applied != self.applied or (fx and not t - fx[-1][0] > -1e-9):
            self.clear()
            self.applied = applied
        elif fx and t - fx[-1][0] > MAX_GAP:
            fx.clear()
        if not fx or t - fx[-1][0] >= MIN_INTERVAL:
            self._chord(meas)
        ht = hist()[0]
        while self.chords and len(ht) and self.chords[0][0] < ht[0] + HALF + EDGE:
            self.chords.popleft()         # out of the IMU history: no longer comparable
        keep = []
        for chord in self.pending:
            if len(ht) and ht[-1] >= chord[1] + HALF + EDGE:
                self.chords.append(chord)
            elif t - chord[1] < MAX_WAIT:
                keep.append(chord)
        self.pending = keep
        return len(self.chords)

    def estimate(self, hist):
        """Return (tau [s], sigma [s], quality, chords) over the chords kept, or None."""
        if len(self.chords) < MIN_CHORDS:
            return None
        ch = np.array(self.chords)
        tau, j_min, info, quality = grid_minimum(
            lambda taus, info=False: _cost(taus, ch, hist, info), HALF, 5, COARSE_STEP,
            GRID_STEP)
        s2 = j_min / max(len(ch) - 3, 1)
        sigma = math.sqrt(s2 / info) if info > 0.0 else math.inf
        return tau, sigma, quality, len(ch)

    def _chord(self, meas):
        """Add the fix; the chord from the oldest fix within `SPAN` to it (module docstring)."""
        fx, t = self.fixes, float(meas.time)
        if self.origin is None:
            r_m, r_n = earth.radii(meas.lat)
            self.origin = (meas.lat, meas.lon, r_m + meas.h,
                           (r_n + meas.h) * math.cos(meas.lat))
        lat0, lon0, k_n, k_e = self.origin
        cov = np.asarray(meas.cov_ned, dtype=float)[:2, :2]
        fx.append((t, (meas.lat - lat0) * k_n, (meas.lon - lon0) * k_e, cov))
        while t - fx[0][0] > SPAN + 0.5 * MIN_INTERVAL:
            fx.popleft()
        t0, n0, e0, c0 = fx[0]
        span = t - t0
        if span < 0.5 * SPAN:
            return
        d_n, d_e = fx[-1][1] - n0, fx[-1][2] - e0
        dist2 = d_n * d_n + d_e * d_e
        if not dist2 > (MIN_SPEED * span) ** 2:
            return
        g = np.array([-d_e, d_n]) / dist2
        var = float(g @ (c0 + cov) @ g)
        if var < MAX_SIGMA ** 2 and t - self.t_chord >= CHORD_INTERVAL:
            self.t_chord = t
            self.pending.append((t0, t, math.atan2(d_e, d_n), var, math.sqrt(dist2) / span))


def _directions(taus, ch, hist):
    """Return the IMU's chord directions (len(taus), N) [rad] over the spans moved by tau."""
    ht, hp = hist[0], hist[1]
    frac = np.linspace(0.0, 1.0, POINTS)
    grid = ch[:, 0:1] + (ch[:, 1:2] - ch[:, 0:1]) * frac            # (N, P)
    w = np.full(POINTS, 1.0)
    w[0] = w[-1] = 0.5                                               # the trapezoid rule
    out = np.empty((len(taus), len(ch)))
    for i, tau in enumerate(taus):
        psi = np.interp(grid + tau, ht, hp)
        out[i] = np.arctan2(np.sin(psi) @ w, np.cos(psi) @ w)
    return out


def _detrend(y, x, w):
    """Return y less its weighted least-squares fit a + b x, per row of y (R, N)."""
    sw, swx, swxx = w.sum(), w @ x, w @ (x * x)
    det = sw * swxx - swx * swx + 1e-12
    swy, swxy = y @ w, y @ (w * x)
    a = (swxx * swy - swx * swxy) / det
    b = (sw * swxy - swx * swy) / det
    return y - a[:, None] - b[:, None] * x[None, :]


def _cost(taus, ch, hist, info=False):
    """Return J(tau) per candidate (and the Gauss-Newton information at a single one)."""
    w = 1.0 / (ch[:, 3] + MODEL_SIGMA ** 2)
    x = 0.5 * (ch[:, 0] + ch[:, 1])
    x = x - x.mean()
    d = ch[:, 2][None, :] - _directions(taus, ch, hist)
    mean = np.angle(np.exp(1j * d) @ w)                 # the wrap does not split them
    d = np.remainder(d - mean[:, None] + np.pi, 2.0 * np.pi) - np.pi
    res = np.minimum(np.abs(_detrend(d, x, w)), CAP)
    total = np.sum(w * res * res, axis=1)
    if not info:
        return total
    step = 0.5 * GRID_STEP
    dg = _directions(taus + step, ch, hist) - _directions(taus - step, ch, hist)
    g = _detrend((np.remainder(dg + np.pi, 2.0 * np.pi) - np.pi) / (2.0 * step), x, w)
    return total, float(np.sum(w * g * g))
