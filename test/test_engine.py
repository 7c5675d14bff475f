"""The engine end to end on short seeded simulated drives: timing, gating, honesty."""

import math

from gnss_ins_fusion.analysis import evaluation
from gnss_ins_fusion.core.aiding.gnss import GnssPosition
from gnss_ins_fusion.core.config import engine_config
from gnss_ins_fusion.core.engine import runner
from gnss_ins_fusion.core.engine.ins_engine import InsEngine
from gnss_ins_fusion.core.init.alignment import AlignmentStatus
from gnss_ins_fusion.core.nav import earth
from gnss_ins_fusion.core.nav.imu_grades import preset
from gnss_ins_fusion.core.nav.state import NavState
from gnss_ins_fusion.sim import scenarios
from gnss_ins_fusion.sim.experiment import gnss_measurements, run_drive
from gnss_ins_fusion.sim.gnss_sim import GnssConfig, simulate_gnss
from gnss_ins_fusion.sim.imu_sim import simulate_imu
import numpy as np
import pytest
from sim_helpers import run_from_truth


@pytest.fixture(scope='module')
def drive():
    """Simulate a 150 s drive at 100 Hz with an industrial IMU and 5 Hz GNSS (shared)."""
    truth = scenarios.car_drive(duration=150.0, rate=100.0)
    imu = simulate_imu(truth, preset('industrial'), seed=7, misalignment=False)
    return truth, imu


def _run(truth, imu, cfg, params=None, seed=8):
    gnss = simulate_gnss(truth, cfg, seed=seed)
    p = {'imu.grade': 'industrial'}
    p.update(params or {})
    eng = InsEngine(engine_config(p))
    sol = runner.run(eng, imu.t, imu.gyro, imu.accel, gnss_measurements(gnss), interval=0.1)
    return eng, sol, gnss


def _truth_error(sol, truth):
    k = np.searchsorted(truth.t, sol.t[-1])
    return earth.lla_to_ned(sol.lat[-1], sol.lon[-1], sol.h[-1],
                            truth.lat[k], truth.lon[k], truth.h[k])


def test_alignment_states_and_start(drive):
    truth, imu = drive
    eng = InsEngine(engine_config({'imu.grade': 'industrial'}))
    assert eng.status is AlignmentStatus.WAITING
    eng.add_imu(imu.t[0], imu.gyro[0], imu.accel[0])
    assert eng.status is AlignmentStatus.ALIGNING
    gnss = simulate_gnss(truth, GnssConfig(rate=5.0), seed=1)
    sol = runner.run(eng, imu.t[1:], imu.gyro[1:], imu.accel[1:], gnss_measurements(gnss))
    assert eng.status is AlignmentStatus.NAVIGATING
    # the drive starts at rest: output at once (heading-free, within 5 s of the first fix),
    # the INS once the car moves (the heading is observable: no speed threshold any more)
    assert sol.t[0] <= gnss.t[0] + 5.0
    k = np.searchsorted(truth.t, eng.startup.t_start)
    assert np.linalg.norm(truth.vel_ned[k]) > 0.1
    assert eng.counters['starts'] == 1


def test_gnss_aided_accuracy_and_consistency(drive):
    truth, imu = drive
    eng, sol, gnss = _run(truth, imu, GnssConfig(rate=5.0, sigma_h=1.5, sigma_v=3.0))
    t_eval = sol.t[0] + 40.0
    m = evaluation.evaluate(sol, truth, P=sol.P, t_start=t_eval)
    raw = gnss.pos_error_ned[gnss.t >= t_eval]
    raw_h = np.sqrt(np.mean(raw[:, 0] ** 2 + raw[:, 1] ** 2))
    assert m.horiz_rmse_m < 0.5 * raw_h
    # position NEES of one run stays near 3 on average (honest covariance)
    assert 1.0 < m.nees_pos_mean < 6.0
    assert 3.0 < m.nees_full_mean < 18.0


def test_hot_path_state_is_plain_floats(drive):
    """
    Keep the IMU-rate state Python floats after start-up and updates.

    A numpy scalar that leaks in (the initializer's latitude once did) makes every strapdown
    step ~2.5x slower without changing a single result.
    """
    truth, imu = drive
    eng, _, _ = _run(truth, imu, GnssConfig(rate=5.0))
    assert eng.counters['gnss_pos_accepted'] > 100
    nom, prop = eng.propagator.nominal, eng.propagator
    hot = (nom.pva, nom.vel_prev, nom.gyro_bias, nom.accel_bias, nom.gyro_scale,
           nom.accel_scale, nom.rate_comp, nom.force_comp, prop.dth_prev, prop.dv_prev,
           prop.last[1], prop.last[2])
    kinds = {type(x).__name__ for group in hot for x in group} | {type(prop.t).__name__}
    assert kinds == {'float'}


