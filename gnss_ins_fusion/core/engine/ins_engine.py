"""The navigation engine: strapdown INS + closed-loop error-state EKF, driven sample by sample.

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
* The engine's own constraints (`gnss_ins_fusion.core.engine.constraints`) for an instant are applied
  after every measurement stamped at that instant.
* A measurement stamped more than ``filter.max_lead`` ahead of the latest IMU sample is
  rejected (a wrong clock) rather than queued.
* Irregular IMU stamps, gaps and saturated samples: `gnss_ins_fusion.core.engine.imu_guard`.
* Filter health, and the recovery steps from inflation to a new alignment:
  `gnss_ins_fusion.core.engine.watchdog`.
"""

import bisect
import collections
import math

import numpy as np

from gnss_ins_fusion.core.filter import error_model
from gnss_ins_fusion.core.nav import strapdown
from gnss_ins_fusion.core.init.alignment import AlignmentStatus
from gnss_ins_fusion.core.config import engine_config
from gnss_ins_fusion.core.engine.constraints import ConstraintsMixin
from gnss_ins_fusion.core.engine.correction import CorrectionMixin
from gnss_ins_fusion.core.engine.timeline import _EPS_T, HistoryMixin
from gnss_ins_fusion.core.engine.imu_guard import ImuGuardMixin
from gnss_ins_fusion.core.init.initializer import Initializer
from gnss_ins_fusion.core.integrity.monitor import IntegrityMonitor
from gnss_ins_fusion.core.engine.startup import PRE_BUFFER, StartupMixin
from gnss_ins_fusion.core.nav.state import NavState, StateIndex
from gnss_ins_fusion.core.init.stationary import StationaryDetector
from gnss_ins_fusion.core.engine.watchdog import WatchdogMixin

_MAX_PENDING = 1000    # measurements waiting for the IMU to reach their stamp
_DETECTOR_RATE = 50.0  # [Hz] samples fed to the stationary detector
DEFERRED_START = 'start fix received; waiting for the IMU to reach its stamp'


