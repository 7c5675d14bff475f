"""The wheel-odometry scale-factor state (ODOSF): model, layout, convergence, carry, report."""

from gnss_ins_fusion.analysis import evaluation
from gnss_ins_fusion.core.aiding.vehicle import WheelOdometry
from gnss_ins_fusion.core.config import engine_config
from gnss_ins_fusion.core.engine import runner
from gnss_ins_fusion.core.engine.ins_engine import InsEngine
from gnss_ins_fusion.core.filter.error_model import noise_rate
from gnss_ins_fusion.core.nav.attitude import euler_to_quat
from gnss_ins_fusion.core.nav.imu_grades import preset
from gnss_ins_fusion.core.nav.state import correct, error_between, NavState, perturb, StateIndex
from gnss_ins_fusion.core.nav.units import deg
from gnss_ins_fusion.msgs.health import engine_status
from gnss_ins_fusion.sim.experiment import gnss_measurements
from gnss_ins_fusion.sim.gnss_sim import GnssConfig, simulate_gnss
from gnss_ins_fusion.sim.imu_sim import simulate_imu
from gnss_ins_fusion.sim.scenarios import car_drive
from gnss_ins_fusion.sim.wheel_sim import simulate_wheel, WheelConfig
import jacobian_check
from jacobian_check import check_fd, rate_est
import numpy as np
import pytest

SCALE = -0.01           # the simulated wheels read 1 % low
OUTAGE = (80.0, 105.0)
WHEELS = {'imu.grade': 'industrial', 'input.use_wheel_odom': True,
          'odom.sigma_speed_rel': 0.0}


def _nav():
    rng = np.random.default_rng(4)
    nav = NavState(t=1.0, lat=deg(47.0), lon=deg(8.0), h=400.0,
                   vel_ned=np.array([11.0, -6.0, 0.3]),
                   quat_nb=euler_to_quat(deg(3.0), deg(-5.0), deg(-30.0)),
                   gyro_bias=rng.normal(0, 1e-3, 3), accel_bias=rng.normal(0, 0.05, 3),
                   gyro_scale=rng.normal(0, 3e-3, 3), accel_scale=rng.normal(0, 3e-3, 3),
                   quat_vb=euler_to_quat(deg(1.0), deg(4.0), deg(-3.0)), odo_scale=0.012)
    raw = (1.0 + nav.gyro_scale) * np.array([0.05, -0.1, 0.4]) + nav.gyro_bias
    nav.omega_ib_b = rate_est(nav, raw)
    return nav, raw


def test_odometry_row_with_the_scale_state_matches_finite_differences(monkeypatch):
    monkeypatch.setitem(jacobian_check.EPS, 'ODOSF', 1e-4)
    nav, raw = _nav()
    idx = StateIndex.build(scale_factors=True, mounting=3, odo_scale=True, time_offset=True)
    odo = WheelOdometry(1.0, 12.0, 0.05, yaw_rate=0.3, sigma_yaw_rate=0.01,
                        lever_arm=(-1.4, 0.2, 0.4))
    H = check_fd(odo, nav, idx, raw)
    # speed = (1 + k) v_fwd: H_k is the forward speed, and the prediction is scaled
    z_plain, H_plain, _ = odo.model(nav, StateIndex.build(scale_factors=True, mounting=3))
    v_fwd = z_plain[0] + 12.0
    z, _, _ = odo.model(nav, idx)
    assert z[0] == pytest.approx(1.012 * v_fwd - 12.0, abs=1e-12)
    assert H[0, idx.ODOSF.start] == pytest.approx(v_fwd, abs=1e-12)
    np.testing.assert_allclose(H[0, idx.VEL], 1.012 * H_plain[0, idx.VEL], atol=1e-12)
    assert H[1, idx.ODOSF.start] == 0.0     # the yaw rate does not see the wheel radius


def test_state_layout_and_correction():
    idx = StateIndex.build(mounting=2, odo_scale=True, time_offset=True)
    assert idx.ODOSF == slice(17, 18) and idx.TOFF == slice(18, 19) and idx.dim == 19
    assert 'ODOSF0' in idx.names()
    nav, _ = _nav()
    dx = np.zeros(idx.dim)
    dx[idx.ODOSF.start] = 0.003
    est = perturb(nav, dx, idx)
    assert est.odo_scale == pytest.approx(0.015)
    assert error_between(est, nav, idx)[idx.ODOSF.start] == pytest.approx(0.003)
    assert correct(est, dx, idx).odo_scale == pytest.approx(0.012)


