"""
Levelling in motion (core/init/motion_level.py): a start while the car accelerates.

The mean specific force of an accelerating car is tilted by atan(a / g) from the vertical:
levelled as it is, 1 m/s^2 is 5.8 deg of roll/pitch error against a 3 deg sigma.  A ground
vehicle's acceleration from the GNSS velocity is removed first; another vehicle kind keeps
the mean as it is but its sigma covers the acceleration.
"""

import math

from gnss_ins_fusion.core.config import engine_config
from gnss_ins_fusion.core.engine.ins_engine import InsEngine
from gnss_ins_fusion.core.nav.attitude import quat_to_euler, wrap_angle
from gnss_ins_fusion.core.nav.imu_grades import preset
from gnss_ins_fusion.sim.experiment import gnss_measurements
from gnss_ins_fusion.sim.gnss_sim import GnssConfig, simulate_gnss
from gnss_ins_fusion.sim.imu_sim import simulate_imu
from gnss_ins_fusion.sim.trajectory import generate_truth, Segment
import numpy as np
import pytest
from sim_helpers import start_from

RATE = 50.0          # [Hz] IMU rate: low, for speed
ACCEL = 1.2          # [m/s^2] the car's acceleration through the start


def _accelerating_start(seed, params):
    """Start a car already moving at 4 m/s that accelerates at ACCEL all through the start."""
    segs = [Segment('accelerate', 12.0, accel=ACCEL, ramp=0.1), Segment('cruise', 5.0)]
    truth = generate_truth(segs, 'car', rate=RATE, heading0=math.radians(40.0), speed0=4.0)
    imu = simulate_imu(truth, preset('industrial'), seed=seed)
    gnss = simulate_gnss(truth, GnssConfig(rate=5.0), seed=seed + 1)
    eng = InsEngine(engine_config(dict({'imu.grade': 'industrial'}, **params)))
    nav, P0, _ = start_from(eng, imu, gnss_measurements(gnss))
    assert nav is not None
    k = int(np.searchsorted(truth.t, nav.t - 1e-9))
    # still accelerating at the start: the case this is about
    assert np.linalg.norm(truth.acc_ned[k, :2]) > 0.8 * ACCEL
    tilt_err = wrap_angle(np.asarray(quat_to_euler(nav.quat_nb))[:2] - truth.euler[k, :2])
    return tilt_err, np.sqrt(np.diag(P0)[6:8])


@pytest.mark.parametrize('seed', [1, 2])
def test_ground_vehicle_levels_in_motion_without_the_acceleration(seed):
    err, sigma = _accelerating_start(seed, {})
    # the acceleration levelled as gravity would tilt it by 7 deg (1.2 / 9.81 rad); what is
    # left is the GNSS speed noise (0.1 m/s) in the slope over the 0.8-1 s before the start
    # (8 seeds: at most 2.7 deg, sigma 3.15)
    assert np.all(np.abs(err) < math.radians(3.5)), np.degrees(err)
    assert np.all(np.abs(err) < 3.0 * sigma), (np.degrees(err), np.degrees(sigma))


def test_other_vehicle_kind_has_the_acceleration_in_its_tilt_sigma():
    # no body-frame model of the motion: levelled from the mean as it is, sigma honest
    err, sigma = _accelerating_start(3, {'vehicle.kind': 'free'})
    assert np.max(np.abs(err)) > math.radians(3.0)
    assert np.all(np.abs(err) < 3.0 * sigma), (np.degrees(err), np.degrees(sigma))
