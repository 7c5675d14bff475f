"""Initial alignment: coarse levelling, gyrocompassing, a static-data aligner, motion heading.

Static alignment [Groves Sec. 5.6.2; Titterton Sec. 10.2]
    A stationary FRD IMU measures the reaction to gravity and the Earth rate only:
        f_ib_b     = C_n^b (0, 0, -g)                          (specific force points Up)
        omega_ib_b = C_n^b omega_ie_n,  omega_ie_n = Omega (cos L, 0, -sin L)
    Levelling solves the first for roll and pitch; gyrocompassing then resolves the mean angular
    rate in the levelled (yaw-free) frame and takes yaw from its horizontal part.  The
    horizontal Earth rate is Omega cos L ~ 15 deg/h at most, so only gyros whose bias is a small
    fraction of it (navigation / good tactical grade) can gyrocompass; `expected_heading_sigma`
    quantifies that so a caller can fall back to `heading_from_velocity` (motion alignment).

Gyro bias: the mean static rate is Earth rate plus bias.  Without an independent heading the
horizontal bias cannot be separated from the horizontal Earth rate (gyrocompassing uses exactly
that component to find yaw, so a horizontal bias appears as a heading error of
b / (Omega cos L)).  Only once yaw is known from elsewhere does `StaticAlignment.gyro_bias`
give a full bias guess.
"""

import dataclasses
import enum
import math

import numpy as np

from gnss_ins_fusion.core.nav import earth
from gnss_ins_fusion.core.nav.attitude import euler_to_mat, euler_to_quat, wrap_angle


class AlignmentStatus(enum.Enum):
    """Alignment state machine of an INS start-up."""

    WAITING = 'waiting'        # no data, or not enough since the last (re)start
    ALIGNING = 'aligning'      # accumulating static data, or waiting for motion (heading)
    NAVIGATING = 'navigating'  # attitude initialised: the filter may run


def level_from_specific_force(f_mean_b):
    """Coarse levelling of a static FRD IMU from its mean specific force.

    Parameters
    ----------
    f_mean_b : array_like, shape (3,)
        Mean specific force in the body frame [m/s^2] (about (0, 0, -g) when level).

    Returns
    -------
    roll, pitch : float
        ZYX Euler angles [rad] of body relative to NED.

    Notes
    -----
    With mat_nb = Rz(yaw) Ry(pitch) Rx(roll), f_b = C_n^b (0, 0, -g) expands to
    f_x = g sin(pitch), f_y = -g sin(roll) cos(pitch), f_z = -g cos(roll) cos(pitch), so
    [Groves eq. 5.101-5.102 analogue]:
        roll  = atan2(-f_y, -f_z)
        pitch = atan2(f_x, sqrt(f_y^2 + f_z^2))
    Exact for any |pitch| < 90 deg; roll is undefined at pitch = +-90 deg.
    """
    fx, fy, fz = (float(v) for v in f_mean_b)
    roll = math.atan2(-fy, -fz)
    pitch = math.atan2(fx, math.hypot(fy, fz))
    return roll, pitch


def gyrocompass(f_mean_b, omega_mean_b, roll, pitch):
    """Heading from the horizontal Earth rate after levelling (static IMU).

    Parameters
    ----------
    f_mean_b : array_like, shape (3,)
        Mean specific force [m/s^2] (unused when roll and pitch are given; kept so the call
        mirrors Groves eq. 5.103 and so ``roll``/``pitch`` may be ``None``).
    omega_mean_b : array_like, shape (3,)
        Mean angular rate omega_ib_b [rad/s].
    roll, pitch : float or None
        Levelling result [rad]; ``None`` levels from ``f_mean_b`` first.

    Returns
    -------
    yaw : float
        Heading [rad] in (-pi, pi].

    Notes
    -----
    Resolve the rate in the levelled frame L (C_b^L = Ry(pitch) Rx(roll)):
        omega_L = C_b^L omega_ib_b = Rz(yaw)^T omega_ie_n
                = (Omega cos L cos yaw, -Omega cos L sin yaw, -Omega sin L)
    so yaw = atan2(-omega_L_y, omega_L_x), which expands to [Groves eq. 5.103]
        yaw = atan2(-w_y cos r + w_z sin r,
                    w_x cos p + w_y sin r sin p + w_z cos r sin p).
    Latitude is not needed; it only sets the signal size Omega cos L.
    """
    if roll is None or pitch is None:
        roll, pitch = level_from_specific_force(f_mean_b)
    wx, wy, wz = (float(v) for v in omega_mean_b)
    sr, cr = math.sin(roll), math.cos(roll)
    sp, cp = math.sin(pitch), math.cos(pitch)
    num = -wy * cr + wz * sr
    den = wx * cp + wy * sr * sp + wz * cr * sp
    return math.atan2(num, den)


