"""
No lock-out: sustained rejection per measurement kind, and the plausibility of a position reset.

`RejectionTracker` watches every relative kind (GNSS velocity, NHC, ZUPT, odometry, AHRS):
a kind is locked out when, over the last ``lockout.window`` seconds, at least
``lockout.min_rejections`` of its measurements were rejected and they are at least
``lockout.reject_share`` of the window, or when it has been rejected in a row for a window
(at least three: slow kinds, 1 Hz GNSS velocity).  The watchdog (`watchdog`) then
1. inflates the states the kind observes (`BLOCKS`) by the factor that would make the
   window's mean NIS consistent, k = (r - s) / (1 - s) (r mean NIS/dof, s share of R in S;
   within [2, `MAX_INFLATE`]), so the measurements can be accepted again;
2. when the kind is locked out again within `RETRY` windows of an inflation: aligns again
   (an engine reset, reason key 'sustained <kind> rejection'), except for a vehicle
   constraint (NHC, ZUPT, ZARU, odometry) while GNSS measurements are being accepted: the
   constraint's model is then the one that is wrong (mounting, slip), which a new alignment
   would not cure; that is counted and reported (``<kind>_lockout_model``) instead; the
   same for GNSS velocity while the time-offset estimate finds an offset not yet applied
   (the watchdog asks `time_offset.TimeOffset.suspected`: the velocities then disagree with
   a sound solution, and the correction, once applied, restarts the engine); and
   for a vehicle constraint while no GNSS measurement arrives at all (an outage): an
   alignment would end the output until GNSS returns, so the states are inflated again.

`reset_verdict` decides whether the rejected fixes of a streak may move the position (the
watchdog's position reset): never onto a single fix, never onto null island, only onto a
cluster of fixes that agree with each other and whose offset from the INS either grew as an
INS velocity error makes it grow (a drift: reset at once; a line from the last accepted
offset through every fix of the streak, on the fixes' own scatter where it is smaller than
the covariance they claim, so a default or zero covariance cannot pass a jump) or appeared
as a jump the INS did not make, which must then persist consistently for
``filter.reset_confirm_time``.  This is
the glitch rejection of a receiver that holds a jump until the following epochs confirm it.
A third kind: the INS itself diverged (an attitude or gyro bias error: it accelerates away,
so the offset is no straight line and grows faster than its velocity sigma says) while the
fixes keep agreeing with each other: `diverged` (an anchored cubic from the last accepted
offset) takes it, and the reset then moves the velocity too.
"""

import collections
import dataclasses
import functools
import math

from gnss_ins_fusion.core.filter.distributions import chi2_isf
import numpy as np

# the error-state blocks each relative kind observes (inflated when it is locked out)
BLOCKS = {'gnss_vel': ('VEL', 'ATT'), 'nhc': ('VEL', 'ATT'), 'odom': ('VEL', 'ATT'),
          'zupt': ('VEL',), 'zaru': ('BG',), 'attitude': ('ATT',), 'heading': ('ATT',)}
VEHICLE_KINDS = ('nhc', 'zupt', 'zaru', 'odom')
GNSS_KINDS = ('gnss_pos', 'gnss_vel', 'gnss_raw')
MAX_INFLATE = 100.0        # largest lock-out inflation (variance: 10x the sigma)
RETRY = 3.0                # [windows] a lock-out this soon after an inflation: align again
NULL_ISLAND = 1e-6         # [rad] |lat| and |lon| below this: a (0, 0) fix, never a position
FIX_MARGIN = 4.0           # variance margin of the cluster tests (time-correlated GNSS errors)
P_CLUSTER = 1e-4           # false-alarm probability of the cluster tests
MAX_FIXES = 200            # rejected fixes kept per streak
MOVE_UNLIKE = 'fixes move unlike the INS'     # a refusal the watchdog may escalate
VAR_FLOOR = 1.0            # [m^2] least variance the observed scatter of the fixes stands for


# a ground vehicle's NHC rejected while the IMU walks (`GaitCheck`)
WALK_SPEED = (0.3, 3.0)    # [m/s] mean speed of a walk
STEP_FORCE_STD = 0.6       # [m/s^2] least spread of |f| at the NHC epochs: steps
GAIT_WINDOW = 100          # NHC epochs kept (10 s at the default 10 Hz)
GAIT_REJECTED = 0.2        # least share of them rejected
NOT_GROUND = ("motion not a ground vehicle's (NHC rejected at walking speed, step-like "
              'accelerations): set vehicle.kind: pedestrian')