def test_late_fixes_equal_on_time_fixes(drive):
    """Fixes arriving 0.35 s late are applied at their stamps: same answer as on time."""
    truth, imu = drive
    k0 = 2000                                   # start both engines from the same state

    def run(latency):
        # GNSS only (as before vehicle.kind): with NHC the GNSS NIS moves the adaptive Q
        # scale, which a late fix changes at its arrival, not at its stamp (4 mm at the end;
        # exact with adapt.enable false); test_engine_timing has NHC and ZUPT exact.  The
        # online time-offset estimate likewise solves at each GNSS velocity's arrival, and
        # its uncertainty enters the fixes' R (`TimeOffset.inflate`): off here (1.6 mm); and
        # the adapted GPOS share (`fix_share`) moves their drive at a fix's arrival: never
        # here (73 um; test_fix_error has the states with late fixes)
        return run_from_truth(truth, imu, k0, GnssConfig(rate=5.0, latency=latency),
                              {'vehicle.kind': 'free', 'gnss.time_offset_estimate': 'off',
                               'fixcorr.states': 'never'})
    _, sol0 = run(0.0)
    eng, sol1 = run(0.35)
    assert eng.counters['replays'] > 100
    assert eng.counters['gnss_pos_too_late'] == 0
    assert eng.counters['gnss_pos_accepted'] > 500
    # the real-time outputs differ (a late fix is not known yet), the final ones must not
    assert sol1.t[-1] == sol0.t[-1]
    d = earth.lla_to_ned(sol1.lat[-1], sol1.lon[-1], sol1.h[-1], sol0.lat[-1], sol0.lon[-1],
                         sol0.h[-1])
    assert np.linalg.norm(d) < 1e-6
    np.testing.assert_allclose(sol1.P[-1], sol0.P[-1], rtol=1e-6, atol=1e-12)


def test_too_late_is_counted_not_applied(drive):
    truth, imu = drive
    eng, _, _ = _run(truth, imu, GnssConfig(rate=1.0, latency=1.5),
                     params={'filter.max_delay': 0.5})
    assert eng.counters['gnss_pos_too_late'] > 50


def test_fix_between_imu_samples_is_applied_at_its_time():
    """A fix stamped mid-interval moves the state as if the IMU had sampled at that time."""
    truth = scenarios.static(duration=2.0, rate=10.0)
    spec = preset('perfect')
    imu = simulate_imu(truth, spec, seed=0)

    def engine():
        e = InsEngine(engine_config({'imu.grade': 'industrial', 'filter.max_delay': 0.0,
                                     'vehicle.kind': 'free'}))
        nav = NavState(t=0.0, lat=truth.lat[0], lon=truth.lon[0], h=truth.h[0],
                       vel_ned=np.array([10.0, 0.0, 0.0]), quat_nb=truth.quat_nb[0])
        e.add_imu(imu.t[0], imu.gyro[0], imu.accel[0])
        e.initialize(nav, np.eye(e.idx.dim) * 1e-2)
        return e
    fix = GnssPosition(0.15, truth.lat[0], truth.lon[0], truth.h[0], np.eye(3) * 1e-4)
    a = engine()
    a.add_measurement(fix)
    for k in range(1, 4):
        a.add_imu(imu.t[k], imu.gyro[k], imu.accel[k])
    assert a.records[-1].time == pytest.approx(0.15)
    # the innovation is the distance travelled at 10 m/s North from t=0 to t=0.15: 1.5 m
    assert a.records[-1].y[0] == pytest.approx(1.5, abs=1e-3)


def test_outlier_is_rejected_and_counted(drive):
    truth, imu = drive
    cfg = GnssConfig(rate=5.0, steps=((100.0, 100.3, (80.0, 0.0, 0.0)),))
    eng, sol, _ = _run(truth, imu, cfg)
    assert eng.counters['gnss_pos_rejected'] >= 2
    bad = [r for r in sol.records if r.kind == 'gnss_pos' and not r.accepted]
    assert all(r.reason == 'chi-square gate' for r in bad)
    assert np.linalg.norm(_truth_error(sol, truth)[:2]) < 2.0


def test_robust_igg3_downweights_outlier(drive):
    truth, imu = drive
    cfg = GnssConfig(rate=5.0, steps=((100.0, 100.3, (80.0, 0.0, 0.0)),))
    eng, sol, _ = _run(truth, imu, cfg, params={'gate.gnss_pos.robust': 'igg3'})
    hit = [r for r in sol.records if r.kind == 'gnss_pos' and 100.0 <= r.time < 100.3]
    assert hit and all(np.max(r.weight) > 1e3 for r in hit)
    assert np.linalg.norm(_truth_error(sol, truth)[:2]) < 2.0


