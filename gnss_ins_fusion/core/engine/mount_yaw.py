"""
A mounting yaw in the wrong quadrant (an IMU mounted backwards or sideways): detect, re-seed.

The mounting states start at ``mount.rpy_deg`` with a few degrees of sigma
(`gnss_ins_fusion.core.engine.mounting`); an IMU turned 90 or 180 deg about its z axis that
nobody configured is far outside what NHC can linearise.  Two checks, fed with every new GNSS
velocity (`YawCheck.add`, at the GNSS rate):

Acceleration (a start from a GNSS course): the start heading is the course plus the
mounting yaw, so a wrong mounting yaw is a wrong IMU heading.  The INS's own acceleration
(C_n^b f^b of the sample at each GNSS epoch: horizontal, so gravity drops out, and the
update corrections do not move it) is then the GNSS one turned by the heading error eps:
over windows of `WINDOW` s, a_gnss = the GNSS velocity difference, a_ins = the mean of
those INS accelerations (horizontal, NED), and
    sum a_g x a_i = sum |a|^2 sin(eps),   sum a_g . a_i = sum |a|^2 cos(eps)
give eps in any quadrant (the velocity-matching heading of in-motion alignment [Groves
Sec. 15.2], here applied to the mounting).  eps = yaw_est - yaw_true, hence the right
mounting yaw is yaw_est - eps; the engine restarts (`Mounting.reseed_yaw`), so that the
next start from a course takes it.

A window counts only when its GNSS acceleration is at least `NOISE_RATIO` times its own
noise, sqrt(tr P_v(t0) + tr P_v(t1)) / dt from the two velocities' horizontal covariances:
velocities from fix differences (the 0.4 m/s rover, 1 Hz, 3 m fixes: 4.2 m/s sigma per axis)
give accelerations of noise alone, whose eps is random and whose correlation passes
`MIN_CORR` over the few windows `EVIDENCE` then needs (rover_offset, 4 seeds: 5 false
re-seeds, each a restart, after its track-shape starts; 3.67 m, now none, 1.79 m), while a
Doppler velocity (0.1 m/s sigma) leaves `MIN_ACCEL` the bound.

Vehicle-frame velocity (a heading that is the IMU's own, e.g. an AHRS): the heading is
right but NHC and wheel odometry act in a frame turned by the error, and the published
vehicle attitude with it.  v_v = C_v^b C_n^b v_gnss points along +x for a car; its mean
direction beta = atan2(sum v_y, sum v_x) over `MIN_SAMPLES` epochs above `MIN_SPEED`
spanning `MIN_MOTION_S` is the mounting yaw error (the right yaw: yaw - beta).  A vehicle
that reverses above 2 m/s for most of its first 30 s of motion would fool it; after a
start from a course the acceleration check's confirmation covers the mounting too (the
heading is the course plus the mounting yaw), so this one runs only after other starts.

One check per start: the acceleration after a start from a course ('pending'), the
vehicle-frame velocity after any other ('heading confirmed': `Mounting.start` sets it).
It ends in a re-seed (counted ``mount_yaw_reseeded``, /diagnostics ``mount_yaw_check``, the
engine's restart reason) or a confirmation ('confirmed').  A rover too slow to accelerate
by `MIN_ACCEL` stays 'pending': nothing changes.
Only errors beyond `LIMIT` (45 deg) act: below, the mounting states' own estimate does.
"""

import math

WINDOW = 1.0          # [s] GNSS velocity differences taken over at least this
MIN_ACCEL = 0.5       # [m/s^2] windows with less GNSS acceleration carry no heading
MAX_ACCEL = 8.0       # [m/s^2] more than a road vehicle does: a glitch, left out
NOISE_RATIO = 2.0     # a window's |a_gnss| at least this times its noise sigma
EVIDENCE = 8.0        # [(m/s^2)^2] sum of |a_gnss|^2 before the acceleration verdict
MIN_CORR = 0.7        # |sum a_g a_i| / sqrt(sum |a_g|^2 sum |a_i|^2) to act on
MIN_SPEED = 2.0       # [m/s] the vehicle-frame velocity check's epochs
MIN_SAMPLES = 20      # epochs before the vehicle-frame verdict
MIN_MOTION_S = 30.0   # [s] and that long from the first of them (not fooled by reversing)
MIN_ALIGN = 0.8       # |mean unit v_v| (a car drives straight ahead: near 1) to act on
LIMIT = math.radians(45.0)


