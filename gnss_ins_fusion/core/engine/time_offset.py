"""
The IMU-GNSS time offset: the configured correction and its online estimate.

Sign (``gnss.time_offset``): t_imu = t_gnss_stamp + offset, i.e. the offset is the IMU clock
minus the GNSS clock; an IMU clock 4.6 s ahead of the GNSS clock is offset = +4.6 s.  Every
GNSS measurement (kinds ``gnss_*``) is moved onto the IMU clock by the offset in force before
the engine uses it.

Online estimate: `toff_search` (the GNSS course against the IMU heading and the GNSS speed
against the integrated forward force, windowed, searched over the candidate offsets).

Applying it (``gnss.time_offset_estimate: apply``): when two successive solutions (5 s
apart, 1 s before the filter starts and in its first 10 s) agree within 2 sigma and each has
its sigma below ``gnss.time_offset_apply_sigma``, a quality of at least `MIN_QUALITY`,
`MIN_APPLY_SAMPLES` samples and an estimate more than 4 sigma and `APPLY_FLOOR` times that
sigma threshold (0.15 s by default) from zero, the offset in force moves by their
inverse-variance mean (`TimeOffset.shift`, which the clock realignment of `clock_lead` uses
too: the samples held move with it) and the estimate goes on from the new offset.  A
navigating engine does not start again (up to `MOVE_LIMIT`): its solution moves with the
clock (`TimeOffset._follow`, `toff_state.TimeOffsetState.move`).  Once one correction is
applied, what is left is corrected from `REFINE_FLOOR` (and 4 sigma) on.  Until the offset is
known its uncertainty is in the fixes' effective R (`toff_consider`).  Seeding the TOFF state
(`toff_state`), a correction in the first seconds of navigation needs one such solution.
``report`` only reports it; ``off`` neither estimates nor reports.  With the lever-arm
states (``states.lever_arm``) the estimate is only reported: a forward antenna lever arm l_x
turns the antenna's course by w_z l_x / u, which at a steady speed u reads exactly as an
offset l_x / u (the configured lever arm is taken out of the course, see `toff_search.cost`).
A first offset below the floor is only reported by default: at 10 m/s 0.1 s is 1 m along
the track, which the effective R carries, and a wrong application would cost more than it
gains.  The filter state (``states.time_offset``): `toff_state`.
"""

import math

from gnss_ins_fusion.core.engine.fix_course import confident as fix_confident, FixCourse
from gnss_ins_fusion.core.engine.toff_consider import MIN_QUALITY, OffsetConsider
from gnss_ins_fusion.core.engine.toff_imu import ImuSeries
from gnss_ins_fusion.core.engine.toff_search import RATE_SPAN, sample_rows, search
from gnss_ins_fusion.core.engine.toff_state import TimeOffsetState
from gnss_ins_fusion.core.nav.strapdown import PVA_VEL