def test_the_state_exists_only_with_wheel_odometry():
    on = engine_config({'input.use_wheel_odom': True, 'odom.scale_random_walk': 2e-4})
    assert InsEngine(on).idx.ODOSF is not None
    assert on.noise.odo_scale_psd == pytest.approx(4e-8)
    idx = InsEngine(on).idx
    assert noise_rate(idx, on.noise)[idx.ODOSF.start, idx.ODOSF.start] == pytest.approx(4e-8)
    assert InsEngine(engine_config({})).idx.ODOSF is None
    off = engine_config({'input.use_wheel_odom': True, 'states.odom_scale': False})
    assert InsEngine(off).idx.ODOSF is None


@pytest.fixture(scope='module')
def drive():
    truth = car_drive(duration=120.0, rate=50.0)
    gnss = simulate_gnss(truth, GnssConfig(rate=1.0, sigma_h=1.5, sigma_v=3.0, sigma_vel=0.1,
                                           outages=(OUTAGE,)), seed=1)
    imu = simulate_imu(truth, preset('industrial'), seed=3)
    wheel = simulate_wheel(truth, WheelConfig(scale_error=SCALE, sigma_speed=0.05), seed=1)
    meas = sorted(gnss_measurements(gnss) + wheel, key=lambda m: m[0])
    out = {}
    for state in (True, False):
        eng = InsEngine(engine_config(dict(WHEELS, **{'states.odom_scale': state})))
        sol = runner.run(eng, imu.t, imu.gyro, imu.accel, list(meas), interval=0.1)
        out[state] = (eng, evaluation.evaluate(sol, truth, outages=(OUTAGE,),
                                               t_start=sol.t[0] + 30.0))
    return out


def test_the_state_converges_to_the_wheel_scale_with_an_honest_sigma(drive):
    eng, met = drive[True]
    k, sigma = eng.odo_scale.report()
    # measured: k -0.01031 +- 0.00061 (a 150 s drive, seeds 1-3: -0.0100, -0.0102, -0.0101,
    # each +- 0.0008)
    assert abs(k - SCALE) < 3.0 * sigma, (k, sigma)
    assert sigma < 0.1 * abs(SCALE)           # from the 2 % it started with
    assert eng.counters['odom_rejected'] == 0
    # without the state the 1 % reads as a speed error the 0.05 m/s sigma cannot hold:
    # measured 0.44 m against 5.09 m (outage drift 0.70 m against 7.95 m)
    _, off = drive[False]
    assert met.horiz_rmse_m < 0.3 * off.horiz_rmse_m
    assert met.outage_drift_max_m < 0.3 * off.outage_drift_max_m


def test_the_estimate_outlives_a_reset_and_is_reported(drive):
    eng, _ = drive[True]
    k, sigma = eng.odo_scale.report()
    values = engine_status(eng, eng.time)[2]
    assert values['odom_scale_error_pct'] == f'{100.0 * k:+.3f}'
    assert float(values['odom_scale_sigma_pct']) == pytest.approx(100.0 * sigma, abs=1e-3)
    assert eng.odo_scale.summary() == {'estimated': True, 'scale_error': k, 'sigma': sigma}
    # a run that never navigated has the prior only: not 'estimated' (red team: the Husky
    # replayed with --odom-topic and no configuration said estimated, k 0.0, sigma 0.02)
    idle = InsEngine(engine_config({'input.use_wheel_odom': True}))
    assert idle.odo_scale.summary() == {'estimated': False, 'scale_error': 0.0, 'sigma': 0.02}
    nav = eng.nav_state()
    eng.reset('test')
    assert eng.odo_scale.report() == pytest.approx((k, sigma))
    eng.initialize(NavState(t=nav.t, lat=nav.lat, lon=nav.lon, h=nav.h,
                            vel_ned=nav.vel_ned, quat_nb=nav.quat_nb), np.eye(15) * 1e-2)
    assert eng.propagator.nominal.odo_scale == pytest.approx(k)
    assert eng.odo_scale.report() == pytest.approx((k, sigma))
    assert not InsEngine(engine_config({})).odo_scale.values()
