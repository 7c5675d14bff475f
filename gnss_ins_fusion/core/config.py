"""Engine parameters: each declared once (default, unit, range, description) and one function
that maps a flat parameter dictionary into the frozen `EngineConfig`.

Keys are dotted (``imu.grade``); the ROS node declares exactly these, and
``config/fusion.yaml`` documents them.  A value of ``None`` for an IMU noise key means "take it
from the grade preset".
"""

import dataclasses
import math

import numpy as np

from gnss_ins_fusion.core.nav import units
from gnss_ins_fusion.core.aiding.gnss_raw import RawSettings
from gnss_ins_fusion.core.filter.ekf import UpdatePolicy
from gnss_ins_fusion.core.filter.error_model import ProcessNoise
from gnss_ins_fusion.core.gnss.clock import clock_psd
from gnss_ins_fusion.core.nav.imu_grades import PRESETS, preset
from gnss_ins_fusion.core.integrity.monitor import MonitorConfig


@dataclasses.dataclass(frozen=True)
class ParamSpec:
    """One parameter: name, default, unit, allowed range or choices, description."""

    name: str
    default: object
    unit: str
    description: str
    lo: float = None
    hi: float = None
    choices: tuple = None


_KINDS = ('gnss_pos', 'gnss_vel', 'gnss_raw', 'nhc', 'zupt', 'zaru', 'odom', 'attitude',
          'heading')
_SYSTEM_SETS = ('G', 'E', 'C', 'GE', 'GC', 'GJ', 'EC', 'GEC', 'GEJ', 'GCJ', 'GECJ')
_ROBUST = ('none', 'huber', 'igg3')