class GaitCheck:
    """
    Whether an IMU whose NHC fails walks: speed and step accelerations, per NHC epoch.

    The walk of gnss_imu_car/walk_0827 with vehicle.kind left at ground: NHC rejected 29% at
    a median 1.4 m/s, 10 s windows with |f| spread 0.7-1.6 m/s^2 at the NHC epochs (the
    real car's drive: none rejected, 0.2-0.75 m/s^2 from 2.6 m/s up).  Asked at a rejected
    NHC (at most once a second): the last `GAIT_WINDOW` epochs, at least `GAIT_REJECTED` of
    them rejected, at a mean speed in `WALK_SPEED` with a spread of |f| of at least
    `STEP_FORCE_STD`, are a walk, not a wheeled vehicle.
    """

    __slots__ = ('epochs', 'n_rejected', 'next_t')

    def __init__(self):
        self.epochs = collections.deque()       # (speed, |f|, rejected)
        self.n_rejected = 0
        self.next_t = -math.inf

    def feed(self, eng, rec):
        """Add the NHC verdict ``rec`` with ``eng``'s speed and force: `add`'s answer."""
        nom = eng.propagator.nominal
        fx, fy, fz = nom.force_comp
        return self.add(rec.time, math.sqrt(nom.speed2()), math.sqrt(fx * fx + fy * fy + fz * fz),
                        not rec.accepted)

    def add(self, t, speed, force, rejected):
        """
        Add one NHC epoch: speed [m/s], specific force norm [m/s^2], its verdict.

        Return True when it is rejected and the window is a walk (the class docstring).
        """
        e = self.epochs
        e.append((speed, force, rejected))
        self.n_rejected += rejected
        if len(e) > GAIT_WINDOW:
            self.n_rejected -= e.popleft()[2]
        if (not rejected or t < self.next_t or len(e) < GAIT_WINDOW
                or self.n_rejected < GAIT_REJECTED * GAIT_WINDOW):
            return False
        self.next_t = t + 1.0
        a = np.array(e, dtype=float)
        return (WALK_SPEED[0] <= float(a[:, 0].mean()) <= WALK_SPEED[1]
                and float(a[:, 1].std()) >= STEP_FORCE_STD)


def not_ground(eng):
    """
    Align ``eng`` again as a pedestrian's: an IMU that walks under NHC (`GaitCheck`).

    NHC off and the GNSS course not taken for the heading from now on (what
    ``vehicle.kind: pedestrian`` does), counted ``motion_not_ground``; /diagnostics say
    WARN with the fixed hint `NOT_GROUND` (``Health.motion_fault``).
    """
    eng.counters['motion_not_ground'] += 1
    eng.health.motion_fault = NOT_GROUND
    eng.cfg = dataclasses.replace(eng.cfg, nhc_enable=False, course_heading=False)
    eng.constraints.cfg = eng.cfg
    eng.health.deferred_reset = NOT_GROUND


@dataclasses.dataclass(frozen=True)
class LockoutConfig:
    """The ``lockout.*`` settings and ``filter.reset_confirm_time`` (`from_params`)."""

    enable: bool
    window: float
    reject_share: float
    min_rejections: int
    confirm_time: float

    @staticmethod
    def from_params(p):
        """Build from a merged parameter dictionary (`core.params`)."""
        return LockoutConfig(enable=bool(p['lockout.enable']),
                             window=float(p['lockout.window']),
                             reject_share=float(p['lockout.reject_share']),
                             min_rejections=int(p['lockout.min_rejections']),
                             confirm_time=float(p['filter.reset_confirm_time']))


class RejectionTracker:
    """Per-kind window of verdicts; says when a kind is locked out (module docstring)."""

    __slots__ = ('cfg', 'kinds', 'gnss_accepted_t', 'gnss_seen_t')

    def __init__(self, cfg):
        self.cfg = cfg
        # kind -> [deque of (t, accepted, k), time of the first rejection in a row, t inflated]
        self.kinds = {}
        self.gnss_accepted_t = self.gnss_seen_t = -math.inf

    def reset(self):
        """Forget every window (an engine reset)."""
        self.kinds.clear()
        self.gnss_accepted_t = self.gnss_seen_t = -math.inf

    def add(self, kind, t, accepted, k):
        """
        Add one verdict (``k`` the P inflation its NIS asks for); return the action.

        None, or ('inflate', k) or ('realign', None) or ('model', None).
        """
        c = self.cfg
        if kind in GNSS_KINDS:
            self.gnss_seen_t = t
            if accepted:
                self.gnss_accepted_t = t
        entry = self.kinds.get(kind)
        if entry is None:
            entry = self.kinds[kind] = [collections.deque(), None, -math.inf]
        q = entry[0]
        if q and t < q[-1][0]:
            q.clear()                   # the clock went back
        q.append((t, accepted, k))
        while q[0][0] < t - c.window:
            q.popleft()
        if accepted or kind not in BLOCKS:
            entry[1] = None
            return None
        if entry[1] is None or t < entry[1]:
            entry[1] = t
        rejected = [x[2] for x in q if not x[1]]
        n = len(rejected)
        in_a_row = n == len(q) and n >= 3 and t - entry[1] >= c.window
        if not in_a_row and (n < c.min_rejections or n < c.reject_share * len(q)):
            return None
        q.clear()
        entry[1] = None
        if t - entry[2] > RETRY * c.window:
            entry[2] = t
            return 'inflate', min(max(float(np.median(rejected)), 2.0), MAX_INFLATE)
        entry[2] = t
        if kind in VEHICLE_KINDS and t - self.gnss_accepted_t < c.window:
            return 'model', None
        if kind in VEHICLE_KINDS and t - self.gnss_seen_t >= c.window:
            return 'inflate', min(max(float(np.median(rejected)), 2.0), MAX_INFLATE)
        return 'realign', None

    def accepted_within(self, kinds, t):
        """Tell whether a measurement of ``kinds`` was accepted in the window before ``t``."""
        t0 = t - self.cfg.window
        for kind in kinds:
            entry = self.kinds.get(kind)
            if entry is not None and any(a and t0 <= ta <= t for ta, a, _ in entry[0]):
                return True
        return False


