"""IMU simulator: error model equation, noise/bias statistics, determinism."""

from gnss_ins_fusion.core.nav import units
from gnss_ins_fusion.core.nav.imu_grades import preset
from gnss_ins_fusion.sim import scenarios
from gnss_ins_fusion.sim.imu_errors import gauss_markov
from gnss_ins_fusion.sim.imu_sim import simulate_imu, static_recording
from gnss_ins_fusion.sim.trajectory import generate_truth, Segment
import numpy as np
import pytest


@pytest.fixture(scope='module')
def moving():
    segs = [Segment('accelerate', 4.0, speed=10.0), Segment('turn', 6.0, turn_angle=1.2)]
    return generate_truth(segs, 'car', rate=100.0)


def test_perfect_imu_is_truth(moving):
    imu = simulate_imu(moving, preset('perfect'), seed=1)
    assert np.array_equal(imu.gyro, moving.omega_ib_b)
    assert np.array_equal(imu.accel, moving.f_ib_b)
    assert imu.rate == pytest.approx(100.0)


def test_error_model_equation(moving):
    spec = preset('consumer')
    imu = simulate_imu(moving, spec, seed=2)
    for name, ideal in (('gyro', moving.omega_ib_b), ('accel', moving.f_ib_b)):
        s, m = getattr(imu, f'{name}_scale'), getattr(imu, f'{name}_misalignment')
        assert np.all(np.diag(m) == 0.0) and np.any(m != 0.0) and np.all(s != 0.0)
        gain = np.eye(3) + np.diag(s) + m
        rebuilt = ideal @ gain.T + getattr(imu, f'{name}_bias') + getattr(imu, f'{name}_noise')
        np.testing.assert_allclose(getattr(imu, name), rebuilt, rtol=0, atol=1e-15)


def test_white_noise_std():
    spec = preset('industrial')
    rate = 200.0
    imu = static_recording(spec, duration=100.0, rate=rate, seed=3)
    sg = units.arw_to_si(spec.arw) * np.sqrt(rate)
    sa = units.vrw_to_si(spec.vrw) * np.sqrt(rate)
    assert imu.gyro_noise.std() == pytest.approx(sg, rel=0.02)
    assert imu.accel_noise.std() == pytest.approx(sa, rel=0.02)
    # Measured minus its slowly varying parts is the white noise.
    resid = imu.gyro - imu.gyro.mean(axis=0) - (imu.gyro_bias - imu.gyro_bias.mean(axis=0))
    assert resid.std() == pytest.approx(sg, rel=0.03)
    # Noise of a 100-Hz recording has sqrt(2) less sigma (same density).
    imu100 = static_recording(spec, duration=100.0, rate=100.0, seed=3)
    assert imu100.gyro_noise.std() == pytest.approx(sg / np.sqrt(2.0), rel=0.03)


def test_gauss_markov_statistics():
    t = np.arange(40000) * 0.01
    x = gauss_markov(np.random.default_rng(5), t, 2.0, 0.1)
    assert x.std() == pytest.approx(2.0, rel=0.06)
    lag1 = np.mean(x[1:] * x[:-1]) / np.mean(x * x)
    assert lag1 == pytest.approx(np.exp(-0.01 / 0.1), abs=0.02)
    # Irregular times: the per-step recursion, same statistics.
    tj = t + np.random.default_rng(6).uniform(-0.003, 0.003, t.size)
    tj[0] = 0.0
    xj = gauss_markov(np.random.default_rng(7), tj, 2.0, 0.1)
    assert xj.std() == pytest.approx(2.0, rel=0.06)
    # Infinite correlation time: a random constant.
    xc = gauss_markov(np.random.default_rng(8), t[:10], 2.0, np.inf)
    assert np.all(xc == xc[0])


def test_bias_processes():
    # Short correlation time so one record holds many correlation times.
    spec = preset('consumer').replace(gyro_bias_corr_time=0.5, accel_bias_corr_time=0.5,
                                      gyro_bias_turn_on=0.0, accel_bias_turn_on=0.0)
    imu = static_recording(spec, duration=300.0, rate=50.0, seed=9)
    assert imu.gyro_bias.std() == pytest.approx(units.deg_per_h_to_si(10.0), rel=0.08)
    assert imu.accel_bias.std() == pytest.approx(units.mg_to_si(0.2), rel=0.08)
    # Turn-on bias over many runs.
    truth = scenarios.static(duration=0.1, rate=100.0)
    spec = preset('industrial')
    runs = [simulate_imu(truth, spec, seed=k) for k in range(300)]
    ons = np.array([r.gyro_turn_on for r in runs])
    assert ons.std() == pytest.approx(units.deg_per_h_to_si(30.0), rel=0.1)
    gm0 = np.array([r.accel_bias[0] - r.accel_turn_on for r in runs])
    assert gm0.std() == pytest.approx(units.mg_to_si(0.01), rel=0.1)
    scales = np.array([r.accel_scale for r in runs])
    assert scales.std() == pytest.approx(units.ppm_to_si(500.0), rel=0.1)
    mis = np.array([r.gyro_misalignment[~np.eye(3, dtype=bool)] for r in runs])
    assert mis.std() == pytest.approx(0.2e-3, rel=0.1)


def test_determinism_and_independence(moving):
    spec = preset('tactical')
    a = simulate_imu(moving, spec, seed=11)
    b = simulate_imu(moving, spec, seed=11)
    c = simulate_imu(moving, spec, seed=12)
    assert np.array_equal(a.gyro, b.gyro) and np.array_equal(a.accel, b.accel)
    assert not np.array_equal(a.gyro, c.gyro)
    d = simulate_imu(moving, spec, seed=11, misalignment=False, scale=False)
    assert (np.array_equal(a.gyro_noise, d.gyro_noise)
            and np.array_equal(a.accel_bias, d.accel_bias))
    assert np.all(d.gyro_misalignment == 0.0) and np.all(d.accel_scale == 0.0)
    e = simulate_imu(moving, spec, seed=11, noise=False, bias=False)
    assert np.all(e.gyro_noise == 0.0) and np.all(e.accel_bias == 0.0)


def test_quantization(moving):
    spec = preset('consumer').replace(gyro_quantization=0.01, accel_quantization=0.005)
    imu = simulate_imu(moving, spec, seed=1)
    lsb = units.deg(0.01)
    np.testing.assert_allclose(imu.gyro / lsb, np.round(imu.gyro / lsb), atol=1e-6)
    np.testing.assert_allclose(imu.accel / 0.005, np.round(imu.accel / 0.005), atol=1e-6)
    raw = simulate_imu(moving, spec, seed=1, quantization=False)
    assert np.abs(imu.gyro - raw.gyro).max() <= lsb / 2 + 1e-12


def test_static_recording_gravity():
    imu = static_recording(preset('navigation'), duration=10.0, rate=100.0, seed=0)
    assert len(imu) == 1001
    assert imu.accel[:, 2].mean() == pytest.approx(-9.806, abs=0.002)    # FRD, level