REALIGN_SIGMA = 0.01       # [s] least sigma of a realignment (leads read at IMU samples)
MIN_SPEED = 0.5            # [m/s] course samples only above this speed
MAX_COURSE_SIGMA = math.radians(5.0)
SPEED_WINDOW = 20.0        # [s] of speed samples
SPEED_INTERVAL = 0.19      # [s] speed samples at most at 5 Hz
MAX_SPEED_SIGMA = 1.0      # [m/s] speed samples less certain than this are left out
# [s] the first search: it needs only this much IMU history past (and RATE_SPAN): +-1 s and
# EDGE had its newest samples wait 1.5 s, the seconds after a drive-off that tell the most
SHORT_SEARCH = 0.75
MIN_COURSE_INTERVAL = 0.5  # [s] course samples kept at most at 2 Hz (the cost of a solution)
MIN_APPLY_SAMPLES = 40
# the first correction: below 3 x apply_sigma (0.15 s) the estimate may read noise as an
# offset (a stand-then-drive start read -0.128 +- 0.029 s, then +0.107 +- 0.019 s, with none)
APPLY_FLOOR = 3.0
REFINE_FLOOR = 0.02        # [s] the least correction after the first
# a correction up to this moves the solution with the clock (`TimeOffset._follow`); a larger
# one (seconds, found by the wide search) restarts the filter; 0.5 s restarted a 0.5 s
# offset (stamps +0.5 s, drive_0708: its first correction 0.51 s, 3.26 m; 1 s: 2.70 m)
MOVE_LIMIT = 1.0           # [s]
# [s] a wide search's offset beyond this replaces the short search's (which spans only
# +-SHORT_SEARCH): the value the two searches were merged at before MOVE_LIMIT became 1 s
WIDE_OVER = 0.5
SOLVE_EVERY = 5.0          # [s] of GNSS time between two solutions while navigating
# [s] before the filter starts (an offset found then is free) and in its first seconds; every
# 0.5 s applied car_time_offset's offset 0.5 s sooner (8 seeds: 0.313 -> 0.288 m), but two
# solutions 0.5 s apart share nearly all their samples: the real car (bench/real_car.py,
# 0.125 s real offset) went 1.33 -> 1.68 m
SOLVE_EVERY_START = 1.0
SOLVE_FAST_SPAN = 10.0     # [s] and in the first seconds of navigation (a drive-off)
# a single solution's first correction (seeded) has variance sigma^2 x this: car_time_offset's
# drive-off solutions (20 seeds) were 0.029 s RMS off at 0.025-0.046 s (error / sigma 0.74 RMS)
SINGLE_VAR_SCALE = 0.5


