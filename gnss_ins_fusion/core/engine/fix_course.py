"""
The IMU-GNSS time offset from position fixes alone (no GNSS velocity): chords of fixes.

Without a GNSS velocity topic the course search (`toff_search`) has no course: one fix
difference at 1 Hz with 2 m fixes is tens of degrees.  The chord between two fixes T seconds
apart (`SPAN`), d = r_k - r_j, is the integral of the velocity over [t_j, t_k]; its direction

    chi = atan2(d_E, d_N),   sigma_chi^2 = g^T (P_j + P_k) g,  g = (-d_E, d_N) / |d|^2

(the first-order form of `course.heading_sigma_from_velocity`).  Stamped tau off, it is the
direction of the vehicle's chord over [t_j + tau, t_k + tau], which the IMU gives up to its
unknown heading c and gyro drift b: with psi the heading integrated from the gyros
(`time_offset.TimeOffset` keeps it at 50 Hz) and u the solution's ground speed (not the
integrated forward specific force: it carries a mounting pitch's share of gravity, 1.2 m/s^2
on the real car; constant before navigation),

    chi_k = arg( integral over [t_j + tau, t_k + tau] of u exp(i psi) dt ) + c + b t_k + e_k

For each candidate tau on a grid over +-`HALF` (then a finer one and a parabola) c and b are
removed by weighted least squares and the capped residual cost J(tau) is evaluated; the
minimum's sigma is the larger of the Gauss-Newton one, s^2 / sum w g^2 with s^2 = J_min /
(N - 3) and g the chord direction's derivative in tau (the free terms removed), and the
sandwich one that lets neighbouring chords' errors correlate (`_sandwich`); the quality is
the least J at least `HALF` / 2 away over J_min, as in `toff_search.search`.  The chords are
the IMU's: the antenna's lever arm (under the solution's attitude) comes off each fix, and
the IMU chord is weighted by the solution's speed (`_speed_weights`).  A chord ends at a new
fix at most every `CHORD_INTERVAL` (a receiver's fix errors are correlated over about a
second), from the oldest fix within `SPAN`.  A gap or a change of the offset in force starts
again.  It feeds `TimeOffset.solve` (its apply rule `confident`) only while no GNSS velocity
came.  Measured (1 Hz fixes only, offsets as t_imu - t_stamp):
* 20 seeds of car_vibration (0.5 m fixes, antenna 1.2 m forward, no offset): -0.012 s mean,
  0.039 s spread, 0.052 s mean sigma, none applied (55b0bf9: +0.137 s mean, 3 applied: the
  forward antenna reads as l_x / u);
* 10 seeds of car_time_offset (0.3 s): 0.324 s mean, 0.096 spread, 0.091 mean sigma, all
  applied (55b0bf9: 0.40 s mean, 5 applied);
* the red team's drive_0708 slice (2 m + 1 m correlated fixes, 4 noise seeds): no offset
  -0.05 .. +0.07 s at sigmas 0.07-0.11 s, stamps 0.3 s late -0.37 .. -0.22 s at 0.07-0.16 s
  (55b0bf9: -0.45 s with no offset, -0.40 +- 0.08 s with 0.3 s: the braking into turns read
  as an offset); applied at the end at most (quality about 1.5, below `MIN_QUALITY`).
"""

import collections
import math

from gnss_ins_fusion.core.engine.toff_search import grid_minimum, wrap_angle
from gnss_ins_fusion.core.nav import earth
from gnss_ins_fusion.core.nav.strapdown import PVA_QUAT, PVA_VEL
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
SPEED_SPAN = 150.0       # [s] of the solution's speeds kept (`note_speed`)
NW_LAGS = 10             # chords whose errors are taken as correlated (two spans)
FIX_SIGNIFICANCE = 3.0   # an estimate this many sigmas from zero is applied (`confident`)
MIN_APPLY_CHORDS = 40


