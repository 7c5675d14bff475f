"""The static IMU simulator (sim.static_imu) and its flicker bias (sim.imu_errors)."""

import math

from gnss_ins_fusion.analysis.allan_fit import gm_avar
from gnss_ins_fusion.core.nav.imu_grades import preset
from gnss_ins_fusion.sim import scenarios
from gnss_ins_fusion.sim.imu_errors import flicker_components
from gnss_ins_fusion.sim.imu_sim import simulate_imu
from gnss_ins_fusion.sim.static_imu import StaticImu
import numpy as np
import pytest


# ---------------------------------------------------------------------------------------------
# sim.static_imu

def _record(imu, duration, chunk):
    parts = list(imu.chunks(duration, chunk))
    return tuple(np.concatenate([p[k] for p in parts]) for k in range(3))


@pytest.mark.parametrize('bias_model', ['flicker', 'gauss_markov'])
def test_static_imu_data_do_not_depend_on_chunk_size(bias_model):
    spec = preset('consumer')
    a = _record(StaticImu(spec, 100.0, seed=4, bias_model=bias_model), 30.0, 1000)
    b = _record(StaticImu(spec, 100.0, seed=4, bias_model=bias_model), 30.0, 1 << 18)
    c = _record(StaticImu(spec, 100.0, seed=4, bias_model=bias_model), 30.0, 777)
    assert a[0].shape == (3000,) and a[1].shape == (3000, 3) and a[2].shape == (3000, 3)
    for u, v, w in zip(a, b, c):
        np.testing.assert_allclose(u, v, rtol=0, atol=1e-15)
        np.testing.assert_allclose(u, w, rtol=0, atol=1e-15)
    np.testing.assert_allclose(a[0], np.arange(3000) / 100.0)
    d = StaticImu(spec, 100.0, seed=5, bias_model=bias_model).record(30.0)
    assert not np.allclose(a[1], d[1])


def test_static_imu_at_rest_reads_minus_g_on_down_axis():
    """FRD body: f = C_n^b (0, 0, -g): level, the z accelerometer reads -g."""
    spec = preset('industrial')
    _, gyro, accel = StaticImu(spec, 100.0, seed=1).record(20.0)
    mean = accel.mean(axis=0)
    assert -9.9 < mean[2] < -9.7
    assert np.all(np.abs(mean[:2]) < 0.1)
    assert np.all(np.abs(gyro.mean(axis=0)) < math.radians(0.1))


def test_static_imu_perfect_spec_is_the_ideal_specific_force_with_attitude():
    roll, pitch = 0.1, -0.2
    truth = scenarios.static(duration=1.0, rate=100.0, roll=roll, pitch=pitch)
    _, gyro, accel = StaticImu(preset('perfect'), 100.0, roll=roll, pitch=pitch).record(2.0)
    np.testing.assert_allclose(accel, np.broadcast_to(truth.f_ib_b[0], accel.shape), atol=1e-12)
    np.testing.assert_allclose(gyro, np.broadcast_to(truth.omega_ib_b[0], gyro.shape),
                               atol=1e-15)
    g = np.linalg.norm(truth.f_ib_b[0])
    expected = g * np.array([math.sin(pitch), -math.sin(roll) * math.cos(pitch),
                             -math.cos(roll) * math.cos(pitch)])
    np.testing.assert_allclose(accel[0], expected, atol=1e-6)


@pytest.mark.parametrize('corr_time', [300.0, 1000.0, 3600.0, math.inf])
def test_flicker_components_allan_floor_is_0_664_b(corr_time):
    b = 2.5e-5
    sigmas, taus = flicker_components(b, corr_time)
    assert np.all(sigmas == sigmas[0]) and sigmas[0] > 0
    top = min(corr_time, 1e5)
    assert taus[0] == pytest.approx(0.01) and taus[-1] == pytest.approx(top)
    tau = np.logspace(-1.0, np.log10(top / 5.0), 100)
    adev = np.sqrt(sum(gm_avar(tau, s, tc) for s, tc in zip(sigmas, taus)))
    np.testing.assert_allclose(adev, 0.664 * b, rtol=0.05)


def test_flicker_components_of_zero_instability_are_zero():
    sigmas, taus = flicker_components(0.0, 1000.0)
    assert np.all(sigmas == 0.0) and len(taus) == len(sigmas)


def test_bias_models_differ_and_unknown_model_raises():
    spec = preset('consumer')
    gm = StaticImu(spec, 100.0, seed=2, bias_model='gauss_markov').record(5.0)
    fl = StaticImu(spec, 100.0, seed=2, bias_model='flicker').record(5.0)
    for data in (gm, fl):
        assert all(np.all(np.isfinite(a)) for a in data)
    assert not np.allclose(gm[1], fl[1])
    with pytest.raises(ValueError, match='unknown bias model'):
        StaticImu(spec, 100.0, bias_model='pink')


def test_simulate_imu_with_flicker_bias_on_a_short_truth():
    truth = scenarios.static(duration=10.0, rate=100.0)
    spec = preset('industrial')
    fl = simulate_imu(truth, spec, seed=3, bias_model='flicker')
    gm = simulate_imu(truth, spec, seed=3, bias_model='gauss_markov')
    n = len(truth.t)
    for imu in (fl, gm):
        assert imu.gyro.shape == (n, 3) and imu.accel.shape == (n, 3)
        assert np.all(np.isfinite(imu.gyro)) and np.all(np.isfinite(imu.accel))
    assert not np.allclose(fl.gyro_bias, gm.gyro_bias)
    # same turn-on draw, the in-run part differs
    np.testing.assert_array_equal(fl.gyro_turn_on, gm.gyro_turn_on)
    assert np.all(np.abs(fl.accel.mean(axis=0) - truth.f_ib_b[0]) < 0.1)
    with pytest.raises(ValueError):
        simulate_imu(truth, spec, seed=3, bias_model='pink')
