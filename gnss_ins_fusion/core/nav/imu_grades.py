"""
IMU error specifications in datasheet units, with presets by grade.

One ``ImuSpec`` describes an IMU the way a datasheet does.  The simulator draws the true sensor
errors from it, and the filter derives its process noise and initial bias uncertainty from it
(through `gnss_ins_fusion.core.nav.units`), so both sides always agree on what a grade means.

Bias model (both sensors): b(t) = b_turn_on + b_gm(t), where b_turn_on is a random constant
drawn once per run with standard deviation ``*_bias_turn_on`` and b_gm is a first-order
Gauss-Markov process with steady-state standard deviation ``*_bias_instability`` and
correlation time ``*_bias_corr_time``:  db/dt = -b/tau + w,  E[w w] = 2 sigma^2 / tau
[Groves Sec. 4.4.2; Brown & Hwang Sec. 2.9].  ``corr_time = inf`` makes b_gm a random constant.
Note: the datasheet's "bias instability" (the Allan minimum) is used directly as the GM sigma.
"""

import dataclasses
import math


@dataclasses.dataclass(frozen=True)
class ImuSpec:
    """Datasheet-style IMU error parameters. Units are in each field's comment."""

    name: str
    arw: float                      # gyro angle random walk [deg/sqrt(h)]
    vrw: float                      # accelerometer velocity random walk [m/s/sqrt(h)]
    gyro_bias_instability: float    # gyro Gauss-Markov bias sigma [deg/h]
    gyro_bias_corr_time: float      # gyro bias correlation time [s] (inf: random constant)
    gyro_bias_turn_on: float        # gyro turn-on bias sigma [deg/h]
    accel_bias_instability: float   # accelerometer Gauss-Markov bias sigma [mg]
    accel_bias_corr_time: float     # accelerometer bias correlation time [s]
    accel_bias_turn_on: float       # accelerometer turn-on bias sigma [mg]
    gyro_scale_factor: float        # gyro scale-factor error sigma [ppm]
    accel_scale_factor: float       # accelerometer scale-factor error sigma [ppm]
    scale_factor_corr_time: float   # scale-factor correlation time [s] (inf: constant)
    misalignment: float             # axis non-orthogonality sigma [mrad] (simulator only)
    gyro_quantization: float        # gyro rate LSB [deg/s] (0: none; simulator only)
    accel_quantization: float       # accelerometer LSB [m/s^2] (0: none; simulator only)

    def replace(self, **changes):
        """Return a copy with some fields changed."""
        return dataclasses.replace(self, **changes)


INF = math.inf

PRESETS = {
    # Smartphone / hobby MEMS (BMI088, ICM-42688 class).
    'consumer': ImuSpec(
        name='consumer', arw=0.3, vrw=0.1,
        gyro_bias_instability=10.0, gyro_bias_corr_time=300.0, gyro_bias_turn_on=200.0,
        accel_bias_instability=0.2, accel_bias_corr_time=300.0, accel_bias_turn_on=10.0,
        gyro_scale_factor=3000.0, accel_scale_factor=3000.0, scale_factor_corr_time=INF,
        misalignment=1.0, gyro_quantization=0.0, accel_quantization=0.0),
    # Industrial MEMS (ADIS16465 class).
    'industrial': ImuSpec(
        name='industrial', arw=0.15, vrw=0.03,
        gyro_bias_instability=2.0, gyro_bias_corr_time=1000.0, gyro_bias_turn_on=30.0,
        accel_bias_instability=0.01, accel_bias_corr_time=1000.0, accel_bias_turn_on=2.0,
        gyro_scale_factor=500.0, accel_scale_factor=500.0, scale_factor_corr_time=INF,
        misalignment=0.2, gyro_quantization=0.0, accel_quantization=0.0),
    # Tactical grade (FOG / high-end MEMS, HG1700 class).
    'tactical': ImuSpec(
        name='tactical', arw=0.05, vrw=0.02,
        gyro_bias_instability=0.5, gyro_bias_corr_time=3600.0, gyro_bias_turn_on=1.0,
        accel_bias_instability=0.05, accel_bias_corr_time=3600.0, accel_bias_turn_on=1.0,
        gyro_scale_factor=150.0, accel_scale_factor=300.0, scale_factor_corr_time=INF,
        misalignment=0.05, gyro_quantization=0.0, accel_quantization=0.0),
    # Navigation grade (RLG / high-end FOG).
    'navigation': ImuSpec(
        name='navigation', arw=0.002, vrw=0.002,
        gyro_bias_instability=0.005, gyro_bias_corr_time=INF, gyro_bias_turn_on=0.01,
        accel_bias_instability=0.01, accel_bias_corr_time=INF, accel_bias_turn_on=0.025,
        gyro_scale_factor=5.0, accel_scale_factor=50.0, scale_factor_corr_time=INF,
        misalignment=0.01, gyro_quantization=0.0, accel_quantization=0.0),
    # Error-free IMU (numerical tests only).
    'perfect': ImuSpec(
        name='perfect', arw=0.0, vrw=0.0,
        gyro_bias_instability=0.0, gyro_bias_corr_time=INF, gyro_bias_turn_on=0.0,
        accel_bias_instability=0.0, accel_bias_corr_time=INF, accel_bias_turn_on=0.0,
        gyro_scale_factor=0.0, accel_scale_factor=0.0, scale_factor_corr_time=INF,
        misalignment=0.0, gyro_quantization=0.0, accel_quantization=0.0),
}


def preset(name):
    """Return the ``ImuSpec`` preset called ``name``; a clear ValueError for an unknown one."""
    try:
        return PRESETS[name]
    except KeyError:
        raise ValueError(
            f'unknown IMU grade {name!r}; choose one of {sorted(PRESETS)}') from None