PARAMS = [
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
    ParamSpec('states.scale_factors', False, 'bool', 'estimate gyro and accel scale factors'),
    ParamSpec('states.lever_arm', False, 'bool', 'estimate the GNSS antenna lever arm'),
    ParamSpec('states.clock', False, 'bool', 'receiver clock bias and drift states'),
    ParamSpec('gnss.lever_arm', [0.0, 0.0, 0.0], 'm',
              'GNSS antenna position in the IMU body frame, FRD'),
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
              '(multipath, atmosphere model errors), for the variance of the ramp test\'s '
              'windowed mean; 0 treats them as white, which makes the test false-alarm', 0,
              3600),
    ParamSpec('integrity.ramp_correlated_share', 0.5, '-',
              'share of the normalised innovations\' variance that is correlated (their '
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
    ParamSpec('filter.cov_interval', 0.1, 's',
              'covariance propagation interval (accumulated transition matrix)', 1e-4, 1.0),
    ParamSpec('filter.max_delay', 1.0, 's',
              'latest arrival of a measurement still applied at its own time', 0, 10),
    ParamSpec('filter.imu_gap_warn', 0.05, 's',
              'IMU intervals longer than this are counted as gaps (imu_gap) and reported; '
              'set it above your IMU\'s own sample interval', 1e-3, 60),
    ParamSpec('filter.max_imu_gap', 0.5, 's',
              'IMU gap beyond which the interval is bridged with the last rates (counted)',
              1e-3, 60),
    ParamSpec('filter.imu_max_rate', 35.0, 'rad/s',
              'IMU samples with a larger angular rate are rejected as corrupt (2000 deg/s)',
              0.1, 1e4),
    ParamSpec('filter.imu_max_accel', 1600.0, 'm/s^2',
              'IMU samples with a larger specific force are rejected as corrupt (163 g)',
              1.0, 1e6),
    ParamSpec('filter.imu_gap_reset', 5.0, 's',
              'IMU gap beyond which the engine resets and aligns again', 1e-3, 3600),
    ParamSpec('filter.time_jump_reset', 1.0, 's',
              'IMU stamps going back by more than this reset the engine (a restarted clock); '
              'smaller steps back are rejected as out of order', 1e-3, 1e6),
    ParamSpec('filter.nis_window', 10, '-',
              'window of accepted position fixes whose mean NIS tests the filter for '
              'overconfidence; above its chi-square bound the covariance is inflated (0: off)',
              0, 1000),
    ParamSpec('filter.reset_after_rejections', 10, '-',
              'after this many consecutive rejected position fixes the position is reset to '
              'the fix (raw epochs: their single-point solution); if the rejections go on for '
              'as many again, the engine aligns again (0: never)', 0, 1000),
    ParamSpec('filter.max_lead', 2.0, 's',
              'measurements stamped further ahead of the latest IMU sample are rejected (a '
              'wrong clock), not queued', 0.01, 3600),
    ParamSpec('filter.max_speed', 1000.0, 'm/s',
              'a navigation state faster than this is not physical: the engine aligns again',
              1.0, 1e5),
    ParamSpec('init.static_duration', 5.0, 's', 'static data needed for levelling', 0.1, 600),
    ParamSpec('init.min_speed', 3.0, 'm/s', 'speed for heading from GNSS velocity', 0.1, 100),
    ParamSpec('init.heading_deg', None, 'deg',
              'known initial heading, clockwise from true north (None: unknown)', -360, 360),
    ParamSpec('init.heading_sigma_deg', 3.0, 'deg',
              'sigma of a heading from GNSS velocity or from init.heading_deg', 0.01, 180),
    ParamSpec('init.max_heading_sigma_deg', 10.0, 'deg',
              'start from a GNSS course only when its sigma is below this', 0.1, 90),
    ParamSpec('init.gyrocompass', 'auto', '-',
              'heading by gyrocompassing: auto uses it when the grade allows', choices=(
                  'auto', 'on', 'off')),
    ParamSpec('init.gyrocompass_max_sigma_deg', 2.0, 'deg',
              'auto gyrocompassing only if its expected heading sigma is below this', 0, 90),
    ParamSpec('init.tilt_sigma_deg', 3.0, 'deg', 'roll/pitch sigma without static levelling',
              0.01, 90),
    ParamSpec('nhc.enable', False, 'bool', 'non-holonomic constraint (ground vehicles)'),
    ParamSpec('nhc.sigma_lateral', 0.1, 'm/s', 'NHC lateral velocity sigma', 1e-4, 10),
    ParamSpec('nhc.sigma_vertical', 0.1, 'm/s', 'NHC vertical velocity sigma', 1e-4, 10),
    ParamSpec('nhc.interval', 0.1, 's', 'NHC update interval', 1e-3, 10),
    ParamSpec('nhc.lever_arm', [0.0, 0.0, 0.0], 'm', 'NHC contact point in the body frame, FRD'),
    ParamSpec('odom.sigma_speed', None, 'm/s',
              'wheel-odometry speed sigma; unset: from the message twist covariance', 1e-4, 10),
    ParamSpec('odom.sigma_speed_rel', 0.02, '-',
              'speed sigma proportional to the speed (wheel slip, radius error), added in '
              'quadrature: message covariances rarely carry it', 0.0, 1.0),
    ParamSpec('odom.use_yaw_rate', True, 'bool',
              'use the odometry yaw rate (off for skid-steer robots, whose yaw rate slips)'),
    ParamSpec('odom.lever_arm', [0.0, 0.0, 0.0], 'm',
              'wheel (axle-centre) point the odometry speed refers to, body frame FRD'),
    ParamSpec('ahrs.enable', False, 'bool',
              'use the orientation in sensor_msgs/Imu when its covariance says it is valid'),
    ParamSpec('ahrs.heading_only', True, 'bool', 'use only the AHRS yaw (roll/pitch ignored)'),
    ParamSpec('ahrs.declination_deg', 0.0, 'deg',
              'magnetic declination, positive east (true = magnetic + declination)', -180, 180),
    ParamSpec('ahrs.yaw_offset_deg', 0.0, 'deg', 'extra AHRS yaw offset, added like the '
              'declination', -180, 180),
    ParamSpec('ahrs.max_sigma_deg', 10.0, 'deg',
              'ignore the AHRS orientation when its sigma exceeds this', 0.001, 180),
    ParamSpec('zupt.enable', False, 'bool', 'zero-velocity and zero-rate updates when static'),
    ParamSpec('zupt.sigma_velocity', 0.01, 'm/s', 'ZUPT velocity sigma', 1e-5, 1),
    ParamSpec('zupt.sigma_rate', 1e-3, 'rad/s', 'ZARU angular-rate sigma', 1e-7, 1),
    ParamSpec('zupt.interval', 0.2, 's', 'ZUPT/ZARU update interval while static', 1e-3, 10),
    ParamSpec('zupt.max_speed', 0.5, 'm/s',
              'ZUPT only while the estimated speed is below this', 0.01, 10),
    ParamSpec('zupt.accel_tol', 0.05, 'm/s^2',
              'ZUPT only while the compensated IMU senses less acceleration than this', 1e-3, 10),
    ParamSpec('zupt.window', 0.5, 's', 'stationary detector window', 0.02, 10),
    ParamSpec('zupt.accel_std', 0.05, 'm/s^2', 'detector accel-magnitude std threshold',
              1e-4, 10),
    ParamSpec('zupt.gyro_std', 0.005, 'rad/s', 'detector gyro-magnitude std threshold',
              1e-6, 10),
] + [
    spec for k in _KINDS for spec in (
        ParamSpec(f'gate.{k}.p_false_alarm', 1e-3 if k.startswith('gnss') else 1e-4, '-',
                  f'{k}: chi-square gate false-alarm probability (0: no gate)', 0, 0.5),
        ParamSpec(f'gate.{k}.robust', 'none', '-',
                  f'{k}: robust weighting instead of hard rejection', choices=_ROBUST))
]

