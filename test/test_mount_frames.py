"""Lever arms in the vehicle frame, the vehicle's published attitude, a backwards IMU."""

from gnss_ins_fusion.core.aiding.gnss import antenna_lla, GnssPosition, GnssVelocity
from gnss_ins_fusion.core.aiding.gnss_raw import GnssRaw
from gnss_ins_fusion.core.aiding.vehicle import NonHolonomic
from gnss_ins_fusion.core.config import engine_config
from gnss_ins_fusion.core.engine import runner
from gnss_ins_fusion.core.engine.ins_engine import InsEngine
from gnss_ins_fusion.core.engine.mount_yaw import YawCheck
from gnss_ins_fusion.core.engine.mounting import vehicle_covariance
from gnss_ins_fusion.core.engine.nominal import Nominal
from gnss_ins_fusion.core.nav import earth
from gnss_ins_fusion.core.nav.attitude import (euler_to_quat, mat_to_quat, quat_to_euler,
                                               quat_to_mat)
from gnss_ins_fusion.core.nav.state import perturb, StateIndex
from gnss_ins_fusion.core.nav.units import deg
from gnss_ins_fusion.msgs import odometry
from gnss_ins_fusion.sim import scenario_set
from jacobian_check import check_fd, LAYOUTS
import numpy as np
import pytest
from test_aiding_gnss import _truth as gnss_truth
from test_aiding_gnss_raw import _exact_epoch, _raw, _truth as raw_truth
from test_aiding_vehicle import _level, _set_rate_nb

TILT = euler_to_quat(deg(2.0), deg(-10.0), deg(5.0))      # IMU in the vehicle: tilted, yawed


def _tilted_truth(seed):
    nav, raw = gnss_truth(seed=seed)
    nav.quat_vb = TILT
    return nav, raw


# ------------------------------------------------------------------ lever arms
def test_gnss_lever_arm_is_turned_by_the_mounting():
    """The configured arm is the vehicle's: the antenna sits at C_n^v l^v, whatever the IMU."""
    nav, _ = _tilted_truth(0)
    lever_v = np.array([1.2, 0.0, -1.4])
    # the antenna at r + C_n^v l^v = r + C_n^b (C_v^b^T l^v)
    lat, lon, h = antenna_lla(nav, nav.mat_vb.T @ lever_v)
    z, _, _ = GnssPosition(10.0, lat, lon, h, np.eye(3), lever_arm=lever_v).model(
        nav, StateIndex.build(mounting=2))
    np.testing.assert_allclose(z, 0.0, atol=1e-6)
    # taken as an arm of the IMU case instead, the antenna is 0.32 m away (10 deg x 1.84 m)
    lat0, lon0, h0 = antenna_lla(nav, lever_v)
    z0, _, _ = GnssPosition(10.0, lat0, lon0, h0, np.eye(3), lever_arm=lever_v).model(
        nav, StateIndex.build(mounting=2))
    assert 0.25 < np.linalg.norm(z0) < 0.45


@pytest.mark.parametrize('name', ['mount2', 'full_mount3', 'full_toff'])
@pytest.mark.parametrize('kind', ['pos', 'vel'])
def test_gnss_mount_jacobian_finite_difference(name, kind):
    idx = LAYOUTS[name]
    nav, raw = _tilted_truth(5)
    if kind == 'pos':
        lat, lon, h = antenna_lla(nav, nav.lever_arm)
        meas = GnssPosition(10.0, lat, lon + 1e-7, h - 1.0, np.eye(3), lever_arm=[0.9, 0.3, -1.2])
    else:
        meas = GnssVelocity(10.0, nav.vel_ned + [0.1, 0.2, -0.1], np.eye(3),
                            lever_arm=[0.9, 0.3, -1.2])
    H = check_fd(meas, nav, idx, raw, atol=1e-6 if kind == 'pos' else 1e-7)
    if idx.LEVER is None:
        # the mounting moves the antenna: 1.5 m arm -> about 1.5 m/rad
        assert np.abs(H[:, idx.MOUNT]).max() > (0.5 if kind == 'pos' else 0.05)


