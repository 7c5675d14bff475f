"""The engine's own pseudo-measurements: non-holonomic constraint and ZUPT/ZARU.

`InsEngine` mixes this in.  The constraints for the instant of an IMU sample are applied when
the next sample arrives, after every measurement stamped at that instant, so that the order
of updates (and hence the result) does not depend on the order in which data arrives.
"""

import math

from gnss_ins_fusion.core.aiding.vehicle import NonHolonomic, ZeroAngularRate, ZeroVelocity
from gnss_ins_fusion.core.nav.earth import gravity


class ConstraintsMixin:
    """NHC and ZUPT/ZARU generation (configuration ``nhc.*`` and ``zupt.*``)."""

    def _auto_updates(self):
        """Apply the constraints due at the current solution time, when enabled."""
        c = self.cfg
        t = self._t
        if t == self._auto_done_t:
            return          # already applied for this instant (a checkpoint holds them)
        self._auto_done_t = t
        # an IMU alone cannot tell standstill from smooth motion: the detector's verdict must
        # agree with a low estimated speed and with no sensed kinematic acceleration
        if c.zupt_enable and self._stationary and t >= self._next_zupt and (
                self._pva[3] ** 2 + self._pva[4] ** 2 + self._pva[5] ** 2
                < c.zupt_max_speed ** 2) and self._kinematic_accel() < c.zupt_accel_tol:
            self._next_zupt = t + c.zupt_interval
            self._apply(ZeroVelocity(t, c.zupt_sigma_velocity))
            self._apply(ZeroAngularRate(t, c.zupt_sigma_rate))
        elif c.nhc_enable and t >= self._next_nhc:
            self._next_nhc = t + c.nhc_interval
            self._apply(NonHolonomic(t, c.nhc_sigma[0], c.nhc_sigma[1], c.nhc_lever_arm))

    def _kinematic_accel(self):
        """|C_b^n f^b + g^n| [m/s^2]: the acceleration the compensated IMU senses.

        Smooth motion (a gentle stop or start) has a small spread but a non-zero
        acceleration, which this separates from standstill far better than the spread.
        """
        lat, _, h, _, _, _, qw, qx, qy, qz = self._pva
        fx, fy, fz = self._f_comp
        an = ((qw * qw + qx * qx - qy * qy - qz * qz) * fx + 2.0 * (qx * qy - qw * qz) * fy
              + 2.0 * (qx * qz + qw * qy) * fz)
        ae = (2.0 * (qx * qy + qw * qz) * fx + (qw * qw - qx * qx + qy * qy - qz * qz) * fy
              + 2.0 * (qy * qz - qw * qx) * fz)
        ad = (2.0 * (qx * qz - qw * qy) * fx + 2.0 * (qy * qz + qw * qx) * fy
              + (qw * qw - qx * qx - qy * qy + qz * qz) * fz + gravity(lat, h))
        return math.sqrt(an * an + ae * ae + ad * ad)