PARAM_BY_NAME = {p.name: p for p in PARAMS}


@dataclasses.dataclass(frozen=True)
class EngineConfig:
    """Everything the engine needs, in SI (built by `engine_config`)."""

    imu_spec: object
    noise: ProcessNoise
    gyro_bias_sigma0: float          # [rad/s]
    accel_bias_sigma0: float         # [m/s^2]
    scale_factors: bool = False
    lever_arm_states: bool = False
    clock_states: bool = False
    gnss_mode: str = 'loose'
    raw: object = None               # aiding_gnss_raw.RawSettings (tight mode)
    n_isb: int = 0
    clock_jump_m: float = 1000.0
    integrity: object = None         # integrity_monitor.MonitorConfig, or None (off)
    monitor: object = None           # the same settings, also when off (integrity_monitor)
    lever_arm: tuple = (0.0, 0.0, 0.0)
    lever_arm_sigma: float = 0.1
    cov_interval: float = 0.1
    max_delay: float = 1.0
    imu_gap_warn: float = 0.05
    max_imu_gap: float = 0.5
    imu_gap_reset: float = 5.0
    imu_max_rate: float = 35.0
    imu_max_accel: float = 1600.0
    time_jump_reset: float = 1.0
    reset_after_rejections: int = 10
    nis_window: int = 10
    max_lead: float = 2.0
    max_speed: float = 1000.0
    gyro_range: float = None         # [rad/s] or None (unknown)
    accel_range: float = None        # [m/s^2] or None (unknown)
    static_duration: float = 5.0
    min_speed: float = 3.0
    heading: float = None            # [rad] or None
    heading_sigma: float = math.radians(3.0)
    max_heading_sigma: float = math.radians(10.0)
    gyrocompass: str = 'auto'
    gyrocompass_max_sigma: float = math.radians(2.0)
    tilt_sigma: float = math.radians(3.0)
    nhc_enable: bool = False
    nhc_sigma: tuple = (0.1, 0.1)
    nhc_interval: float = 0.1
    nhc_lever_arm: tuple = (0.0, 0.0, 0.0)
    odom_sigma_speed: float = None
    odom_sigma_speed_rel: float = 0.02
    odom_use_yaw_rate: bool = True
    odom_lever_arm: tuple = (0.0, 0.0, 0.0)
    ahrs_enable: bool = False
    ahrs_heading_only: bool = True
    ahrs_declination: float = 0.0
    ahrs_yaw_offset: float = 0.0
    ahrs_max_sigma: float = math.radians(10.0)
    zupt_enable: bool = False
    zupt_sigma_velocity: float = 0.01
    zupt_sigma_rate: float = 1e-3
    zupt_interval: float = 0.2
    zupt_window: float = 0.5
    zupt_max_speed: float = 0.5
    zupt_accel_tol: float = 0.05
    zupt_accel_std: float = 0.05
    zupt_gyro_std: float = 0.005
    policies: dict = dataclasses.field(default_factory=dict)

    def policy(self, kind):
        """The `UpdatePolicy` for a measurement kind (defaults for an unknown kind)."""
        return self.policies.get(kind, UpdatePolicy())


def defaults():
    """Flat dictionary of every parameter's default."""
    return {p.name: p.default for p in PARAMS}


