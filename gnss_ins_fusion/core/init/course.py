"""
Course alignment: heading from the velocity over ground and its uncertainty.

A vehicle that drives forwards without sideslip points along its velocity, so the course over
ground (from GNSS velocity) gives the heading once the speed is well above the velocity noise
[Groves Sec. 5.6.3].  Gyros too poor to gyrocompass are aligned this way.
"""

import collections
import math

from gnss_ins_fusion.core.filter.gating import chi2_threshold
import numpy as np

BASELINE_DRIFT = 0.1     # [m/s] wander of single-point or SBAS fix errors


def heading_from_velocity(vel_ned, min_speed):
    """
    Course over ground [rad] as the heading of a vehicle moving forward, or ``None``.

    Parameters
    ----------
    vel_ned : array_like, shape (3,)
        Velocity in NED [m/s].
    min_speed : float
        Minimum horizontal speed [m/s]; below it the course is meaningless.

    Returns
    -------
    float or None
        yaw = atan2(v_E, v_N) in (-pi, pi], or ``None`` when too slow.  Equals the heading only
        without sideslip and when driving forwards (reversing gives yaw + pi).

    """
    v_n, v_e = float(vel_ned[0]), float(vel_ned[1])
    speed = math.hypot(v_n, v_e)
    if speed < min_speed or speed == 0.0:
        return None
    return math.atan2(v_e, v_n)


def heading_sigma_from_velocity(vel_ned, vel_cov):
    """
    One-sigma error [rad] of `heading_from_velocity` from the velocity covariance.

    Parameters
    ----------
    vel_ned : array_like, shape (3,)
        Velocity in NED [m/s].
    vel_cov : float or array_like, shape (2, 2) or (3, 3)
        A scalar per-axis sigma [m/s], or the NE (or NED) velocity covariance [m^2/s^2].

    Returns
    -------
    float
        sigma_yaw [rad]; sigma_v / speed for an isotropic scalar sigma, ``inf`` at rest.

    Notes
    -----
    d yaw = (v_N d v_E - v_E d v_N) / s^2, so sigma^2 = g^T P_NE g with g = (-v_E, v_N) / s^2.

    """
    v_n, v_e = float(vel_ned[0]), float(vel_ned[1])
    s2 = v_n * v_n + v_e * v_e
    if s2 == 0.0:
        return math.inf
    cov = np.asarray(vel_cov, dtype=float)
    if cov.ndim == 0:
        return float(cov) / math.sqrt(s2)
    g = np.array([-v_e, v_n]) / s2
    return math.sqrt(max(float(g @ cov[:2, :2] @ g), 0.0))


class _Epochs:
    """The timed epochs (t, ...) a course estimator keeps, oldest first: ``epochs``."""

    def clear(self):
        """Forget the epochs (a new filter)."""
        self.epochs.clear()

    def shift(self, delta):
        """Move the epochs' times by ``delta`` [s] (their clock was realigned)."""
        self.epochs = collections.deque((t + delta, *rest) for t, *rest in self.epochs)


class BaselineCourse(_Epochs):
    """
    Course over the longest straight baseline of recent epochs, and its sigma.

    With position fixes only, one epoch's velocity is too noisy for a course at low speed
    (sigma_v / speed); the displacement over a straight stretch of T seconds gives
    sigma = sqrt(var_0 + var_1) / |dr|, which shrinks with T.  The stretch is straight when
    the yaw in the level frame (`level_frame`, from the gyros) stays within ``max_turn`` of
    its latest value; it ends at a rest.  The fix errors' wander (`BASELINE_DRIFT`) is added
    to the displacement's variance.  Epochs: (t, r_n, r_e, horizontal variance per
    axis, level-frame yaw, moving).
    """

    def __init__(self, window=10.0, max_turn=math.radians(3.0)):
        self.window = float(window)
        self.max_turn = float(max_turn)
        self.epochs = collections.deque()

    def add(self, t, r_ne, var_h, yaw_level, moving):
        """Add one epoch (see the class docstring)."""
        ep = self.epochs
        ep.append((float(t), float(r_ne[0]), float(r_ne[1]), float(var_h), float(yaw_level),
                   bool(moving)))
        while t - ep[0][0] > self.window:
            ep.popleft()

    def course(self):
        """Return (course [rad], sigma [rad]) over the longest straight baseline, or None."""
        ep = self.epochs
        if len(ep) < 2 or not ep[-1][5]:
            return None
        last = ep[-1]
        j = len(ep) - 1
        while j > 0:
            prev = ep[j - 1]
            turn = abs(math.remainder(prev[4] - last[4], 2.0 * math.pi))
            if not prev[5] or turn > self.max_turn:
                break
            j -= 1
        first = ep[j]
        d_n, d_e = last[1] - first[1], last[2] - first[2]
        dist = math.hypot(d_n, d_e)
        if j == len(ep) - 1 or dist == 0.0:
            return None
        # GNSS position errors wander (multipath, SBAS corrections): BASELINE_DRIFT x T of
        # the displacement does not average out
        drift = BASELINE_DRIFT * (last[0] - first[0])
        return (math.atan2(d_e, d_n),
                math.sqrt(2.0 * (last[3] + first[3]) + drift * drift) / dist)


