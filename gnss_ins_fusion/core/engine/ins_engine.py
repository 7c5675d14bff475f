"""
The navigation engine: strapdown INS and closed-loop error-state EKF, sample by sample.

    engine = InsEngine(engine_config({'imu.grade': 'industrial'}))
    engine.add_imu(t, gyro_frd, accel_frd)      # rates [rad/s], specific force [m/s^2]
    engine.add_measurement(GnssPosition(...))   # any `Measurement`
    nav = engine.nav_state()                    # `NavState`;  engine.covariance() -> P

Timing rules
* IMU samples are instantaneous rates at their stamps; each interval is integrated from the
  trapezoidal increments.  A stamp that does not increase is rejected and counted.
* A measurement is applied at its own time of validity: when it lies between two IMU samples
  the interval is split there (rates interpolated linearly); when it arrives up to
  ``filter.max_delay`` late it is applied at its stamp by re-propagating a short history
  (`gnss_ins_fusion.core.engine.timeline`); later than that it is rejected and counted.
* The covariance is propagated every ``filter.cov_interval`` seconds with the transition
  matrix of the mean specific force and rate over that interval [Groves Sec. 14.2.6], and at
  every measurement.
* The engine's own constraints (`gnss_ins_fusion.core.engine.constraints`) for an instant are
  applied after every measurement stamped at that instant.
* A measurement stamped more than ``filter.max_lead`` ahead of the latest IMU sample is
  rejected (a wrong clock) rather than queued.
* Irregular IMU stamps, gaps, saturated samples: `imu_guard`; filter health and recovery
  (inflation to a new alignment): `watchdog`; a numerical error is a reset: `state_guard`.

`InsEngine` is a thin composition of named parts, each owning its state: ``propagator``
(strapdown and covariance accumulation, `propagator`) over the ``nominal`` state
(`nominal`), ``imu_guard`` (IMU checks), ``clock_gate`` (stamps against the IMU clock,
`clock_lead`), ``timeline`` (pending measurements, logged history) with ``history``
(checkpoints, late-measurement replay, `history`), ``updater`` (linearisation, clock jump,
integrity screening, update, injection), ``constraints`` (NHC, ZUPT), ``health`` (watchdog),
``startup``, ``mounting`` (IMU-to-vehicle, `mounting`) and ``time_offset`` (IMU-GNSS,
`time_offset`).
"""

import collections

from gnss_ins_fusion.core.config import engine_config
from gnss_ins_fusion.core.engine.carry import keep_carried, start_carried
from gnss_ins_fusion.core.engine.clock_lead import ClockGate
from gnss_ins_fusion.core.engine.constraints import Constraints
from gnss_ins_fusion.core.engine.history import History
from gnss_ins_fusion.core.engine.imu_guard import ImuGuard
from gnss_ins_fusion.core.engine.mounting import Mounting
from gnss_ins_fusion.core.engine.nominal import Nominal
from gnss_ins_fusion.core.engine.odo_scale import OdoScale
from gnss_ins_fusion.core.engine.propagator import Propagator
from gnss_ins_fusion.core.engine.rest_noise import REST_SPEED, RestNoise
from gnss_ins_fusion.core.engine.startup import Startup
from gnss_ins_fusion.core.engine.state_guard import guarded, guarded_sample
from gnss_ins_fusion.core.engine.time_offset import TimeOffset
from gnss_ins_fusion.core.engine.timeline import EPS_T, Timeline
from gnss_ins_fusion.core.engine.updater import Updater
from gnss_ins_fusion.core.engine.watchdog import Health
from gnss_ins_fusion.core.filter.ekf import ErrorStateKalman
from gnss_ins_fusion.core.filter.fix_error import FixErrorStates
from gnss_ins_fusion.core.filter.whiteness import FixCorrelation
from gnss_ins_fusion.core.init.alignment import AlignmentStatus
from gnss_ins_fusion.core.init.initializer import Initializer
from gnss_ins_fusion.core.integrity.monitor import IntegrityMonitor
from gnss_ins_fusion.core.nav.state import StateIndex
from gnss_ins_fusion.core.nav.strapdown import PVA_VEL