class FixCourse:
    """The chords of fixes and the offset they give (module docstring)."""

    __slots__ = ('fixes', 'origin', 'applied', 'pending', 'chords', 't_chord', 'speeds', 'fit')

    def __init__(self):
        self.fixes = collections.deque()   # (t, r_N, r_E, cov NE (2, 2)) on one clock
        self.origin = None                 # (lat, lon, R_M + h, (R_N + h) cos lat)
        self.applied = None                # the offset in force the fixes' times carry
        self.pending = []                  # chords (t0, t1, chi, var, speed) for the IMU
        self.chords = collections.deque()  # those the IMU history has passed
        self.t_chord = -math.inf           # end of the latest chord
        self.speeds = collections.deque()  # (t on the IMU clock, solution's ground speed)
        self.fit = math.inf                # J_min / (N - 3) of the latest estimate

    def clear(self):
        """Forget the fixes and the chords waiting (another clock, a gap)."""
        self.fixes.clear()
        self.speeds.clear()
        self.origin = None
        self.pending = []
        self.chords.clear()
        self.t_chord = -math.inf

    def take(self, toff, meas):
        """Take a GNSS measurement of `time_offset.TimeOffset` ``toff``; solve when due."""
        if meas.kind != 'gnss_pos' or meas.check():
            return
        eng = toff.engine
        lever = (0.0, 0.0)
        if eng is not None and eng.kf is not None:
            pva = eng.propagator.nominal.pva
            self.note_speed(eng.propagator.t, pva[PVA_VEL])
            arm = getattr(meas, 'lever_arm', None)
            lever = _lever_ne(pva[PVA_QUAT], (toff.lever_x, 0.0, 0.0) if arm is None else arm)
        if (self.add(meas, toff.applied, toff._history, lever)
                and meas.time >= toff.t_solve):
            toff.t_solve = meas.time + SOLVE_EVERY
            toff.solve()

    def note_speed(self, t, vel_ned):
        """
        Keep the solution's ground speed at ``t`` (IMU clock): the chords' speed profile.

        Kept over the IMU history's span; a clock that went back starts it again.
        """
        sp = self.speeds
        if sp and t <= sp[-1][0]:
            if t < sp[-1][0] - MAX_GAP:
                sp.clear()
            else:
                return
        sp.append((float(t), math.hypot(float(vel_ned[0]), float(vel_ned[1]))))
        while sp and sp[0][0] < t - SPEED_SPAN:
            sp.popleft()

    def add(self, meas, applied, hist, lever=(0.0, 0.0)):
        """
        Take a fix (its time on the IMU clock with the offset ``applied`` in force).

        ``lever``: the antenna's lever arm in N, E [m] (`_lever_ne`), taken out of the fix:
        the chords are the IMU's.  A forward arm l_x turns the antenna's chord ahead of the
        heading by w_z l_x / u, which reads as an offset l_x / u (the simulated car's 1.2 m:
        +0.09 s on 20 zero-offset seeds, and two wrong corrections).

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
            self._chord(meas, lever)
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
        speed = _speed_weights(ch, self.speeds)
        tau, j_min, info, quality = grid_minimum(
            lambda taus, info=False: _cost(taus, ch, hist, speed, info), HALF, 5, COARSE_STEP,
            GRID_STEP)
        s2 = j_min / max(len(ch) - 3, 1)
        self.fit = s2
        sigma = math.sqrt(s2 / info) if info > 0.0 else math.inf
        robust = _sandwich(tau, ch, hist, speed)
        return tau, max(sigma, robust), quality, len(ch)

    def _chord(self, meas, lever):
        """Add the fix; the chord from the oldest fix within `SPAN` to it (module docstring)."""
        fx, t = self.fixes, float(meas.time)
        if self.origin is None:
            r_m, r_n = earth.radii(meas.lat)
            self.origin = (meas.lat, meas.lon, r_m + meas.h,
                           (r_n + meas.h) * math.cos(meas.lat))
        lat0, lon0, k_n, k_e = self.origin
        cov = np.asarray(meas.cov_ned, dtype=float)[:2, :2]
        fx.append((t, (meas.lat - lat0) * k_n - lever[0], (meas.lon - lon0) * k_e - lever[1],
                   cov))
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


def confident(estimate, floor, min_quality):
    """
    Return True for an estimate (tau, sigma, quality, chords) to apply (`time_offset`).

    Its sandwich sigma is honest (20 zero-offset seeds of 1 Hz fixes: spread 0.03-0.04 s
    against a mean sigma of 0.05 s), so its significance decides, not a fixed sigma bound:
    |tau| above `FIX_SIGNIFICANCE` sigma and ``floor`` [s], from at least `MIN_APPLY_CHORDS`
    chords, with a distinct minimum (quality at least ``min_quality``).  The quality asks
    more than the sigma for many chords (a single minimum of sigma s raises J half the
    search away by (HALF / 2)^2 / (s^2 (N - 3)) times J_min: the real car's -0.31 +- 0.08 s,
    truth -0.30, has 1.5), but relaxing it applied -0.81 s to a diverging INS (a 2 deg/s
    gyro bias step, `test_diverged_reset`): kept.
    """
    tau, sigma, quality, n = estimate
    if not (math.isfinite(sigma) and sigma > 0.0) or n < MIN_APPLY_CHORDS:
        return False
    return quality >= min_quality and abs(tau) > max(FIX_SIGNIFICANCE * sigma, floor)


def _lever_ne(quat, arm):
    """Return the N, E components [m] of the body-frame arm under the attitude (w, x, y, z)."""
    qw, qx, qy, qz = quat
    ax, ay, az = float(arm[0]), float(arm[1]), float(arm[2])
    # the first two rows of mat_nb [Groves eq. 2.34]
    n = ((qw * qw + qx * qx - qy * qy - qz * qz) * ax + 2.0 * (qx * qy - qw * qz) * ay
         + 2.0 * (qx * qz + qw * qy) * az)
    e = (2.0 * (qx * qy + qw * qz) * ax + (qw * qw - qx * qx + qy * qy - qz * qz) * ay
         + 2.0 * (qy * qz - qw * qx) * az)
    return n, e


def _grid(ch):
    """Return the times (N, P) of the chords' `POINTS` samples (their fixes' clock)."""
    return ch[:, 0:1] + (ch[:, 1:2] - ch[:, 0:1]) * np.linspace(0.0, 1.0, POINTS)


def _speed_weights(ch, speeds):
    """
    Return the trapezoid weights (N, P) of the chords' samples times the speed there.

    The chord is the integral of the velocity, u exp(i psi): a car braking into a turn and
    speeding out of it puts more of its chord after the turn than a constant speed would,
    which reads as an offset (on the real car fixes only, -0.4 to -0.5 s where there is
    none).  The speed is the solution's (`note_speed`, at the fixes, on the IMU clock) where
    it covers the chord, else constant; fixes and solution a residual offset apart differ by
    it times the acceleration, second order.
    """
    w = np.ones((len(ch), POINTS))
    w[:, 0] = w[:, -1] = 0.5                                         # the trapezoid rule
    if len(speeds) < 2:
        return w
    st = np.array([x[0] for x in speeds])
    su = np.array([x[1] for x in speeds])
    covered = (ch[:, 0] >= st[0]) & (ch[:, 1] <= st[-1])
    if covered.any():
        u = np.interp(_grid(ch[covered]), st, su)
        w[covered] *= np.maximum(u, MIN_SPEED) / np.maximum(u.mean(axis=1, keepdims=True),
                                                            MIN_SPEED)
    return w


def _directions(taus, ch, hist, speed):
    """Return the IMU's chord directions (len(taus), N) [rad] over the spans moved by tau."""
    ht, hp = hist[0], hist[1]
    # every candidate at once (R, N, P): each chord's sum over its own contiguous P samples,
    # as one candidate at a time did (the same bits, a ninth of the numpy calls)
    psi = np.interp(_grid(ch)[None] + np.asarray(taus, dtype=float)[:, None, None], ht, hp)
    return np.arctan2((np.sin(psi) * speed).sum(axis=2), (np.cos(psi) * speed).sum(axis=2))


