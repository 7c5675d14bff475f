"""Parameter declarations and their mapping to EngineConfig (core/config.py)."""

import math

from gnss_ins_fusion.core import config
from gnss_ins_fusion.core import params as registry
from gnss_ins_fusion.core.filter.ekf import UpdatePolicy
from gnss_ins_fusion.core.nav import units
from gnss_ins_fusion.core.nav.imu_grades import PRESETS
from gnss_ins_fusion.core.param_spec import check_value, PROGRAMS
import pytest

DEG_H = math.pi / 180.0 / 3600.0        # deg/h in rad/s, by hand
MG = 9.80665e-3                         # mg in m/s^2


def test_defaults_map_to_engine_config():
    cfg = config.engine_config()
    assert isinstance(cfg, config.EngineConfig)
    assert cfg == config.engine_config({}) == config.engine_config(registry.defaults())
    assert cfg.imu_spec == PRESETS['industrial']
    # industrial preset: turn-on 30 deg/h, instability 2 deg/h, 2 mg, 0.01 mg
    assert cfg.gyro_bias_sigma0 == pytest.approx(math.hypot(30.0, 2.0) * DEG_H, rel=1e-12)
    assert cfg.accel_bias_sigma0 == pytest.approx(math.hypot(2.0, 0.01) * MG, rel=1e-12)
    assert cfg.noise.gyro_psd == pytest.approx((0.15 * math.pi / 180.0 / 60.0) ** 2, rel=1e-12)
    assert cfg.noise.accel_psd == pytest.approx((0.03 / 60.0) ** 2, rel=1e-12)
    assert cfg.cov_interval == 0.1 and cfg.max_delay == 1.0
    assert cfg.heading is None
    assert cfg.heading_sigma == pytest.approx(math.radians(3.0))
    assert cfg.tilt_sigma == pytest.approx(math.radians(3.0))
    assert cfg.lever_arm == (0.0, 0.0, 0.0)
    assert (cfg.scale_factors, cfg.lever_arm_states, cfg.clock_states) == (False, False, False)
    # vehicle.kind ground (issue 15, defaults must work): NHC and ZUPT on, mounting pitch
    # and yaw estimated
    assert cfg.nhc_enable is True and cfg.zupt_enable is True and cfg.mount_states == 2
    assert cfg.nhc_sigma == (0.1, 0.1)
    # one policy per measurement kind; GNSS gates at 1e-3, the others at 1e-4
    assert cfg.policy('gnss_pos') == UpdatePolicy(p_false_alarm=1e-3, robust='none')
    assert cfg.policy('nhc') == UpdatePolicy(p_false_alarm=1e-4, robust='none')
    with pytest.raises(KeyError):
        cfg.policy('no_such_kind')       # every kind has its gate.<kind>.* keys


def test_values_reach_engine_config():
    cfg = config.engine_config({
        'imu.grade': 'tactical', 'init.heading_deg': 90.0, 'gnss.lever_arm': [0.1, -0.2, -1.0],
        'filter.cov_interval': 0.02, 'states.lever_arm': True, 'nhc.enable': True,
        'gate.gnss_pos.robust': 'igg3', 'gate.zupt.p_false_alarm': 0.0,
        'init.gyrocompass': 'off', 'nhc.sigma_vertical': 0.3})
    assert cfg.imu_spec == PRESETS['tactical']
    assert cfg.heading == pytest.approx(math.pi / 2.0, rel=1e-15)
    assert cfg.lever_arm == (0.1, -0.2, -1.0)
    assert cfg.cov_interval == 0.02
    assert cfg.lever_arm_states is True and cfg.nhc_enable is True
    assert cfg.policy('gnss_pos').robust == 'igg3'
    assert cfg.policy('zupt').p_false_alarm == 0.0
    assert cfg.gyrocompass == 'off'
    assert cfg.nhc_sigma == (0.1, 0.3)


@pytest.mark.parametrize('key,value', [
    ('imu.grade', 'bogus'),
    ('filter.cov_interval', -1),
    ('filter.cov_interval', 'fast'),
    ('filter.cov_interval', float('nan')),
    ('nhc.enable', 'yes'),
    ('gnss.lever_arm', [1, 2]),
    ('gnss.lever_arm', [1.0, 2.0, float('inf')]),
    ('gate.gnss_pos.robust', 'tukey'),
    ('init.min_speed', 1e6),
    ('imu.arw', -0.1),
])
def test_wrong_value_raises_naming_the_key(key, value):
    with pytest.raises(ValueError, match=key.replace('.', r'\.')):
        registry.validate({key: value})
    with pytest.raises(ValueError, match=key.replace('.', r'\.')):
        config.engine_config({key: value})