def test_bad_imu_samples_are_counted(drive):
    truth, imu = drive
    eng = InsEngine(engine_config({}))
    assert eng.add_imu(1.0, [0, 0, 0], [0, 0, -9.8])
    assert not eng.add_imu(1.0, [0, 0, 0], [0, 0, -9.8])
    assert not eng.add_imu(0.5, [0, 0, 0], [0, 0, -9.8])
    assert not eng.add_imu(2.0, [float('nan'), 0, 0], [0, 0, -9.8])
    assert eng.counters['imu_time_not_increasing'] == 2
    assert eng.counters['imu_nonfinite'] == 1


def test_unknown_heading_converges(drive):
    """Heading from the first GNSS velocity, refined by the filter: < 0.5 deg within 60 s."""
    truth, imu = drive
    eng, sol, _ = _run(truth, imu, GnssConfig(rate=5.0))
    k = np.searchsorted(truth.t, sol.t)
    from gnss_ins_fusion.core.nav.attitude import quat_to_euler
    yaw = np.array([quat_to_euler(q)[2] for q in sol.quat_nb])
    err = np.degrees(np.abs((yaw - truth.euler[k, 2] + math.pi) % (2 * math.pi) - math.pi))
    late = (sol.t > sol.t[0] + 60.0)
    assert err[late].max() < 0.5


def test_monte_carlo_style_short_run_is_seeded():
    """The same seed gives the same answer (determinism of simulator + engine)."""
    truth = scenarios.car_drive(duration=40.0, rate=50.0)
    a = run_drive('industrial', seed=3, truth=truth, eval_start=5.0)
    b = run_drive('industrial', seed=3, truth=truth, eval_start=5.0)
    assert a.metrics.horiz_rmse_m == b.metrics.horiz_rmse_m


def test_engine_injection_equals_state_correct():
    """The engine's float-level correction is the same rule as state.correct."""
    from gnss_ins_fusion.core.nav.attitude import euler_to_quat
    from gnss_ins_fusion.core.nav.state import correct
    eng = InsEngine(engine_config({'states.scale_factors': True, 'states.lever_arm': True,
                                   'states.clock': True}))
    nav = NavState(t=1.0, lat=0.7, lon=0.2, h=250.0, vel_ned=np.array([10.0, -3.0, 0.2]),
                   quat_nb=euler_to_quat(0.05, -0.1, 2.0), gyro_bias=np.array([1e-4, 2e-4, 3e-4]),
                   accel_bias=np.array([0.01, 0.02, -0.03]), gyro_scale=np.full(3, 1e-3),
                   accel_scale=np.full(3, -1e-3), lever_arm=np.array([1.0, 0.5, -1.0]),
                   clock_bias=100.0, clock_drift=1.0)
    eng.add_imu(1.0, [0, 0, 0], [0, 0, -9.8])
    eng.initialize(nav, np.eye(eng.idx.dim))
    dx = np.random.default_rng(0).normal(size=eng.idx.dim) * 1e-3
    eng.propagator.nominal.inject(dx, eng.idx)
    got, want = eng.nav_state(), correct(nav, dx, eng.idx)
    for f in ('lat', 'lon', 'h', 'clock_bias', 'clock_drift'):
        assert getattr(got, f) == pytest.approx(getattr(want, f), rel=1e-12, abs=1e-12), f
    for f in ('vel_ned', 'quat_nb', 'gyro_bias', 'accel_bias', 'gyro_scale', 'accel_scale',
              'lever_arm'):
        np.testing.assert_allclose(getattr(got, f), getattr(want, f), rtol=1e-12, atol=1e-15)


def test_absurd_inputs_are_counted_not_used():
    eng = InsEngine(engine_config({}))
    assert not eng.add_imu(1.0, [0, 0, 0], [0, 0, -9.8 * 1000])          # 1000 g
    assert not eng.add_imu(1.1, [100.0, 0, 0], [0, 0, -9.8])             # 5700 deg/s
    assert eng.counters['imu_out_of_range'] == 2
    eng.add_measurement(GnssPosition(1.0, 2.0, 0.0, 0.0, np.eye(3)))       # lat 115 deg
    eng.add_measurement(GnssPosition(1.0, 0.7, 0.1, 5e6, np.eye(3)))       # 5000 km up
    eng.add_measurement(GnssPosition(1.0, 0.7, 0.1, 10.0, -np.eye(3)))     # bad covariance
    assert eng.counters['gnss_pos_invalid'] == 3
    assert 'covariance' in eng.last_event