def _detrend(y, x, w):
    """Return y less its weighted least-squares fit a + b x, per row of y (R, N)."""
    sw, swx, swxx = w.sum(), w @ x, w @ (x * x)
    det = sw * swxx - swx * swx + 1e-12
    swy, swxy = y @ w, y @ (w * x)
    a = (swxx * swy - swx * swxy) / det
    b = (sw * swxy - swx * swy) / det
    return y - a[:, None] - b[:, None] * x[None, :]


def _residuals(taus, ch, hist, speed):
    """Return the weights (N,) and the capped residuals (len(taus), N) after c and b."""
    w = 1.0 / (ch[:, 3] + MODEL_SIGMA ** 2)
    x = 0.5 * (ch[:, 0] + ch[:, 1])
    x = x - x.mean()
    d = ch[:, 2][None, :] - _directions(taus, ch, hist, speed)
    mean = np.angle(np.exp(1j * d) @ w)                 # the wrap does not split them
    d = wrap_angle(d - mean[:, None])
    r = _detrend(d, x, w)
    return w, x, np.clip(r, -CAP, CAP)


def _slope(tau, ch, hist, speed, w, x):
    """Return the chord direction's derivative in tau (N,), the free terms removed."""
    taus = np.array([tau])
    step = 0.5 * GRID_STEP
    dg = _directions(taus + step, ch, hist, speed) - _directions(taus - step, ch, hist, speed)
    return _detrend(wrap_angle(dg) / (2.0 * step), x, w)[0]


def _cost(taus, ch, hist, speed, info=False):
    """Return J(tau) per candidate (and the Gauss-Newton information at a single one)."""
    w, x, res = _residuals(taus, ch, hist, speed)
    total = np.sum(w * res * res, axis=1)
    if not info:
        return total
    g = _slope(float(taus[0]), ch, hist, speed, w, x)
    return total, float(np.sum(w * g * g))


def _sandwich(tau, ch, hist, speed):
    """
    Return the offset's sigma [s] from the spread of its scores, correlated chords allowed.

    The Gauss-Newton sigma takes the chords as independent; they are not: chords ending a
    second apart overlap over most of their `SPAN`, and a receiver's slow errors and the
    heading's drift are common to neighbours.  The heteroscedasticity- and
    autocorrelation-consistent (Newey-West) variance of the weighted least-squares minimum,
    with the scores u_k = w_k g_k r_k in time order and Bartlett weights up to `NW_LAGS`,

        var = (sum_k u_k^2 + 2 sum_l (1 - l / (L + 1)) sum_k u_k u_{k+l}) / (sum_k w_k g_k^2)^2

    [Newey & West 1987, Econometrica 55(3):703-708].  Against the spread of 20 seeds'
    estimates (module docstring).
    """
    w, x, res = _residuals(np.array([tau]), ch, hist, speed)
    g = _slope(tau, ch, hist, speed, w, x)
    info = float(np.sum(w * g * g))
    if not info > 0.0:
        return math.inf
    u = w * g * res[0]
    var = float(u @ u)
    for lag in range(1, min(NW_LAGS, len(u) - 1) + 1):
        var += 2.0 * (1.0 - lag / (NW_LAGS + 1.0)) * float(u[lag:] @ u[:-lag])
    return math.sqrt(max(var, 0.0)) / info
