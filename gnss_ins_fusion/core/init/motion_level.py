"""
Levelling in motion: the mean specific force less the acceleration the GNSS velocity gives.

The accelerometers sense f^b = C_n^b (a^n - g^n): the mean of a moving vehicle's specific force
is not the reaction to gravity, and levelling from it as from rest tilts the solution by
atan(|a| / g), 5.8 deg at 1 m/s^2 (a start while accelerating).  In-motion levelling removes
the vehicle's acceleration first [Groves 2nd ed. Sec. 5.6.1 (levelling needs the
acceleration known), Sec. 14.4.3 (in-motion alignment, the acceleration from GNSS velocity)].
A ground vehicle moves along its body x axis (no slip: the course heading and the NHC make the
same assumption), v^b = (u, 0, 0), so its acceleration in body axes needs no heading:

    a^b = dv^b/dt + omega^b x v^b = (du/dt, omega_z u, -omega_y u)

with u the GNSS speed (forwards), du/dt the least-squares slope of the GNSS speeds of the last
1-2 s, omega the mean gyro rate over the same span; f^b - a^b = -g^b is then levelled as at rest
(`levelling.level_from_specific_force`).  Its tilt sigma adds, to ``init.tilt_sigma_deg``,
what the removal leaves [rad, per axis, small angles]:

    sigma_a^2 = sigma_speed^2 / sum (t_k - t_mean)^2 + (sigma_gyro u)^2 + std_f^2 / n
    sigma_tilt^2 = sigma_cfg^2 + sigma_a^2 / g^2

(the speed noise in the slope, the gyro bias in the lateral term, the vibration spread of
the mean).  The speed is the antenna's: its difference from the IMU's acceleration through the
lever arm, omega x (omega x l) + omega' x l, is left out (0.15 m/s^2 at 0.3 rad/s and 1.5 m,
in the base sigma).  A car reversing, or an IMU mounted backwards and not configured so, breaks
the forward assumption as it breaks the course heading's.

Another vehicle kind levels from the mean as it is, and its sigma adds the acceleration it
holds, |dv^n_h| / dt of the GNSS velocities.  Without GNSS velocities over the window, or with
some too noisy to tell the acceleration (their slope's sigma above g sigma_cfg: velocities from
fix differences), the mean is levelled as it is with the base sigma, as before; a ground
vehicle levels again once they come.  (The bound sqrt(|f|^2 - g^2) of |a_h| from the IMU alone
is no use: an accelerometer bias b along g moves it by sqrt(2 g b), 1.4 m/s^2 at 0.1 m/s^2.)
"""

import collections
import math

from gnss_ins_fusion.core.init.levelling import level_from_specific_force
from gnss_ins_fusion.core.nav import units
import numpy as np

WINDOW = 1.0        # [s] of specific force averaged for levelling in motion (shortest)
SPAN = 2.0          # [s] of GNSS velocities fitted for the acceleration (longest)
_KEEP = 3.0         # [s] of IMU samples kept (GNSS velocities arrive late)