@pytest.mark.parametrize('use_rate', [True, False])
def test_tight_mount_jacobian_finite_difference(use_rate):
    """Pseudoranges and rates with a vehicle-frame arm on a tilted IMU: H_MOUNT too."""
    idx = StateIndex.build(clock=True, n_isb=1, mounting=2)
    nav, raw = raw_truth(seed=1)
    nav.quat_vb = TILT
    epoch = _exact_epoch(nav, seed=4)
    epoch['pseudorange'] = epoch['pseudorange'] + np.linspace(-3.0, 3.0, 8)
    meas = GnssRaw(10.0, 1.3e9, lever_arm=[0.9, 0.3, -1.2], settings=_raw(
        systems='GE', elevation_mask_deg=-90.0, use_rate=use_rate), **epoch)
    H = check_fd(meas, nav, idx, raw, atol=2e-6, rtol=2e-5,
                 eps={'ATT': 1e-3, 'BG': 1e-4, 'MOUNT': 1e-3})
    assert np.abs(H[:8, idx.MOUNT]).max() > 0.5


def test_nhc_lever_arm_is_the_vehicles():
    """A rear-axle point given in the vehicle frame: the same NHC on a straight or tilted IMU."""
    rear = [-1.5, 0.0, 0.3]
    z = {}
    for name, quat_vb in (('straight', (1.0, 0.0, 0.0, 0.0)), ('tilted', TILT)):
        nav = _level(deg(30.0), 5.0 * np.array([np.cos(deg(30.0)), np.sin(deg(30.0)), 0.0]))
        mat_nv = quat_to_mat(nav.quat_nb)
        nav.quat_vb = np.array(quat_vb, dtype=float)
        nav.quat_nb = mat_to_quat(mat_nv @ nav.mat_vb)          # C_n^b = C_n^v C_v^b
        # the vehicle turns right at 0.4 rad/s about its own z
        _set_rate_nb(nav, nav.mat_vb.T @ np.array([0.0, 0.0, 0.4]))
        z[name] = NonHolonomic(0.0, 0.1, 0.1, lever_arm=rear).model(
            nav, StateIndex.build(mounting=2))[0]
    # w x l = (0, 0, 0.4) x (-1.5, 0, 0.3) = (0, -0.6, 0)
    np.testing.assert_allclose(z['straight'], [-0.6, 0.0], atol=1e-9)
    np.testing.assert_allclose(z['tilted'], z['straight'], atol=1e-9)


# ------------------------------------------------------------------ the vehicle's attitude
def test_vehicle_covariance_is_the_vehicle_attitude_error():
    """phi_v = phi - C_n^v m: the covariance of the vehicle frame's attitude error."""
    idx = StateIndex.build(mounting=3)
    nav, _ = _tilted_truth(1)
    mat_nv = nav.mat_nb @ nav.mat_vb.T
    rng = np.random.default_rng(3)
    A = rng.normal(size=(idx.dim, idx.dim)) * 1e-3
    P = A @ A.T
    out = vehicle_covariance(P, idx, mat_nv)
    # linear map dx -> phi_v from the perturbed frames themselves
    J = np.zeros((3, idx.dim))
    for k in range(idx.dim):
        dx = np.zeros(idx.dim)
        dx[k] = 1e-6
        est = perturb(nav, dx, idx)
        m = (quat_to_mat(est.quat_nb) @ quat_to_mat(est.quat_vb).T) @ mat_nv.T
        # C_est C^T = I - [phi_v x]
        J[:, k] = 0.5 * np.array([m[2, 1] - m[1, 2], m[0, 2] - m[2, 0],
                                  m[1, 0] - m[0, 1]]) / -1e-6
    np.testing.assert_allclose(out[idx.ATT, idx.ATT], J @ P @ J.T, rtol=1e-4, atol=1e-12)
    np.testing.assert_allclose(out[idx.ATT, idx.POS], J @ P[:, idx.POS], rtol=1e-4,
                               atol=1e-12)
    np.testing.assert_allclose(out[idx.POS, idx.POS], P[idx.POS, idx.POS])
    assert vehicle_covariance(P, StateIndex.build(), mat_nv) is not None


