"""
Initialization: from raw IMU samples and the first GNSS fixes to a navigation state and P0.

Output starts as soon as the position is known; the INS starts once the heading is.
[Groves Sec. 5.6, 14.4.1]

* position: a consistent cluster of `heading_free.CLUSTER_FIXES` fixes (they, the GNSS
  velocity of the same span and a rest the IMU reports must fit one constant-velocity track;
  a null-island fix is refused) starts the heading-free filter (`heading_free`).  From then
  on the engine outputs its position and velocity with roll and pitch, and a yaw guess of
  sigma pi/sqrt(3) (uniform on the circle): status HEADING_FREE, reason 'heading not yet
  observable'.
* roll and pitch: levelling from 0.5 s of rest (the stationary detector's thresholds come
  from the data's own quiet level, `quiet_level`), else from the mean specific force of the
  last second in motion less the acceleration the GNSS velocity gives (`motion_level`: a
  ground vehicle, levelled again as the GNSS velocities span more of 2 s); then carried
  by the gyros in a level frame of unknown yaw (`level_frame`), with the drift of the gyro
  bias in the sigma.
* heading, the first source available: ``init.heading_deg``; an AHRS heading
  (``ahrs.enable``); gyrocompassing after ``init.static_duration`` of rest when it is allowed
  and its expected sigma is below ``init.gyrocompass_max_sigma_deg``; velocity matching
  (the IMU's specific force in the level frame against the GNSS velocity changes over a
  window, `level_frame.velocity_match`); the course over ground of the heading-free filter's
  velocity once its sigma (sigma_v / speed, from the filter covariance) stays below
  ``init.max_heading_sigma_deg`` for `heading_sources.COURSE_EPOCHS` epochs in motion and
  the speed is above the floor ``init.min_speed`` (a ground vehicle's heading equals its
  course driving forwards without slip; a drone needs another source), from the shape of
  the track of fixes with NHC on (`track_heading`), or over a straight baseline of fixes
  (`course.BaselineCourse`, at twice its sigma).  No speed threshold
  beyond that floor.
* rest: the detector's verdict, unless the GNSS velocity, the fixes (a consistent cluster
  moving away) or the mean horizontal specific force in the level frame say the vehicle
  moves: a smooth start has a small spread, which the detector alone takes for rest.
* start: the INS starts at the time of the heading-free filter's latest update, from its
  position (moved from the antenna to the IMU through the lever arm) and velocity with their
  covariance, so the output is continuous; the engine replays what it buffered since.
* gyro bias: the static mean rate minus the Earth rate in body once the heading is known.
"""

import collections
import math

from gnss_ins_fusion.core.aiding.ahrs import AttitudeAiding
from gnss_ins_fusion.core.aiding.gnss import GnssPosition, GnssVelocity
from gnss_ins_fusion.core.init import free_output
from gnss_ins_fusion.core.init.alignment import AlignmentStatus, StaticAligner
from gnss_ins_fusion.core.init.course import (BaselineCourse, CourseOffset,
                                              heading_sigma_from_velocity)
from gnss_ins_fusion.core.init.heading_free import (consistent_cluster, HeadingFree,
                                                    HOLD_AFTER, plausible_fix, Q_HORIZONTAL,
                                                    RESET_AFTER)
from gnss_ins_fusion.core.init.heading_sources import cluster_course_epochs, first_heading
from gnss_ins_fusion.core.init.level_frame import LevelFrame, MATCH_WINDOW
from gnss_ins_fusion.core.init.motion_level import MotionLevel
from gnss_ins_fusion.core.init.quiet_level import MAX_STATIC_RATE, quiet_level
from gnss_ins_fusion.core.init.start_state import start_nav
from gnss_ins_fusion.core.init.stationary import StationaryDetector
from gnss_ins_fusion.core.init.track_heading import TrackHeading