def expected_heading_sigma(gyro_bias_rad_s, gyro_noise_density, duration, lat, tilt_sigma=0.0):
    """One-sigma gyrocompass heading error [rad] to expect.

    Parameters
    ----------
    gyro_bias_rad_s : float
        Gyro bias sigma per axis [rad/s] (turn-on plus instability).
    gyro_noise_density : float
        Gyro white-noise density (ARW) [rad/s/sqrt(Hz)].
    duration : float
        Averaging time [s].
    lat : float
        Geodetic latitude [rad].
    tilt_sigma : float, optional
        Levelling error [rad]; couples the vertical Earth rate into the horizontal one.

    Returns
    -------
    float
        Heading sigma [rad]; ``inf`` at the poles.

    Notes
    -----
    An east-pointing rate error d_w rotates the sensed horizontal Earth rate by
    d_w / (Omega cos L) [Groves Sec. 5.6.2; Titterton Sec. 10.2.2]; the mean of white noise has
    sigma N / sqrt(T); a tilt d about north leaks Omega sin L d east, i.e. d tan L of heading:
        sigma_yaw^2 = (b^2 + N^2 / T) / (Omega cos L)^2 + (tilt tan L)^2
    """
    horiz = earth.OMEGA_IE * math.cos(lat)
    if horiz <= 1e-12 * earth.OMEGA_IE:
        return math.inf
    var_rate = gyro_bias_rad_s ** 2 + gyro_noise_density ** 2 / max(duration, 1e-9)
    return math.sqrt(var_rate / horiz ** 2 + (tilt_sigma * math.tan(lat)) ** 2)


def heading_from_velocity(vel_ned, min_speed):
    """Course over ground [rad] as the heading of a vehicle moving forward, or ``None``.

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
    """One-sigma error [rad] of `heading_from_velocity` from the velocity covariance.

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


@dataclasses.dataclass
class StaticAlignment:
    """Result of a static alignment window (angles [rad], rates [rad/s], f [m/s^2])."""

    roll: float
    pitch: float
    yaw: float                   # gyrocompass yaw, or None when not requested
    roll_sigma: float            # levelling uncertainty [rad]
    pitch_sigma: float
    yaw_sigma: float             # expected gyrocompass sigma [rad], or None
    f_mean_b: np.ndarray         # (3,) mean specific force
    omega_mean_b: np.ndarray     # (3,) mean angular rate = C_n^b omega_ie_n + gyro bias
    accel_std: np.ndarray        # (3,) per-axis sample std [m/s^2]
    gyro_std: np.ndarray         # (3,) per-axis sample std [rad/s]
    duration: float              # [s]
    n_samples: int

    def quat_nb(self, yaw=None):
        """Attitude quaternion [w, x, y, z] using ``yaw`` (default: the gyrocompass yaw)."""
        yaw = self.yaw if yaw is None else yaw
        if yaw is None:
            raise ValueError('no yaw: gyrocompass not run; pass an external yaw')
        return euler_to_quat(self.roll, self.pitch, yaw)

    def gyro_bias(self, yaw, lat):
        """Gyro bias guess [rad/s]: mean rate minus C_n^b omega_ie_n.

        Only meaningful for a ``yaw`` independent of this data (velocity, dual antenna,
        magnetometer); with the gyrocompass yaw the horizontal part is zero by construction.
        """
        mat_nb = euler_to_mat(self.roll, self.pitch, yaw)
        return self.omega_mean_b - mat_nb.T @ earth.earth_rate_ned(lat)