@pytest.fixture(scope='module')
def tilted_run():
    """car_tilted_imu (IMU pitched 10 deg, not configured), seed 0: engine and solution."""
    sc = scenario_set.build('car_tilted_imu', 0)
    eng = InsEngine(engine_config({'imu.grade': sc.grade,
                                   'gnss.lever_arm': list(sc.lever_arm)}))
    sol = runner.run(eng, sc.imu.t, sc.imu.gyro, sc.imu.accel, sc.measurements, interval=0.5)
    return sc, eng, sol


def test_published_attitude_is_the_vehicles(tilted_run):
    """The tilted IMU: the output's pitch is the car's (about 0), not the IMU case's 10 deg."""
    sc, eng, sol = tilted_run
    t_row, pva, rate = eng.output_row()
    pitch_out = np.degrees(quat_to_euler(pva[6:10])[1])
    pitch_imu = np.degrees(quat_to_euler(eng.nav_state().quat_nb)[1])
    pitch_car = np.degrees(quat_to_euler(sc.truth.interpolate(np.array([t_row])).quat_nb[0])[1])
    assert abs(pitch_imu - pitch_car - 10.0) < 1.0        # the engine's IMU attitude
    assert abs(pitch_out - pitch_car) < 0.5               # what it publishes
    # so does the solution over the drive (after the mounting converged)
    late = sol.t > 60.0
    truth = sc.truth.interpolate(sol.t[late])
    d_pitch = [quat_to_euler(q)[1] - quat_to_euler(p)[1]
               for q, p in zip(sol.quat_nb[late], truth.quat_nb)]
    assert np.degrees(np.abs(d_pitch)).max() < 0.5
    # the Odometry message carries it: q_enu_flu of the vehicle, its rate about its own z
    values = odometry.OdometryValues(eng.idx, (pva[0], pva[1], pva[2])).values(
        pva, rate, eng.covariance())
    q_xyzw = values[3:7]
    rows = odometry.rows_from_blocks(np.array([pva]), np.array([rate]), (pva[0], pva[1], pva[2]))
    np.testing.assert_allclose(rows[0, 3:7], q_xyzw, atol=1e-12)
    # the orientation covariance is the vehicle's (phi - C_n^v m), not the IMU's: ROS rot
    # x, y, z (ENU) = NED phi_E, phi_N, -phi_D
    P = eng.covariance()
    a = eng.idx.ATT.start
    P_v = vehicle_covariance(P, eng.idx, quat_to_mat(pva[6:10]))
    rot = [values[7 + 6 * k + k] for k in (3, 4, 5)]
    np.testing.assert_allclose(rot, [P_v[a + 1, a + 1], P_v[a, a], P_v[a + 2, a + 2]],
                               rtol=1e-9)
    assert abs(rot[2] - P[a + 2, a + 2]) > 0.01 * P[a + 2, a + 2]   # the mounting is in it
    # the replay's batches carry the same
    batch = odometry.odometry_rows(np.array([pva]), np.array([rate]), [P], [0], eng.idx,
                                   (pva[0], pva[1], pva[2]))
    np.testing.assert_allclose(batch[0], values, rtol=1e-9, atol=1e-12)
    assert eng.counters['mount_yaw_reseeded'] == 0
    assert eng.mounting.yaw_check.verdict == 'confirmed'