MIN_LEVEL_REST = 0.5     # [s] rest that levels
_FIX_MAX_AGE = 1.5       # [s] a heading source older than this is not used
_DETECTOR_RATE = 50.0    # [Hz] samples fed to the stationary detector
_ZUPT_INTERVAL = 0.2     # [s] zero-velocity updates of the heading-free filter at rest
_ZUPT_SIGMA = 0.02       # [m/s]
_MOVING = 0.2            # [m/s] a GNSS speed above this (and 3 sigma) is motion, not rest
_MOVING_HOLD = 2.0       # [s] how long that evidence holds
_ACCEL_TOL = 0.1         # [m/s^2] horizontal acceleration in the level frame that is motion
NOT_OBSERVABLE = 'heading-free: heading not yet observable'


class Initializer:
    """Collects data until a navigation state can be started; see the module docstring."""

    def __init__(self, config, idx, counters=None):
        self.cfg = config
        self.idx = idx
        self.counters = counters if counters is not None else collections.Counter()
        self._noise = config.noise
        self.aligner = StaticAligner(
            MIN_LEVEL_REST, config.zupt_accel_std_max, config.zupt_gyro_std_max,
            accel_bias_sigma=config.accel_bias_sigma0, gyro_bias_sigma=config.gyro_bias_sigma0,
            gyro_noise_density=math.sqrt(self._noise.gyro_psd))
        self.detector = None
        self.still = False
        self._det_next = -math.inf
        self._delay = collections.deque()   # samples waiting for the detector's verdict
        self._motion = MotionLevel(config.nhc_enable, config.tilt_sigma, config.gyro_bias_sigma0)
        self.level = LevelFrame()
        self._next_level = -math.inf
        self.fixes = collections.deque(maxlen=8)
        self.vels = collections.deque(maxlen=16)
        self.free = None                    # the heading-free filter (`heading_free`)
        self.fix = self.vel = self.ahrs = None
        self.last_imu = None
        self.yaw_guess = 0.0
        self.course_ok = 0
        self.baseline = BaselineCourse()   # course over a straight stretch (fixes only)
        self.course_offset = CourseOffset()  # course over many noisy velocity epochs
        self.track = TrackHeading()         # heading from the track's shape (fixes only)
        self._match = collections.deque()   # (t, v_ned horizontal) waiting for dv'
        self.matched_epochs = collections.deque()  # (t, dv', v) of the velocity-matching window
        self._next_zupt = -math.inf
        self._moving_until = -math.inf      # GNSS proves motion until then (no rest)
        self._cov_cache = None              # (free.P, t, covariance) of the output
        self._dv_ring = collections.deque(maxlen=5)   # (t, dv') every 0.25 s
        self.reason = 'waiting for IMU data'
        self.timing_sigma = None            # [s] the offset's (`heading_timing`); None: cfg

    @property
    def status(self):
        """Return WAITING before IMU data, HEADING_FREE with a position, else ALIGNING."""
        if self.last_imu is None:
            return AlignmentStatus.WAITING
        return AlignmentStatus.ALIGNING if self.free is None else AlignmentStatus.HEADING_FREE

    # ------------------------------------------------------------------ IMU
    def add_imu(self, t, gyro, accel):
        """Feed one raw IMU rate sample (FRD, SI)."""
        if self.detector is None and self.last_imu is not None and t > self.last_imu[0]:
            c = self.cfg
            self.detector = StationaryDetector(
                window_s=c.zupt_window, accel_std_thresh=c.zupt_accel_std_max,
                gyro_std_thresh=c.zupt_gyro_std_max, gyro_mean_thresh=MAX_STATIC_RATE,
                quiet=quiet_level(c, max(t - self.last_imu[0], 1.0 / _DETECTOR_RATE)))
        det = self.detector
        if det is not None and t >= self._det_next:
            self._det_next = t + 1.0 / _DETECTOR_RATE - 1e-6
            self.still = (det.update(t, gyro, accel) and t >= self._moving_until
                          and self._gnss_agrees_still() and not self._accelerating(t))
        self._feed_aligner(t, gyro, accel)
        self._level(t, gyro, accel)
        self.level.add(t, gyro, accel)
        free = self.free
        self.track.add_imu(t, self.level, self.still,
                           free.lever if free is not None else self.cfg.lever_arm)
        if free is not None and self.still and t >= self._next_zupt:
            self._next_zupt = t + _ZUPT_INTERVAL
            free.add_zero_velocity(t, _ZUPT_SIGMA)
        self.last_imu = (t, gyro, accel)
        if self.free is None and not self.fixes:
            self.reason = 'waiting for a GNSS fix'
        self._complete_match()

    def _accelerating(self, t):
        """
        Tell whether the level frame senses a horizontal acceleration (smooth motion).

        The mean horizontal specific force of the last second in the level frame, beyond
        what the tilt sigma leaks (2 g sigma_tilt) plus `_ACCEL_TOL`: a smooth start has
        a small spread (the detector's tests pass) but not a zero mean.
        """
        lv = self.level
        if lv.q is None:
            return False
        ring = self._dv_ring
        if not ring or t - ring[-1][0] >= 0.25:
            ring.append((t, lv.dv[0], lv.dv[1]))
        t0, n0, e0 = ring[0]
        if t - t0 < 0.5:
            return False
        a_h = math.hypot(lv.dv[0] - n0, lv.dv[1] - e0) / (t - t0)
        return a_h > 2.0 * 9.81 * lv.tilt_sigma(t) + _ACCEL_TOL

    def _gnss_agrees_still(self):
        """Rest needs the heading-free filter's speed to agree (when there is one)."""
        free = self.free
        if free is None:
            return True
        v = free.x[3:6]
        var = float(free.P[3, 3] + free.P[4, 4])
        return v[0] * v[0] + v[1] * v[1] < max(9.0 * var, 0.25 ** 2)

    def _feed_aligner(self, t, w, f):
        """Feed the static window with the samples whose window the detector judged."""
        delay, al = self._delay, self.aligner
        delay.append((t, w, f))
        window = self.cfg.zupt_window
        if self.still and al.frozen:
            al.reset()                     # a new rest: level again from it
        while delay and delay[0][0] <= t - window:
            ts, ws, fs = delay.popleft()
            if self.still:
                al.add(ts, fs, ws)
            else:
                al.interrupt()

    def _level(self, t, w, f):
        """Level from rest when there is one, else from the motion of the last second."""
        motion, lv = self._motion, self.level
        motion.add(t, w, f)
        al = self.aligner
        if al.ready and not al.frozen and t >= self._next_level:
            self._next_level = t + 0.5
            sol = al.solution()
            tilt = max(sol.roll_sigma, sol.pitch_sigma, 1e-4)
            bias_sigma = math.sqrt(self._noise.gyro_psd / max(sol.duration, 1e-3)
                                   + self._noise.gyro_bias_sigma ** 2)
            lv.level(t, sol.roll, sol.pitch, tilt, sol.omega_mean_b,
                     min(bias_sigma, self.cfg.gyro_bias_sigma0))
            motion.refine = False
        elif motion.ready() and (
                lv.q is None or lv.tilt_sigma(t) > 2.0 * max(self.cfg.tilt_sigma, lv.tilt_sigma0)
                or (motion.refine and motion.fresh(self.vels))):
            # first levelling in motion, again once the GNSS velocities give the acceleration
            # it held (over a longer span), and once the gyros' drift makes the carried
            # attitude twice as uncertain
            roll, pitch, tilt, _ = motion.level(self.vels)
            first = lv.q is None         # later: the gyro bias of a rest is kept
            lv.level(t, roll, pitch, tilt, (0.0, 0.0, 0.0) if first else None,
                     self.cfg.gyro_bias_sigma0)

    # ------------------------------------------------------------------ measurements
    def add_measurement(self, meas):
        """Use a GNSS fix or velocity; returns (NavState, P0) once ready, else None."""
        if isinstance(meas, GnssPosition):
            why = plausible_fix(meas)
            if why:
                self.counters['gnss_pos_implausible'] += 1
                self.reason = f'GNSS fix refused: {why}'
                return None
            self.fix = meas
            self.fixes.append(meas)
            self._position(meas)
        elif isinstance(meas, GnssVelocity):
            self.vel = meas
            self.vels.append(meas)
            v, c = meas.vel_ned, meas.cov_ned
            moving = v[0] * v[0] + v[1] * v[1] > max(9.0 * (c[0, 0] + c[1, 1]), _MOVING ** 2)
            if moving:
                # smooth motion looks like rest to an IMU: the GNSS velocity says otherwise
                self._moving_until = meas.time + _MOVING_HOLD
                self.still = False
            if self.level.q is not None and not self.still:
                self.course_offset.add(meas.time, v, c, self.level.euler()[2])
            free = self.free
            if free is not None and not free.add_velocity(meas):
                self.counters['gnss_vel_rejected_heading_free'] += 1
                if moving:
                    # the rest has ended: its zero-velocity updates no longer hold
                    free.release_velocity()
                    free.add_velocity(meas)
        elif isinstance(meas, AttitudeAiding):
            # an AHRS heading (magnetometer): usable for the start, like a configured heading
            self.ahrs = meas
            return None
        else:
            return None
        if self.last_imu is None or self.free is None:
            return None
        if isinstance(meas, GnssVelocity) or self.vel is None or (
                meas.time - self.vel.time > _FIX_MAX_AGE):
            # one course epoch per GNSS epoch: its velocity when there is one
            self._course_epoch()
        return self._try_start(meas.time)

    def _open_process_noise(self, t):
        """
        Set the heading-free filter's acceleration PSD from the IMU's horizontal acceleration.

        |a_h| needs no heading: the specific force integrated in the level frame over the last
        second, |d dv'| / dt (gravity is vertical there).  A tilt error leaks g dtheta into
        it, so only the part above 2 g sigma_tilt counts: PSD = Q_HORIZONTAL + a^2 dt, dt the
        fix interval (at most 1 s): the velocity change a dt over an interval has the variance
        q dt of a white acceleration, so the model follows an acceleration without trusting
        the fixes more than that (a^2 x 1 s at 5 Hz: car heading-free 0.287 m against the CV
        baseline's 0.279, 4 seeds; a^2 dt 0.266; the 1 Hz rover unchanged, 0.872).
        """
        hist = self.level.history
        if self.free is None or len(hist) < 2:
            return
        t1, n1, e1 = hist[-1]
        t0, n0, e0 = self.level.entry_before(1.0)
        if t1 - t0 <= 0.0:
            return
        a_h = math.hypot(n1 - n0, e1 - e0) / (t1 - t0)
        a = max(0.0, a_h - 2.0 * 9.81 * self.level.tilt_sigma(t1))
        fixes = self.fixes
        dt = min(fixes[-1].time - fixes[-2].time, 1.0) if len(fixes) > 1 else 1.0
        self.free.q[0] = self.free.q[1] = Q_HORIZONTAL + a * a * max(dt, 0.0)

    def _position(self, fix):
        """Start the heading-free filter from a consistent cluster, or update it."""
        free = self.free
        self._open_process_noise(fix.time)
        if free is not None:
            if free.add_fix(fix):
                self._match.append((free.t, free.x[3:5].copy()))
                c = fix.cov_ned
                self.track.add_fix(fix.time, free.ned(fix), 0.5 * (c[0][0] + c[1][1]))
                return
            self.counters['gnss_pos_rejected_heading_free'] += 1
            if free.rejected_in_row < RESET_AFTER:
                return
        x, cov, why = consistent_cluster(self.fixes, self.vels, self.still and free is None)
        if x is None:
            self.reason = why
            return
        if free is not None and self.still and free.rejected_in_row < HOLD_AFTER:
            # at rest a jumping fix is the receiver's fault, unless the fixes agree on a
            # motion (the IMU cannot tell smooth motion from rest)
            if x[3] * x[3] + x[4] * x[4] < max(9.0 * (cov[3, 3] + cov[4, 4]), _MOVING ** 2):
                return
            self._moving_until = fix.time + _MOVING_HOLD
            self.still = False
        lever = fix.lever_arm if fix.lever_arm is not None else self.cfg.lever_arm
        last = self.fixes[-1]
        self.free = HeadingFree(last.time, x, cov, (last.lat, last.lon, last.h), lever)
        self.counters['heading_free_resets' if free is not None else 'heading_free_starts'] += 1
        self._match.clear()
        self.matched_epochs.clear()
        self.baseline.clear()
        self.course_offset.clear()
        self.track.clear()
        self.course_ok = cluster_course_epochs(self)
        self.reason = NOT_OBSERVABLE

    def shift_gnss_clock(self, delta):
        """Move what the GNSS gave onto its clock realigned by ``delta`` [s] (`clock_lead`)."""
        if self.free is not None:
            self.free.t += delta
        for part in (self.track, self.baseline, self.course_offset):
            part.shift(delta)
        self._match = collections.deque((t + delta, v) for t, v in self._match)
        self.matched_epochs.clear()             # paired with dv' at the old stamps
        self._moving_until += delta

    def _complete_match(self):
        """Pair the GNSS velocity epochs with dv' once the IMU has passed them."""
        match = self._match
        while match:
            t, v = match[0]
            dv = self.level.dv_at(t)
            if dv is None:
                if self.level.history and t < self.level.history[0][0]:
                    match.popleft()
                    continue
                return
            match.popleft()
            self.matched_epochs.append((t, dv, v))
            while t - self.matched_epochs[0][0] > MATCH_WINDOW:
                self.matched_epochs.popleft()

    def _course_epoch(self):
        """Count the epochs in a row whose course sigma is small; keep the yaw guess."""
        free, c = self.free, self.cfg
        v = free.x[3:6]
        speed = math.hypot(v[0], v[1])
        sigma = heading_sigma_from_velocity(v, free.P[3:6, 3:6])
        if sigma < 0.5:
            self.yaw_guess = math.atan2(v[1], v[0])
        moving = speed >= c.min_speed and not self.still
        ok = moving and sigma < c.max_heading_sigma
        self.course_ok = self.course_ok + 1 if ok else 0
        if self.level.q is not None:
            P = free.P
            self.baseline.add(free.t, free.x[0:2], 0.5 * (P[0, 0] + P[1, 1]),
                              self.level.euler()[2], moving)
        return sigma

    def _try_start(self, t_now):
        if self.level.q is None:
            self.reason = 'levelling (waiting for IMU data)'
            return None
        head = first_heading(self, t_now)
        if head is None:
            self.reason = NOT_OBSERVABLE
            return None
        yaw, yaw_sigma, source = head
        free = self.free
        roll, pitch, _ = self.level.euler()
        tilt = self.level.tilt_sigma(self.last_imu[0])
        al = self.aligner
        sol = al.solution() if al.ready and self.last_imu[0] - al.t_last < 60.0 else None
        self.reason = 'started'
        self.counters[f'start_heading_{source.replace(" ", "_")}'] += 1
        return start_nav(self.cfg, self.idx, free, roll, pitch, yaw, tilt, yaw_sigma, sol,
                         self._noise, fix=self.fix)

    # ------------------------------------------------------------------ heading-free output
    @property
    def has_output(self):
        """Tell whether there is a heading-free output: a position and an IMU sample (N1)."""
        # the fixes alone start the filter, also while no IMU sample is taken (a reset in a
        # long saturated run); its row needs the IMU's rate (N1: TypeError on last_imu None)
        return self.free is not None and self.last_imu is not None

    def nav_state(self, t):
        """Return the heading-free `NavState` (the IMU's) at ``t``, or None (`has_output`)."""
        return free_output.nav_state(self, t) if self.has_output and t is not None else None

    def output_row(self, t):
        """Return (t, PVA tuple, compensated rate tuple) of the heading-free solution, or None."""
        return free_output.output_row(self, t) if self.has_output and t is not None else None

    def output_biases(self):
        """Return the (gyro, accel) biases of the heading-free `nav_state` (float tuples)."""
        return self.level.bias, (0.0, 0.0, 0.0)

    def covariance(self, t):
        """Return the error-state covariance of the heading-free solution, or None."""
        if not self.has_output or t is None:
            return None
        cache = self._cov_cache
        if cache is not None and cache[0] is self.free.P and 0.0 <= t - cache[1] < 0.1:
            return cache[2]      # the same object: callers read it, never write it
        P0 = free_output.covariance(self, t)
        self._cov_cache = (self.free.P, t, P0)
        return P0
