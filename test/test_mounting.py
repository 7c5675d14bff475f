"""IMU-to-vehicle mounting: a tilted or yawed IMU does as well as a straight one."""

import copy

from gnss_ins_fusion.analysis import evaluation
from gnss_ins_fusion.core.aiding.gnss import antenna_lla, GnssVelocity, select_lever_arm
from gnss_ins_fusion.core.config import engine_config
from gnss_ins_fusion.core.engine import runner
from gnss_ins_fusion.core.engine.ins_engine import InsEngine
from gnss_ins_fusion.core.engine.mounting import vehicle_attitude
from gnss_ins_fusion.core.nav import earth
from gnss_ins_fusion.core.nav.attitude import (euler_to_mat, euler_to_quat, mat_to_quat,
                                               quat_to_euler)
from gnss_ins_fusion.core.nav.imu_grades import preset
from gnss_ins_fusion.core.nav.state import correct, NavState
from gnss_ins_fusion.sim.experiment import gnss_measurements
from gnss_ins_fusion.sim.gnss_sim import GnssConfig, simulate_gnss
from gnss_ins_fusion.sim.imu_sim import simulate_imu
from gnss_ins_fusion.sim.scenarios import car_drive
import numpy as np
import pytest

DURATION = 150.0
OUTAGE = (90.0, 120.0)
LAND = {'imu.grade': 'industrial', 'nhc.enable': True, 'zupt.enable': True}


@pytest.fixture(scope='module')
def drive():
    truth = car_drive(duration=DURATION, rate=50.0)
    gnss = simulate_gnss(truth, GnssConfig(rate=1.0, sigma_h=1.5, sigma_v=3.0, sigma_vel=0.1,
                                           outages=(OUTAGE,)), seed=11)
    imu = simulate_imu(truth, preset('industrial'), seed=3)
    return truth, imu, gnss_measurements(gnss), {}


def run_mounted(drive, rpy_deg, params=None):
    """
    Run the engine on the drive with the IMU mounted at ``rpy_deg`` in the vehicle.

    The simulated samples are the vehicle's; the IMU's are w_b = C_b^v w_v (and the same for
    the specific force), with C_v^b the IMU's attitude in the vehicle frame.  The truth
    (the vehicle's position) is unchanged: the IMU sits at the vehicle's reference point.
    """
    truth, imu, meas, cache = drive
    key = repr((rpy_deg, sorted((params or {}).items())))
    if key not in cache:
        mat_vb = euler_to_mat(*np.radians(rpy_deg))
        # row vectors: (C_b^v w)^T = w^T C_v^b
        gyro, accel = imu.gyro @ mat_vb, imu.accel @ mat_vb
        eng = InsEngine(engine_config(dict(LAND, **(params or {}))))
        sol = runner.run(eng, imu.t, gyro, accel, copy.deepcopy(meas), interval=0.1)
        met = evaluation.evaluate(sol, truth, outages=(OUTAGE,), t_start=sol.t[0] + 30.0)
        cache[key] = (eng, met)
    return cache[key]


@pytest.mark.parametrize('rpy', [(0.0, 10.0, 0.0), (0.0, 0.0, 5.0)], ids=['tilted', 'yawed'])
def test_misaligned_imu_does_as_well_as_a_straight_one(drive, rpy):
    _, straight = run_mounted(drive, (0.0, 0.0, 0.0))
    eng, met = run_mounted(drive, rpy)
    # measured: straight 0.362 m / 1.02 m, tilted 0.362 / 1.02, yawed 0.338 / 0.83
    assert met.horiz_rmse_m < 1.1 * straight.horiz_rmse_m
    assert met.outage_drift_max_m < 1.3 * straight.outage_drift_max_m + 0.3
    # and the estimate finds the mounting, with an honest sigma
    (roll, pitch, yaw), sig = eng.mounting.report()
    got = np.degrees([pitch, yaw])
    sig = np.degrees(sig[1:])
    assert np.all(np.abs(got - rpy[1:]) < np.maximum(3.0 * sig, 0.1)), (got, sig)
    assert np.all(sig < 0.5)
    assert eng.counters['nhc_rejected'] == 0