class YawCheck:
    """The two checks of the module docstring, for one start."""

    __slots__ = ('anchor', 'acc_sum', 'sums', 'vel_sum', 'vel_t0', 'verdict', 'angle')

    def __init__(self):
        self.restart()

    def restart(self):
        """Forget the evidence (a new start)."""
        self.anchor = None                  # (t, v_n, v_e) of the window's first GNSS epoch
        self.acc_sum = [0.0, 0.0, 0]        # INS acceleration N, E summed over the window, n
        self.sums = [0.0, 0.0, 0.0, 0.0]    # dot, cross, |a_g|^2, |a_i|^2
        self.vel_sum = [0.0, 0.0, 0]        # unit v_v x, y summed, n
        self.vel_t0 = None                  # [s] the first of them
        self.verdict = 'pending'
        self.angle = 0.0                    # [rad] the error found (0: none)

    def add(self, t, vel_gnss, accel_ins, vel_v, var_h=0.0):
        """
        Add one GNSS velocity epoch; return None or (kind, error [rad]) to re-seed.

        ``vel_gnss`` (3,) NED [m/s]; ``accel_ins`` (3,) the INS's acceleration NED, only
        its horizontal part used [m/s^2] (None: unknown); ``vel_v`` (3,) that velocity in
        the vehicle frame as
        the current mounting has it; ``var_h`` the trace of the GNSS velocity's horizontal
        covariance [m^2/s^2].  kind: 'heading' (restart) or 'in_place'.
        """
        if self.verdict == 'pending':
            return self._acceleration(t, vel_gnss, accel_ins, var_h)
        if self.verdict == 'heading confirmed':
            return self._vehicle_velocity(t, vel_v)
        return None

    def _acceleration(self, t, vel, acc, var_h):
        if acc is None:
            return None
        a = self.acc_sum
        a[0] += acc[0]
        a[1] += acc[1]
        a[2] += 1
        if self.anchor is None:
            self.anchor, a[:] = (t, vel[0], vel[1], var_h), [0.0, 0.0, 0]
            return None
        dt = t - self.anchor[0]
        if dt < WINDOW:
            return None
        gn, ge = (vel[0] - self.anchor[1]) / dt, (vel[1] - self.anchor[2]) / dt
        in_, ie = a[0] / a[2], a[1] / a[2]
        var_a = (var_h + self.anchor[3]) / (dt * dt)    # the window's acceleration noise
        self.anchor, a[:] = (t, vel[0], vel[1], var_h), [0.0, 0.0, 0]
        g2 = gn * gn + ge * ge
        if not max(MIN_ACCEL ** 2, NOISE_RATIO ** 2 * var_a) <= g2 <= MAX_ACCEL ** 2:
            return None
        s = self.sums
        s[0] += gn * in_ + ge * ie
        s[1] += gn * ie - ge * in_
        s[2] += g2
        s[3] += in_ * in_ + ie * ie
        if s[2] < EVIDENCE:
            return None
        eps = math.atan2(s[1], s[0])
        corr = math.hypot(s[0], s[1]) / math.sqrt(s[2] * s[3]) if s[3] > 0.0 else 0.0
        return self._decide('heading', eps, corr >= MIN_CORR)

    def _vehicle_velocity(self, t, vel_v):
        vx, vy = vel_v[0], vel_v[1]
        speed = math.hypot(vx, vy)
        if speed < MIN_SPEED:
            return None
        if self.vel_t0 is None:
            self.vel_t0 = t
        v = self.vel_sum
        v[0] += vx / speed
        v[1] += vy / speed
        v[2] += 1
        if v[2] < MIN_SAMPLES or t - self.vel_t0 < MIN_MOTION_S:
            return None
        beta = math.atan2(v[1], v[0])
        return self._decide('in_place', beta, math.hypot(v[0], v[1]) / v[2] >= MIN_ALIGN)

    def _decide(self, kind, err, sure):
        if abs(err) <= LIMIT:
            self.verdict = 'confirmed'
            return None
        if not sure:
            return None                     # big but not consistent: keep looking
        self.verdict, self.angle = f're-seeded ({kind})', err
        return kind, err
