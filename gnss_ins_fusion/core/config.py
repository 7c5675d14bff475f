"""
Build the settings objects from the parameter registry (`gnss_ins_fusion.core.params`).

`engine_config` maps a flat parameter dictionary (dotted keys, datasheet units) into the
frozen `EngineConfig` in SI; `monitor_config`, `raw_settings` and `update_policies` build the
parts (the integrity monitor's, the tightly coupled model's and the gates' settings) for code
and tests that need only those.  None of these settings classes has defaults of its own:
every value comes from the registry.
"""

import dataclasses
import math

from gnss_ins_fusion.core.aiding.gnss_raw import RawSettings
from gnss_ins_fusion.core.engine.lockout import LockoutConfig
from gnss_ins_fusion.core.filter.adaptive import AdaptConfig
from gnss_ins_fusion.core.filter.ekf import UpdatePolicy
from gnss_ins_fusion.core.filter.error_model import ProcessNoise
from gnss_ins_fusion.core.filter.whiteness import FixCorrelationConfig
from gnss_ins_fusion.core.gnss.clock import clock_psd
from gnss_ins_fusion.core.integrity.monitor import MonitorConfig
from gnss_ins_fusion.core.nav import units
from gnss_ins_fusion.core.nav.imu_grades import preset
from gnss_ins_fusion.core.params import KINDS, validate, vehicle_switch


@dataclasses.dataclass(frozen=True)
class EngineConfig:
    """Everything the engine needs, in SI (built by `engine_config`)."""

    imu_spec: object
    noise: ProcessNoise
    gyro_bias_sigma0: float          # [rad/s]
    accel_bias_sigma0: float         # [m/s^2]
    scale_factors: bool
    lever_arm_states: bool
    clock_states: bool
    gnss_mode: str
    raw: object                      # aiding_gnss_raw.RawSettings (tight mode)
    n_isb: int
    clock_jump_m: float
    integrity: object                # integrity_monitor.MonitorConfig, or None (off)
    monitor: object                  # the same settings, also when off (integrity_monitor)
    lever_arm: tuple
    lever_arm_sigma: float
    cov_interval: float
    max_delay: float
    imu_gap_warn: float
    max_imu_gap: float
    imu_gap_reset: float
    imu_max_rate: float
    imu_max_accel: float
    time_jump_reset: float
    reset_after_rejections: int
    nis_window: int
    max_lead: float
    max_speed: float
    gyro_range: float                # [rad/s] or None (unknown)
    accel_range: float               # [m/s^2] or None (unknown)
    static_duration: float
    min_speed: float
    heading: float                   # [rad] or None
    heading_sigma: float
    max_heading_sigma: float
    course_heading: bool             # the GNSS course may give the start heading
    gyrocompass: str
    gyrocompass_max_sigma: float
    tilt_sigma: float
    nhc_enable: bool
    nhc_sigma: tuple
    nhc_interval: float
    nhc_lever_arm: tuple
    odom_sigma_speed: float
    odom_sigma_speed_rel: float
    odom_use_yaw_rate: bool
    odom_lever_arm: tuple
    odom_scale_state: bool           # the ODOSF error state (`odo_scale`)
    odom_scale_sigma: float          # [-] its initial sigma
    ahrs_enable: bool
    ahrs_heading_only: bool
    ahrs_declination: float
    ahrs_yaw_offset: float
    ahrs_max_sigma: float
    zupt_enable: bool
    zupt_sigma_velocity: float
    zupt_sigma_rate: float
    zupt_interval: float
    zupt_window: float
    zupt_max_speed: float
    zupt_accel_tol: float
    zupt_accel_std: float
    zupt_gyro_std: float
    adapt: object                    # adaptive.AdaptConfig (adapt.*)
    lockout: object                  # lockout.LockoutConfig (lockout.*, reset plausibility)
    fixcorr: object                  # whiteness.FixCorrelationConfig (fixcorr.*)
    # mounting and time offset (issue 15 items 4, 7)
    mount_states: int                # 0 (none), 2 (pitch, yaw) or 3 (roll, pitch, yaw)
    mount_rpy: tuple                 # [rad] IMU roll, pitch, yaw in the vehicle frame
    mount_sigma: tuple               # [rad] initial roll, pitch, yaw sigmas
    mount_yaw_check: bool            # re-seed a mounting yaw in the wrong quadrant
    time_offset: float               # [s] t_imu = t_gnss + this
    time_offset_estimate: str        # off, report, apply
    time_offset_window: float        # [s]
    time_offset_search: float        # [s]
    time_offset_apply_sigma: float   # [s]
    time_offset_state: bool          # the TOFF error state (loose coupling)
    time_offset_sigma: float         # [s] its initial sigma
    time_offset_seeded: bool         # the TOFF state frozen until the first correction
    zupt_quiet_factor: float
    zupt_accel_std_max: float
    zupt_gyro_std_max: float
    policies: dict

    def policy(self, kind):
        """Return the `UpdatePolicy` for a measurement kind (one of `params.KINDS`)."""
        return self.policies[kind]