class TimeOffset(ImuSeries):
    """
    The offset in force and its online estimate (see the module docstring).

    The IMU side of the estimate (the heading and speed series) is its base, `ImuSeries`.
    """

    def __init__(self, cfg, engine=None):
        self.filter = TimeOffsetState(cfg, engine)   # the TOFF state (`toff_state`)
        self.consider = OffsetConsider(self)           # the effective R (`toff_consider`)
        self.engine = engine
        self.applied = float(cfg.time_offset)
        # an antenna lever arm being estimated reads as an offset l_x / u: only reported
        self.mode = ('report' if cfg.lever_arm_states and cfg.time_offset_estimate == 'apply'
                     else cfg.time_offset_estimate)
        self.window = float(cfg.time_offset_window)
        self.search = float(cfg.time_offset_search)
        self.apply_sigma = float(cfg.time_offset_apply_sigma)
        ImuSeries.__init__(self, self.window + 2.0 * self.search + 10.0)
        self.course = []            # (t on the IMU clock with the applied offset, chi, var, l/u)
        self.speeds = []            # (t likewise, v_N, v_E [m/s], their variance [m^2/s^2])
        self.t_solve = -math.inf
        self._estimate = None       # (residual tau [s], sigma [s], quality, samples)
        self.n_applied = 0
        self.moved_var = 0.0        # [s^2] variance of the latest correction
        self.velocities = False     # a GNSS velocity came: the offset can be estimated
        self.realigned = None       # sigma [s] of the latest clock realignment (`clock_lead`)
        self.speed = 0.0            # latest GNSS horizontal speed [m/s]
        self.lever_x = float(cfg.lever_arm[0])   # antenna forward of the IMU [m]
        self.from_fixes = FixCourse()   # the offset from fixes alone (`fix_course`)

    # ------------------------------------------------------------------ the filter state
    @property
    def carry(self):
        """Give the TOFF state carried over a reset (`toff_state.TimeOffsetState.carry`)."""
        return self.filter.carry

    @carry.setter
    def carry(self, value):
        self.filter.carry = value

    @property
    def estimate(self):
        """Give the residual offset found: (tau [s], sigma [s], quality, samples) or None."""
        return self._estimate

    @estimate.setter
    def estimate(self, value):
        self._estimate = value
        self.consider.remember(value)      # a good one stands in the effective R

    @property
    def nav_vel(self):
        """Give the solution's velocities kept for its acceleration (`toff_consider`)."""
        return self.consider.nav_vel

    @nav_vel.setter
    def nav_vel(self, value):
        self.consider.nav_vel = list(value)

    def state(self):
        """Give the TOFF estimate and sigma [s] while navigating with it, else None."""
        return self.filter.estimate()

    def start(self, nav, P0, idx, f_b=None):
        """Set the TOFF state when navigation starts (`toff_state`)."""
        return self.filter.start(nav, P0, idx, f_b)

    def keep(self):
        """Carry the TOFF state over a reset (`toff_state.TimeOffsetState.keep`)."""
        self.filter.keep()

    # ------------------------------------------------------------------ inputs
    def correct(self, meas):
        """Move a GNSS measurement onto the IMU clock (once: a replayed one is not moved)."""
        done = getattr(meas, 'time_offset_applied', 0.0)
        if done != self.applied:
            meas.time += self.applied - done
            meas.time_offset_applied = self.applied

    def take(self, meas):
        """
        Move a GNSS measurement onto the IMU clock and take its course into the estimate.

        Returns True when the engine has to start again: the estimate moved the offset in
        force by more than `MOVE_LIMIT` while navigating (seconds: beyond the first-order
        move of the solution, `_follow`).  A smaller correction moves the solution with the
        clock (no restart), and ``meas`` moves onto the new clock with the samples held.
        """
        self.correct(meas)
        before = self.applied
        self.add_gnss(meas)
        if self.applied == before:
            return False
        self.correct(meas)
        return self._follow(self.applied - before, self.moved_var)

    def _follow(self, delta, var):
        """
        Carry the engine's solution over a correction of ``delta`` [s] (variance ``var``).

        Before navigation, what the initializer holds moves onto the new clock (as for a
        realignment, `Initializer.shift_gnss_clock`) and so do the measurements buffered for
        the start.  Navigating, a correction up to `MOVE_LIMIT` moves the solution
        (`TimeOffsetState.move`: position by v delta, velocity by a delta, P by the
        correction's variance), the queued GNSS measurements move with the clock and the
        history before now is forgotten (`History.restart`: its checkpoints hold
        the solution on the old clock).  Returns True for a restart (a larger correction).
        Before, every correction restarted: 3 s on the wrong offset, then 1 s heading-free
        (car_time_offset, 4 seeds: 0.41 m, NEES/3 1.9).
        """
        eng = self.engine
        if eng is None:
            return False
        if eng.kf is None:
            if self.filter.seeded:
                self.filter.carry = (0.0, var)    # the start seeds the state (`toff_state`)
            eng.initializer.shift_gnss_clock(delta)
            for m in eng.startup.pre_meas:
                if m.kind.startswith('gnss'):
                    self.correct(m)
            return False
        if abs(delta) > MOVE_LIMIT:
            return True
        self.filter.move(delta, var, self.consider.acceleration(), self._fresh())
        timeline = eng.timeline
        for _, _, m in timeline.pending:
            if m.kind.startswith('gnss'):
                self.correct(m)
        timeline.pending = sorted(((m.time, seq, m) for _, seq, m in timeline.pending),
                                  key=lambda e: (e[0], e[1]))
        eng.history.restart()
        return False

    def _fresh(self):
        """Return True in the engine's first `SOLVE_FAST_SPAN` s of navigation (`toff_state`)."""
        eng = self.engine
        return (eng is not None and eng.kf is not None
                and eng.time - eng.startup.t_start <= SOLVE_FAST_SPAN)

    def shift(self, delta):
        """
        Move the offset in force by ``delta`` [s]: the samples held move with it.

        The estimate (relative to the offset in force) starts again, and so does the TOFF
        state (`toff_state`: not carried over the reset that follows).  The online estimate's
        correction and the clock realignment (`clock_lead`) both come through here.
        """
        delta = float(delta)
        self.applied += delta
        self.filter.carry = False
        self.course = [(t + delta, x, v, k) for t, x, v, k in self.course]
        self.speeds = [(t + delta, *rest) for t, *rest in self.speeds]
        self.estimate = None
        self.consider.forget()
        self.t_solve = -math.inf

    def realign(self, delta, sigma):
        """Move the offset in force by a clock realignment (`clock_lead`), its sigma [s]."""
        self.shift(delta)
        self.realigned = max(float(sigma), REALIGN_SIGMA)

    def add_gnss(self, meas):
        """Take the course and speed of a GNSS velocity (stamp already corrected); solve."""
        if self.mode == 'off':
            return
        vel = getattr(meas, 'vel_ned', None)
        if vel is None and not self.velocities:
            self.from_fixes.take(self, meas)    # fixes only: chords of fixes (`fix_course`)
        if vel is None or meas.check():
            return          # no velocity, or one the engine drops (counted there)
        self.velocities = True
        vn, ve = float(vel[0]), float(vel[1])
        eng = self.engine
        if eng is not None and eng.kf is not None:
            self.consider.note_velocity(eng.propagator.t, eng.propagator.nominal.pva[PVA_VEL])
        sp2 = vn * vn + ve * ve
        self.speed = math.sqrt(sp2) if sp2 < 1e4 else 0.0
        cov = meas.cov_ned
        c_nn, c_ee, c_ne = float(cov[0, 0]), float(cov[1, 1]), float(cov[0, 1])
        t = meas.time
        var_h = 0.5 * (c_nn + c_ee)
        if var_h < MAX_SPEED_SIGMA ** 2 and (
                not self.speeds or t - self.speeds[-1][0] >= SPEED_INTERVAL):
            self.speeds.append((t, vn, ve, var_h))
            while self.speeds[0][0] < t - SPEED_WINDOW:
                self.speeds.pop(0)
        if sp2 > MIN_SPEED ** 2:
            var = (ve * ve * c_nn + vn * vn * c_ee - 2.0 * vn * ve * c_ne) / (sp2 * sp2)
            if var < MAX_COURSE_SIGMA ** 2 and not (
                    self.course and t - self.course[-1][0] < MIN_COURSE_INTERVAL):
                lever = getattr(meas, 'lever_arm', None)
                lever_x = self.lever_x if lever is None else float(lever[0])
                # the antenna's course leads the heading by (w_z l_x) / u in a turn
                self.course.append((t, math.atan2(ve, vn), var, lever_x / math.sqrt(sp2)))
                while self.course and self.course[0][0] < t - self.window:
                    self.course.pop(0)
        if t >= self.t_solve:
            settled = eng is None or (eng.kf is not None
                                      and t - eng.startup.t_start > SOLVE_FAST_SPAN)
            self.t_solve = t + (SOLVE_EVERY if settled else SOLVE_EVERY_START)
            self.solve(settled)

    def acceleration(self):
        """Return the solution's NED acceleration [m/s^2] (`toff_consider`)."""
        return self.consider.acceleration()

    # ------------------------------------------------------------------ effective R
    def variance(self):
        """Return the mean square [s^2] of the offset left (`toff_consider`)."""
        return self.consider.variance()

    def inflate(self, meas, nav, lin):
        """Add the offset's uncertainty to a GNSS fix's or velocity's R (`toff_consider`)."""
        self.consider.inflate(meas, nav, lin)

    # ------------------------------------------------------------------ estimate
    def solve(self, settled=True):
        """
        Estimate the residual offset from the sample windows; apply it when confident.

        Before the filter starts and in its first seconds (not ``settled``): the course and
        the speed, +-`SHORT_SEARCH` first (a drive-off, at once); then the course alone over
        +-``search``: on the real car (1 Hz fixes) the speed term, its residuals correlated
        over seconds (slopes, the fixes' own errors), read 0.13 +- 0.03 s where there is none.
        """
        if self.n_hist < 2:
            return None
        hist = self._history()      # (t, psi, U); the samples as arrays once for both searches
        course, speeds = sample_rows(self.course), sample_rows([] if settled else self.speeds)
        est = search(SHORT_SEARCH, hist, course, speeds, RATE_SPAN)
        if settled or self.search > SHORT_SEARCH:
            wide = search(self.search, hist, course, speeds)
            if wide is not None and (est is None or (abs(wide[0]) > WIDE_OVER
                                                     and wide[2] >= MIN_QUALITY)):
                est = wide      # an offset beyond the short search (seconds)
        if not self.velocities:
            est = self.from_fixes.estimate(hist)     # fixes only (`fix_course`)
        if est is None:
            return None
        tau, sigma = est[0], est[1]
        previous, self.estimate = self.estimate, est
        # seeded (`toff_state`), in the first seconds of navigation: a first correction needs
        # one solution (the state refines it; two cost car_time_offset 1 s on the old clock)
        single = self.filter.seeded and not self.n_applied and self._fresh()
        if (self.mode == 'apply' and self._confident(est)
                and (single or (previous is not None and self._confident(previous)
                                and abs(previous[0] - tau) < 2.0 * sigma))
                and (not self.n_applied or self.filter.disagrees(tau, sigma, self.apply_sigma))):
            if single:
                delta, self.moved_var = tau, SINGLE_VAR_SCALE * sigma * sigma
            else:
                w0, w1 = previous[1] ** -2, sigma ** -2
                delta, self.moved_var = (w0 * previous[0] + w1 * tau) / (w0 + w1), 1.0 / (w0 + w1)
            self.shift(delta)
            self.n_applied += 1
            self.estimate = (0.0, *est[1:])
        return self.estimate

    def suspected(self):
        """Return True when the estimate finds an offset not yet applied (over 3 sigma, 0.05 s)."""
        e = self.estimate
        if self.mode != 'apply' or e is None:
            return False
        state = self.state()
        tau, sigma = (e[0], e[1]) if state is None else (e[0] - state[0],
                                                         math.hypot(e[1], state[1]))
        return abs(tau) > max(3.0 * sigma, 0.05)

    def _confident(self, estimate):
        """Return True for an estimate to apply (see the module docstring)."""
        if not self.velocities:
            return fix_confident(estimate, self._floor(), MIN_QUALITY)   # `fix_course`
        tau, sigma, quality, n = estimate
        return (sigma < self.apply_sigma and quality >= MIN_QUALITY and n >= MIN_APPLY_SAMPLES
                and abs(tau) > max(4.0 * sigma, self._floor()))

    def _floor(self):
        """
        Return the least correction [s]: `APPLY_FLOOR` x the sigma threshold for the first.

        Once a correction has been applied (an offset is there: the estimate is not reading
        noise as one), what is left is corrected from `REFINE_FLOOR` on.
        """
        return REFINE_FLOOR if self.n_applied else APPLY_FLOOR * self.apply_sigma

    # ------------------------------------------------------------------ output
    def report(self):
        """
        Return (offset estimate [s], sigma [s], source).

        The estimate is the offset in force plus the residual one; source is 'estimated'
        (an online estimate exists), 'configured' (``gnss.time_offset`` only, sigma NaN),
        'realigned' (fixes that stayed ahead or behind moved it, `clock_lead`: the sigma is
        half the range of their leads, the receiver's own latency not in it), 'applied' (the
        online estimate moved the offset in force) or 'filter' (navigating with the TOFF
        state: the offset in force plus the state's estimate, its sigma).
        """
        state = self.state()
        if state is not None:
            return self.applied + state[0], state[1], 'applied' if self.n_applied else 'filter'
        source = ('applied' if self.n_applied else 'realigned' if self.realigned is not None
                  else None)
        if self.estimate is None or not math.isfinite(self.estimate[1]):
            sigma = math.nan if self.realigned is None else self.realigned
            return self.applied, sigma, source or 'configured'
        tau, sigma = self.estimate[0], self.estimate[1]
        return self.applied + tau, sigma, source or 'estimated'

    def summary(self):
        """Return the report as a JSON-ready dict (the replay report), NaN as None."""
        est, sigma, source = self.report()
        q = None if self.estimate is None else self.estimate[2]
        return {'estimate_s': est, 'sigma_s': None if math.isnan(sigma) else sigma,
                'source': source, 'in_force_s': self.applied, 'peak_quality': q,
                'corrections': self.n_applied, 'filter_state': self.state() is not None}

    def values(self):
        """Return the report for /diagnostics: strings by key."""
        est, sigma, source = self.report()
        return {'gnss_time_offset_s': f'{est:.3f}',
                'gnss_time_offset_sigma_s': 'unknown' if math.isnan(sigma) else f'{sigma:.3f}',
                'gnss_time_offset_source': source,
                'gnss_time_offset_in_force_s': f'{self.applied:.3f}'}
