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
known its uncertainty is in the fixes' effective R (`TimeOffset.inflate`).
``report`` only reports it; ``off`` neither estimates nor reports.  With the lever-arm
states (``states.lever_arm``) the estimate is only reported: a forward antenna lever arm l_x
turns the antenna's course by w_z l_x / u, which at a steady speed u reads exactly as an
offset l_x / u (the configured lever arm is taken out of the course, see `toff_search.cost`).
A first offset below the floor is only reported by default: at 10 m/s 0.1 s is 1 m along
the track, which the effective R carries, and a wrong application would cost more than it
gains.  The filter state (``states.time_offset``): `toff_state`.
"""

import math

from gnss_ins_fusion.core.engine.fix_course import FixCourse
from gnss_ins_fusion.core.engine.toff_search import search
from gnss_ins_fusion.core.engine.toff_state import TimeOffsetState
from gnss_ins_fusion.core.nav.strapdown import PVA_VEL
import numpy as np

REALIGN_SIGMA = 0.01       # [s] least sigma of a realignment (leads read at IMU samples)
STORE_RATE = 50.0          # [Hz] IMU heading samples kept
MIN_SPEED = 0.5            # [m/s] course samples only above this speed
MAX_COURSE_SIGMA = math.radians(5.0)
SPEED_WINDOW = 20.0        # [s] of speed samples
SPEED_INTERVAL = 0.19      # [s] speed samples at most at 5 Hz
MAX_SPEED_SIGMA = 1.0      # [m/s] speed samples less certain than this are left out
SHORT_SEARCH = 1.0         # [s] the first search: it needs only this much IMU history past
MIN_COURSE_INTERVAL = 0.5  # [s] course samples kept at most at 2 Hz (the cost of a solution)
MIN_QUALITY = 2.0
MIN_APPLY_SAMPLES = 40
# the first correction: below 3 x apply_sigma (0.15 s) the estimate may read noise as an
# offset (a stand-then-drive start read -0.128 +- 0.029 s, then +0.107 +- 0.019 s, with none)
APPLY_FLOOR = 3.0
REFINE_FLOOR = 0.02        # [s] the least correction after the first
# a correction up to this moves the solution with the clock (`TimeOffset._follow`); a larger
# one (seconds, found by the wide search) restarts the filter
MOVE_LIMIT = 0.5           # [s]
SOLVE_EVERY = 5.0          # [s] of GNSS time between two solutions while navigating
SOLVE_EVERY_START = 1.0    # [s] before the filter starts (an offset found then is free)
SOLVE_FAST_SPAN = 10.0     # [s] and in the first seconds of navigation (a drive-off)
ACCEL_SPAN = 1.0           # [s] the solution's acceleration over this (a correction's move)
MIN_ACCEL_SPAN = 0.3       # [s] and at least over this
LOWPASS_TAU = 1.0          # [s] low-pass of the specific force for the down direction


class TimeOffset:
    """The offset in force and its online estimate (see the module docstring)."""

    def __init__(self, cfg, engine=None):
        self.filter = TimeOffsetState(cfg, engine)   # the TOFF state (`toff_state`)
        self.engine = engine
        self.applied = float(cfg.time_offset)
        # an antenna lever arm being estimated reads as an offset l_x / u: only reported
        self.mode = ('report' if cfg.lever_arm_states and cfg.time_offset_estimate == 'apply'
                     else cfg.time_offset_estimate)
        self.window = float(cfg.time_offset_window)
        self.search = float(cfg.time_offset_search)
        self.apply_sigma = float(cfg.time_offset_apply_sigma)
        n = int((self.window + 2.0 * self.search + 10.0) * STORE_RATE)
        self.hist_t = np.full(n, np.nan)
        self.hist_psi = np.zeros(n)
        self.hist_u = np.zeros(n)
        self.n_hist = 0
        self.psi = 0.0
        self.u = 0.0                # integral of the forward specific force [m/s]
        self.t_last = None
        self.t_store = -math.inf
        self.down = None            # low-passed specific force, FRD [m/s^2]
        self.course = []            # (t on the IMU clock with the applied offset, chi, var, l/u)
        self.speeds = []            # (t likewise, v_N, v_E [m/s], their variance [m^2/s^2])
        self.t_solve = -math.inf
        self.estimate = None        # (residual tau [s], sigma [s], quality, samples)
        self.n_applied = 0
        self.moved_var = 0.0        # [s^2] variance of the latest correction
        self.nav_vel = []           # (t, v_N, v_E, v_D) of the solution at GNSS velocities
        self.velocities = False     # a GNSS velocity came: the offset can be estimated
        self.realigned = None       # sigma [s] of the latest clock realignment (`clock_lead`)
        self.known_var = None       # [s^2] `variance` of the latest good estimate on this clock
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
            eng.initializer.shift_gnss_clock(delta)
            for m in eng.startup.pre_meas:
                if m.kind.startswith('gnss'):
                    self.correct(m)
            return False
        if abs(delta) > MOVE_LIMIT:
            return True
        self.filter.move(delta, var, self.acceleration())
        timeline = eng.timeline
        for _, _, m in timeline.pending:
            if m.kind.startswith('gnss'):
                self.correct(m)
        timeline.pending = sorted(((m.time, seq, m) for _, seq, m in timeline.pending),
                                  key=lambda e: (e[0], e[1]))
        eng.history.restart()
        return False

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
        self.known_var = None
        self.t_solve = -math.inf

    def realign(self, delta, sigma):
        """Move the offset in force by a clock realignment (`clock_lead`), its sigma [s]."""
        self.shift(delta)
        self.realigned = max(float(sigma), REALIGN_SIGMA)

    def add_imu(self, t, w, f, pva=None):
        """
        Integrate the rate about the down direction and the forward force (scalar code).

        ``pva`` (the navigation solution laid out by `strapdown.PVA_QUAT`, when there is
        one) gives the down direction from its attitude;
        without it the low-passed specific force does, less the centripetal acceleration
        of a forward speed (the latest GNSS speed): left in, its tilt, lagging the turn, read
        as a delay of some 0.05 s.  The samples a start replays (`startup`) were taken
        already; one before the latest otherwise means the clock went back: the history
        starts again.
        """
        if self.mode == 'off':
            return
        eng = self.engine
        if eng is not None and eng.startup.replaying:
            return          # a start replays its buffer: samples taken already
        d = self.down
        if self.t_last is not None and t < self.t_last:
            # the clock went back: the history no longer matches the stamps
            self.n_hist, self.t_store, self.course, self.speeds = 0, -math.inf, [], []
        if d is None or self.t_last is None or not 0.0 < t - self.t_last < 0.5:
            # the first sample, or a gap: the heading and speed series restart, and the
            # samples before it go (one constant would not fit across the turn and the speed
            # change left out: a 1 s IMU dropout read as 0.17 s)
            if self.t_last is not None:
                self.course, self.speeds = [], []
            self.down = [f[0], f[1], f[2]]
            self.t_last = t
            return
        dt = t - self.t_last
        self.t_last = t
        a = dt / (LOWPASS_TAU + dt)
        u = self.speed
        # f - w x (u, 0, 0): the specific force of gravity alone
        d[0] += a * (f[0] - d[0])
        d[1] += a * (f[1] - w[2] * u - d[1])
        d[2] += a * (f[2] + w[1] * u - d[2])
        self.u += f[0] * dt
        if pva is not None:
            # the third row of mat_nb: the down axis in the body frame
            qw, qx, qy, qz = pva[6], pva[7], pva[8], pva[9]
            self.psi += (2.0 * (qx * qz - qw * qy) * w[0] + 2.0 * (qy * qz + qw * qx) * w[1]
                         + (qw * qw - qx * qx - qy * qy + qz * qz) * w[2]) * dt
        else:
            n = math.sqrt(d[0] * d[0] + d[1] * d[1] + d[2] * d[2])
            if n > 1.0:
                # the specific force points up: the rate about down is -w . f / |f|
                self.psi -= (w[0] * d[0] + w[1] * d[1] + w[2] * d[2]) / n * dt
        if t >= self.t_store:
            self.t_store = t + 1.0 / STORE_RATE - 1e-9
            k = self.n_hist % self.hist_t.size
            self.hist_t[k] = t
            self.hist_psi[k] = self.psi
            self.hist_u[k] = self.u
            self.n_hist += 1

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
            t_nav, v_nav = eng.propagator.t, eng.propagator.nominal.pva[PVA_VEL]
            if self.nav_vel and t_nav < self.nav_vel[-1][0]:
                self.nav_vel = []           # a replay of the history, or a clock gone back
            self.nav_vel.append((t_nav, *v_nav))
            while t_nav - self.nav_vel[0][0] > ACCEL_SPAN:
                self.nav_vel.pop(0)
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
        """
        Return the solution's NED acceleration [m/s^2] over the last `ACCEL_SPAN` s.

        From its velocity at the GNSS velocity epochs (kept while navigating): the mean
        over a second, not one sample's specific force with its vibration.  Zero without
        two epochs `MIN_ACCEL_SPAN` apart.
        """
        hist = self.nav_vel
        if len(hist) < 2 or hist[-1][0] - hist[0][0] < MIN_ACCEL_SPAN:
            return (0.0, 0.0, 0.0)
        (t0, *v0), (t1, *v1) = hist[0], hist[-1]
        return tuple((b - a) / (t1 - t0) for a, b in zip(v0, v1))

    # ------------------------------------------------------------------ effective R
    def variance(self):
        """
        Return the mean square [s^2] of the offset left after the one in force.

        The residual estimate's tau^2 + sigma^2 once it has a distinct minimum
        (`MIN_QUALITY`) with a sigma below ``gnss.time_offset_sigma``; that sigma squared
        before (nothing known yet), or a realignment's sigma squared; 0 with the TOFF state
        navigating (its own H carries it), with ``gnss.time_offset_estimate: off`` or before
        any GNSS velocity (nothing can estimate it: the offset configured is taken as known;
        the comma segment, fixes only, lost 0.527 -> 1.485 m to the prior along its track).
        """
        if self.mode == 'off' or not self.velocities or self.state() is not None:
            return 0.0
        prior = self.filter.sigma0 ** 2 if self.realigned is None else self.realigned ** 2
        e = self.estimate
        if e is None or e[2] < MIN_QUALITY or not e[1] ** 2 < prior:
            # a poor solution (a straight stretch, a wide search's flat cost) does not undo
            # what a good one found on this clock: the offset has not moved since
            return prior if self.known_var is None else self.known_var
        # its sigma is optimistic (residuals correlated over seconds: car_time_offset's
        # estimates were 1.4-2.3 of theirs off), but twice it cost car_vibration 0.008 m for
        # NEES/3 1.7 -> 1.6 in car_time_offset (20 seeds)
        self.known_var = min(e[0] * e[0] + e[1] * e[1], prior)
        return self.known_var

    def inflate(self, meas, nav, lin):
        """
        Add the offset's uncertainty to a GNSS fix's or velocity's R (`Updater.apply`).

        A fix stamped tau off holds the antenna at t + tau: r + v tau, a velocity v + a tau
        (the TOFF rows, `core.aiding.gnss`); an unknown tau of mean square q is an error of
        covariance q v v^T (q a a^T) [the consider-parameter covariance, Bar-Shalom et al.
        2001, Sec. 10.3.2 (a Schmidt filter's)].  It goes into ``lin.R`` (the effective R
        that the gate, the NIS and the watchdog see), kept on the measurement for a replay
        of the history (the same R as at its first update).  v is the solution's
        velocity, a its acceleration over the last second (`acceleration`); a velocity's
        only from a measured offset (`variance` of an estimate), not from the prior.
        """
        kind = meas.kind
        if kind != 'gnss_pos' and kind != 'gnss_vel':
            return
        eng = self.engine
        if eng is not None and not eng.timeline.reports(meas):
            extra = getattr(meas, 'toff_cov', None)     # replayed: as at its first update
        else:
            q = self.variance()
            extra = None
            if kind == 'gnss_vel' and self.known_var is None:
                # a velocity only once an offset is measured, not for the prior: the
                # solution's acceleration at a start carries its velocity jumps (a slow
                # rover, 1000 deg/h gyro bias: two lock-out resets, 17.6 m instead of 0.83)
                q = 0.0
            if q > 0.0:
                u = np.asarray(nav.vel_ned if kind == 'gnss_pos' else self.acceleration(),
                               dtype=float)
                extra = q * np.outer(u, u)
            meas.toff_cov = extra
        if extra is not None:
            lin.R = lin.R + extra

    # ------------------------------------------------------------------ estimate
    def _history(self):
        """Return the stored IMU series, oldest first, as (t, psi, U)."""
        n = min(self.n_hist, self.hist_t.size)
        k = self.n_hist % self.hist_t.size
        idx = np.arange(k - n, k) % self.hist_t.size
        return self.hist_t[idx], self.hist_psi[idx], self.hist_u[idx]

    def solve(self, settled=True):
        """
        Estimate the residual offset from the sample windows; apply it when confident.

        Before the filter starts and in its first seconds (not ``settled``): the course and
        the speed, +-1 s first (a drive-off, at once); then the course alone over
        +-``search``: on the real car (1 Hz fixes) the speed term, its residuals correlated
        over seconds (slopes, the fixes' own errors), read 0.13 +- 0.03 s where there is none.
        """
        if self.n_hist < 2:
            return None
        ht, hp, hu = self._history()
        hist = (ht, hp, hu)
        speeds = [] if settled else self.speeds
        est = search(SHORT_SEARCH, hist, self.course, speeds)
        if settled or self.search > SHORT_SEARCH:
            wide = search(self.search, hist, self.course, speeds)
            if wide is not None and (est is None or (abs(wide[0]) > SHORT_SEARCH - 0.5
                                                     and wide[2] >= MIN_QUALITY)):
                est = wide      # an offset beyond the short search (seconds)
        if not self.velocities:
            est = self.from_fixes.estimate(hist)     # fixes only (`fix_course`)
        if est is None:
            return None
        tau, sigma = est[0], est[1]
        previous, self.estimate = self.estimate, est
        if (self.mode == 'apply' and self._confident(est)
                and previous is not None and self._confident(previous)
                and abs(previous[0] - tau) < 2.0 * sigma
                and self.filter.disagrees(tau, sigma, self.apply_sigma)):
            w0, w1 = previous[1] ** -2, sigma ** -2
            self.shift((w0 * previous[0] + w1 * tau) / (w0 + w1))
            self.moved_var = 1.0 / (w0 + w1)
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