def validate(params):
    """Check values against their declarations; returns (merged dict, unknown keys).

    Raises ValueError with one clear line per bad value.
    """
    merged = defaults()
    unknown = sorted(k for k in params if k not in PARAM_BY_NAME)
    errors = []
    for key, value in params.items():
        spec = PARAM_BY_NAME.get(key)
        if spec is None:
            continue
        if value is None:
            merged[key] = None
            continue
        if spec.choices is not None:
            if value not in spec.choices:
                errors.append(f'{key}={value!r}: must be one of {list(spec.choices)}')
        elif isinstance(spec.default, bool):
            if not isinstance(value, bool):
                errors.append(f'{key}={value!r}: must be true or false')
        elif isinstance(spec.default, int) and not isinstance(value, bool) and (
                not isinstance(value, (int, float)) or float(value) != int(value)
                or not spec.lo <= value <= spec.hi):
            errors.append(f'{key}={value!r}: must be a whole number in [{spec.lo}, {spec.hi}]')
        elif isinstance(spec.default, list):
            arr = np.asarray(value, dtype=float) if _is_vec3(value) else None
            if arr is None or not np.all(np.isfinite(arr)):
                errors.append(f'{key}={value!r}: must be a list of 3 finite numbers [{spec.unit}]')
        else:
            try:
                x = float(value)
            except (TypeError, ValueError):
                errors.append(f'{key}={value!r}: must be a number [{spec.unit}]')
                continue
            if math.isnan(x) or (spec.lo is not None and x < spec.lo) or (
                    spec.hi is not None and x > spec.hi):
                errors.append(f'{key}={value!r}: must be in [{spec.lo}, {spec.hi}] {spec.unit}')
        merged[key] = value
    if errors:
        raise ValueError('invalid parameters:\n  ' + '\n  '.join(errors))
    return merged, unknown


def _is_vec3(value):
    try:
        return len(value) == 3 and all(isinstance(float(v), float) for v in value)
    except (TypeError, ValueError):
        return False


