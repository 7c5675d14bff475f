"""
A mounting yaw in the wrong quadrant (an IMU mounted backwards or sideways): detect, re-seed.

The mounting states start at ``mount.rpy_deg`` with a few degrees of sigma
(`gnss_ins_fusion.core.engine.mounting`); an IMU turned 90 or 180 deg about its z axis that
nobody configured is far outside what NHC can linearise.  Two checks, fed with every new GNSS
velocity (`YawCheck.add`, at the GNSS rate):

Acceleration (a start from a GNSS course): the start heading is the course plus the
mounting yaw, so a wrong mounting yaw is a wrong IMU heading.  The INS then sees the GNSS
acceleration turned by the heading error eps.  Like is compared with like: over windows of
`WINDOW` s between two GNSS velocities, dv_gnss = their difference and dv_ins = the INS's
own velocity increment over the same interval, sum C_n^b f^b dt at the IMU rate (horizontal:
g^n is vertical; the Coriolis terms, below 2e-3 m/s^2 at 15 m/s, left out), not one
vibrating sample at the epoch.  The updates rotate C_n^b while the evidence builds (they
pull the wrong heading round): each increment is turned back by the heading corrections
made since the start (`Nominal.add_free_increment`), i.e. resolved in the start's heading
moved by the gyros alone.  Then, per window, z = a_g* a_i (complex N + iE) and
    Z = sum z = sum |a|^2 exp(i eps)
give eps in any quadrant (the velocity-matching heading of in-motion alignment [Groves
Sec. 15.2], here applied to the mounting).  eps = yaw_est - yaw_true = m_start - m_true, so
the evidence is kept over resets and restarts as Z exp(-i m_start) (about m_true, whatever
start mounting it was gathered under) and turned to the current start's at the verdict.
A verdict needs sum |a_g|^2 >= `EVIDENCE` and is decisive only against its own noise: the
residual r = a_i - R(eps) a_g gives sigma_r^2 = (sum |a_i|^2 + sum |a_g|^2 - 2|Z|) / (2n - 1)
per axis and sigma(eps) = sigma_r / sqrt(sum |a_g|^2) (the Fisher information of a rotation
of the a_g); a re-seed needs |eps| - `N_SIGMA` sigma > `LIMIT`, a confirmation |eps| +
`N_SIGMA` sigma <= `LIMIT`; anything between keeps collecting (nothing changes).  The
right mounting yaw is m_start - eps; the engine restarts (`Mounting.reseed_yaw`), so that
the next start from a course takes it.

A window counts only when its GNSS acceleration is at least `NOISE_RATIO` times its own
noise, sqrt(tr P_v(t0) + tr P_v(t1)) / dt from the two velocities' horizontal covariances:
velocities from fix differences (the 0.4 m/s rover, 1 Hz, 3 m fixes: 4.2 m/s sigma per axis)
give accelerations of noise alone, whose eps is random (rover_offset, 4 seeds: 5 false
re-seeds, each a restart, after its track-shape starts, before this gate), while a Doppler
velocity (0.1 m/s sigma) leaves `MIN_ACCEL` the bound.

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
N_SIGMA = 3.0         # a verdict's margin from LIMIT in sigmas of the estimate
MAX_SIGMA = math.radians(15.0)   # [rad] and never on a noisier estimate than this
MAX_BIAS = 0.3        # [m/s^2] a start's mean INS-GNSS residual beyond: centred
MIN_CORR = 0.7        # |Z| / sqrt(sum |a_g|^2 sum |a_i|^2) for a verdict (the model fits)
MIN_SPEED = 2.0       # [m/s] the vehicle-frame velocity check's epochs
MIN_SAMPLES = 20      # epochs before the vehicle-frame verdict
MIN_MOTION_S = 30.0   # [s] and that long from the first of them (not fooled by reversing)
MIN_ALIGN = 0.8       # |mean unit v_v| (a car drives straight ahead: near 1) to act on
LIMIT = math.radians(45.0)


class YawCheck:
    """The two checks of the module docstring, for one start (the evidence outlives it)."""

    __slots__ = ('anchor', 'sums', 'start_sums', 'yaw_start', 'vel_sum', 'vel_t0',
                 'verdict', 'angle', 'sigma')

    def __init__(self):
        # the centred evidence of the starts before this one, turned by -m_start:
        # Re, Im of Z, sum |a_g|^2, sum |a_i|^2, degrees of freedom
        self.sums = [0.0, 0.0, 0.0, 0.0, 0]
        self.start_sums = None
        self.yaw_start = 0.0
        self.restart()

    def restart(self):
        """Begin a new start: its own verdict, the evidence so far kept (module docstring)."""
        if self.start_sums is not None:
            self.sums = self._with_start()
        self.anchor = None                  # (t, v_n, v_e, dv_n, dv_e, var_h): window start
        # this start's windows: Re z, Im z, |a_g|^2, |a_i|^2, a_g N, E, a_i N, E, n
        self.start_sums = [0.0] * 8 + [0]
        self.vel_sum = [0.0, 0.0, 0]        # unit v_v x, y summed, n
        self.vel_t0 = None                  # [s] the first of them
        self.verdict = 'pending'
        self.angle = 0.0                    # [rad] the error found (0: none)
        self.sigma = math.inf               # [rad] its sigma (the acceleration check)

    def _with_start(self):
        """
        Return `sums` with this start's windows (module docstring).

        Centred (a bias of the start's own taken out, 2 degrees of freedom fewer) where the
        start's mean residual a_i - R(eps) a_g exceeds `MAX_BIAS`; as they are otherwise
        (a straight acceleration from rest leaves nothing after centring).
        """
        zr, zi, g2, i2, gn, ge, in_, ie, n = self.start_sums
        out = list(self.sums)
        if n < 1:
            return out
        inv = 1.0 / n
        z = math.hypot(zr, zi)
        c, s = (zr / z, zi / z) if z > 0.0 else (1.0, 0.0)
        # the mean residual of the start's own fit: (sum a_i - R sum a_g) / n
        bn, be = (in_ - c * gn + s * ge) * inv, (ie - s * gn - c * ge) * inv
        dof = 2 * n
        if n >= 2 and bn * bn + be * be > MAX_BIAS ** 2:
            zr -= (gn * in_ + ge * ie) * inv
            zi -= (gn * ie - ge * in_) * inv
            g2 -= (gn * gn + ge * ge) * inv
            i2 -= (in_ * in_ + ie * ie) * inv
            dof -= 2
        c, s = math.cos(self.yaw_start), math.sin(self.yaw_start)
        out[0] += zr * c + zi * s
        out[1] += zi * c - zr * s
        out[2] += g2
        out[3] += i2
        out[4] += dof
        return out

    def add(self, t, vel_gnss, dv_ins, vel_v, var_h=0.0):
        """
        Add one GNSS velocity epoch; return None or (kind, error [rad]) to re-seed.

        ``vel_gnss`` (3,) NED [m/s]; ``dv_ins`` (N, E) the INS velocity increment summed
        since this start in the frame of the module docstring [m/s] (None: unknown);
        ``vel_v`` (3,) that velocity in the vehicle frame as the current mounting has it;
        ``var_h`` the trace of the GNSS velocity's horizontal covariance [m^2/s^2].
        kind: 'heading' (restart) or 'in_place'.
        """
        if self.verdict == 'pending':
            return self._acceleration(t, vel_gnss, dv_ins, var_h)
        if self.verdict == 'heading confirmed':
            return self._vehicle_velocity(t, vel_v)
        return None

    def estimate(self):
        """Return (eps, sigma, sum |a_g|^2, correlation) for this start (module docstring)."""
        re, im, g2, i2, dof = self._with_start()
        if dof < 2 or g2 <= 0.0 or i2 <= 0.0:
            return 0.0, math.inf, g2, 0.0
        c, s = math.cos(self.yaw_start), math.sin(self.yaw_start)
        eps = math.atan2(im * c + re * s, re * c - im * s)
        z = math.hypot(re, im)
        res2 = max(i2 + g2 - 2.0 * z, 0.0) / (dof - 1)
        return eps, math.sqrt(res2 / g2), g2, z / math.sqrt(g2 * i2)

    def _acceleration(self, t, vel, dv, var_h):
        if dv is None:
            return None
        anchor = self.anchor
        self.anchor = (t, vel[0], vel[1], dv[0], dv[1], var_h)
        if anchor is None:
            return None
        dt = t - anchor[0]
        if dt < WINDOW:
            self.anchor = anchor
            return None
        inv = 1.0 / dt
        gn, ge = (vel[0] - anchor[1]) * inv, (vel[1] - anchor[2]) * inv
        in_, ie = (dv[0] - anchor[3]) * inv, (dv[1] - anchor[4]) * inv
        g2 = gn * gn + ge * ge
        var_a = (var_h + anchor[5]) * inv * inv     # the window's acceleration noise
        if not max(MIN_ACCEL ** 2, NOISE_RATIO ** 2 * var_a) <= g2 <= MAX_ACCEL ** 2:
            return None
        sm = self.start_sums
        sm[0] += gn * in_ + ge * ie         # z = conj(a_g) a_i
        sm[1] += gn * ie - ge * in_
        sm[2] += g2
        sm[3] += in_ * in_ + ie * ie
        sm[4] += gn
        sm[5] += ge
        sm[6] += in_
        sm[7] += ie
        sm[8] += 1
        eps, sigma, g2_all, corr = self.estimate()
        if g2_all < EVIDENCE:
            return None
        self.sigma = sigma
        if sigma > MAX_SIGMA or corr < MIN_CORR:
            return None                     # the model does not fit (yet): keep collecting
        if abs(eps) + N_SIGMA * sigma <= LIMIT:
            self.verdict = 'confirmed'
            return None
        if abs(eps) - N_SIGMA * sigma <= LIMIT:
            return None                     # not decisive: keep collecting
        return self._decide('heading', eps, True)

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