def _merged(params):
    """Check ``params`` and merge them over the defaults (unknown keys left out)."""
    if isinstance(params, _Checked):
        return params
    merged, _ = validate(params or {})
    return _Checked(merged)


class _Checked(dict):
    """A parameter dictionary already through `validate` (not checked twice)."""


def raw_settings(params=None):
    """Build the `RawSettings` of the ``tight.*`` parameters (defaults where not given)."""
    p = _merged(params)
    return RawSettings(systems=p['tight.systems'],
                       elevation_mask_deg=p['tight.elevation_mask_deg'],
                       code_sigma_zenith=p['tight.code_sigma_zenith'],
                       rate_sigma_zenith=p['tight.rate_sigma_zenith'],
                       use_rate=p['tight.use_rate'],
                       iono_model_error=p['tight.iono_model_error'],
                       tropo_model_error=p['tight.tropo_model_error'],
                       error_correlation_time=p['tight.error_correlation_time'],
                       epoch_interval=p['tight.epoch_interval'],
                       code_slow_share=p['tight.code_slow_share'])


def update_policies(params=None):
    """Build the gate of each measurement kind, {kind: `UpdatePolicy`}, from ``gate.*``."""
    p = _merged(params)
    return {k: UpdatePolicy(p_false_alarm=p[f'gate.{k}.p_false_alarm'],
                            robust=p[f'gate.{k}.robust']) for k in KINDS}


# [ppm] from this gyro scale-factor sigma on, states.scale_factors left unset estimates them:
# unmodelled, the consumer preset's 3000 ppm turned into heading errors of 0.3 deg after each
# turn that the filter took for 0.1 deg, and NHC then pulled the velocity along the wrong
# heading (car_short_rest, 4 seeds: antenna RMSE 0.29 -> 0.25 m against the constant-velocity
# baseline's 0.28, NEES/3 1.4 -> 1.2); the industrial preset's 500 ppm gain nothing
SCALE_FACTOR_STATES_PPM = 1000.0


def scale_factor_states(p, spec):
    """Return whether the scale factors are states: states.scale_factors, or by the spec."""
    value = p['states.scale_factors']
    if value is not None:
        return bool(value)
    return spec.gyro_scale_factor >= SCALE_FACTOR_STATES_PPM