class CourseOffset(_Epochs):
    """
    Heading from many GNSS velocity epochs, each too noisy alone (a slow rover).

    A ground vehicle moving forwards points along its course, so each epoch k in motion gives
    the offset between the heading and the yaw of the level frame (`level_frame`, integrated
    from the gyros with an arbitrary start): d_k = course_k - yaw_level_k, with
    sigma_k^2 = (sigma_v / speed)^2 (`heading_sigma_from_velocity`) + ``slip``^2 (the crab
    angle of a slipping skid-steer vehicle).  The level frame's yaw drifts with the gyro
    bias b, the same for every epoch, so d_k = alpha + beta tau_k with tau_k = t_k - t_now,
    beta = -b a priori N(0, sigma_bg^2), and alpha the offset now: weighted least squares
    for (alpha, beta) [a straight-line fit with a prior on the slope], the heading now is
    yaw_level(now) + alpha with sigma_alpha from the normal matrix, scaled up by
    sqrt(chi^2 / dof) when the epochs scatter more than their sigmas; epochs that disagree
    beyond the chi-square gate (a reversal, a skid) give no heading.  At 0.4 m/s with
    0.1 m/s Doppler noise one epoch is 14 deg; 10 epochs are 4.5 deg.
    """

    def __init__(self, window=60.0, slip=math.radians(2.0), min_epochs=4):
        self.window, self.slip, self.min_epochs = float(window), float(slip), int(min_epochs)
        self.epochs = collections.deque()      # (t, d_k, sigma_k^2)

    def add(self, t, vel_ned, vel_cov, yaw_level):
        """Add one GNSS velocity epoch taken in motion, with the level frame's yaw then."""
        sigma = heading_sigma_from_velocity(vel_ned, vel_cov)
        if not sigma < 0.5:                    # [rad] slower than twice the noise: no course
            return
        course = math.atan2(float(vel_ned[1]), float(vel_ned[0]))
        self.epochs.append((float(t), math.remainder(course - yaw_level, 2.0 * math.pi),
                            sigma * sigma + self.slip * self.slip))
        while t - self.epochs[0][0] > self.window:
            self.epochs.popleft()

    def heading(self, yaw_level, t_now, gyro_bias_sigma, p_false_alarm=1.35e-3):
        """Return (yaw [rad], sigma [rad]) now, or None (too few, or inconsistent epochs)."""
        ep = self.epochs
        if len(ep) < self.min_epochs:
            return None
        tau = np.array([e[0] for e in ep]) - t_now
        d = np.array([e[1] for e in ep])
        w = 1.0 / np.array([e[2] for e in ep])
        centre = math.atan2(float(w @ np.sin(d)), float(w @ np.cos(d)))
        d = np.remainder(d - centre + math.pi, 2.0 * math.pi) - math.pi    # unwrapped
        prior = 1.0 / max(gyro_bias_sigma, 1e-9) ** 2
        normal = np.array([[w.sum(), w @ tau], [w @ tau, w @ (tau * tau) + prior]])
        cov = np.linalg.inv(normal)
        alpha, beta = cov @ np.array([w @ d, w @ (tau * d)])
        res = d - alpha - beta * tau
        chi2 = float(w @ (res * res)) + beta * beta * prior
        dof = len(ep) - 1
        if chi2 > chi2_threshold(dof, p_false_alarm):   # (1.35e-3: a one-sided 3 sigma)
            return None
        sigma = math.sqrt(max(1.0, chi2 / dof) * float(cov[0, 0]))
        return math.remainder(yaw_level + centre + alpha, 2.0 * math.pi), sigma