def test_all_bad_values_reported_at_once():
    with pytest.raises(ValueError) as err:
        registry.validate({'imu.grade': 'bogus', 'nhc.enable': 'yes', 'filter.cov_interval': -1})
    msg = str(err.value)
    for key in ('imu.grade', 'nhc.enable', 'filter.cov_interval'):
        assert key in msg


def test_unknown_keys_are_returned():
    merged, unknown = registry.validate({'imu.grade': 'consumer', 'imu.grde': 'x',
                                         'filter.speed': 3})
    assert unknown == ['filter.speed', 'imu.grde']
    assert merged['imu.grade'] == 'consumer'
    assert 'imu.grde' not in merged
    # every declared key is present with its default where not given
    assert set(merged) == set(registry.PARAM_BY_NAME)
    assert merged['filter.cov_interval'] == 0.1
    assert registry.validate({}) == (registry.defaults(), [])


def test_datasheet_overrides_reach_noise_in_si():
    cfg = config.engine_config({
        'imu.grade': 'consumer', 'imu.arw': 0.5, 'imu.vrw': 0.2,
        'imu.gyro_bias_instability': 7.0, 'imu.gyro_bias_corr_time': 123.0,
        'imu.gyro_bias_turn_on': 100.0, 'imu.accel_bias_instability': 0.5,
        'imu.accel_bias_corr_time': 456.0, 'imu.accel_bias_turn_on': 3.0,
        'imu.gyro_scale_factor': 1000.0, 'imu.accel_scale_factor': 2000.0})
    n = cfg.noise
    # ARW 0.5 deg/sqrt(h) -> (0.5 * pi/180 / 60)^2 rad^2/s
    assert n.gyro_psd == pytest.approx((0.5 * math.pi / 180.0 / 60.0) ** 2, rel=1e-12)
    assert n.accel_psd == pytest.approx((0.2 / 60.0) ** 2, rel=1e-12)
    assert n.gyro_bias_sigma == pytest.approx(7.0 * DEG_H, rel=1e-12)
    assert n.gyro_bias_tau == 123.0
    assert n.accel_bias_sigma == pytest.approx(0.5 * MG, rel=1e-12)
    assert n.accel_bias_tau == 456.0
    assert n.gyro_scale_sigma == pytest.approx(1e-3, rel=1e-12)
    assert n.accel_scale_sigma == pytest.approx(2e-3, rel=1e-12)
    assert cfg.gyro_bias_sigma0 == pytest.approx(math.hypot(100.0, 7.0) * DEG_H, rel=1e-12)
    assert cfg.accel_bias_sigma0 == pytest.approx(math.hypot(3.0, 0.5) * MG, rel=1e-12)
    # the spec keeps datasheet units; what was not overridden comes from the preset
    assert cfg.imu_spec.arw == 0.5
    assert cfg.imu_spec.misalignment == PRESETS['consumer'].misalignment
    # an explicit None means "from the preset"
    assert config.engine_config({'imu.grade': 'consumer', 'imu.arw': None}).noise.gyro_psd == \
        pytest.approx(units.arw_to_si(PRESETS['consumer'].arw) ** 2, rel=1e-15)


def test_every_param_is_documented():
    names = [p.name for p in registry.PARAMS]
    assert len(names) == len(set(names))
    for p in registry.PARAMS:
        assert isinstance(p.unit, str) and p.unit.strip(), p.name
        assert isinstance(p.description, str) and p.description.strip(), p.name
        if p.choices is not None:
            assert p.default in p.choices, p.name
        assert check_value(p, p.default)[1] is None, p.name
        assert p.uses and set(p.uses) <= set(PROGRAMS), p.name
    # the defaults themselves validate
    registry.validate(registry.defaults())


@pytest.mark.parametrize('params, want', [
    ({'imu.grade': 'consumer'}, True),                # 3000 ppm: unmodelled, heading errors
    ({'imu.grade': 'industrial'}, False),             # 500 ppm
    ({'imu.grade': 'consumer', 'states.scale_factors': False}, False),
    ({'imu.grade': 'industrial', 'states.scale_factors': True}, True),
    ({'imu.grade': 'industrial', 'imu.gyro_scale_factor': 1000.0}, True),
])
def test_scale_factor_states_follow_the_gyro_scale_factor_sigma_when_unset(params, want):
    cfg = config.engine_config(params)
    assert cfg.scale_factors is want
    assert (config.SCALE_FACTOR_STATES_PPM <= PRESETS['consumer'].gyro_scale_factor
            and config.SCALE_FACTOR_STATES_PPM > PRESETS['industrial'].gyro_scale_factor)
