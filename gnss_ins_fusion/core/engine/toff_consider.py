"""
The IMU-GNSS offset not yet known, in the GNSS measurements' effective R (a consider share).

A fix stamped tau off holds the antenna at t + tau: r + v tau, a velocity v + a tau (the TOFF
rows, `core.aiding.gnss`); an unknown tau of mean square q is an error of covariance
q v v^T (q a a^T) [the consider-parameter covariance, Bar-Shalom et al. 2001, Sec. 10.3.2
(a Schmidt filter's)].  `OffsetConsider` keeps what that needs: the mean square of the
offset left after the one in force (`OffsetConsider.variance`, from the latest good estimate
of `time_offset.TimeOffset`, remembered when it is made: `OffsetConsider.remember`) and the
solution's acceleration over the last second (`OffsetConsider.acceleration`).
"""

import numpy as np

MIN_QUALITY = 2.0          # an estimate with a distinct minimum (`toff_search.search`)
ACCEL_SPAN = 1.0           # [s] the solution's acceleration over this (a correction's move)
MIN_ACCEL_SPAN = 0.3       # [s] and at least over this


class OffsetConsider:
    """The unknown offset's share of the GNSS R (module docstring) for a `TimeOffset`."""

    __slots__ = ('offset', 'nav_vel', 'known_var')

    def __init__(self, offset):
        self.offset = offset        # the `time_offset.TimeOffset` it belongs to
        self.nav_vel = []           # (t, v_N, v_E, v_D) of the solution at GNSS velocities
        self.known_var = None       # [s^2] mean square of the latest good estimate, this clock

    def forget(self):
        """Forget what was known: the offset in force moved (a new clock)."""
        self.known_var = None

    def prior(self):
        """Return the variance [s^2] of the offset while nothing is measured on this clock."""
        off = self.offset
        return off.filter.sigma0 ** 2 if off.realigned is None else off.realigned ** 2

    def remember(self, estimate):
        """
        Remember a new estimate (tau, sigma, quality, samples) of the offset left, if good.

        Good: a distinct minimum (`MIN_QUALITY`) and its sigma below the prior's; its tau^2 +
        sigma^2 (at most the prior) is then what `variance` gives until the next good one.
        A poor one (a straight stretch, a wide search's flat cost) does not undo what a good
        one found on this clock: the offset has not moved since.
        """
        if estimate is None:
            return
        tau, sigma, quality = estimate[0], estimate[1], estimate[2]
        prior = self.prior()
        if quality >= MIN_QUALITY and sigma ** 2 < prior:
            # its sigma is optimistic (residuals correlated over seconds: car_time_offset's
            # estimates were 1.4-2.3 of theirs off), but twice it cost car_vibration 0.008 m
            # for NEES/3 1.7 -> 1.6 in car_time_offset (20 seeds)
            self.known_var = min(tau * tau + sigma * sigma, prior)

    def note_velocity(self, t_nav, vel_nav):
        """Keep the solution's velocity at a GNSS velocity's epoch (the last `ACCEL_SPAN`)."""
        hist = self.nav_vel
        if hist and t_nav < hist[-1][0]:
            hist.clear()            # a replay of the history, or a clock gone back
        # Python floats: the same values as numpy's scalars, cheaper to subtract
        hist.append((t_nav, float(vel_nav[0]), float(vel_nav[1]), float(vel_nav[2])))
        while t_nav - hist[0][0] > ACCEL_SPAN:
            hist.pop(0)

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
        (t0, a0, a1, a2), (t1, b0, b1, b2) = hist[0], hist[-1]
        span = t1 - t0
        return ((b0 - a0) / span, (b1 - a1) / span, (b2 - a2) / span)

    def variance(self):
        """
        Return the mean square [s^2] of the offset left after the one in force.

        The latest good estimate's (`remember`); the prior before (``gnss.time_offset_sigma``
        squared, or a realignment's sigma squared); 0 with the TOFF state navigating (its own
        H carries it), with ``gnss.time_offset_estimate: off`` or before any GNSS velocity
        (nothing can estimate it: the offset configured is taken as known; the comma segment,
        fixes only, lost 0.527 -> 1.485 m to the prior along its track).
        """
        off = self.offset
        if off.mode == 'off' or not off.velocities or off.state() is not None:
            return 0.0
        return self.prior() if self.known_var is None else self.known_var

    def inflate(self, meas, nav, lin):
        """
        Add the offset's uncertainty to a GNSS fix's or velocity's R (`Updater.apply`).

        q v v^T (q a a^T) goes into ``lin.R`` (the effective R that the gate, the NIS and the
        watchdog see), kept on the measurement for a replay of the history (the same R as at
        its first update).  v is the solution's velocity, a its acceleration over the last
        second (`acceleration`); a velocity's only from a measured offset, not from the prior:
        the solution's acceleration at a start carries its velocity jumps (a slow rover,
        1000 deg/h gyro bias: two lock-out resets, 17.6 m instead of 0.83).
        """
        kind = meas.kind
        if kind != 'gnss_pos' and kind != 'gnss_vel':
            return
        eng = self.offset.engine
        if eng is not None and not eng.timeline.reports(meas):
            extra = getattr(meas, 'toff_cov', None)     # replayed: as at its first update
        else:
            q = self.variance()
            extra = None
            if kind == 'gnss_vel' and self.known_var is None:
                q = 0.0
            if q > 0.0:
                u = nav.vel_ned if kind == 'gnss_pos' else self.acceleration()
                u0, u1, u2 = float(u[0]), float(u[1]), float(u[2])
                # q u u^T: q times each product, as q * np.outer(u, u) (one numpy call)
                extra = np.array(((q * (u0 * u0), q * (u0 * u1), q * (u0 * u2)),
                                  (q * (u1 * u0), q * (u1 * u1), q * (u1 * u2)),
                                  (q * (u2 * u0), q * (u2 * u1), q * (u2 * u2))))
            meas.toff_cov = extra
        if extra is not None:
            lin.R = lin.R + extra
