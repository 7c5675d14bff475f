"""Starting, restarting and resetting the engine (mixed into `InsEngine`).

`initialize` starts from a given state; `_start` starts from the initializer's solution at
the time of the fix it used and replays the IMU samples and measurements buffered since then,
so that nothing is extrapolated; `reset` drops the solution and aligns again, counted and
reported (the causes are listed in `watchdog`); ``degraded`` holds the reason until the
engine navigates again.
"""

import math

import numpy as np

from gnss_ins_fusion.core.nav import earth
from gnss_ins_fusion.core.filter.ekf import ErrorStateKalman
from gnss_ins_fusion.core.engine.timeline import _EPS_T
from gnss_ins_fusion.core.init.initializer import Initializer

PRE_BUFFER = 10.0      # [s] data kept before navigation starts, replayed from the start fix


class StartupMixin:
    """Start-up and reset of the navigation state (see the module docstring)."""

    def initialize(self, nav, P0):
        """Start navigating from a given state and covariance (bypasses the initializer)."""
        c = nav
        # plain floats: numpy scalars here would make every strapdown step several times slower
        self._pva = (float(c.lat), float(c.lon), float(c.h), *map(float, c.vel_ned),
                     *map(float, c.quat_nb))
        self._vel_prev = tuple(map(float, c.vel_ned))
        self._bg = tuple(map(float, c.gyro_bias))
        self._ba = tuple(map(float, c.accel_bias))
        self._sg = tuple(map(float, c.gyro_scale))
        self._sa = tuple(map(float, c.accel_scale))
        self._lever = np.array(c.lever_arm, dtype=float)
        self._clock = (float(c.clock_bias), float(c.clock_drift))
        # the receiver clock state holds nothing until the first raw epoch sets it
        self._clock_known = False
        self._isb = np.array(c.isb, dtype=float)
        self._dth_prev = self._dv_prev = (0.0, 0.0, 0.0)
        self._dt_prev = 0.0
        self._w_comp = self._f_comp = (0.0, 0.0, 0.0)
        self.kf = ErrorStateKalman(P0)
        self._t = self._t_start = self._cp_t = float(nav.t)
        if self._last is not None and abs(self._last[0] - self._t) > _EPS_T:
            # hold the latest rates up to the start time; a sample at that time replaces them
            self._last = (self._t, self._last[1], self._last[2])
            self._last_held = True
        self._reset_cov_accumulator()
        self._next_nhc = self._next_zupt = self._t
        self._auto_done_t = None
        self._clear_history()
        self._checkpoint()
        self.last_event = 'navigation started'
        self.counters['starts'] += 1
        if self.degraded is not None:
            reason, t_reset = self.degraded
            self.degraded = None
            lost = self._t - t_reset if t_reset is not None else math.nan
            self.recoveries.append((self._t, 'navigating again',
                                    f'{lost:.1f} s after the reset ({reason})'))
            self.last_event = f'navigating again, {lost:.1f} s after the reset ({reason})'

    def _start(self, nav, P0):
        """Start at ``nav.t`` (the initializer's fix time) and replay what came since."""
        imu = list(self._pre_imu)
        meas = sorted((m for m in self._pre_meas if m.time > nav.t + _EPS_T),
                      key=lambda m: m.time)
        self._pre_imu.clear()
        self._pre_meas.clear()
        k = 0
        while k < len(imu) and imu[k][0] <= nav.t + _EPS_T:
            k += 1
        if k == 0:
            # the IMU started after the fix: move the start to the first sample
            self._extrapolate(nav, imu[0][0])
            k = 1
        if k < len(imu) and imu[k - 1][0] < nav.t - _EPS_T:
            # rates at the fix time, between the two samples around it
            self._last = imu[k - 1][:3]
            t1, w1, f1 = imu[k][:3]
            self._last = (nav.t, *self._interpolate(nav.t, t1, w1, f1))
        else:
            self._last = imu[k - 1][:3]
        self.initialize(nav, P0)
        self.counters['imu'] -= len(imu) - k       # counted once already, on arrival
        j = 0
        for t, w, f, still in imu[k:]:
            while j < len(meas) and meas[j].time <= t + _EPS_T:
                self.add_measurement(meas[j])
                j += 1
            self.add_imu(t, w, f, _stationary=still)
        for m in meas[j:]:
            self.add_measurement(m)

    @staticmethod
    def _extrapolate(nav, t):
        """Move ``nav`` to time ``t`` at constant velocity (a short start-up gap only)."""
        dt = t - nav.t
        r_m, r_n = earth.radii(nav.lat)
        nav.lat += nav.vel_ned[0] * dt / (r_m + nav.h)
        nav.lon += nav.vel_ned[1] * dt / ((r_n + nav.h) * math.cos(nav.lat))
        nav.h -= nav.vel_ned[2] * dt
        nav.t = t

    def reset(self, reason):
        """Drop the solution and start the initialization again (counted, reported)."""
        self.counters['resets'] += 1
        self.last_event = f'reset: {reason}'
        self.kf = None
        self.initializer = Initializer(self.cfg, self.idx)
        self._detector.reset()
        self._stationary_in, self._detector_next = False, -math.inf
        self._pending = []
        self._clear_history()
        self._pre_imu.clear()
        self._pre_meas.clear()
        self._start_deferred = None
        self._reject_streak = (0, None, ())
        self._watch_next = -math.inf
        # (reason, time of the first IMU sample after the reset: set on its arrival, on the
        # new clock if the reset was for a clock that went back)
        self.degraded = (reason, None)
        self._deferred_reset = None
