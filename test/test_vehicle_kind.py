"""
vehicle.kind (issue 15, defaults must work): what NHC, ZUPT and the mounting states follow.

A user sets the IMU grade, the mounting and the lever arm; the vehicle kind (default ground)
turns on what such a vehicle needs, and an explicit ``nhc.enable`` / ``zupt.enable`` wins.
"""

from gnss_ins_fusion.apps.config_doc import fusion_document
from gnss_ins_fusion.core.config import engine_config
from gnss_ins_fusion.core.engine import runner
from gnss_ins_fusion.core.engine.ins_engine import InsEngine
from gnss_ins_fusion.core.nav.imu_grades import preset
from gnss_ins_fusion.core.nav.state import NavState
from gnss_ins_fusion.core.params import PARAM_BY_NAME, validate, VEHICLE_SWITCHES
from gnss_ins_fusion.sim import scenario_set, scenarios
from gnss_ins_fusion.sim.imu_sim import simulate_imu
import numpy as np
import pytest
import yaml


@pytest.mark.parametrize('params,nhc,zupt,mount', [
    ({}, True, True, 2),
    ({'vehicle.kind': 'ground'}, True, True, 2),
    ({'vehicle.kind': 'pedestrian'}, False, True, 0),
    ({'vehicle.kind': 'free'}, False, False, 0),
    # an explicit switch wins over the kind, either way
    ({'nhc.enable': False}, False, True, 0),
    ({'zupt.enable': False}, True, False, 2),
    ({'vehicle.kind': 'free', 'nhc.enable': True}, True, False, 2),
    ({'vehicle.kind': 'pedestrian', 'zupt.enable': False}, False, False, 0),
    # None (a YAML ~, an unset ROS parameter) is "from vehicle.kind"
    ({'vehicle.kind': 'free', 'nhc.enable': None, 'zupt.enable': None}, False, False, 0),
    # the mounting states follow NHC or wheel odometry, and states.mounting
    ({'vehicle.kind': 'free', 'input.use_wheel_odom': True}, False, False, 2),
    ({'states.mounting': False}, True, True, 0),
    ({'mount.estimate_roll': True}, True, True, 3),
])
def test_kind_and_explicit_switches(params, nhc, zupt, mount):
    cfg = engine_config(params)
    assert (cfg.nhc_enable, cfg.zupt_enable, cfg.mount_states) == (nhc, zupt, mount)
    idx = InsEngine(cfg).idx
    assert (idx.MOUNT is not None) == bool(mount)


def test_switches_are_checked_as_booleans_and_the_kind_as_a_choice():
    assert validate({'nhc.enable': True})[0]['nhc.enable'] is True
    assert validate({})[0]['nhc.enable'] is None
    for key, bad in (('nhc.enable', 'yes'), ('zupt.enable', 1.0), ('vehicle.kind', 'car')):
        with pytest.raises(ValueError, match=key.replace('.', r'\.')):
            validate({key: bad})
    assert PARAM_BY_NAME['nhc.enable'].kind == PARAM_BY_NAME['zupt.enable'].kind == 'bool'
    assert set(PARAM_BY_NAME['vehicle.kind'].choices) == set(VEHICLE_SWITCHES)
    # every kind says what each switch is
    assert all(set(v) == {'nhc.enable', 'zupt.enable'} for v in VEHICLE_SWITCHES.values())


def test_the_documented_file_leaves_the_switches_to_the_kind():
    doc = yaml.safe_load(fusion_document())['/**']['ros__parameters']
    assert doc['vehicle']['kind'] == 'ground'
    assert 'enable' not in doc['nhc'] and 'enable' not in doc['zupt']
    merged, _ = validate({'vehicle.kind': doc['vehicle']['kind']})
    cfg = engine_config(merged)
    assert cfg.nhc_enable and cfg.zupt_enable


def _rest_records(gyro_vibration, seconds=20.0):
    """ZARU records of an engine at rest whose gyro scatters by ``gyro_vibration`` per axis."""
    truth = scenarios.static(duration=seconds, rate=100.0)
    imu = simulate_imu(truth, preset('industrial'), seed=4)
    gyro = imu.gyro + np.random.default_rng(5).normal(0.0, gyro_vibration, imu.gyro.shape)
    eng = InsEngine(engine_config({'imu.grade': 'industrial'}))
    nav = NavState(t=float(imu.t[0]), lat=truth.lat[0], lon=truth.lon[0], h=truth.h[0],
                   vel_ned=np.zeros(3), quat_nb=truth.quat_nb[0])
    eng.add_imu(imu.t[0], gyro[0], imu.accel[0])
    eng.initialize(nav, np.eye(eng.idx.dim) * 1e-4)
    for k in range(1, len(imu.t)):
        eng.add_imu(imu.t[k], gyro[k], imu.accel[k])
    return [r for r in eng.records if r.kind == 'zaru'], eng.counters


@pytest.mark.parametrize('vibration', [0.0, 0.005])
def test_zaru_is_weighted_with_the_gyro_spread_measured_at_rest(vibration):
    """
    An idling engine scatters one sample's rate by mrad/s: ZARU must be weighted with it.

    With zupt.sigma_rate (1 mrad/s) alone the 5 mrad/s vibration would give a ZARU NIS/dof of
    about 25 (0.005^2 / 0.001^2) and reject most updates; with the spread in quadrature it is
    near 1.  Without vibration zupt.sigma_rate dominates (conservative, as before).
    """
    recs, counters = _rest_records(vibration)
    assert len(recs) > 60 and counters['zupt_accepted'] > 60
    assert counters['zaru_rejected'] <= 0.05 * len(recs)
    nis = np.mean([r.nis / r.dof for r in recs])
    assert nis < 2.0 and (nis > 0.5 or not vibration), nis
    # the innovation variance holds zupt.sigma_rate and the spread (sqrt(3) x per axis)
    s_median = float(np.median([np.diag(r.S) for r in recs]))
    assert s_median >= 0.8 * (1e-3 ** 2 + vibration ** 2)


def test_a_pedestrian_never_takes_the_gnss_course_for_the_heading():
    """A body-worn IMU does not point where its wearer walks: no course start (red team)."""
    sc = scenario_set.build('car_short_rest', 0)       # moving at once: a course start
    starts = {}
    for kind in ('ground', 'pedestrian'):
        eng = InsEngine(engine_config({'imu.grade': sc.grade, 'vehicle.kind': kind,
                                       'gnss.lever_arm': list(sc.lever_arm)}))
        runner.run(eng, sc.imu.t[:3000], sc.imu.gyro[:3000], sc.imu.accel[:3000],
                   [m for m in sc.measurements if m[0] < sc.imu.t[2999]], interval=1.0)
        starts[kind] = {k: v for k, v in eng.counters.items()
                        if k.startswith('start_heading_')}
    assert starts['ground'].get('start_heading_course', 0) >= 1, starts
    assert not any('course' in k for k in starts['pedestrian']), starts
