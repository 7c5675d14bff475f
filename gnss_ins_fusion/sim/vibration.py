"""
Band-limited vibration of a vehicle: an IMU's noise in motion is not its datasheet noise.

Engine, drivetrain and road excite the mounting in a band of some tens of Hz; an IMU sampled
at 100-200 Hz sees it as extra, nearly white noise of several times the static figure (the
issue's real cars: accelerometer std 0.04-0.15 m/s^2 at rest with the engine idling).  The
model: unit-variance Gaussian noise, band-passed (Butterworth, ``order``, ``band_hz``, upper
edge kept below 0.45 of the sample rate), scaled per axis by

    std(t) = w_axis * min(idle + per_speed * speed(t), max)

for the accelerometers [m/s^2] and, with their own figures, for the gyros [rad/s].
``w_axis`` weighs the forward, right and down axes (the vertical shakes most).  Band-passed
noise averages out over a sample interval's neighbours: its integral (velocity, angle) stays
small, so the truth is unchanged and the added signal is pure measurement error.

Band-passed noise has no power at low frequency, so on its own it hardly moves a filter's
velocity: it fools static detectors and levelling.  What real IMUs also show in motion is a
broadband rise of the white noise (rectified vibration, sculling and coning left over by the
sensor's own filters): the issue's rover needed 3-5x its static figure.  ``white_gain``
models it: extra white noise so that the total white noise is the IMU's own (``white_sigmas``,
per sample) times min(1 + white_gain_per_speed * speed, white_gain_max).
"""

import dataclasses

import numpy as np
from scipy.signal import butter, sosfilt


@dataclasses.dataclass(frozen=True)
class Vibration:
    """
    Vibration levels (standard deviations per axis before ``axis_weights``).

    band_hz          (low, high) pass band [Hz]
    accel_idle       accelerometer std at rest (engine idling; 0: engine off) [m/s^2]
    accel_per_speed  added std per unit speed [m/s^2 per m/s]
    accel_max        std ceiling [m/s^2]
    gyro_idle, gyro_per_speed, gyro_max   the same for the gyros [rad/s, rad/s per m/s]
    axis_weights     (forward, right, down) weights [-]
    order            Butterworth order of the band-pass
    white_gain_per_speed, white_gain_max   broadband white-noise gain over the IMU's own
                     [1 per m/s, -] (module docstring; 0: none)
    """

    band_hz: tuple = (10.0, 40.0)
    accel_idle: float = 0.0
    accel_per_speed: float = 0.015
    accel_max: float = 0.3
    gyro_idle: float = 0.0
    gyro_per_speed: float = 0.0005
    gyro_max: float = 0.01
    axis_weights: tuple = (0.6, 0.8, 1.0)
    order: int = 4
    white_gain_per_speed: float = 0.0
    white_gain_max: float = 1.0

    def replace(self, **changes):
        """Return a copy with some fields changed."""
        return dataclasses.replace(self, **changes)

    def accel_std(self, speed):
        """Vertical-axis accelerometer std at ``speed`` [m/s] (array or float) [m/s^2]."""
        return np.minimum(self.accel_idle + self.accel_per_speed * np.abs(speed),
                          self.accel_max)

    def gyro_std(self, speed):
        """Vertical-axis gyro std at ``speed`` [m/s] [rad/s]."""
        return np.minimum(self.gyro_idle + self.gyro_per_speed * np.abs(speed), self.gyro_max)

    def white_gain(self, speed):
        """Total white noise over the IMU's own at ``speed`` [m/s] (at least 1)."""
        return np.maximum(np.minimum(1.0 + self.white_gain_per_speed * np.abs(speed),
                                     self.white_gain_max), 1.0)


def band_noise(rng, n, rate, band_hz, order=4):
    """
    Unit-variance band-passed Gaussian noise (n, 3) at ``rate`` [Hz].

    Filtered white noise, 1 s of filter warm-up dropped, each axis scaled to unit std.
    """
    lo, hi = band_hz
    hi = min(hi, 0.45 * rate)
    if not 0.0 < lo < hi:
        raise ValueError(f'vibration band {band_hz} does not fit a {rate:.0f} Hz IMU')
    sos = butter(order, [lo, hi], btype='bandpass', fs=rate, output='sos')
    warm = int(rate)
    x = sosfilt(sos, rng.standard_normal((n + warm, 3)), axis=0)[warm:]
    return x / x.std(axis=0)


def vibration_samples(t, speed, vib, rng, white_sigmas=(0.0, 0.0)):
    """
    Vibration (gyro (N,3) [rad/s], accel (N,3) [m/s^2]) at the IMU times ``t`` (N,).

    ``speed`` (N,) [m/s] sets the level (`Vibration`); ``rng`` a numpy Generator;
    ``white_sigmas`` (gyro [rad/s], accel [m/s^2]) the IMU's own per-sample white noise, which
    the broadband part multiplies (extra sigma = sigma sqrt(gain^2 - 1)).
    """
    t = np.asarray(t, dtype=float)
    speed = np.asarray(speed, dtype=float)
    rate = 1.0 / float(np.median(np.diff(t)))
    w = np.asarray(vib.axis_weights, dtype=float)
    accel = band_noise(rng, len(t), rate, vib.band_hz, vib.order)
    gyro = band_noise(rng, len(t), rate, vib.band_hz, vib.order)
    accel *= vib.accel_std(speed)[:, None] * w
    gyro *= vib.gyro_std(speed)[:, None] * w
    extra = np.sqrt(vib.white_gain(speed) ** 2 - 1.0)[:, None]
    white = rng.standard_normal((2, len(t), 3))
    gyro += white_sigmas[0] * extra * white[0]
    accel += white_sigmas[1] * extra * white[1]
    return gyro, accel