class InsEngine(StartupMixin, HistoryMixin, ConstraintsMixin, CorrectionMixin, ImuGuardMixin,
                WatchdogMixin):
    """Strapdown INS with a closed-loop error-state EKF (see the module docstring)."""

    def __init__(self, config=None):
        self.cfg = config if config is not None else engine_config()
        c = self.cfg
        self.idx = StateIndex.build(scale_factors=c.scale_factors, lever_arm=c.lever_arm_states,
                                    clock=c.clock_states, n_isb=c.n_isb)
        self.kf = None
        self.initializer = Initializer(c, self.idx)
        self.counters = collections.Counter()
        self.records = collections.deque(maxlen=2000)
        self.on_innovation = None
        self.last_event = ''
        self._init_history()
        self._pending = []                  # (time, seq, meas) not yet reached by the IMU
        self._seq = 0
        self._reject_streak = (0, None, ())  # rejected fixes in a row, first time, NIS window
        self._deferred_reset = None         # a reset found inside an update, done after it
        self._detector = StationaryDetector(window_s=c.zupt_window,
                                            accel_std_thresh=c.zupt_accel_std,
                                            gyro_std_thresh=c.zupt_gyro_std)
        self._constraints = c.nhc_enable or c.zupt_enable
        self._max_rate2, self._max_accel2 = c.imu_max_rate ** 2, c.imu_max_accel ** 2
        # configuration read at every sample, as plain attributes
        self._cp_due = c.cov_interval - _EPS_T     # checkpoint/covariance epoch interval
        self._acc_limit = 2.0 * c.cov_interval     # longest linearisation interval
        self._log_on = c.max_delay > 0.0           # history kept for late measurements
        self._max_gap = c.max_imu_gap
        self._zupt = c.zupt_enable
        self._stationary = False            # detector verdict at the current sample
        self._stationary_in = False         # latest verdict of the detector itself
        self._detector_next = -math.inf     # next sample time the detector is fed
        self._monitor = (IntegrityMonitor(c.integrity) if c.integrity is not None else None)
        self.last_integrity = None            # MonitorResult of the last raw epoch
        self.on_integrity = None              # callback (time, MonitorResult) per raw epoch
        self._F = np.zeros((self.idx.dim, self.idx.dim))
        self._eye = np.eye(self.idx.dim)
        # G Qc G^T does not depend on the state for isotropic sensor noise: computed once
        self._gqg = error_model.noise_rate(self.idx, c.noise)
        self._pre_imu = collections.deque()   # raw samples before navigation starts
        self._pre_meas = collections.deque()  # measurements before navigation starts
        self._start_deferred = None           # (nav, P0) waiting for the IMU to reach nav.t
        self._cov_cache = None                # (kf.P it came from, time, P) of covariance()
        self._t = None                      # time of the navigation solution
        self._last = None                   # last raw sample (t, w, f) as float tuples
        self._last_held = False             # _last is the previous rates held to _t
        self._init_imu_guard()
        self._init_watchdog()

    # ------------------------------------------------------------------ properties
    @property
    def status(self):
        """AlignmentStatus: WAITING, ALIGNING or NAVIGATING."""
        return AlignmentStatus.NAVIGATING if self.kf is not None else self.initializer.status

    @property
    def time(self):
        """Time of the current solution [s] (None before the first IMU sample)."""
        return self._t

    # ------------------------------------------------------------------ IMU
    def add_imu(self, t, gyro, accel, _stationary=None):
        """Add one IMU sample: angular rate [rad/s] and specific force [m/s^2], FRD.

        Returns True when the sample was used, False when it was rejected (counted in
        ``counters``: 'imu_nonfinite', 'imu_time_not_increasing').
        """
        t = float(t)
        w = (float(gyro[0]), float(gyro[1]), float(gyro[2]))
        f = (float(accel[0]), float(accel[1]), float(accel[2]))
        x = t + w[0] + w[1] + w[2] + f[0] + f[1] + f[2]
        if x - x != 0.0:
            # NaN or Inf somewhere (inf - inf and nan - nan are NaN): one test for all seven
            self.counters['imu_nonfinite'] += 1
            return False
        w2 = w[0] * w[0] + w[1] * w[1] + w[2] * w[2]
        f2 = f[0] * f[0] + f[1] * f[1] + f[2] * f[2]
        if w2 > self._max_rate2 or f2 > self._max_accel2:
            # beyond any IMU's range: a corrupt sample, not motion
            self.counters['imu_out_of_range'] += 1
            return False
        last = self._last
        if (last is None or t <= last[0] + _EPS_T or t > last[0] + self._max_gap
                or self._jump_held is not None):
            # not the next sample of a running stream: the first one, a repeat, a jump of
            # the clock or a gap (`imu_guard`)
            used = self._irregular_sample(t, w, f)
            if used is not None:
                return used
        if w2 >= self._rail_w2 or f2 >= self._rail_f2:
            self._check_saturation(t, w, f)
        if not self._replaying:
            self.counters['imu'] += 1
        # the stationary verdict is taken once, on arrival, and logged for replays; the
        # detector sees at most _DETECTOR_RATE samples per second (its window statistics
        # need no more, and it would otherwise cost a third of the sample's time)
        if _stationary is None:
            _stationary = self._stationary_in
            if self._zupt and t >= self._detector_next:
                self._detector_next = t + 1.0 / _DETECTOR_RATE - 1e-6
                _stationary = self._stationary_in = self._detector.update(t, w, f)
        if self.kf is not None:
            self._navigate(t, w, f, _stationary)
        if self.kf is None:
            if self.degraded is not None and self.degraded[1] is None:
                self.degraded = (self.degraded[0], t)      # the first sample after a reset
            self.initializer.add_imu(t, w, f)
            self._last, self._last_held, self._t = (t, w, f), False, t
            self._pre_imu.append((t, w, f, _stationary))
            while t - self._pre_imu[0][0] > PRE_BUFFER:
                self._pre_imu.popleft()
            if self._start_deferred is not None and t >= self._start_deferred[0].t - _EPS_T:
                started, self._start_deferred = self._start_deferred, None
                self.initializer.reason = 'started'
                self._start(*started)
        return True

    def _navigate(self, t, w, f, stationary):
        """One navigating IMU sample: constraints, checkpoint, measurements, mechanization."""
        if t - self._last[0] > self._gap_warn:
            # a gap, judged on the whole interval (measurements split it below)
            rates = self._gap(t - self._last[0], w, f)
            if rates is None:
                if not self._replaying:
                    self.reset(self._deferred_reset)
                return
            w, f = rates
        # constraints due at the previous sample (after every measurement stamped there)
        if self._constraints:
            self._auto_updates()
        if self._t - self._cp_t >= self._cp_due:
            self._flush_covariance()
            self._cp_t = self._t
            self._checkpoint()
        reached = False
        while self._pending and self._pending[0][0] <= t + _EPS_T and not self._deferred_reset:
            tm, _, meas = self._pending.pop(0)
            if tm < t - _EPS_T:
                # split the interval at the measurement time
                if tm > self._t + _EPS_T:
                    self._propagate(tm, *self._interpolate(tm, t, w, f))
            elif not reached:
                self._log_event(('imu', t, w, f, stationary))
                self._propagate(t, w, f)
                reached = True
            self._log_event(('meas', tm, meas))
            self._apply(meas)
        if not reached and not self._deferred_reset:
            # (_log_event, inlined for the common case)
            if self._replaying:
                self._replay_pos += 1
            elif self._log_on:
                self._log.append(('imu', t, w, f, stationary))
            self._propagate(t, w, f)
        self._stationary = stationary
        if self._deferred_reset and not self._replaying:
            self.reset(self._deferred_reset)

    def _interpolate(self, tm, t1, w1, f1):
        """Rates at tm, linearly between the last sample and (t1, w1, f1)."""
        t0, w0, f0 = self._last
        a = (tm - t0) / (t1 - t0)
        b = 1.0 - a
        return ((b * w0[0] + a * w1[0], b * w0[1] + a * w1[1], b * w0[2] + a * w1[2]),
                (b * f0[0] + a * f1[0], b * f0[1] + a * f1[1], b * f0[2] + a * f1[2]))

    def _propagate(self, t, w, f):
        """Mechanize from the last sample to (t, w, f); accumulate for the covariance."""
        t0, w0, f0 = self._last
        self._last, self._last_held = (t, w, f), False
        dt = t - t0
        bg, ba, sg, sa = self._bg, self._ba, self._sg, self._sa
        h = 0.5 * dt
        # compensated increments: (raw - b dt) / (1 + s)  (sensor model of core.state)
        dth = (((w0[0] + w[0]) * h - bg[0] * dt) / (1.0 + sg[0]),
               ((w0[1] + w[1]) * h - bg[1] * dt) / (1.0 + sg[1]),
               ((w0[2] + w[2]) * h - bg[2] * dt) / (1.0 + sg[2]))
        dv = (((f0[0] + f[0]) * h - ba[0] * dt) / (1.0 + sa[0]),
              ((f0[1] + f[1]) * h - ba[1] * dt) / (1.0 + sa[1]),
              ((f0[2] + f[2]) * h - ba[2] * dt) / (1.0 + sa[2]))
        # previous increments rescaled to this interval's length (irregular sampling)
        if self._dt_prev > 0.0:
            r = dt / self._dt_prev
            p, u = self._dth_prev, self._dv_prev
            dth_p = (p[0] * r, p[1] * r, p[2] * r)
            dv_p = (u[0] * r, u[1] * r, u[2] * r)
        else:
            dth_p, dv_p = dth, dv
        pva = self._pva
        new = strapdown.step(pva, self._vel_prev, dth_p, dv_p, dth, dv, dt)
        self._vel_prev = (pva[3], pva[4], pva[5])
        self._pva = new
        self._dth_prev, self._dv_prev, self._dt_prev = dth, dv, dt
        self._t = t
        inv = 1.0 / dt
        self._w_comp = (dth[0] * inv, dth[1] * inv, dth[2] * inv)
        self._f_comp = (dv[0] * inv, dv[1] * inv, dv[2] * inv)
        s = self._acc
        s[0] += dth[0]
        s[1] += dth[1]
        s[2] += dth[2]
        s[3] += dv[0]
        s[4] += dv[1]
        s[5] += dv[2]
        self._acc_dt += dt
        if self._acc_dt >= self._acc_limit:
            # long split intervals or gaps: keep the linearisation interval bounded
            self._flush_covariance()

    # ------------------------------------------------------------------ covariance
    def _reset_cov_accumulator(self):
        self._acc = [0.0] * 6
        self._acc_dt = 0.0

    def _flush_covariance(self):
        """Propagate P over the accumulated interval: P = Phi P Phi^T + Qd; the receiver
        clock's nominal bias integrates its drift over the same interval (b' = d)."""
        phi_qd = self._pending_transition()
        if phi_qd is not None:
            self.kf.predict(*phi_qd)
            if self.idx.CLK is not None:
                self._clock = (self._clock[0] + self._clock[1] * self._acc_dt, self._clock[1])
            self._reset_cov_accumulator()
            self._book_saturation()
            self._watch()

    def _pending_transition(self):
        """(Phi, Qd) of the interval accumulated since the last covariance epoch, or None."""
        dt = self._acc_dt
        if dt <= 0.0:
            return None
        s = self._acc
        inv = 1.0 / dt
        pva = self._pva
        F = error_model.system_matrix(
            self.idx, pva[0], pva[2], pva[3:6], pva[6:10],
            (s[3] * inv, s[4] * inv, s[5] * inv), (s[0] * inv, s[1] * inv, s[2] * inv),
            self.cfg.noise, out_F=self._F)
        return error_model.discretize(F, self._gqg, dt, eye=self._eye)

    def _snapshot(self):
        return (self._pva, self._vel_prev, self._bg, self._ba, self._sg, self._sa,
                self._lever.copy(), self._clock, self._isb.copy(), self._dth_prev,
                self._dv_prev, self._dt_prev, self._last, self._last_held, self._w_comp,
                self._f_comp, self._next_nhc, self._next_zupt, self._auto_done_t,
                self._stationary, self._reject_streak, self._cp_t, self._clock_known)

    def _restore(self, cp):
        (self._pva, self._vel_prev, self._bg, self._ba, self._sg, self._sa, lever, self._clock,
         isb, self._dth_prev, self._dv_prev, self._dt_prev, self._last, self._last_held,
         self._w_comp, self._f_comp, self._next_nhc, self._next_zupt, self._auto_done_t,
         self._stationary, self._reject_streak, self._cp_t, self._clock_known) = cp.nav
        self._lever, self._isb = lever.copy(), isb.copy()
        self.kf.P = cp.P.copy()
        self._t = cp.t
        self._reset_cov_accumulator()

    # ------------------------------------------------------------------ measurements
    def add_measurement(self, meas):
        """Apply a `Measurement` at its own time (see the module docstring's timing rules)."""
        tm = meas.time
        why, what = meas.check(), 'invalid'
        if not why and self._t is not None and tm > self._t + self.cfg.max_lead:
            why, what = f'stamped {tm - self._t:.3f} s ahead of the IMU', 'from_future'
        if why:
            self.counters[f'{meas.kind}_{what}'] += 1
            self.last_event = f'{meas.kind} dropped: {why}'
            return
        dropped = getattr(meas, 'dropped', None)
        if dropped:
            # rows no receiver can produce (`GnssRaw._screen_rows`): left out, counted
            for reason, n in dropped.items():
                self.counters[f'{meas.kind}_rows_dropped: {reason}'] += n
        if self.kf is None:
            startup = getattr(meas, 'startup_measurements', None)
            if startup is not None:
                # raw observations start the filter through their own fixes (`GnssRaw`)
                for m in startup():
                    self.add_measurement(m)
                return
            self._pre_meas.append(meas)
            while self._pre_meas and tm - self._pre_meas[0].time > PRE_BUFFER:
                self._pre_meas.popleft()
            started = self.initializer.add_measurement(meas)
            if started is not None:
                if not self._pre_imu or self._pre_imu[-1][0] < started[0].t - _EPS_T:
                    # the fix came before the IMU samples up to its time (another driver's
                    # latency): start when the IMU reaches it, so that none is lost
                    self._start_deferred = started
                    self.initializer.reason = DEFERRED_START
                else:
                    self._start(*started)
            return
        if tm > self._t + _EPS_T:
            self._seq += 1
            bisect.insort(self._pending, (tm, self._seq, meas), key=lambda e: (e[0], e[1]))
            if len(self._pending) > _MAX_PENDING:
                # the one furthest in the future is the least useful
                dropped = self._pending.pop()
                self.counters[f'{dropped[2].kind}_dropped_queue_full'] += 1
            return
        if tm >= self._t - _EPS_T:
            self._log_event(('meas', tm, meas))
            self._apply(meas)
        else:
            self._apply_late(meas)
        if self._deferred_reset and not self._replaying:
            self.reset(self._deferred_reset)

    # ------------------------------------------------------------------ outputs
    def nav_state(self):
        """The current navigation solution as a `NavState` (None before navigation starts)."""
        if self.kf is None:
            return None
        p = self._pva
        return NavState(t=self._t, lat=p[0], lon=p[1], h=p[2], vel_ned=np.array(p[3:6]),
                        quat_nb=np.array(p[6:10]), gyro_bias=np.array(self._bg),
                        accel_bias=np.array(self._ba), gyro_scale=np.array(self._sg),
                        accel_scale=np.array(self._sa), lever_arm=self._lever.copy(),
                        clock_bias=self._clock[0], clock_drift=self._clock[1],
                        isb=self._isb.copy(), omega_ib_b=np.array(self._w_comp),
                        f_ib_b=np.array(self._f_comp))

    def output_row(self):
        """(t, PVA tuple, compensated angular rate FRD tuple) of the current solution, or None
        before navigation: what an output at the IMU rate needs, without building a NavState
        (PVA = lat, lon, h, v_n, v_e, v_d, q_w, q_x, q_y, q_z as in `strapdown`)."""
        if self.kf is None:
            return None
        return self._t, self._pva, self._w_comp

    def covariance(self, max_age=0.0, copy=True):
        """Error-state covariance at the current time (propagated to it), a copy.

        ``max_age`` [s] > 0 accepts a covariance up to ``max_age`` old: the filter's own
        covariance when its last epoch is that recent (always, for ``max_age`` =
        ``filter.cov_interval``), else the answer of an earlier call made at most ``max_age``
        ago with no filter step since.  Outputs at the IMU rate use this: the propagation to
        'now' costs more than the strapdown step itself.  ``copy=False`` returns that array
        itself, the same object until the filter steps again: read it, never write it.
        """
        if self.kf is None:
            return None
        if max_age > 0.0 and self._acc_dt < max_age:
            # the last covariance epoch is at most max_age ago
            return self.kf.P.copy() if copy else self.kf.P
        cache = self._cov_cache
        if (max_age > 0.0 and cache is not None and cache[0] is self.kf.P
                and 0.0 <= self._t - cache[1] < max_age):
            return cache[2].copy() if copy else cache[2]
        # propagated to now without moving the covariance epochs: reading must not change
        # what the filter computes next
        phi_qd = self._pending_transition()
        if phi_qd is None:
            P = self.kf.P.copy()
        else:
            phi, qd = phi_qd
            P = phi @ self.kf.P @ phi.T + qd
            P = 0.5 * (P + P.T)
        self._cov_cache = (self.kf.P, self._t, P)   # kf.P is replaced, never changed in place
        return P.copy() if copy else P

    def check_health(self):
        """Covariance health check (see `ErrorStateKalman.check`); returns a status string."""
        return 'not navigating' if self.kf is None else self.kf.check()