def inflation_needed(nis, dof, share):
    """Return k = (r - s) / (1 - s): the P scale that makes NIS/dof r consistent."""
    s = min(share, 1.0 - 1e-9)
    return (nis / max(dof, 1) - s) / (1.0 - s)


def is_null_island(lla):
    """Whether a fix (lat, lon, h) [rad, rad, m] is the (0, 0) of a receiver with no fix."""
    return lla is not None and abs(lla[0]) < NULL_ISLAND and abs(lla[1]) < NULL_ISLAND


@functools.lru_cache(maxsize=64)
def _bound(dof):
    return chi2_isf(P_CLUSTER, dof)


def _line_fit(t, z, var):
    """
    Weighted straight-line fit z(t) = a + b t per axis; return (chi-square, dof, b (3,), s2).

    ``t`` (m,), ``z`` (m, 3) offsets INS - fix, ``var`` (m, 3) their variances; ``s2`` (3,)
    the observed variance of the fixes about the line per axis (sum r^2 / (m - 2)).
    """
    w = 1.0 / (FIX_MARGIN * var)
    tc = t - t.mean()
    chi, slope, s2 = 0.0, np.zeros(3), np.zeros(3)
    for k in range(3):
        wk = w[:, k]
        sw, swt, swtt = wk.sum(), (wk * tc).sum(), (wk * tc * tc).sum()
        swz, swtz = (wk * z[:, k]).sum(), (wk * tc * z[:, k]).sum()
        det = sw * swtt - swt * swt
        b = (sw * swtz - swt * swz) / det if det > 0.0 else 0.0
        a = (swz - b * swt) / sw
        r = z[:, k] - a - b * tc
        chi += float((wk * r * r).sum())
        slope[k] = b
        s2[k] = float((r * r).sum()) / max(len(t) - 2, 1)
    return chi, 3 * max(len(t) - 2, 1), slope, s2


def _extrapolate(t, z, var, t_at):
    """Return the weighted line fit of ``z`` (m, 3) at ``t_at``: value (3,), variance (3,)."""
    w = 1.0 / (FIX_MARGIN * var)
    d = t - t_at
    sw, swd, swdd = w.sum(axis=0), (w * d[:, None]).sum(axis=0), (w * (d * d)[:, None]).sum(axis=0)
    swz, swdz = (w * z).sum(axis=0), (w * d[:, None] * z).sum(axis=0)
    det = np.maximum(sw * swdd - swd * swd, 1e-12)
    # intercept at t_at of z = a + b (t - t_at), and its variance (the inverse normal matrix)
    return (swdd * swz - swd * swdz) / det, swdd / det


def _poly_fit(s, z, var, powers):
    """
    Weighted fit z(s) = sum_j c_j s^j (j in ``powers``) per axis; return (chi-square, c).

    ``s`` (m,), ``z`` (m, 3), ``var`` (m, 3); ``c`` (len(powers), 3).
    """
    a = s[:, None] ** np.asarray(powers, dtype=float)[None, :]
    w = 1.0 / (FIX_MARGIN * var)
    chi, coef = 0.0, np.zeros((len(powers), 3))
    for k in range(3):
        sw = np.sqrt(w[:, k])
        coef[:, k] = np.linalg.lstsq(a * sw[:, None], z[:, k] * sw, rcond=None)[0]
        r = z[:, k] - a @ coef[:, k]
        chi += float((w[:, k] * r * r).sum())
    return chi, coef


def max_drift(sigma_v):
    """Return the largest rate [m/s] of the offset INS - fix an INS velocity error explains."""
    return 3.0 * sigma_v + 2.0


