"""
Static alignment window: the start-up status and the static-data aligner.

`StaticAligner` accumulates static IMU samples, detects motion, and levels (and optionally
gyrocompasses, `levelling`) from the window mean; the heading of a moving vehicle is in
`course`.

Gyro bias: the mean static rate is Earth rate plus bias.  Without an independent heading the
horizontal bias cannot be separated from the horizontal Earth rate (gyrocompassing uses exactly
that component to find yaw, so a horizontal bias appears as a heading error of
b / (Omega cos L)).  Only once yaw is known from elsewhere does `StaticAlignment.gyro_bias`
give a full bias guess.
"""

import dataclasses
import enum
import math

from gnss_ins_fusion.core.init import levelling
from gnss_ins_fusion.core.nav import earth
from gnss_ins_fusion.core.nav.attitude import euler_to_mat, euler_to_quat, wrap_angle
import numpy as np

_SQRT = math.sqrt


class AlignmentStatus(enum.Enum):
    """Alignment state machine of an INS start-up."""

    WAITING = 'waiting'        # no data, or not enough since the last (re)start
    ALIGNING = 'aligning'      # accumulating static data, or waiting for motion (heading)
    HEADING_FREE = 'heading-free'  # position and velocity output, heading not observable yet
    NAVIGATING = 'navigating'  # attitude initialised: the filter may run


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
        """
        Gyro bias guess [rad/s]: mean rate minus C_n^b omega_ie_n.

        Only meaningful for a ``yaw`` independent of this data (velocity, dual antenna,
        magnetometer); with the gyrocompass yaw the horizontal part is zero by construction.
        """
        mat_nb = euler_to_mat(self.roll, self.pitch, yaw)
        return self.omega_mean_b - mat_nb.T @ earth.earth_rate_ned(lat)


class StaticAligner:
    """
    Accumulates static IMU samples with running sums and detects motion.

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
        """Tell whether ``min_duration_s`` of static data has been accumulated."""
        return self.n >= self.min_samples and self.duration >= self.min_duration_s

    @property
    def status(self):
        """Return WAITING (too few samples), ALIGNING (accumulating) or NAVIGATING (complete)."""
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

    def interrupt(self, reason='motion'):
        """Motion found by an outside detector: freeze a complete window, else empty it."""
        if self.frozen or self.n == 0:
            return
        if self.ready:
            self.frozen = True
        else:
            if self.n >= self.min_samples:
                self.n_restarts += 1
                self.last_restart_reason = reason
            self.reset()

    def _motion(self, x):
        """Reason string if sample x (with the current window) indicates motion, else None."""
        n = self.n
        if n < self.min_samples:
            return None
        # `_mean` and `_std` written out (the same expressions): this runs at every sample
        spike, la, lg = self.spike_factor, self.max_accel_std, self.max_gyro_std
        sa, sg = spike * la, spike * lg
        several = n >= 2
        for xk, x0k, sk, s2k, lim, spike_lim in zip(x, self._x0, self._s, self._s2,
                                                    (la, la, la, lg, lg, lg),
                                                    (sa, sa, sa, sg, sg, sg)):
            if abs(xk - (x0k + sk / n)) > spike_lim:
                return 'spike'
            var = (s2k - sk * sk / n) / (n - 1) if several else 0.0
            if (_SQRT(var) if var > 0.0 else 0.0) > lim:
                return 'std'
        return None

    def add(self, t, f_b, omega_b):
        """
        Add one IMU sample.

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
        # the sums of (x - x0) and (x - x0)^2, unrolled (per sample)
        x0, s1, s2 = self._x0, self._s, self._s2
        d0, d1, d2 = x[0] - x0[0], x[1] - x0[1], x[2] - x0[2]
        d3, d4, d5 = x[3] - x0[3], x[4] - x0[4], x[5] - x0[5]
        s1[0] += d0
        s1[1] += d1
        s1[2] += d2
        s1[3] += d3
        s1[4] += d4
        s1[5] += d5
        s2[0] += d0 * d0
        s2[1] += d1 * d1
        s2[2] += d2 * d2
        s2[3] += d3 * d3
        s2[4] += d4 * d4
        s2[5] += d5 * d5
        return self.status

    def solution(self, lat=None, gyrocompass=False):
        """
        Alignment from the current window, or ``None`` with fewer than ``min_samples``.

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
        roll, pitch = levelling.level_from_specific_force(f)
        g = float(np.linalg.norm(f))
        roll_sigma = math.sqrt(self.accel_bias_sigma ** 2 + f_std[1] ** 2 / self.n) / g
        pitch_sigma = math.sqrt(self.accel_bias_sigma ** 2 + f_std[0] ** 2 / self.n) / g
        yaw = yaw_sigma = None
        if gyrocompass:
            if lat is None:
                raise ValueError('gyrocompass needs the latitude')
            yaw = float(wrap_angle(levelling.gyrocompass(f, w, roll, pitch)))
            dur = max(self.duration, 1e-9)
            # Noise of the mean: N / sqrt(T) == std / sqrt(n) for white noise.
            dens = self.gyro_noise_density or float(np.max(w_std)) * math.sqrt(dur / self.n)
            yaw_sigma = levelling.expected_heading_sigma(
                self.gyro_bias_sigma, dens, dur, lat, max(roll_sigma, pitch_sigma))
        return StaticAlignment(roll=roll, pitch=pitch, yaw=yaw, roll_sigma=roll_sigma,
                               pitch_sigma=pitch_sigma, yaw_sigma=yaw_sigma, f_mean_b=f,
                               omega_mean_b=w, accel_std=f_std, gyro_std=w_std,
                               duration=self.duration, n_samples=self.n)