class StaticAligner:
    """Accumulates static IMU samples with running sums and detects motion.

    Parameters
    ----------
    min_duration_s : float
        Static time needed before the alignment is complete [s].
    max_accel_std, max_gyro_std : float
        Largest per-axis sample std of the window accepted as static [m/s^2], [rad/s]; set
        them a few times above the sensor's per-sample noise (density * sqrt(rate)).
    accel_bias_sigma : float, optional
        Accelerometer bias sigma [m/s^2] for the tilt uncertainty (tilt ~ b_a / g).
    gyro_bias_sigma : float, optional
        Gyro bias sigma [rad/s] for the gyrocompass heading uncertainty.
    gyro_noise_density : float, optional
        Gyro ARW [rad/s/sqrt(Hz)]; 0 estimates the noise of the mean from the data.
    spike_factor : float, optional
        A single sample further than ``spike_factor * max_std`` from the window mean is motion.
    max_gap_s : float, optional
        A time gap above this (or time going backwards) restarts the window [s].
    min_samples : int, optional
        Samples needed before the std tests run (status WAITING until then).

    Notes
    -----
    Sums are plain Python floats of the samples minus the window's first sample (the shifted
    data algorithm, so E[x^2] - E[x]^2 does not cancel catastrophically).  Motion before the
    alignment completes restarts the window with the current sample; motion after it freezes
    the solution (the vehicle started moving: the moment navigation begins).
    """

    def __init__(self, min_duration_s, max_accel_std, max_gyro_std, accel_bias_sigma=0.0,
                 gyro_bias_sigma=0.0, gyro_noise_density=0.0, spike_factor=6.0,
                 max_gap_s=0.5, min_samples=10):
        self.min_duration_s = float(min_duration_s)
        self.max_accel_std = float(max_accel_std)
        self.max_gyro_std = float(max_gyro_std)
        self.accel_bias_sigma = float(accel_bias_sigma)
        self.gyro_bias_sigma = float(gyro_bias_sigma)
        self.gyro_noise_density = float(gyro_noise_density)
        self.spike_factor = float(spike_factor)
        self.max_gap_s = float(max_gap_s)
        self.min_samples = int(min_samples)
        self.n_restarts = 0
        self.last_restart_reason = None
        self.frozen = False
        self.reset()

    def reset(self):
        """Empty the window (the restart counter is kept)."""
        self.n = 0
        self.t0 = None
        self.t_last = None
        self._x0 = [0.0] * 6          # first sample: f (3), omega (3)
        self._s = [0.0] * 6           # sum of (x - x0)
        self._s2 = [0.0] * 6          # sum of (x - x0)^2
        self.frozen = False

    # -- running statistics -------------------------------------------------------------
    def _mean(self, k):
        return self._x0[k] + self._s[k] / self.n

    def _std(self, k):
        if self.n < 2:
            return 0.0
        var = (self._s2[k] - self._s[k] * self._s[k] / self.n) / (self.n - 1)
        return math.sqrt(var) if var > 0.0 else 0.0

    @property
    def duration(self):
        """Time spanned by the current window [s]."""
        return 0.0 if self.n == 0 else self.t_last - self.t0

    @property
    def ready(self):
        """True once ``min_duration_s`` of static data has been accumulated."""
        return self.n >= self.min_samples and self.duration >= self.min_duration_s

    @property
    def status(self):
        """WAITING (too few samples), ALIGNING (accumulating), NAVIGATING (complete)."""
        if self.ready:
            return AlignmentStatus.NAVIGATING
        if self.n < self.min_samples:
            return AlignmentStatus.WAITING
        return AlignmentStatus.ALIGNING

    def _restart(self, reason, t, x):
        self.n_restarts += 1
        self.last_restart_reason = reason
        self.reset()
        self._start(t, x)

    def _start(self, t, x):
        self.t0 = self.t_last = t
        self._x0 = list(x)
        self.n = 1

    def _motion(self, x):
        """Reason string if sample x (with the current window) indicates motion, else None."""
        if self.n < self.min_samples:
            return None
        for k in range(6):
            lim = self.max_accel_std if k < 3 else self.max_gyro_std
            if abs(x[k] - self._mean(k)) > self.spike_factor * lim:
                return 'spike'
            if self._std(k) > lim:
                return 'std'
        return None

    def add(self, t, f_b, omega_b):
        """Add one IMU sample.

        Parameters
        ----------
        t : float
            Sample time [s].
        f_b : array_like, shape (3,)
            Specific force [m/s^2], FRD.
        omega_b : array_like, shape (3,)
            Angular rate [rad/s], FRD.

        Returns
        -------
        AlignmentStatus
        """
        t = float(t)
        x = (float(f_b[0]), float(f_b[1]), float(f_b[2]),
             float(omega_b[0]), float(omega_b[1]), float(omega_b[2]))
        if self.frozen:
            return self.status
        if self.n == 0:
            self._start(t, x)
            return self.status
        if t <= self.t_last or t - self.t_last > self.max_gap_s:
            if self.ready:
                self.frozen = True
            else:
                self._restart('time', t, x)
            return self.status
        reason = self._motion(x)
        if reason is not None:
            if self.ready:
                self.frozen = True
            else:
                self._restart(reason, t, x)
            return self.status
        self.n += 1
        self.t_last = t
        for k in range(6):
            d = x[k] - self._x0[k]
            self._s[k] += d
            self._s2[k] += d * d
        return self.status

    def solution(self, lat=None, gyrocompass=False):
        """Alignment from the current window, or ``None`` with fewer than ``min_samples``.

        Parameters
        ----------
        lat : float, optional
            Latitude [rad]; needed for ``gyrocompass`` (heading sigma).
        gyrocompass : bool, optional
            Also compute yaw from the Earth rate and its expected sigma.

        Returns
        -------
        StaticAlignment or None
            Tilt sigma per axis = sqrt(b_a^2 + std^2 / n) / g (pitch from x, roll from y,
            small-tilt approximation) [Groves Sec. 5.6.1].
        """
        if self.n < self.min_samples:
            return None
        f = np.array([self._mean(k) for k in range(3)])
        w = np.array([self._mean(k) for k in range(3, 6)])
        f_std = np.array([self._std(k) for k in range(3)])
        w_std = np.array([self._std(k) for k in range(3, 6)])
        roll, pitch = level_from_specific_force(f)
        g = float(np.linalg.norm(f))
        roll_sigma = math.sqrt(self.accel_bias_sigma ** 2 + f_std[1] ** 2 / self.n) / g
        pitch_sigma = math.sqrt(self.accel_bias_sigma ** 2 + f_std[0] ** 2 / self.n) / g
        yaw = yaw_sigma = None
        if gyrocompass:
            if lat is None:
                raise ValueError('gyrocompass needs the latitude')
            yaw = float(wrap_angle(gyrocompass_yaw(f, w, roll, pitch)))
            dur = max(self.duration, 1e-9)
            # Noise of the mean: N / sqrt(T) == std / sqrt(n) for white noise.
            dens = self.gyro_noise_density or float(np.max(w_std)) * math.sqrt(dur / self.n)
            yaw_sigma = expected_heading_sigma(self.gyro_bias_sigma, dens, dur, lat,
                                               max(roll_sigma, pitch_sigma))
        return StaticAlignment(roll=roll, pitch=pitch, yaw=yaw, roll_sigma=roll_sigma,
                               pitch_sigma=pitch_sigma, yaw_sigma=yaw_sigma, f_mean_b=f,
                               omega_mean_b=w, accel_std=f_std, gyro_std=w_std,
                               duration=self.duration, n_samples=self.n)


# Alias so `StaticAligner.solution` can keep a parameter called ``gyrocompass``.
gyrocompass_yaw = gyrocompass
