"""
The registry's sensor and GNSS-model keys: imu, states, GNSS arm and mode, tight, integrity.

Declarations only; `gnss_ins_fusion.core.params` assembles the registry and says which
programs read them.
"""

import math

from gnss_ins_fusion.core.nav.imu_grades import PRESETS
from gnss_ins_fusion.core.param_spec import ParamSpec

_SYSTEM_SETS = ('G', 'E', 'C', 'GE', 'GC', 'GJ', 'EC', 'GEC', 'GEJ', 'GCJ', 'GECJ')

SENSOR_SPECS = [
    ParamSpec('imu.grade', 'industrial', '-', 'IMU grade preset for noise and initial biases',
              choices=tuple(k for k in PRESETS)),
    ParamSpec('imu.arw', None, 'deg/sqrt(h)', 'gyro angle random walk (None: preset)', 0, 100),
    ParamSpec('imu.vrw', None, 'm/s/sqrt(h)', 'accel velocity random walk (None: preset)', 0, 100),
    ParamSpec('imu.gyro_bias_instability', None, 'deg/h',
              'gyro bias Gauss-Markov sigma (None: preset)', 0, 1e5),
    ParamSpec('imu.gyro_bias_corr_time', None, 's',
              'gyro bias correlation time, inf = random constant (None: preset)', 1e-3, math.inf),
    ParamSpec('imu.gyro_bias_turn_on', None, 'deg/h',
              'initial gyro bias sigma (None: preset)', 0, 1e6),
    ParamSpec('imu.accel_bias_instability', None, 'mg',
              'accel bias Gauss-Markov sigma (None: preset)', 0, 1e3),
    ParamSpec('imu.accel_bias_corr_time', None, 's',
              'accel bias correlation time (None: preset)', 1e-3, math.inf),
    ParamSpec('imu.accel_bias_turn_on', None, 'mg', 'initial accel bias sigma (None: preset)',
              0, 1e4),
    ParamSpec('imu.gyro_scale_factor', None, 'ppm', 'gyro scale-factor sigma (None: preset)',
              0, 1e6),
    ParamSpec('imu.accel_scale_factor', None, 'ppm', 'accel scale-factor sigma (None: preset)',
              0, 1e6),
    ParamSpec('imu.gyro_range', None, 'deg/s',
              'gyro measurement range: a sample at it on any axis is saturated (flagged, '
              'its unknown excess added to the attitude covariance); None: unknown, then a '
              'value repeated exactly above 3 rad/s is taken as the rail', 1, 1e5),
    ParamSpec('imu.accel_range', None, 'g',
              'accelerometer measurement range (saturation, as imu.gyro_range; None: a value '
              'repeated exactly above 2 g is taken as the rail)', 0.1, 1e4),
    ParamSpec('states.scale_factors', None, 'bool',
              'estimate gyro and accel scale factors (true or false; unset: on when the gyro '
              'scale-factor sigma, imu.gyro_scale_factor or the grade preset, is at least '
              '1000 ppm: the consumer grade, whose 3000 ppm leave 0.3 deg of heading error '
              'after a 120 deg turn)', value_type='bool'),
    ParamSpec('states.lever_arm', False, 'bool', 'estimate the GNSS antenna lever arm'),
    ParamSpec('states.clock', False, 'bool', 'receiver clock bias and drift states'),
    ParamSpec('gnss.lever_arm', [0.0, 0.0, 0.0], 'm',
              'GNSS antenna position relative to the IMU, measured in the vehicle frame (FRD, '
              'after input.imu_mount_rpy_deg): turned into the IMU axes by the mounting '
              'estimate (states.lever_arm: in the IMU axes)', -100, 100, length=3),
    ParamSpec('gnss.lever_arm_sigma', 0.1, 'm', 'initial lever-arm sigma (lever-arm states)',
              0, 10),
    ParamSpec('gnss.mode', 'loose', '-',
              'loose: position/velocity fixes; tight: pseudoranges and rates (adds the '
              'receiver clock states)', choices=('loose', 'tight')),
    ParamSpec('tight.systems', 'G', '-',
              'GNSS systems used in tight mode; the first is the clock reference, each other '
              'one gets an inter-system-bias state', choices=_SYSTEM_SETS),
    ParamSpec('tight.elevation_mask_deg', 10.0, 'deg', 'satellites below are not used', 0, 60),
    ParamSpec('tight.code_sigma_zenith', 1.0, 'm',
              'pseudorange sigma at zenith where the table gives none (grows as 1/sin el)',
              0.01, 100),
    ParamSpec('tight.rate_sigma_zenith', 0.1, 'm/s',
              'pseudorange-rate sigma at zenith where the table gives none', 1e-3, 10),
    ParamSpec('tight.use_rate', True, 'bool', 'use the pseudorange rates (Doppler)'),
    ParamSpec('tight.iono_model_error', 0.5, '-',
              'ionosphere model error as a fraction of the modelled delay (1 sigma; Klobuchar '
              'removes about half)', 0, 2),
    ParamSpec('tight.tropo_model_error', 0.3, 'm',
              'troposphere model error, scaled by 1/(sin el + 0.1) (1 sigma)', 0, 10),
    ParamSpec('tight.error_correlation_time', 120.0, 's',
              'correlation time of the atmosphere model errors: their variance is inflated '
              'by (1 + phi)/(1 - phi), phi = exp(-epoch_interval / this) (0: white)', 0, 3600),
    ParamSpec('tight.code_slow_share', 0.5, '-',
              'share of the code noise variance that varies slowly (multipath) rather than '
              'white: the integrity tests expect the filter to follow it (0: all white)', 0, 1),
    ParamSpec('tight.epoch_interval', 1.0, 's', 'the receiver measurement interval', 0.01, 60),
    ParamSpec('tight.clock_jump_m', 1000.0, 'm',
              'a common pseudorange offset above this is a receiver clock jump, absorbed '
              'into the clock state (0: never)', 0, 1e9),
    ParamSpec('integrity.enable', False, 'bool',
              'screen raw GNSS epochs in the engine: chi-square test, exclusion, windowed '
              'ramp test, protection levels (gnss.mode tight)'),
    ParamSpec('integrity.p_fa', 1e-5, '-', 'false-alarm probability per epoch', 1e-12, 0.1),
    ParamSpec('integrity.p_md', 1e-3, '-', 'missed-detection probability (protection levels)',
              1e-12, 0.5),
    ParamSpec('integrity.integrity_risk', 1e-7, '-',
              'fault-free share of the integrity risk (protection levels)', 1e-15, 0.1),
    ParamSpec('integrity.max_exclusions', 1, '-', 'satellites excluded per epoch at most',
              0, 10),
    ParamSpec('integrity.ramp_window_short', 30.0, 's',
              'short window of the slow-ramp test (AIME-style windowed mean of each '
              "satellite's normalised innovations; 0: off)", 0, 3600),
    ParamSpec('integrity.ramp_window_long', 60.0, 's',
              'long window of the slow-ramp test (0: off)', 0, 3600),
    ParamSpec('integrity.ramp_p_fa', 1e-5, '-',
              'false-alarm probability of each windowed ramp test', 1e-12, 0.1),
    ParamSpec('integrity.ramp_correlation_time', 30.0, 's',
              'correlation time of the slowly varying share of the normalised innovations '
              "(multipath, atmosphere model errors), for the variance of the ramp test's "
              'windowed mean; 0 treats them as white, which makes the test false-alarm', 0,
              3600),
    ParamSpec('integrity.ramp_correlated_share', 0.5, '-',
              "share of the normalised innovations' variance that is correlated (their "
              'autocorrelation at one epoch); measure both on fault-free data (on the '
              'simulator: 0.47 at 1 s, 0.24 at 20 s)', 0, 1),
    ParamSpec('integrity.max_rejection_time', 10.0, 's',
              'when every GNSS epoch has been rejected whole (failed fixes, or raw epochs '
              'exclusion could not repair) for this long, the next is passed on with an alert: '
              'the INS prediction is then the likelier fault (0: never)', 0, 86400),
    ParamSpec('integrity.hal', 40.0, 'm', 'horizontal alert limit', 0.1, 1e4),
    ParamSpec('integrity.val', 50.0, 'm', 'vertical alert limit', 0.1, 1e4),
    ParamSpec('integrity.max_speed', 70.0, 'm/s',
              'NavSatFix jump test without an INS prediction: a step between two fixes '
              'longer than this speed allows is a jump', 0.1, 1e4),
    ParamSpec('clock.h0', 2e-19, '-',
              'receiver oscillator Allan coefficient h_0 (white frequency noise; TCXO 2e-19)',
              0, 1e-15),
    ParamSpec('clock.h_2', 2e-20, '-',
              'receiver oscillator Allan coefficient h_-2 (random-walk frequency; TCXO 2e-20)',
              0, 1e-15),
]
