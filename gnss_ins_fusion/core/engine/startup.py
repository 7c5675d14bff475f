"""
Starting, restarting and resetting the engine (`Startup`, a part of `InsEngine`).

`InsEngine.initialize` starts from a given state; `Startup.start` starts from the
initializer's solution at the time of the fix it used and replays the IMU samples and
measurements buffered since then, so that nothing is extrapolated; `InsEngine.reset` drops
the solution and aligns again, counted and reported (the causes are listed in `watchdog`);
``degraded`` holds the reason until the engine navigates again.
"""

import collections
import math

from gnss_ins_fusion.core.engine.timeline import EPS_T
from gnss_ins_fusion.core.init.heading_timing import timing_sigma
from gnss_ins_fusion.core.nav import earth

PRE_BUFFER = 10.0      # [s] data kept before navigation starts, replayed from the start fix
DEFERRED_START = 'start fix received; waiting for the IMU to reach its stamp'


class Startup:
    """What is buffered before navigation starts, and the start from it."""

    __slots__ = ('eng', 'pre_imu', 'pre_meas', 'deferred', 't_start', 'replaying')

    def __init__(self, eng):
        self.eng = eng
        self.pre_imu = collections.deque()    # raw samples before navigation starts
        self.pre_meas = collections.deque()   # measurements before navigation starts
        self.deferred = None                  # (nav, P0) waiting for the IMU to reach nav.t
        self.t_start = None                   # time navigation started
        self.replaying = False                # replaying the buffer (samples seen already)

    def clear(self):
        """Drop what is buffered (a reset)."""
        self.pre_imu.clear()
        self.pre_meas.clear()
        self.deferred = None

    def add_imu(self, t, w, f, stationary):
        """Buffer a sample before navigation; start when a deferred start is reached."""
        eng = self.eng
        self.pre_imu.append((t, w, f, stationary))
        while t - self.pre_imu[0][0] > PRE_BUFFER:
            self.pre_imu.popleft()
        if self.deferred is not None and t >= self.deferred[0].t - EPS_T:
            started, self.deferred = self.deferred, None
            eng.initializer.reason = 'started'
            self.start(*started)

    def add_measurement(self, meas):
        """Pass a measurement before navigation to the initializer, starting when it can."""
        eng = self.eng
        self.pre_meas.append(meas)
        while self.pre_meas and meas.time - self.pre_meas[0].time > PRE_BUFFER:
            self.pre_meas.popleft()
        # the offset's sigma now, for the start heading's timing term (`heading_timing`)
        eng.initializer.timing_sigma = timing_sigma(eng.time_offset)
        started = eng.initializer.add_measurement(meas)
        if started is not None:
            if not self.pre_imu or self.pre_imu[-1][0] < started[0].t - EPS_T:
                # the fix came before the IMU samples up to its time (another driver's
                # latency): start when the IMU reaches it, so that none is lost
                self.deferred = started
                eng.initializer.reason = DEFERRED_START
            else:
                self.start(*started)

    def start(self, nav, P0):
        """Start at ``nav.t`` (the initializer's fix time) and replay what came since."""
        eng = self.eng
        prop = eng.propagator
        imu = list(self.pre_imu)
        meas = sorted((m for m in self.pre_meas if m.time > nav.t + EPS_T),
                      key=lambda m: m.time)
        self.pre_imu.clear()
        self.pre_meas.clear()
        k = 0
        while k < len(imu) and imu[k][0] <= nav.t + EPS_T:
            k += 1
        if k == 0:
            # the IMU started after the fix: move the start to the first sample
            _extrapolate(nav, imu[0][0])
            k = 1
        if k < len(imu) and imu[k - 1][0] < nav.t - EPS_T:
            # rates at the fix time, between the two samples around it
            prop.last = imu[k - 1][:3]
            t1, w1, f1 = imu[k][:3]
            prop.last = (nav.t, *prop.interpolate(nav.t, t1, w1, f1))
        else:
            prop.last = imu[k - 1][:3]
        eng.initialize(nav, P0, placed=True)
        eng.counters['imu'] -= len(imu) - k       # counted once already, on arrival
        j = 0
        self.replaying = True
        for t, w, f, still in imu[k:]:
            while j < len(meas) and meas[j].time <= t + EPS_T:
                eng.add_measurement(meas[j])
                j += 1
            eng.add_imu(t, w, f, _stationary=still)
        self.replaying = False
        for m in meas[j:]:
            eng.add_measurement(m)

    def started(self, t):
        """Navigation started at ``t``: report the recovery from a reset, if any."""
        eng = self.eng
        self.t_start = t
        eng.last_event = 'navigation started'
        eng.counters['starts'] += 1
        health = eng.health
        if health.degraded is not None:
            reason, t_reset = health.degraded
            health.degraded = None
            health.recovered_at = t
            lost = t - t_reset if t_reset is not None else math.nan
            health.recoveries.append((t, 'navigating again',
                                      f'{lost:.1f} s after the reset ({reason})'))
            eng.last_event = f'navigating again, {lost:.1f} s after the reset ({reason})'


def _extrapolate(nav, t):
    """Move ``nav`` to time ``t`` at constant velocity (a short start-up gap only)."""
    dt = t - nav.t
    r_m, r_n = earth.radii(nav.lat)
    nav.lat += nav.vel_ned[0] * dt / (r_m + nav.h)
    nav.lon += nav.vel_ned[1] * dt / ((r_n + nav.h) * math.cos(nav.lat))
    nav.h -= nav.vel_ned[2] * dt
    nav.t = t