class InsEngine:
    """Strapdown INS with a closed-loop error-state EKF (see the module docstring)."""

    def __init__(self, config=None):
        self.cfg = config if config is not None else engine_config()
        c = self.cfg
        self.idx = StateIndex.build(scale_factors=c.scale_factors, lever_arm=c.lever_arm_states,
                                    clock=c.clock_states, n_isb=c.n_isb, mounting=c.mount_states,
                                    time_offset=c.time_offset_state,
                                    odo_scale=c.odom_scale_state,
                                    fix_error=(c.fixcorr.states != 'never'
                                               and c.fixcorr.state_share > 0.0
                                               and not c.clock_states))
        self.kf = None
        self.counters = collections.Counter()
        self.initializer = Initializer(c, self.idx, self.counters)
        self.records = collections.deque(maxlen=2000)
        self.on_innovation = None             # callback (InnovationRecord) per update
        self.last_event = ''
        self.last_integrity = None            # MonitorResult of the last raw epoch
        self.on_integrity = None              # callback (time, MonitorResult) per raw epoch
        self.propagator = Propagator(c, self.idx)
        self.rest_noise = RestNoise()         # the IMU's noise as mounted (`rest_noise`)
        self.imu_guard = ImuGuard(self)
        self.timeline = Timeline(c)
        self.history = History(self)           # checkpoints, late measurements (`history`)
        self.constraints = Constraints(c)
        self.health = Health(self)
        self.mounting, self.time_offset = Mounting(self), TimeOffset(c, self)
        self.clock_gate = ClockGate(self)
        self.odo_scale = OdoScale(self)       # the wheel-odometry scale factor (`odo_scale`)
        self.fix_correlation = FixCorrelation(c.fixcorr)   # correlated fix errors (`whiteness`)
        # ... and as the GPOS states (`fix_error`)
        self.fix_error = FixErrorStates(c.fixcorr, self.idx, c.noise.fix_error_tau,
                                        self.propagator.gqg, self.fix_correlation.fix_share)
        self.startup = Startup(self)
        self.updater = Updater(self, IntegrityMonitor(c.integrity)
                               if c.integrity is not None else None)
        self._max_rate2, self._max_accel2 = c.imu_max_rate ** 2, c.imu_max_accel ** 2

    # ------------------------------------------------------------------ properties
    @property
    def status(self):
        """AlignmentStatus: WAITING, ALIGNING, HEADING_FREE (with output) or NAVIGATING."""
        return AlignmentStatus.NAVIGATING if self.kf is not None else self.initializer.status

    @property
    def has_output(self):
        """Tell whether there is a solution to output (navigating, or heading-free)."""
        return self.kf is not None or self.initializer.has_output

    @property
    def time(self):
        """Time of the current solution [s] (None before the first IMU sample)."""
        return self.propagator.t

    @property
    def degraded(self):
        """(reason, time of the first sample after it) from a reset until navigating again."""
        return self.health.degraded

    @property
    def recoveries(self):
        """Return the latest recovery steps, (time, step, reason) (`watchdog`)."""
        return self.health.recoveries

    def since_recovery(self, t=None):
        """Return [s] from navigating again after the last reset to ``t`` (now), or None."""
        t0 = self.health.recovered_at
        return None if t0 is None else max(0.0, (self.time if t is None else t) - t0)

    # ------------------------------------------------------------------ start and reset
    def initialize(self, nav, P0, placed=False):
        """
        Start navigating from a given state and covariance (bypasses the initializer).

        ``placed``: the position is the antenna's moved through the lever arm with ``nav``'s
        attitude before the mounting (the initializer's start, `Mounting.start`).
        """
        prop = self.propagator
        nav, P0 = start_carried(self, nav, P0, placed)    # what outlived a reset (`carry`)
        self.kf = ErrorStateKalman(P0)
        t = float(nav.t)
        prop.start(Nominal(nav), t)
        self.timeline.cp_t = t
        if prop.last is not None and abs(prop.last[0] - t) > EPS_T:
            # hold the latest rates up to the start time; a sample at that time replaces them
            prop.last = (t, prop.last[1], prop.last[2])
            prop.last_held = True
        self.constraints.start(t)
        self.timeline.clear()
        self.history.checkpoint()
        self.startup.started(t)

    def reset(self, reason):
        """Drop the solution and start the initialization again (counted, reported)."""
        self.counters['resets'] += 1
        self.last_event = f'reset: {reason}'
        keep_carried(self)      # the mounting, time offset, odometry scale (`carry`)
        self.kf = None
        self.initializer = Initializer(self.cfg, self.idx, self.counters)
        self.constraints.reset()
        self.timeline.pending = []
        self.timeline.clear()
        self.startup.clear()
        self.health.reset()
        self.fix_correlation.reset()
        # (reason, time of the first IMU sample after it, on the new clock after a clock that
        # went back); none for a pedestrian's alignment: heading-free is its normal (WARN)
        self.health.degraded = None if reason == self.health.motion_fault else (reason, None)
        self.health.recovered_at = None

    # ------------------------------------------------------------------ IMU
    @guarded_sample
    def add_imu(self, t, gyro, accel, _stationary=None):
        """
        Add one IMU sample: angular rate [rad/s] and specific force [m/s^2], FRD.

        Returns True when the sample was used, False when it was rejected (counted in
        ``counters``: 'imu_nonfinite', 'imu_time_not_increasing', 'imu_saturated_rejected').
        """
        t = float(t)
        w = (float(gyro[0]), float(gyro[1]), float(gyro[2]))
        f = (float(accel[0]), float(accel[1]), float(accel[2]))
        w2 = w[0] * w[0] + w[1] * w[1] + w[2] * w[2]
        f2 = f[0] * f[0] + f[1] * f[1] + f[2] * f[2]
        x = t + w2 + f2
        if x - x != 0.0 and (x := t + w[0] + w[1] + w[2] + f[0] + f[1] + f[2]) - x != 0.0:
            # NaN or Inf in the seven (inf - inf, nan - nan are NaN; squares may overflow)
            self.counters['imu_nonfinite'] += 1
            return False
        if w2 > self._max_rate2 or f2 > self._max_accel2:   # beyond any IMU: corrupt, not motion
            self.counters['imu_out_of_range'] += 1
            return False
        prop, guard = self.propagator, self.imu_guard
        last = prop.last
        if (last is None or t <= last[0] + EPS_T or t > last[0] + guard.max_gap
                or guard.jump_held is not None):
            # not the next sample of a stream: the first, a repeat, a clock jump, a gap
            used = guard.irregular_sample(t, w, f)
            if used is not None:
                return used
        clipped = False
        if w2 >= guard.rail_w2 or f2 >= guard.rail_f2:
            clipped = guard.check_saturation(t, w, f)
            if clipped is False:
                return False            # deep in a saturated run: never integrated (N3)
        elif guard.sat_open:
            guard.end_run()             # a rejecting or failed saturated run ended (`imu_guard`)
        if not self.timeline.replaying:
            self.counters['imu'] += 1
            self.time_offset.add_imu(t, w, f, prop.nominal.pva if self.kf else None)
            rest = self.rest_noise
            if t >= rest.t_skip and rest.add(t, w, f, self._slow):
                prop.set_white_psd(*rest.psd())   # (`rest_noise`)
                rest.changes.append((t, prop.white_psd))
        elif self.rest_noise.changes and self.rest_noise.changes[-1][0] >= t:
            # a replay of the history: the densities change at the same sample again
            for t_change, psd in self.rest_noise.changes:
                if t_change == t:
                    prop.set_white_psd(*psd)
        # the stationary verdict is taken once, on arrival, and logged for replays
        if _stationary is None:
            cons = self.constraints
            _stationary = cons.stationary_in
            if cons.zupt and t >= cons.detector_next:
                _stationary = cons.detect(t, w, f)
        if self.kf is not None:
            self._navigate(t, w, f, _stationary)
            if clipped and self.kf is not None:
                # a clip's error in P at once (`imu_guard`, N3), also after an epoch just now
                self.flush_covariance()
                self.imu_guard.book_saturation(self.kf, self.idx)
        if self.kf is None:
            health = self.health
            if health.degraded is not None and health.degraded[1] is None:
                health.degraded = (health.degraded[0], t)   # the first sample after a reset
            prop.last, prop.last_held, prop.t = (t, w, f), False, t
            if not self.imu_guard.sat_long:     # a long saturated run: no data to align on
                self.initializer.add_imu(t, w, f)
                self.startup.add_imu(t, w, f, _stationary)
        return True

    def _slow(self):
        """Tell whether the solution is at rest by its speed (`rest_noise`; none: False)."""
        row = self.output_row()
        if row is None:
            return False
        vn, ve, vd = row[1][PVA_VEL]
        return vn * vn + ve * ve + vd * vd < min(self.cfg.zupt_max_speed, REST_SPEED) ** 2

    def _navigate(self, t, w, f, stationary):
        """One navigating IMU sample: constraints, checkpoint, measurements, mechanization."""
        prop, timeline, health = self.propagator, self.timeline, self.health
        if t - prop.last[0] > self.imu_guard.gap_warn:
            # a gap, judged on the whole interval (measurements split it below)
            rates = self.imu_guard.gap(t - prop.last[0], w, f)
            if rates is None:
                if not timeline.replaying:
                    self.reset(health.deferred_reset)
                return
            w, f = rates
        # constraints due at the previous sample (after every measurement stamped there)
        if self.constraints.enabled:
            self.constraints.apply_due(prop.t, prop.nominal, self.updater.apply)
        if prop.t - timeline.cp_t >= timeline.cp_due:
            self.flush_covariance()
            timeline.cp_t = prop.t
            self.history.checkpoint()
        reached = False
        pending = timeline.pending
        while pending and pending[0][0] <= t + EPS_T and not health.deferred_reset:
            tm, _, meas = pending.pop(0)
            if tm < t - EPS_T:
                # split the interval at the measurement time
                if tm > prop.t + EPS_T:
                    self._propagate(tm, *prop.interpolate(tm, t, w, f))
            elif not reached:
                timeline.log_event(('imu', t, w, f, stationary))
                self._propagate(t, w, f)
                reached = True
            timeline.log_event(('meas', tm, meas))
            self.updater.apply(meas)
            pending = timeline.pending
        if not reached and not health.deferred_reset:
            # (Timeline.log_event, inlined for the common case)
            if timeline.replaying:
                timeline.replay_pos += 1
            elif timeline.log_on:
                timeline.log.append(('imu', t, w, f, stationary))
            if prop.propagate(t, w, f):
                self.flush_covariance()
        self.constraints.stationary = stationary
        if health.deferred_reset and not timeline.replaying:
            self.reset(health.deferred_reset)

    def _propagate(self, t, w, f):
        """Mechanize to (t, w, f); the covariance too when its interval is at its limit."""
        if self.propagator.propagate(t, w, f):
            self.flush_covariance()

    # ------------------------------------------------------------------ covariance
    def flush_covariance(self):
        """
        Propagate P over the accumulated interval: P = Phi P Phi^T + Qd.

        The receiver clock's nominal bias integrates its drift over the same interval (b' = d).
        """
        prop = self.propagator
        phi_qd = prop.pending_transition()
        if phi_qd is not None:
            self.kf.predict(*phi_qd)
            if self.idx.CLK is not None:
                clock = prop.nominal.clock
                prop.nominal.clock = (clock[0] + clock[1] * prop.acc_dt, clock[1])
            if self.idx.GPOS is not None:
                self.fix_error.decay(prop.nominal, prop.acc_dt)
            prop.reset_accumulator()
            self.imu_guard.book_saturation(self.kf, self.idx)
            self.health.watch()

    # ------------------------------------------------------------------ measurements
    @guarded
    def add_measurement(self, meas):
        """Apply a `Measurement` at its own time (see the module docstring's timing rules)."""
        if meas.kind.startswith('gnss') and not self.timeline.replaying:
            if self.time_offset.take(meas) and self.kf is not None:   # (`time_offset`)
                self.reset('GNSS time offset corrected')
        why, what = self.clock_gate.screen(meas)      # (`clock_lead`)
        if why:
            self.counters[f'{meas.kind}_{what}'] += 1
            self.last_event = f'{meas.kind} dropped: {why}'
            return
        for reason, n in meas.rows_dropped().items():
            # rows no receiver can produce (`GnssRaw`): left out, counted
            self.counters[f'{meas.kind}_rows_dropped: {reason}'] += n
        if self.kf is None:
            startup = meas.startup_measurements()
            if len(startup) != 1 or startup[0] is not meas:
                # raw observations start the filter through their own fixes (`GnssRaw`)
                for m in startup:
                    m.time_offset_applied = self.time_offset.applied   # on the IMU clock
                    self.add_measurement(m)
                return
            if meas.kind in ('gnss_pos', 'gnss_vel'):
                self.fix_error.start_measurement(meas)  # the share; the start's GPOS var
            self.startup.add_measurement(meas)
            return
        timeline, tm, t_now = self.timeline, meas.time, self.propagator.t
        if tm > t_now + EPS_T:
            dropped = timeline.queue(meas)
            if dropped is not None:
                # the one furthest in the future is the least useful
                self.counters[f'{dropped.kind}_dropped_queue_full'] += 1
            return
        if tm >= t_now - EPS_T:
            timeline.log_event(('meas', tm, meas))
            self.updater.apply(meas)
        else:
            self.history.apply_late(meas)
        if self.health.deferred_reset and not timeline.replaying:
            self.reset(self.health.deferred_reset)

    # ------------------------------------------------------------------ outputs
    def nav_state(self):
        """Return the navigation solution as a `NavState` (None before there is a position)."""
        if self.kf is None:
            return self.initializer.nav_state(self.propagator.t)
        return self.propagator.nominal.nav_state(self.propagator.t)

    def output_row(self):
        """
        Return (t, PVA tuple, compensated angular rate FRD tuple), or None before navigation.

        What an output at the IMU rate needs, without building a NavState (the PVA tuple
        laid out by `strapdown.PVA_POS`, `PVA_VEL`, `PVA_QUAT`).  The attitude and rate are
        the vehicle's (base_link), the mounting removed (`Mounting.vehicle_row`).
        """
        if self.kf is None:
            return self.mounting.vehicle_row(self.initializer.output_row(self.propagator.t))
        prop = self.propagator
        return self.mounting.vehicle_row((prop.t, prop.nominal.pva, prop.nominal.rate_comp))

    def covariance(self, max_age=0.0, copy=True):
        """
        Error-state covariance at the current time (propagated to it), a copy.

        ``max_age`` [s] > 0 accepts a covariance up to ``max_age`` old: the filter's own
        covariance when its last epoch is that recent (always, for ``max_age`` =
        ``filter.cov_interval``), else the answer of an earlier call made at most ``max_age``
        ago with no filter step since.  Outputs at the IMU rate use this: the propagation to
        'now' costs more than the strapdown step itself.  ``copy=False`` returns that array
        itself, the same object until the filter steps again: read it, never write it.
        """
        if self.kf is None:
            P = self.initializer.covariance(self.propagator.t)   # heading-free, or None
            return P.copy() if copy and P is not None else P
        P = self.propagator.covariance_now(self.kf.P, max_age)
        return P.copy() if copy else P

    def check_health(self):
        """Covariance health check (see `ErrorStateKalman.check`); returns a status string."""
        return 'not navigating' if self.kf is None else self.kf.check()