def engine_config(params=None):
    """Map a flat parameter dict (dotted keys, datasheet units) to an `EngineConfig`."""
    p, _ = validate(params or {})
    spec = preset(p['imu.grade'])
    overrides = {k: p['imu.' + k] for k in (
        'arw', 'vrw', 'gyro_bias_instability', 'gyro_bias_corr_time', 'gyro_bias_turn_on',
        'accel_bias_instability', 'accel_bias_corr_time', 'accel_bias_turn_on',
        'gyro_scale_factor', 'accel_scale_factor') if p['imu.' + k] is not None}
    spec = spec.replace(**{k: float(v) for k, v in overrides.items()})
    policies = {k: UpdatePolicy(p_false_alarm=float(p[f'gate.{k}.p_false_alarm']),
                                robust=p[f'gate.{k}.robust']) for k in _KINDS}
    heading = p['init.heading_deg']
    tight = p['gnss.mode'] == 'tight'
    q_clock = clock_psd(float(p['clock.h0']), float(p['clock.h_2']))
    return EngineConfig(
        imu_spec=spec,
        noise=ProcessNoise.from_spec(spec, clock_bias_psd=q_clock[0], clock_drift_psd=q_clock[1],
                                     lever_arm_psd=0.0),
        gyro_bias_sigma0=units.deg_per_h_to_si(math.hypot(spec.gyro_bias_turn_on,
                                                          spec.gyro_bias_instability)),
        accel_bias_sigma0=units.mg_to_si(math.hypot(spec.accel_bias_turn_on,
                                                    spec.accel_bias_instability)),
        scale_factors=bool(p['states.scale_factors']),
        lever_arm_states=bool(p['states.lever_arm']),
        clock_states=bool(p['states.clock']) or tight,
        gnss_mode=p['gnss.mode'],
        raw=RawSettings(systems=p['tight.systems'],
                        elevation_mask_deg=float(p['tight.elevation_mask_deg']),
                        code_sigma_zenith=float(p['tight.code_sigma_zenith']),
                        rate_sigma_zenith=float(p['tight.rate_sigma_zenith']),
                        use_rate=bool(p['tight.use_rate']),
                        iono_model_error=float(p['tight.iono_model_error']),
                        tropo_model_error=float(p['tight.tropo_model_error']),
                        error_correlation_time=float(p['tight.error_correlation_time']),
                        epoch_interval=float(p['tight.epoch_interval']),
                        code_slow_share=float(p['tight.code_slow_share'])),
        n_isb=len(p['tight.systems']) - 1 if tight else 0,
        clock_jump_m=float(p['tight.clock_jump_m']),
        integrity=monitor_config(p) if p['integrity.enable'] else None,
        monitor=monitor_config(p),
        lever_arm=tuple(float(v) for v in p['gnss.lever_arm']),
        lever_arm_sigma=float(p['gnss.lever_arm_sigma']),
        cov_interval=float(p['filter.cov_interval']),
        max_delay=float(p['filter.max_delay']),
        imu_gap_warn=float(p['filter.imu_gap_warn']),
        max_imu_gap=float(p['filter.max_imu_gap']),
        imu_gap_reset=float(p['filter.imu_gap_reset']),
        imu_max_rate=float(p['filter.imu_max_rate']),
        imu_max_accel=float(p['filter.imu_max_accel']),
        time_jump_reset=float(p['filter.time_jump_reset']),
        reset_after_rejections=int(p['filter.reset_after_rejections']),
        nis_window=int(p['filter.nis_window']),
        max_lead=float(p['filter.max_lead']),
        max_speed=float(p['filter.max_speed']),
        gyro_range=(None if p['imu.gyro_range'] is None
                    else units.deg(float(p['imu.gyro_range']))),
        accel_range=(None if p['imu.accel_range'] is None
                     else float(p['imu.accel_range']) * units.G0),
        static_duration=float(p['init.static_duration']),
        min_speed=float(p['init.min_speed']),
        heading=None if heading is None else units.deg(float(heading)),
        heading_sigma=units.deg(float(p['init.heading_sigma_deg'])),
        max_heading_sigma=units.deg(float(p['init.max_heading_sigma_deg'])),
        gyrocompass=p['init.gyrocompass'],
        gyrocompass_max_sigma=units.deg(float(p['init.gyrocompass_max_sigma_deg'])),
        tilt_sigma=units.deg(float(p['init.tilt_sigma_deg'])),
        nhc_enable=bool(p['nhc.enable']),
        nhc_sigma=(float(p['nhc.sigma_lateral']), float(p['nhc.sigma_vertical'])),
        nhc_interval=float(p['nhc.interval']),
        nhc_lever_arm=tuple(float(v) for v in p['nhc.lever_arm']),
        odom_sigma_speed=(None if p['odom.sigma_speed'] is None
                          else float(p['odom.sigma_speed'])),
        odom_sigma_speed_rel=float(p['odom.sigma_speed_rel']),
        odom_use_yaw_rate=bool(p['odom.use_yaw_rate']),
        odom_lever_arm=tuple(float(v) for v in p['odom.lever_arm']),
        ahrs_enable=bool(p['ahrs.enable']),
        ahrs_heading_only=bool(p['ahrs.heading_only']),
        ahrs_declination=units.deg(float(p['ahrs.declination_deg'])),
        ahrs_yaw_offset=units.deg(float(p['ahrs.yaw_offset_deg'])),
        ahrs_max_sigma=units.deg(float(p['ahrs.max_sigma_deg'])),
        zupt_enable=bool(p['zupt.enable']),
        zupt_sigma_velocity=float(p['zupt.sigma_velocity']),
        zupt_sigma_rate=float(p['zupt.sigma_rate']),
        zupt_interval=float(p['zupt.interval']),
        zupt_window=float(p['zupt.window']),
        zupt_max_speed=float(p['zupt.max_speed']),
        zupt_accel_tol=float(p['zupt.accel_tol']),
        zupt_accel_std=float(p['zupt.accel_std']),
        zupt_gyro_std=float(p['zupt.gyro_std']),
        policies=policies)


def _yaml_value(v):
    if isinstance(v, bool):
        return 'true' if v else 'false'
    if isinstance(v, str):
        return v if v else "''"
    if isinstance(v, list):
        return '[' + ', '.join(_yaml_value(x) for x in v) + ']'
    if isinstance(v, float) and math.isinf(v):
        return '.inf'
    if isinstance(v, float) and math.isnan(v):
        return '.nan'
    text = repr(v)
    if isinstance(v, float) and 'e' in text and '.' not in text:
        # YAML 1.1 (PyYAML) reads 2e-19 as a string; 2.0e-19 is a float everywhere
        text = text.replace('e', '.0e')
    return text


_HEADER = ('# gnss_ins_fusion engine parameters: generated from gnss_ins_fusion/core/config.py',
           '# (python -m gnss_ins_fusion.core.config > config/fusion.yaml).  Units are in [].')


