"""Engine features on short seeded simulations: constraints, lever arm, AHRS, resets."""

import math

from gnss_ins_fusion.core.aiding.ahrs import ahrs_aiding
from gnss_ins_fusion.core.config import engine_config
from gnss_ins_fusion.core.nav import earth
from gnss_ins_fusion.core.nav.attitude import euler_to_quat, quat_to_euler
from gnss_ins_fusion.sim import scenarios
from gnss_ins_fusion.sim.experiment import run_drive
from gnss_ins_fusion.sim.gnss_sim import GnssConfig
import numpy as np
import pytest


@pytest.fixture(scope='module')
def truth():
    return scenarios.car_drive(duration=200.0, rate=100.0)


def test_nhc_reduces_outage_drift(truth):
    cfg = GnssConfig(rate=1.0, outages=((120.0, 170.0),))
    with_nhc = run_drive('consumer', seed=2, truth=truth, gnss_config=cfg,
                         params={'nhc.enable': True, 'states.scale_factors': True})
    without = run_drive('consumer', seed=2, truth=truth, gnss_config=cfg,
                        params={'nhc.enable': False, 'states.scale_factors': True})
    assert with_nhc.engine.counters['nhc_accepted'] > 1000
    assert with_nhc.metrics.outage_drift_max_m < 0.7 * without.metrics.outage_drift_max_m


def test_zupt_only_at_standstill(truth):
    r = run_drive('industrial', seed=1, truth=truth, params={'zupt.enable': True})
    zupt = [x for x in r.solution.records if x.kind == 'zupt']
    assert len(zupt) > 20
    k = np.searchsorted(r.truth.t, [x.time for x in zupt])
    speed = np.linalg.norm(r.truth.vel_ned[np.minimum(k, len(r.truth.t) - 1)], axis=1)
    # every zero-velocity update happened while the car really stood still
    assert speed.max() < 0.05


def test_lever_arm_configured_and_estimated(truth):
    lever = (1.2, -0.4, -1.5)            # antenna forward, left and above the IMU (FRD)
    cfg = GnssConfig(rate=5.0, lever_arm=lever)
    known = run_drive('industrial', seed=4, truth=truth, gnss_config=cfg, eval_start=40.0)
    est = run_drive('industrial', seed=4, truth=truth, gnss_config=cfg, eval_start=40.0,
                    params={'states.lever_arm': True, 'gnss.lever_arm': [0.0, 0.0, 0.0],
                            'gnss.lever_arm_sigma': 2.0})
    ignored = run_drive('industrial', seed=4, truth=truth, gnss_config=cfg, eval_start=40.0,
                        params={'gnss.lever_arm': [0.0, 0.0, 0.0]})
    assert known.metrics.horiz_rmse_m < 0.6
    assert known.metrics.horiz_rmse_m < 0.7 * ignored.metrics.horiz_rmse_m
    # the horizontal lever arm is observable through the turns: within 0.3 m of the truth
    got = est.engine.nav_state().lever_arm
    assert np.all(np.abs(got[:2] - np.array(lever[:2])) < 0.3), got


def test_position_reset_after_sustained_rejection(truth):
    """
    Reset the position to the fix after a sustained rejection.

    A receiver that comes back 300 m away: fixes are rejected, the position is reset to the
    fix after 10 (attitude and biases kept, so no new alignment), and the engine then
    navigates on the new fixes instead of rejecting forever.
    """
    cfg = GnssConfig(rate=1.0, steps=((100.0, 200.0, (300.0, 0.0, 0.0)),))
    r = run_drive('industrial', seed=5, truth=truth, gnss_config=cfg)
    c = r.engine.counters
    assert c['watchdog_inflations'] == 0 and c['watchdog_position_resets'] == 1
    assert c['resets'] == 0 and c['starts'] == 1
    assert c['gnss_pos_rejected'] >= 10
    # the step is reported as NIS far too high (P would need x 30,000: not inflated)
    steps = [s for _, s, _ in r.engine.recoveries]
    assert steps.count('position reset') == 1 and 'inflate' not in steps, steps
    assert set(steps) == {'position reset', 'NIS high'}
    assert r.engine.status.name == 'NAVIGATING'
    # on the shifted fixes: 300 m north of the truth at the end, to the fix noise
    sol, tr = r.solution, r.truth
    d = earth.lla_to_ned(sol.lat[-1], sol.lon[-1], sol.h[-1], tr.lat[-1], tr.lon[-1], tr.h[-1])
    assert abs(d[0] - 300.0) < 5.0 and abs(d[1]) < 5.0, d


def test_drone_flight_without_vehicle_constraints():
    truth = scenarios.drone_flight(rate=100.0)
    r = run_drive('industrial', seed=6, truth=truth, gnss_config=GnssConfig(rate=5.0),
                  eval_start=20.0, params={'init.heading_deg': math.degrees(
                      float(truth.euler[0, 2])), 'init.heading_sigma_deg': 2.0,
                      'vehicle.kind': 'free'})
    assert r.metrics.horiz_rmse_m < 0.7
    assert r.metrics.heading_rmse_deg < 1.0


def test_ahrs_aiding_validity_rules():
    cfg = engine_config({'ahrs.declination_deg': 10.0, 'ahrs.max_sigma_deg': 5.0})
    q = euler_to_quat(0.0, 0.0, math.radians(30.0))
    good = np.diag(np.radians([1.0, 1.0, 2.0]) ** 2)
    meas, why = ahrs_aiding(1.0, q, good, cfg)
    assert why == '' and meas.kind == 'heading'
    # magnetic 30 deg + declination 10 deg east = true 40 deg
    assert math.degrees(quat_to_euler(meas.quat_nb_meas)[2]) == pytest.approx(40.0)
    unknown = good.copy()
    unknown[0, 0] = -1.0
    assert ahrs_aiding(1.0, q, unknown, cfg)[0] is None
    assert ahrs_aiding(1.0, q, np.diag(np.radians([1.0, 1.0, 20.0]) ** 2), cfg)[0] is None
    assert ahrs_aiding(1.0, q, np.zeros((3, 3)), cfg)[0] is None
    assert ahrs_aiding(1.0, q * np.nan, good, cfg)[0] is None