class MotionLevel:
    """
    The IMU samples of the last seconds and the in-motion levelling from them.

    Parameters
    ----------
    ground : bool
        A ground vehicle (moves along its body x axis): the acceleration is removed.
    tilt_sigma : float
        Base tilt sigma of a levelling in motion [rad] (``init.tilt_sigma_deg``).
    gyro_sigma : float
        Gyro bias sigma [rad/s] (the lateral term omega_z u).

    """

    def __init__(self, ground, tilt_sigma, gyro_sigma):
        self.ground = bool(ground)
        self.tilt_sigma = float(tilt_sigma)
        self.gyro_sigma = float(gyro_sigma)
        self.samples = collections.deque()    # (t, w, f)
        self.checked = None                   # stamp of the last GNSS velocity tried
        self.refine = False                   # a longer GNSS span would level better
        self._fresh_span = None               # (`_span_key`, span) `fresh` found

    def add(self, t, w, f):
        """Keep one IMU sample."""
        samples = self.samples
        samples.append((t, w, f))
        while t - samples[0][0] > _KEEP:
            samples.popleft()

    def ready(self):
        """Tell whether the samples span (most of) a window."""
        s = self.samples
        return bool(s) and s[-1][0] - s[0][0] >= 0.9 * WINDOW

    def span(self, vels):
        """
        Return the GNSS velocities to fit, the latest within the samples, or None.

        Those of the last `SPAN` seconds up to the latest one the IMU has passed, at least
        0.8 `WINDOW` apart.
        """
        s = self.samples
        if not s or len(vels) < 2:
            return None
        t_first, t_last = s[0][0], s[-1][0]
        k1 = next((k for k in range(len(vels) - 1, -1, -1)
                   if t_first < vels[k].time <= t_last), None)
        if k1 is None:
            return None
        t1 = vels[k1].time
        span = [v for v in list(vels)[:k1 + 1] if v.time >= max(t_first, t1 - SPAN)]
        return span if len(span) > 1 and t1 - span[0].time >= 0.8 * WINDOW else None

    def fresh(self, vels):
        """
        Tell whether a new GNSS velocity gives a (better) in-motion levelling (ground only).

        The latest velocity is tried once, once the IMU has passed it (cheap per sample).
        """
        s = self.samples
        if not self.ground or not vels or not s:
            return False
        t1 = vels[-1].time
        if t1 == self.checked or t1 > s[-1][0]:
            return False
        self.checked = t1
        span = self.span(vels)
        # `level` right after takes this span, found for the same samples and velocities
        self._fresh_span = (self._span_key(vels), span)
        return span is not None

    def _span_key(self, vels):
        """Return what `span` depends on that changes: the sample and velocity stamps."""
        s = self.samples
        if not s or not vels:
            return None
        return (s[0][0], s[-1][0], len(s), len(vels), vels[0].time, vels[-1].time)

    def level(self, vels):
        """
        Level from the samples and the GNSS velocities ``vels`` (oldest first).

        Returns (roll, pitch, tilt_sigma, compensated): compensated tells whether the
        vehicle's acceleration was removed (module docstring).
        """
        s = self.samples
        fresh, self._fresh_span = self._fresh_span, None
        if fresh is not None and fresh[0] == self._span_key(vels):
            span = fresh[1]
        else:
            span = self.span(vels)
        t0, t1 = (span[0].time, span[-1].time) if span else (s[-1][0] - WINDOW, s[-1][0])
        win = [x for x in s if t0 < x[0] <= t1] or list(s)
        f = np.mean([x[2] for x in win], axis=0)
        var_f = float(np.sum(np.var([x[2] for x in win], axis=0))) / len(win)
        g = units.G0
        noisy = False
        if span is not None:
            tv = np.array([v.time for v in span]) - t1
            tc = tv - tv.mean()
            var_speed = float(np.mean([_speed_var(np.asarray(v.vel_ned, dtype=float),
                                                  np.asarray(v.cov_ned, dtype=float))
                                       for v in span]))
            var_slope = var_speed / float(tc @ tc)
            noisy = var_slope > (g * self.tilt_sigma) ** 2
        if noisy:
            span = None         # too noisy to tell the acceleration: as without, once
        self.refine = self.ground and not noisy and (span is None or t1 - t0 < 0.9 * SPAN)
        if span is not None:
            self.checked = t1
        if span is None:
            return (*level_from_specific_force(f), self.tilt_sigma, False)
        if not self.ground:
            # no body-frame model of the motion: the acceleration stays, and its size is in
            # the sigma (module docstring)
            dv = np.asarray(span[-1].vel_ned) - np.asarray(span[0].vel_ned)
            a_h = math.hypot(dv[0], dv[1]) / (t1 - t0)
            return (*level_from_specific_force(f),
                    math.hypot(self.tilt_sigma, a_h / g), False)
        speed = np.array([float(np.linalg.norm(v.vel_ned)) for v in span])
        # du/dt: the least-squares slope of the GNSS speed over the span
        du = float(tc @ (speed - speed.mean())) / float(tc @ tc)
        u = float(speed.mean())
        w = np.mean([x[1] for x in win], axis=0)
        # a^b = (du/dt, omega_z u, -omega_y u)  [Groves Sec. 5.6.1, 14.4.3]
        a_b = np.array([du, w[2] * u, -w[1] * u])
        var_a = var_slope + (self.gyro_sigma * u) ** 2 + var_f
        return (*level_from_specific_force(f - a_b),
                math.sqrt(self.tilt_sigma ** 2 + var_a / (g * g)), True)


def _speed_var(v, cov):
    """Return the variance of the speed |v| [m^2/s^2] (along v; slow: the mean variance)."""
    n2 = float(v @ v)
    if n2 < 1e-4:
        return float(np.trace(cov)) / 3.0
    return float(v @ cov @ v) / n2