def test_without_mount_states_nhc_fights_the_mounting(drive):
    """The same yawed (and tilted) IMU with the mounting taken as straight: NHC rejections."""
    _, straight = run_mounted(drive, (0.0, 0.0, 0.0))
    eng_on, on = run_mounted(drive, (0.0, 0.0, 5.0))
    eng_off, off = run_mounted(drive, (0.0, 0.0, 5.0), {'states.mounting': False})
    # measured: 0 rejections with the states, 131 without (41 with the lock-out inflating
    # the states after the first 5 s of rejections); RMSE 0.34 m against 42 m
    assert eng_on.counters['nhc_rejected'] == 0
    assert eng_off.counters['nhc_rejected'] > 20
    assert off.horiz_rmse_m > 5.0 * on.horiz_rmse_m
    # adaptation off: inflating Q rescues the tilted run (0.46 m drift) by hiding the wrong
    # model; this test is about the model itself
    eng_tilt, tilt = run_mounted(drive, (0.0, 10.0, 0.0),
                                 {'states.mounting': False, 'adapt.enable': False})
    # measured: 945 of 1324 NHC updates rejected, outage drift 2.9 m against 1.0 m
    assert eng_tilt.counters['nhc_rejected'] > 0.5 * eng_tilt.counters['nhc_accepted']
    assert tilt.outage_drift_max_m > 2.0 * straight.outage_drift_max_m


def test_known_mounting_needs_no_estimate(drive):
    """mount.rpy_deg given, states off: the constraints use it, no rejection."""
    eng, met = run_mounted(drive, (0.0, 0.0, 5.0),
                           {'states.mounting': False, 'mount.rpy_deg': [0.0, 0.0, 5.0]})
    _, straight = run_mounted(drive, (0.0, 0.0, 0.0))
    assert eng.counters['nhc_rejected'] == 0
    assert met.horiz_rmse_m < 1.2 * straight.horiz_rmse_m
    rpy, _ = eng.mounting.report()
    assert np.degrees(rpy[2]) == pytest.approx(5.0, abs=1e-9)


def test_mount_states_only_for_ground_vehicle_aiding():
    assert InsEngine(engine_config({'vehicle.kind': 'free'})).idx.MOUNT is None
    # the default vehicle.kind, ground, has NHC on
    assert InsEngine(engine_config({})).idx.MOUNT == slice(15, 17)
    assert InsEngine(engine_config({'vehicle.kind': 'pedestrian'})).idx.MOUNT is None
    assert InsEngine(engine_config({'nhc.enable': True})).idx.MOUNT == slice(15, 17)
    assert InsEngine(engine_config({'input.use_wheel_odom': True})).idx.MOUNT is not None
    idx = InsEngine(engine_config({'nhc.enable': True, 'mount.estimate_roll': True})).idx
    assert idx.mount_axes() == (0, 1, 2)
    assert InsEngine(engine_config({'nhc.enable': True,
                                    'states.mounting': False})).idx.MOUNT is None


def test_start_and_injection_with_mount_states():
    """P0 without MOUNT is extended; the float injection equals `state.correct`."""
    eng = InsEngine(engine_config({'nhc.enable': True, 'mount.estimate_roll': True,
                                   'mount.rpy_deg': [1.0, -2.0, 3.0],
                                   'init.heading_deg': 10.0}))
    nav = NavState(t=1.0, lat=0.7, lon=0.2, h=250.0, vel_ned=np.array([10.0, -3.0, 0.2]),
                   quat_nb=euler_to_quat(0.05, -0.1, 2.0))
    eng.add_imu(1.0, [0, 0, 0], [0, 0, -9.8])
    eng.initialize(nav, np.eye(15))
    P = eng.kf.P
    # (the GPOS states of the default fixcorr.states adapt follow the MOUNT block)
    assert eng.idx.MOUNT == slice(15, 18) and P.shape == (eng.idx.dim, eng.idx.dim)
    np.testing.assert_allclose(np.sqrt(np.diag(P)[eng.idx.MOUNT]), np.radians([2.0, 5.0, 5.0]))
    start = eng.nav_state()
    # a configured heading is the IMU's own: not turned by the mounting yaw
    np.testing.assert_allclose(start.quat_nb, nav.quat_nb)
    np.testing.assert_allclose(np.degrees(eng.mounting.report()[0]), [1.0, -2.0, 3.0])
    dx = np.random.default_rng(0).normal(size=eng.idx.dim) * 1e-3
    eng.propagator.nominal.inject(dx, eng.idx)
    np.testing.assert_allclose(eng.nav_state().quat_vb,
                               correct(start, dx, eng.idx).quat_vb, rtol=1e-12, atol=1e-15)
    # a reset keeps the estimate and its covariance for the next start
    eng.reset('test')
    assert eng.mounting.carried.cov.shape == (3, 3)
    np.testing.assert_allclose(eng.mounting.report()[0],
                               quat_to_euler(correct(start, dx, eng.idx).quat_vb), atol=1e-12)


