"""
A GNSS velocity in a turn while the IMU-GNSS time offset is not yet measured (`TurnTiming`).

A velocity stamped tau off is the vehicle's at t + tau: v + a tau, and in a turn at yaw rate
r the acceleration has the part r x v (J v r, J the rotation by +90 deg about down), so its
course is off by r tau.  `time_offset.TimeOffset.inflate` adds q a a^T to the R of a velocity
only once an offset is measured (the solution's acceleration at a start carries its
velocity jumps); before, nothing: in a 26 deg/s turn with stamps 0.4 s early the velocities
turned the heading 9 deg off while its sigma shrank to 0.6 deg (the red team's drive_0708
start).  Here, while the offset is only its prior (no TOFF state, no measured estimate), a
velocity's R gets q u u^T with u = r J v (the gyros' rate about down times the solution's
velocity, no velocity differences) and q the prior's variance [the consider covariance of
`TimeOffset.inflate`, Bar-Shalom et al. 2001, Sec. 10.3.2].  It is kept on the measurement
for a replay of the history.

That covariance is white from epoch to epoch while the offset is one bias: the filter still
averages it down over a turn.  So the heading is only as good as its sigma once the offset
is measured: until then, while the heading the turns may have moved, r sigma_tau, exceeds
three times the vehicle's heading sigma, /diagnostics is WARN with the fixed reason
`TURN_WARNING` (for `TURN_HOLD` after the last such velocity), and for `TURN_HOLD` after the
offset is measured when a turn had set it by then: the heading the turn moved is still in
the solution, with the sigma it had (a drive_0708-like start: 2 deg off at a 0.6 deg sigma
for 5 s after the offset was measured).
"""

import math

from gnss_ins_fusion.core.engine.mounting import vehicle_attitude, vehicle_covariance
from gnss_ins_fusion.core.nav.strapdown import PVA_QUAT
import numpy as np

TURN_HOLD = 10.0       # [s] the warning holds this long after the last turn that set it
TURN_WARNING = 'heading unverified: turning before the IMU-GNSS time offset is measured'


class TurnTiming:
    """The turn's share of an unmeasured offset in a velocity's R, and the warning."""

    __slots__ = ('eng', 't_turn', 't_known')

    def __init__(self, eng):
        self.eng = eng
        self.t_turn = -math.inf       # the latest velocity whose turn set the warning
        self.t_known = None           # the first velocity after the offset was measured

    def _prior(self):
        """Return the offset's variance [s^2] while it is only its prior, else 0."""
        toff = self.eng.time_offset
        if toff.mode == 'off' or toff.state() is not None:
            return 0.0
        q = toff.variance()           # the prior (or a realignment's), or a measured one
        return q if toff.consider.known_var is None else 0.0

    def inflate(self, meas, nav, lin):
        """Add q u u^T to a GNSS velocity's ``lin.R`` (module docstring)."""
        if meas.kind != 'gnss_vel':
            return
        eng = self.eng
        if not eng.timeline.reports(meas):
            extra = getattr(meas, 'turn_cov', None)     # replayed: as at its first update
        else:
            extra = None
            q = self._prior()
            if q <= 0.0 and self.t_known is None and self.t_turn > -math.inf:
                self.t_known = meas.time
            if q > 0.0:
                rate = float((nav.mat_nb @ nav.omega_ib_b)[2])      # about down [rad/s]
                v = nav.vel_ned
                u = rate * np.array([-float(v[1]), float(v[0]), 0.0])
                extra = q * np.outer(u, u)
                if abs(rate) * math.sqrt(q) > 3.0 * self._heading_sigma():
                    self.t_turn = meas.time
            meas.turn_cov = extra
        if extra is not None:
            lin.R = lin.R + extra

    def _heading_sigma(self):
        """Return the vehicle frame's heading sigma [rad] now (`mounting.vehicle_covariance`)."""
        eng = self.eng
        nom = eng.propagator.nominal
        P = eng.kf.P
        if eng.idx.MOUNT is not None:
            P = vehicle_covariance(P, eng.idx, vehicle_attitude(nom.pva[PVA_QUAT], nom.quat_vb))
        k = eng.idx.ATT.start + 2
        return math.sqrt(max(float(P[k, k]), 0.0))

    def warning(self):
        """
        Return `TURN_WARNING` while it holds (module docstring), else None.

        On the engine's own clock (the velocities' stamps), not the caller's.
        """
        eng = self.eng
        if eng.kf is None:
            return None
        now = eng.propagator.t
        if self._prior() > 0.0:
            return TURN_WARNING if now - self.t_turn < TURN_HOLD else None
        known = self.t_known
        if known is None or not known - self.t_turn < TURN_HOLD or not now - known < TURN_HOLD:
            return None
        return TURN_WARNING