def engine_config(params=None):
    """Map a flat parameter dict (dotted keys, datasheet units) to an `EngineConfig`."""
    p = _merged(params)
    spec = preset(p['imu.grade'])
    overrides = {k: p['imu.' + k] for k in (
        'arw', 'vrw', 'gyro_bias_instability', 'gyro_bias_corr_time', 'gyro_bias_turn_on',
        'accel_bias_instability', 'accel_bias_corr_time', 'accel_bias_turn_on',
        'gyro_scale_factor', 'accel_scale_factor') if p['imu.' + k] is not None}
    spec = spec.replace(**{k: float(v) for k, v in overrides.items()})
    heading = p['init.heading_deg']
    tight = p['gnss.mode'] == 'tight'
    q_clock = clock_psd(float(p['clock.h0']), float(p['clock.h_2']))
    cfg = EngineConfig(
        imu_spec=spec,
        noise=ProcessNoise.from_spec(spec, clock_bias_psd=q_clock[0], clock_drift_psd=q_clock[1],
                                     lever_arm_psd=0.0,
                                     mount_psd=units.arw_to_si(float(p['mount.random_walk']))
                                     ** 2,
                                     time_offset_psd=float(p['gnss.time_offset_random_walk'])
                                     ** 2,
                                     fix_error_tau=float(p['fixcorr.time_constant'])),
        gyro_bias_sigma0=units.deg_per_h_to_si(math.hypot(spec.gyro_bias_turn_on,
                                                          spec.gyro_bias_instability)),
        accel_bias_sigma0=units.mg_to_si(math.hypot(spec.accel_bias_turn_on,
                                                    spec.accel_bias_instability)),
        scale_factors=scale_factor_states(p, spec),
        lever_arm_states=bool(p['states.lever_arm']),
        clock_states=bool(p['states.clock']) or tight,
        gnss_mode=p['gnss.mode'],
        raw=raw_settings(p),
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
        course_heading=p['vehicle.kind'] != 'pedestrian',
        gyrocompass=p['init.gyrocompass'],
        gyrocompass_max_sigma=units.deg(float(p['init.gyrocompass_max_sigma_deg'])),
        tilt_sigma=units.deg(float(p['init.tilt_sigma_deg'])),
        nhc_enable=vehicle_switch(p, 'nhc.enable'),
        nhc_sigma=(float(p['nhc.sigma_lateral']), float(p['nhc.sigma_vertical'])),
        nhc_interval=float(p['nhc.interval']),
        nhc_lever_arm=tuple(float(v) for v in p['nhc.lever_arm']),
        odom_sigma_speed=(None if p['odom.sigma_speed'] is None
                          else float(p['odom.sigma_speed'])),
        odom_sigma_speed_rel=float(p['odom.sigma_speed_rel']),
        odom_use_yaw_rate=bool(p['odom.use_yaw_rate']),
        odom_lever_arm=tuple(float(v) for v in p['odom.lever_arm']),
        odom_scale_state=bool(p['states.odom_scale']) and bool(p['input.use_wheel_odom']),
        odom_scale_sigma=float(p['odom.scale_sigma']),
        ahrs_enable=bool(p['ahrs.enable']),
        ahrs_heading_only=bool(p['ahrs.heading_only']),
        ahrs_declination=units.deg(float(p['ahrs.declination_deg'])),
        ahrs_yaw_offset=units.deg(float(p['ahrs.yaw_offset_deg'])),
        ahrs_max_sigma=units.deg(float(p['ahrs.max_sigma_deg'])),
        zupt_enable=vehicle_switch(p, 'zupt.enable'),
        zupt_sigma_velocity=float(p['zupt.sigma_velocity']),
        zupt_sigma_rate=float(p['zupt.sigma_rate']),
        zupt_interval=float(p['zupt.interval']),
        zupt_window=float(p['zupt.window']),
        zupt_max_speed=float(p['zupt.max_speed']),
        zupt_accel_tol=float(p['zupt.accel_tol']),
        zupt_accel_std=float(p['zupt.accel_std']),
        zupt_gyro_std=float(p['zupt.gyro_std']),
        adapt=AdaptConfig.from_params(p),
        lockout=LockoutConfig.from_params(p),
        fixcorr=FixCorrelationConfig.from_params(p),
        **_mount_time_settings(p),
        zupt_quiet_factor=float(p['zupt.quiet_factor']),
        zupt_accel_std_max=float(p['zupt.accel_std_max']),
        zupt_gyro_std_max=float(p['zupt.gyro_std_max']),
        policies=update_policies(p))
    # the odometry scale factor's random walk (ODOSF, `core.engine.odo_scale`)
    return dataclasses.replace(cfg, noise=dataclasses.replace(
        cfg.noise, odo_scale_psd=float(p['odom.scale_random_walk']) ** 2))


def _mount_time_settings(p):
    """Return the mounting and time-offset fields of `EngineConfig` (issue 15 items 4, 7)."""
    vehicle = vehicle_switch(p, 'nhc.enable') or bool(p['input.use_wheel_odom'])
    toff_layout = p['gnss.mode'] != 'tight' and not p['states.lever_arm']
    seeded = bool(p['gnss.time_offset_seed_state']) and p['gnss.time_offset_estimate'] == 'apply'
    return {
        'mount_states': ((3 if p['mount.estimate_roll'] else 2)
                         if p['states.mounting'] and vehicle else 0),
        'mount_rpy': tuple(units.deg(float(a)) for a in p['mount.rpy_deg']),
        'mount_sigma': tuple(units.deg(float(p[f'mount.{a}_sigma_deg']))
                             for a in ('roll', 'pitch', 'yaw')),
        'mount_yaw_check': bool(p['mount.yaw_check']),
        'time_offset': float(p['gnss.time_offset']),
        'time_offset_estimate': p['gnss.time_offset_estimate'],
        'time_offset_window': float(p['gnss.time_offset_window']),
        'time_offset_search': float(p['gnss.time_offset_search']),
        'time_offset_apply_sigma': float(p['gnss.time_offset_apply_sigma']),
        # the time-offset state (loose coupling: the tight model has no TOFF rows; not with
        # the lever-arm states: at a steady speed u an arm l_x reads as an offset l_x / u),
        # or seeded by the online estimate's first correction (`toff_state`)
        'time_offset_state': toff_layout and (bool(p['states.time_offset']) or seeded),
        'time_offset_seeded': toff_layout and seeded and not p['states.time_offset'],
        'time_offset_sigma': float(p['gnss.time_offset_sigma'])}


def monitor_config(params=None):
    """Build the `MonitorConfig` of the ``integrity.*`` parameters (defaults else)."""
    p = _merged(params)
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