def yaml_document(node_name='/**', extra=None, select=None, header=_HEADER):
    """The documented parameter file (config/fusion.yaml is this text; a test keeps it so).

    Every parameter appears with its default, unit, range or choices and description; a
    parameter whose default is "from the grade preset" is shown commented out with the
    preset's value for the default grade.  ``select``: only the engine parameters it
    accepts (by name); ``header``: the comment lines on top.
    """
    lines = [*header, f'{node_name}:', '  ros__parameters:']
    grade = preset(PARAM_BY_NAME['imu.grade'].default)
    group = None
    for p in PARAMS:
        if select is not None and not select(p.name):
            continue
        head, _, leaf = p.name.rpartition('.')
        parts = head.split('.')
        if head != group:
            for depth, part in enumerate(parts):
                if group is None or group.split('.')[:depth + 1] != parts[:depth + 1]:
                    lines.append('    ' + '  ' * depth + part + ':')
            group = head
        indent = '    ' + '  ' * len(parts)
        rng = (f' one of {list(p.choices)}' if p.choices else
               f' range [{p.lo}, {p.hi}]' if p.lo is not None else '')
        doc = f'# [{p.unit}] {p.description}' + (f';{rng}' if rng else '')
        if p.default is None and head == 'imu' and hasattr(grade, leaf):
            lines.append(f'{indent}# {leaf}: {_yaml_value(getattr(grade, leaf))}  {doc} '
                         f'(default: from imu.grade; {grade.name} shown)')
        elif p.default is None:
            lines.append(f'{indent}# {leaf}:  {doc} (default: unset)')
        else:
            lines.append(f'{indent}{leaf}: {_yaml_value(p.default)}  {doc}')
    for name, (default, unit, text) in (extra or {}).items():
        head, _, leaf = name.rpartition('.')
        if head != group:
            lines.append('    ' + head + ':')
            group = head
        lines.append(f'      {leaf}: {_yaml_value(default)}  # [{unit}] {text} (node)')
    return '\n'.join(lines) + '\n'


def stack_document():
    """config/stack.yaml: one file for `gnss-ins-fusion stack` (python -m
    gnss_ins_fusion.core.config stack > config/stack.yaml): the parameters both nodes read
    under ``/**``, the rest under each node's name."""
    from gnss_ins_fusion.ros import fusion_node, integrity_node
    shared = integrity_node.SHARED_PREFIXES

    def is_shared(name):
        return name.startswith(shared)
    head = ('# gnss-ins-fusion stack: fusion_node and integrity_monitor from one file; generated',
            '# (python -m gnss_ins_fusion.core.config stack > config/stack.yaml).  Units in [].',
            '# What both nodes read (the GNSS models, the integrity settings):')
    both = integrity_node.SHARED_NODE_PARAMS

    def own(params):
        return {k: v for k, v in params.items() if k not in both}
    return (yaml_document('/**', select=is_shared, header=head,
                          extra={k: fusion_node.NODE_PARAMS[k] for k in both})
            + yaml_document('fusion_node', extra=own(fusion_node.NODE_PARAMS),
                            select=lambda n: not is_shared(n), header=('# the filter:',))
            + yaml_document('integrity_monitor', extra=own(integrity_node.NODE_PARAMS),
                            select=lambda n: False, header=('# the monitor:',)))


if __name__ == '__main__':
    import sys
    if sys.argv[1:] == ['stack']:
        print(stack_document(), end='')
    else:
        # the node's own parameters are documented in the same file (fusion_node.NODE_PARAMS)
        from gnss_ins_fusion.ros.fusion_node import NODE_PARAMS
        print(yaml_document(extra=NODE_PARAMS), end='')


def monitor_config(p):
    """The `integrity_monitor.MonitorConfig` of the ``integrity.*`` parameters in ``p``."""
    return MonitorConfig(
        p_fa=float(p['integrity.p_fa']), p_md=float(p['integrity.p_md']),
        integrity_risk=float(p['integrity.integrity_risk']),
        max_exclusions=int(p['integrity.max_exclusions']),
        ramp_windows=tuple(w for w in (float(p['integrity.ramp_window_short']),
                                       float(p['integrity.ramp_window_long'])) if w > 0),
        ramp_p_fa=float(p['integrity.ramp_p_fa']),
        ramp_correlation_time=float(p['integrity.ramp_correlation_time']),
        ramp_correlated_share=float(p['integrity.ramp_correlated_share']),
        hal=float(p['integrity.hal']), val=float(p['integrity.val']),
        max_speed=float(p['integrity.max_speed']),
        max_rejection_time=float(p['integrity.max_rejection_time']))