def diverged(anchor, fixes, drift_max):
    """
    Return the rate (3,) [m/s] of the offset INS - fix at the last fix if the INS diverged.

    A diverging INS (a tilt or heading error: an acceleration error) makes the offset grow
    from the last accepted one with a rate that starts within ``drift_max`` and accelerates,
    so it is z(s) = z_a + c1 s + c2 s^2 + c3 s^3 (s the time since the anchor), while the
    fixes keep agreeing with each other about a smooth track of their own.  Weighted with
    the variance the fixes show about a free cubic of their own (where smaller than the one
    they claim, so a default covariance cannot pass a held jump), the anchored cubic must fit
    and its rate at the anchor c1 stay within ``drift_max``.  A jump (held, or 50 m steps)
    does not meet the anchor; fixes moving at 30 m/s from the anchor on start too fast.
    None when they do not qualify (fewer than 6 fixes).
    """
    if len(fixes) < 6:
        return None
    t = np.array([f[0] for f in fixes])
    z = np.array([f[1] for f in fixes])
    var = np.array([f[2] for f in fixes])
    s = t - anchor[0]
    chi, coef = _poly_fit(s, z, var, (0, 1, 2, 3))
    s2 = ((z - (s[:, None] ** np.arange(4.0)[None, :]) @ coef) ** 2).sum(axis=0) / (len(t) - 4)
    var = np.minimum(var, np.maximum(s2, VAR_FLOOR))
    chi, coef = _poly_fit(s, z - np.asarray(anchor[1]), var, (1, 2, 3))
    if chi > _bound(3 * (len(t) - 3)) or float(np.linalg.norm(coef[0])) > drift_max:
        return None
    return coef[0] + 2.0 * coef[1] * s[-1] + 3.0 * coef[2] * s[-1] ** 2


def reset_verdict(anchor, fixes, min_fixes, sigma_v, confirm_time, t_first=None):
    """
    Return (True, how) when the fixes may move the position, else (False, why); fixed keys.

    ``anchor`` (t, z) the offset INS - fix of the last accepted fix, or None; ``fixes``
    ((t, z (3,), var (3,), null island), ...) the rejected fixes of the streak (its latest
    `MAX_FIXES`); ``sigma_v`` [m/s] the INS velocity sigma (the drift rate an INS velocity
    error explains); ``t_first`` the time of the streak's first rejection (default the
    oldest of ``fixes``: at 10 Hz `MAX_FIXES` span less than ``confirm_time``).
    """
    if len(fixes) < max(min_fixes, 1):
        return False, 'too few fixes'
    recent = fixes[-max(min_fixes, 2):]
    if any(f[3] for f in recent):
        return False, 'null island fix'
    if len(fixes) == 1:
        # one fix only when the streak length configured is one (filter.reset_after_rejections)
        return (True, 'single fix') if confirm_time <= 0.0 else (False, 'single fix')
    t = np.array([f[0] for f in recent])
    z = np.array([f[1] for f in recent])
    var = np.array([f[2] for f in recent])
    drift_max = max_drift(sigma_v)
    chi, dof, slope, s2 = _line_fit(t, z, var)
    if chi > _bound(dof) or float(np.linalg.norm(slope)) > drift_max:
        if anchor is not None and diverged(anchor, fixes, drift_max) is not None:
            return True, 'diverged'
        if chi > _bound(dof):
            return False, 'fixes disagree with each other'
        return False, MOVE_UNLIKE
    if anchor is not None:
        # the drift test over the whole streak (a drift grows from the anchor through every
        # fix of it), with the variance the fixes show about their own line when it is
        # smaller than the one they claim (a default for an unknown or zero covariance, 5 m):
        # a 30 m jump held for 10 fixes is then no drift, whatever the covariance says
        t = np.array([f[0] for f in fixes])
        z = np.array([f[1] for f in fixes])
        var = np.minimum(np.array([f[2] for f in fixes]), np.maximum(s2, VAR_FLOOR))
        ta = np.append(t, anchor[0])
        za = np.vstack([z, anchor[1]])
        vara = np.vstack([var, var[-1]])
        chi, dof, slope, _ = _line_fit(ta, za, vara)
        # and the fixes' own line, taken back to the anchor, must meet it: a drift grows
        # from the last accepted offset, a jump held flat does not
        z_back, var_back = _extrapolate(t, z, var, anchor[0])
        miss = np.asarray(anchor[1]) - z_back
        meets = float((miss * miss / (var_back + FIX_MARGIN * var[-1])).sum()) <= _bound(3)
        if chi <= _bound(dof) and meets and float(np.linalg.norm(slope)) <= drift_max:
            return True, 'drift'
    if t[-1] - (fixes[0][0] if t_first is None else min(t_first, fixes[0][0])) >= confirm_time:
        return True, 'confirmed'
    return False, 'jump the INS did not make'