def test_course_start_heading_takes_the_mounting_yaw():
    """A start from a GNSS course: IMU heading = course + mounting yaw, correlated P0."""
    eng = InsEngine(engine_config({'nhc.enable': True, 'mount.rpy_deg': [0.0, 0.0, 4.0]}))
    nav = NavState(t=1.0, lat=0.7, lon=0.2, h=250.0, vel_ned=np.array([10.0, 0.0, 0.0]),
                   quat_nb=euler_to_quat(0.0, 0.0, 0.0))          # the course: north
    P0 = np.zeros((17, 17))
    P0[:15, :15] = np.eye(15) * 1e-4
    eng.add_imu(1.0, [0, 0, 0], [0, 0, -9.8])
    eng.initialize(nav, P0)
    assert np.degrees(quat_to_euler(eng.nav_state().quat_nb)[2]) == pytest.approx(4.0)
    P = eng.kf.P
    var_m = np.radians(5.0) ** 2
    assert P[8, 8] == pytest.approx(1e-4 + var_m)
    assert P[8, 16] == pytest.approx(var_m)


@pytest.mark.parametrize('rpy, heading', [([0.0, 0.0, 90.0], None), ([0.0, 10.0, 30.0], None),
                                          ([0.0, 0.0, 90.0], 20.0)])
def test_start_places_the_antenna_with_the_vehicle_attitude(rpy, heading):
    """The initializer's start: the antenna where the fix is, whatever the mounting."""
    params = {'nhc.enable': True, 'mount.rpy_deg': rpy, 'gnss.lever_arm': [1.5, 0.3, -0.8]}
    if heading is not None:
        params['init.heading_deg'] = heading     # the IMU's own heading, not a course
    eng = InsEngine(engine_config(params))
    lever = np.array([1.5, 0.3, -0.8])
    ant = (0.7, 0.2, 250.0)
    # as `start_state.start_nav` places it: the antenna moved through the arm with the
    # attitude before the mounting (the course, or the configured heading)
    quat = euler_to_quat(0.02, -0.01, np.radians(heading or 0.0))
    probe = NavState(t=1.0, lat=ant[0], lon=ant[1], h=ant[2], vel_ned=np.zeros(3),
                     quat_nb=quat, lever_arm=lever)
    lat, lon, h = antenna_lla(probe, -lever)
    nav = NavState(t=1.0, lat=lat, lon=lon, h=h, vel_ned=np.array([10.0, 0.0, 0.0]),
                   quat_nb=quat, lever_arm=lever)
    P0 = np.zeros((17, 17))
    P0[:15, :15] = np.eye(15) * 1e-4
    eng.add_imu(1.0, [0, 0, 0], [0, 0, -9.8])
    eng.initialize(nav, P0, placed=True)
    start = eng.nav_state()
    got = antenna_lla(start, select_lever_arm(start, eng.idx, None))
    d = earth.lla_to_ned(*got, *ant)
    # main took the arm with the attitude before the mounting: 0.05 m (yaw 90, course),
    # 0.27 m (pitch 10, yaw 30), 2.16 m (yaw 90, the IMU's own heading) off
    assert np.linalg.norm(d) < 1e-6


def test_vehicle_attitude_removes_the_mounting():
    mat_nv = euler_to_mat(0.02, -0.03, 1.2)                     # the vehicle in n
    mat_vb = euler_to_mat(0.0, np.radians(10.0), np.radians(5.0))
    quat_nb = mat_to_quat(mat_nv @ mat_vb)                      # the IMU in n
    np.testing.assert_allclose(vehicle_attitude(quat_nb, mat_to_quat(mat_vb)), mat_nv,
                               atol=1e-12)


def test_diagnostics_say_the_mounting_yaw_is_unchecked_without_gnss_velocity():
    """No GNSS velocity (fixes only, the Husky): /diagnostics say so; sigmas labelled right."""
    eng = InsEngine(engine_config({'nhc.enable': True, 'mount.rpy_deg': [0.0, 10.0, 0.0]}))
    nav = NavState(t=1.0, lat=0.7, lon=0.2, h=250.0, vel_ned=np.array([10.0, 0.0, 0.0]),
                   quat_nb=euler_to_quat(0.0, 0.0, 0.0))
    P0 = np.zeros((17, 17))
    P0[:15, :15] = np.eye(15) * 1e-4
    eng.add_imu(1.0, [0, 0, 0], [0, 0, -9.8])
    eng.initialize(nav, P0)
    values = eng.mounting.values()
    # main: 'pending' for ever, and the sigmas under an Euler-angle key
    assert values['mount_yaw_check'] == 'unchecked: no GNSS velocity'
    assert 'mount_rotation_sigma_deg' in values and 'mount_sigma_deg' not in values
    assert eng.mounting.summary()['rotation_sigma_deg'][1] == pytest.approx(5.0)
    eng.mounting.check_yaw(GnssVelocity(1.0, np.array([10.0, 0.0, 0.0]), np.eye(3) * 0.01),
                           eng.nav_state())
    assert eng.mounting.values()['mount_yaw_check'] == 'pending'