# ------------------------------------------------------------------ a backwards IMU
def _mounted_run(yaw_deg, seed=1, duration=80.0):
    truth = scenario_set._car_truth(seed, duration=duration)
    sc = scenario_set._assemble('car_mounted', '', truth, seed, 'industrial',
                                scenario_set.CAR_GNSS, vibration=scenario_set.CAR_VIBRATION,
                                mount_rpy_deg=(0.0, 0.0, yaw_deg), mount_known=False)
    eng = InsEngine(engine_config({'imu.grade': sc.grade,
                                   'gnss.lever_arm': list(sc.lever_arm)}))
    sol = runner.run(eng, sc.imu.t, sc.imu.gyro, sc.imu.accel, sc.measurements, interval=0.5)
    return sc, eng, sol


@pytest.mark.parametrize('yaw', [180.0, -90.0])
def test_backwards_or_sideways_imu_is_reseeded(yaw):
    """An IMU turned 180 or 90 deg, not configured: found, re-seeded, then navigates."""
    sc, eng, sol = _mounted_run(yaw)
    # measured (seed 1, 80 s): re-seeded once, 16-27 s; then 0.2 m, the yaw within 0.1 deg
    assert eng.counters['mount_yaw_reseeded'] == 1
    assert eng.counters['mount_yaw_reseeded_heading'] == 1
    rpy, sig = eng.mounting.report()
    err = (np.degrees(rpy[2]) - yaw + 180.0) % 360.0 - 180.0
    assert abs(err) < max(3.0 * np.degrees(sig[2]), 0.5)
    assert eng.mounting.values()['mount_yaw_check'].startswith('confirmed')
    late = sol.t > 45.0
    truth = sc.truth.interpolate(sol.t[late])
    r_m, r_n = earth.radii(float(truth.lat[0]))
    dn = (sol.lat[late] - truth.lat) * r_m
    de = (sol.lon[late] - truth.lon) * r_n * np.cos(truth.lat)
    assert np.sqrt(np.mean(dn ** 2 + de ** 2)) < 0.6
    assert eng.status.name == 'NAVIGATING'


def test_yaw_check_verdicts():
    """The acceleration check: a 180 deg turned INS increment; a consistent one confirms."""
    for turn, want in ((np.pi, 'heading'), (0.1, None)):
        chk = YawCheck()
        rot = np.array([[np.cos(turn), -np.sin(turn)], [np.sin(turn), np.cos(turn)]])
        found = None
        for k in range(80):
            t = 0.2 * k
            v = np.array([10.0 + 1.5 / 0.3 * np.sin(0.3 * t),
                          1.5 / 0.3 * (1.0 - np.cos(0.3 * t)), 0.0])
            # the INS's increment since the start, turned, with an accelerometer bias of
            # its own (0.4 m/s^2: the centring takes it out)
            dv_i = rot @ (v[:2] - [10.0, 0.0]) + 0.4 * t
            found = found or chk.add(t, v, tuple(dv_i), (10.0, 0.0, 0.0))
        if want is None:
            assert found is None and chk.verdict == 'confirmed'
        else:
            assert found[0] == want and abs(abs(found[1]) - np.pi) < 0.2
            assert chk.sigma < np.radians(5.0)


def test_yaw_check_refuses_noise_and_keeps_evidence():
    """Evidence that is not decisive re-seeds nothing; a restart keeps it, in the m_true frame."""
    rng = np.random.default_rng(2)
    chk = YawCheck()
    dv = np.zeros(2)
    for k in range(60):
        # the INS's increments unrelated to the GNSS ones: no verdict either way
        dv += rng.normal(size=2) * 1.5
        v = (10.0 + rng.normal() * 1.5, rng.normal() * 1.5, 0.0)
        assert chk.add(float(k), v, tuple(dv), (10.0, 0.0, 0.0)) is None
    assert chk.verdict == 'pending'
    # 180 deg off (m_start - m_true = pi): half the evidence, a restart under a mounting
    # already turned by 90 deg (eps = -pi/2 then), the other half: one consistent verdict
    chk = YawCheck()
    found = None
    for part, (m_start, eps) in enumerate(((0.0, np.pi), (np.pi / 2, -np.pi / 2))):
        chk.restart()
        chk.yaw_start = m_start
        rot = np.array([[np.cos(eps), -np.sin(eps)], [np.sin(eps), np.cos(eps)]])
        for k in range(3):
            t = 100.0 * part + k
            v = np.array([10.0 + 2.5 * np.sin(0.8 * t), 2.5 * np.cos(0.8 * t), 0.0])
            found = found or chk.add(t, v, tuple(rot @ v[:2]), (10.0, 0.0, 0.0))
        if part == 0:
            assert found is None and chk.verdict == 'pending'    # not enough yet
    assert found[0] == 'heading' and abs(found[1] + np.pi / 2) < 0.05
    # a vehicle-frame velocity along -x (heading right, mounting yaw 180 deg off)
    chk = YawCheck()
    chk.verdict = 'heading confirmed'
    found = [chk.add(1.0 * k, (8.0, 0.0, 0.0), None, (-8.0, 0.1, 0.0)) for k in range(40)]
    hits = [k for k, f in enumerate(found) if f is not None]
    assert hits == [30]                             # once, 30 s after the first epoch
    kind, err = found[30]
    assert kind == 'in_place' and abs(abs(err) - np.pi) < 0.1


def test_free_increment_is_not_rotated_by_updates():
    """The check's INS increment: C_n^b dv, with the updates' attitude corrections undone."""
    nav, _ = _tilted_truth(2)
    idx = StateIndex.build(mounting=2)
    nom = Nominal(nav)
    nom.dv_free = (0.0, 0.0)
    dv = (0.3, -0.2, -9.8)
    nom.add_free_increment(dv)
    first = np.array(nom.dv_free)
    np.testing.assert_allclose(first, (nav.mat_nb @ dv)[:2], atol=1e-12)
    # an update turns the attitude by 1 rad about D and tilts it by 0.05 rad
    dx = np.zeros(idx.dim)
    dx[idx.ATT] = (0.05, -0.03, 1.0)
    nom.inject(dx, idx)
    nom.add_free_increment(dv)
    np.testing.assert_allclose(np.array(nom.dv_free) - first, first, atol=1e-9)
    # while C_n^b itself moved it by about 1 rad
    turned = quat_to_mat(nom.pva[6:10]) @ dv
    assert np.linalg.norm(turned[:2] - first) > 0.5 * np.linalg.norm(first)


def test_yaw_check_ignores_accelerations_of_velocity_noise():
    """Fix-difference velocities of a slow rover: their accelerations are noise, no verdict."""
    sigma = 4.2          # [m/s] per axis: 1 Hz differences of 3 m fixes
    reseeded = {0.0: 0, 2.0 * sigma ** 2: 0}
    for var_h in reseeded:
        for seed in range(20):
            rng = np.random.default_rng(seed)
            chk = YawCheck()
            found = None
            for k in range(120):
                v = np.array([0.4, 0.0, 0.0])
                v[:2] += rng.normal(0.0, sigma, 2)
                found = found or chk.add(float(k), v, rng.normal(0.0, 0.1, 3), v, var_h)
            reseeded[var_h] += found is not None
            if var_h > 0.0:
                assert chk.verdict == 'pending'
    # measured: the single-sample check re-seeded 14 of 20 without the covariance; the
    # INS increments unrelated to those velocities fail the fit (sigma, correlation) anyway
    assert reseeded[0.0] == 0
    assert reseeded[2.0 * sigma ** 2] == 0
    # the gate itself: an INS that follows the noise turned 180 deg is a consistent fit
    # (re-seeded without the covariance), but no window stands out from the noise
    for var_h, want in ((0.0, 'heading'), (2.0 * sigma ** 2, None)):
        rng = np.random.default_rng(1)
        chk = YawCheck()
        found = None
        for k in range(120):
            v = np.array([0.4, 0.0, 0.0])
            v[:2] += rng.normal(0.0, sigma, 2)
            found = found or chk.add(float(k), v, tuple(-v[:2]), v, var_h)
        assert (found and found[0]) == want
