"""
Allan deviation, its fit, static-stretch detection and the static IMU simulator.

analysis.allan, analysis.allan_fit, analysis.static_detect and sim.static_imu with its
flicker bias.
"""

import decimal
import math

from gnss_ins_fusion.analysis import allan_fit
from gnss_ins_fusion.analysis.allan import allan_deviation, AllanAccumulator
from gnss_ins_fusion.analysis.allan_fit import gm_avar
from gnss_ins_fusion.analysis.static_detect import find_static, WindowStats
from gnss_ins_fusion.core.nav.imu_grades import preset
from gnss_ins_fusion.sim import scenarios
from gnss_ins_fusion.sim.imu_errors import flicker_components
from gnss_ins_fusion.sim.imu_sim import simulate_imu
from gnss_ins_fusion.sim.static_imu import StaticImu
import numpy as np
import pytest
from scipy.optimize import minimize_scalar


# ---------------------------------------------------------------------------------------------
# brute-force reference: IEEE 952 Eq. C.8, every start point k (or every stride-th)

def brute_terms(x, m, stride=1):
    """
    Return (sum over the start points of (theta_k+2m - 2 theta_k+m + theta_k)^2, count).

    The sum per axis, theta in samples * rate (theta_0 = 0).
    """
    theta = np.concatenate((np.zeros((1, x.shape[1])), np.cumsum(x, axis=0)))
    k = np.arange(0, len(x) - 2 * m + 1, stride)
    if not len(k):
        return np.zeros(x.shape[1]), 0
    d = theta[k + 2 * m] - 2.0 * theta[k + m] + theta[k]
    return (d * d).sum(axis=0), len(k)


def brute_adev(x, dt, m, stride=1):
    """
    Compute the overlapping Allan deviation at tau = m dt.

    theta = dt cumsum, AVAR = sum/(2 tau^2 n): with `brute_terms` (theta in samples * rate)
    the dt^2 cancels, AVAR = sum/(2 m^2 n).
    """
    total, count = brute_terms(x, m, stride)
    return np.sqrt(total / (2.0 * m * m * count))


def feed(acc, x, chunk):
    """Add ``x`` to ``acc`` in chunks of ``chunk`` samples."""
    for k in range(0, len(x), chunk):
        acc.add(x[k:k + chunk])


def small_result(x, chunk, dt=0.005):
    """Return the accumulator (`FINE_MAX`, `DEC`) fed with ``x`` in chunks, and its result."""
    acc = AllanAccumulator(dt, n_axes=x.shape[1], fine_max=FINE_MAX, decimation=DEC)
    feed(acc, x, chunk)
    return acc, acc.result()


def cluster_sizes(res):
    return np.round(res.tau / res.dt).astype(int)


FINE_MAX, DEC = 256, 16            # small accumulator: m < 256 exact, coarse grid every 16


@pytest.fixture(scope='module')
def rate_data():
    """3 axes: white noise + a random walk + offsets (one like gravity)."""
    rng = np.random.default_rng(11)
    n = 3000
    return (rng.standard_normal((n, 3)) + 0.05 * np.cumsum(rng.standard_normal((n, 3)), axis=0)
            + [0.0, 3.0, -9.81])


# ---------------------------------------------------------------------------------------------
# core.allan

@pytest.mark.parametrize('chunk', [1, 7, 777, 3000])
def test_fine_taus_equal_brute_force_for_any_chunking(rate_data, chunk):
    dt = 0.005
    acc, res = small_result(rate_data, chunk, dt)
    ms = cluster_sizes(res)
    fine = ms < FINE_MAX
    assert np.array_equal(ms[fine], acc.m_fine)
    for m, adev in zip(ms[fine], res.adev[fine]):
        np.testing.assert_allclose(adev, brute_adev(rate_data, dt, m), rtol=1e-9)
    assert res.n_samples == len(rate_data) and res.segments == 1 and res.dt == dt
    np.testing.assert_allclose(res.tau, ms * dt)


def test_result_does_not_depend_on_chunking(rate_data):
    results = [small_result(rate_data, chunk)[1] for chunk in (1, 7, 777, len(rate_data))]
    for r in results[1:]:
        np.testing.assert_array_equal(r.tau, results[0].tau)
        np.testing.assert_allclose(r.adev, results[0].adev, rtol=1e-9)
        np.testing.assert_array_equal(r.clusters, results[0].clusters)


@pytest.mark.parametrize('chunk', [7, 777, 3000])
def test_coarse_taus_equal_brute_force_with_start_stride_decimation(rate_data, chunk):
    dt = 0.005
    _, res = small_result(rate_data, chunk, dt)
    ms = cluster_sizes(res)
    coarse = ms >= FINE_MAX
    assert coarse.sum() >= 5
    assert np.all(ms[coarse] % DEC == 0)
    assert ms[coarse].max() * 2 <= len(rate_data)
    for m, adev in zip(ms[coarse], res.adev[coarse]):
        np.testing.assert_allclose(adev, brute_adev(rate_data, dt, m, stride=DEC), rtol=1e-9)


def test_coarse_taus_close_to_full_overlapping_estimator():
    """
    Start points every 64 samples lose next to nothing against every start point.

    Default accumulator (fine_max 1024, decimation 64) on 2e5 samples.
    """
    rng = np.random.default_rng(5)
    n, dt = 200_000, 0.01
    x = rng.standard_normal((n, 2))
    x[:, 1] += 1e-3 * np.cumsum(rng.standard_normal(n))
    res = allan_deviation(x, dt)
    ms = cluster_sizes(res)
    coarse = ms >= 1024
    assert coarse.sum() >= 10
    for m, adev, k in zip(ms[coarse], res.adev[coarse], res.clusters[coarse]):
        np.testing.assert_allclose(adev, brute_adev(x, dt, m, stride=64), rtol=1e-9)
        tol = 0.03 if k >= 2 else 0.1
        np.testing.assert_allclose(adev, brute_adev(x, dt, m), rtol=tol)


def test_segments_pool_their_own_terms_and_no_cluster_spans_the_break():
    rng = np.random.default_rng(3)
    dt = 0.01
    seg1 = rng.standard_normal((3000, 2)) + [1.0, -2.0]
    seg2 = 0.3 * rng.standard_normal((1700, 2)) + [50.0, 40.0]     # a step at the break
    acc = AllanAccumulator(dt, n_axes=2, fine_max=FINE_MAX, decimation=DEC)
    feed(acc, seg1, 500)
    acc.new_segment()
    acc.new_segment()                   # an empty segment is dropped
    feed(acc, seg2, 333)
    res = acc.result()
    assert res.segments == 2 and res.n_samples == 4700
    ms = cluster_sizes(res)
    assert ms.max() * 2 <= 3000         # coarse taus from the longest segment
    for m, adev, k in zip(ms, res.adev, res.clusters):
        stride = 1 if m < FINE_MAX else DEC
        s1, c1 = brute_terms(seg1, m, stride)
        s2, c2 = brute_terms(seg2, m, stride)
        assert c1 + c2 > 0
        np.testing.assert_allclose(adev, np.sqrt((s1 + s2) / (2.0 * m * m * (c1 + c2))),
                                   rtol=1e-9)
        assert k == max(3000 // m - 1, 0) + max(1700 // m - 1, 0)
    # had a cluster spanned the 50-unit step, the short-tau adev would be far above 1
    assert np.all(res.adev[ms < 100] < 1.5)


def test_white_noise_level_and_rel_error():
    rng = np.random.default_rng(7)
    n, dt, sigma = 200_000, 0.01, np.array([1.0, 0.02, 3e-4])
    x = sigma * rng.standard_normal((n, 3))
    res = allan_deviation(x, dt)
    ms = cluster_sizes(res)
    np.testing.assert_array_equal(res.clusters, n // ms - 1)
    np.testing.assert_allclose(res.rel_error, 1.0 / np.sqrt(2.0 * (n // ms - 1)), rtol=1e-12)
    many = res.clusters >= 1000
    assert many.sum() >= 15
    density = sigma * math.sqrt(dt)             # white noise: adev sqrt(tau) = density
    np.testing.assert_allclose(res.adev[many] * np.sqrt(res.tau[many, None]),
                               np.broadcast_to(density, (many.sum(), 3)), rtol=0.03)


def test_large_constant_offset_keeps_precision():
    """
    An accelerometer axis at rest gives the same curve as its noise alone.

    9.81 m/s^2 + 1e-3 noise: the offset is taken off before the cumulative sum.
    """
    rng = np.random.default_rng(9)
    noise = 1e-3 * rng.standard_normal((100_000, 1))
    ref = allan_deviation(noise, 0.01)
    for chunk in (1000, 100_000):
        acc = AllanAccumulator(0.01, n_axes=1)
        feed(acc, noise + 9.81, chunk)
        res = acc.result()
        np.testing.assert_array_equal(res.tau, ref.tau)
        np.testing.assert_allclose(res.adev, ref.adev, rtol=1e-6)


def test_large_offset_with_single_sample_first_chunk():
    rng = np.random.default_rng(10)
    noise = 1e-3 * rng.standard_normal((20_000, 1))
    ref = allan_deviation(noise, 0.01)
    acc = AllanAccumulator(0.01, n_axes=1)
    acc.add(noise[:1] + 9.81)
    feed(acc, noise[1:] + 9.81, 4096)
    np.testing.assert_allclose(acc.result().adev, ref.adev, rtol=1e-6)


@pytest.mark.parametrize('shape', [(10, 5), (10,), (2, 10, 6), (10, 7)])
def test_add_rejects_bad_shape(shape):
    acc = AllanAccumulator(0.01, n_axes=6)
    with pytest.raises(ValueError):
        acc.add(np.zeros(shape))


def test_empty_chunk_is_ignored():
    acc = AllanAccumulator(0.01, n_axes=6)
    acc.add(np.zeros((0, 6)))
    assert acc.result().n_samples == 0 and acc.result().segments == 0


def test_bad_fine_max_decimation_raises():
    with pytest.raises(ValueError):
        AllanAccumulator(0.01, fine_max=1000, decimation=64)     # not a multiple
    with pytest.raises(ValueError):
        AllanAccumulator(0.01, fine_max=512, decimation=64)      # only 8 times


def test_allan_deviation_rejects_1d_input_with_value_error():
    with pytest.raises(ValueError):
        allan_deviation(np.zeros(1000), 0.01)


# ---------------------------------------------------------------------------------------------
# core.allan_fit

N_ARW, B_INST = 4.36e-5, 9.7e-6        # industrial gyro: 0.15 deg/sqrt(h), 2 deg/h [rad]


def analytic_curve(n, b, k, duration, dt=0.0025, per_decade=10):
    tau = np.logspace(np.log10(dt), np.log10(duration / 2),
                      int(np.log10(duration / 2 / dt) * per_decade) + 1)
    adev = np.sqrt(n ** 2 / tau + (0.664 * b) ** 2 + k ** 2 * tau / 3.0)
    rel = 1.0 / np.sqrt(2.0 * (duration / tau - 1.0))
    return tau, adev, rel


@pytest.mark.parametrize('k_rrw', [3e-7, 1e-6])
def test_fit_axis_recovers_white_floor_and_rrw(k_rrw):
    fit = allan_fit.fit_axis(*analytic_curve(N_ARW, B_INST, k_rrw, 36000.0), 36000.0)
    assert fit.warnings == []
    assert fit.white.found and fit.bias_instability.found and fit.rate_random_walk.found
    assert fit.white.value == pytest.approx(N_ARW, rel=0.01)
    assert fit.bias_instability.value == pytest.approx(B_INST, rel=0.01)
    assert fit.rate_random_walk.value == pytest.approx(k_rrw, rel=0.01)
    assert fit.sigma_min == pytest.approx(0.664 * B_INST, rel=0.01)
    # the floor ends where the RRW term reaches it: K^2 tau / 3 = (0.664 B)^2
    assert fit.tau_min == pytest.approx(3.0 * (0.664 * B_INST) ** 2 / k_rrw ** 2, rel=0.02)
    assert fit.white.tau_range[1] <= allan_fit.MAX_WHITE_TAU
    for f in (fit.white, fit.bias_instability, fit.rate_random_walk):
        assert 0.0 < f.rel_error <= allan_fit.MAX_REL_ERROR


def test_fit_axis_without_rrw_reports_it_not_found():
    fit = allan_fit.fit_axis(*analytic_curve(N_ARW, B_INST, 0.0, 36000.0), 36000.0)
    assert not fit.rate_random_walk.found
    assert math.isnan(fit.rate_random_walk.value)
    assert fit.white.value == pytest.approx(N_ARW, rel=0.01)
    assert fit.bias_instability.value == pytest.approx(B_INST, rel=0.01)
    assert fit.tau_min == pytest.approx(fit.bias_instability.tau_range[1])
    assert fit.warnings == []


def test_fit_axis_warns_when_record_too_short():
    """60 s of a gyro whose white noise meets its floor near 46 s: the floor is not reached."""
    fit = allan_fit.fit_axis(*analytic_curve(N_ARW, B_INST, 0.0, 60.0), 60.0)
    assert any('too short' in w for w in fit.warnings)
    assert fit.white.value == pytest.approx(N_ARW, rel=0.01)
    assert fit.bias_instability.value >= B_INST          # an upper bound
    assert fit.tau_min < 60.0 / 4


def gm_curve(n, sigma, corr, duration, dt=0.0025, per_decade=10):
    """White + first-order Gauss-Markov: the filter's own model, analytic."""
    tau = np.logspace(np.log10(dt), np.log10(duration / 2),
                      int(np.log10(duration / 2 / dt) * per_decade) + 1)
    adev = np.sqrt(n ** 2 / tau + gm_avar(tau, sigma, corr))
    rel = 1.0 / np.sqrt(2.0 * (duration / tau - 1.0))
    return tau, adev, rel


def test_gauss_markov_fit_recovers_the_filters_own_model():
    """A Gauss-Markov bias whose hump lies inside a 10 h record: sigma_b and T_b back."""
    sigma, corr = 1e-5, 5000.0
    fit = allan_fit.fit_axis(*gm_curve(N_ARW, sigma, corr, 36000.0), 36000.0)
    sigma_b, t_b = allan_fit.gauss_markov(fit)
    assert sigma_b == pytest.approx(sigma, rel=0.05)
    assert t_b == pytest.approx(corr, rel=0.1)
    assert not fit.gm_at_bound


def test_gauss_markov_fit_of_a_flicker_floor_peaks_at_the_longest_tau_and_covers_it():
    """
    A flat floor keeps the Gauss-Markov long.

    Its hump no earlier than the longest analysed tau; with the white noise it does not fall
    far below the floor there.
    """
    tau, adev, rel = analytic_curve(N_ARW, B_INST, 0.0, 36000.0)
    fit = allan_fit.fit_axis(tau, adev, rel, 36000.0)
    sigma_b, t_b = allan_fit.gauss_markov(fit)
    t_hi = fit.bias_instability.tau_range[1]
    assert t_b >= t_hi / allan_fit.GM_PEAK_TAU * (1.0 - 1e-9)
    i = int(np.argmin(np.abs(tau - t_hi)))
    model = math.sqrt(N_ARW ** 2 / tau[i] + gm_avar(tau[i], sigma_b, t_b))
    assert model >= 0.9 * adev[i]
    # larger than the bias instability: its rise must reach the floor
    assert sigma_b > B_INST


def test_gauss_markov_fit_of_a_rate_random_walk_keeps_its_slope():
    """
    White + rate random walk only: T_b at the top of the range (a lower bound).

    With sigma_b^2 / T_b = K^2 / 2, the Gauss-Markov's own random walk for tau << T_b.
    """
    k = 1e-6
    fit = allan_fit.fit_axis(*analytic_curve(N_ARW, 0.0, k, 36000.0), 36000.0)
    sigma_b, t_b = allan_fit.gauss_markov(fit)
    assert fit.gm_at_bound
    assert sigma_b ** 2 / t_b == pytest.approx(k ** 2 / 2.0, rel=0.2)


def test_gauss_markov_mapping_of_a_failed_fit_is_nan():
    failed = allan_fit.AxisFit(allan_fit.NOT_FOUND, allan_fit.NOT_FOUND, allan_fit.NOT_FOUND,
                               math.nan, math.nan, [])
    assert all(math.isnan(v) for v in allan_fit.gauss_markov(failed))


def test_gm_avar_peak_is_0_6174_sigma_at_1_8926_corr_time():
    corr_time = 7.0
    res = minimize_scalar(lambda tau: -gm_avar(tau, 2.0, corr_time), bounds=(1.0, 50.0),
                          method='bounded', options={'xatol': 1e-9})
    assert res.x / corr_time == pytest.approx(allan_fit.GM_PEAK_TAU, abs=1e-4)
    assert math.sqrt(-res.fun) / 2.0 == pytest.approx(allan_fit.GM_PEAK, abs=1e-4)


def _gm_exact(u):
    """(2u - 3 + 4 e^-u - e^-2u) / u^2 in 50-digit decimal arithmetic."""
    with decimal.localcontext() as ctx:
        ctx.prec = 50
        d = decimal.Decimal(repr(float(u)))
        return float((2 * d - 3 + 4 * (-d).exp() - (-2 * d).exp()) / (d * d))


def test_gm_avar_small_u_series_matches_closed_form():
    for u in (1e-7, 1e-6, 1e-5, 5e-5, 9.9e-5, 9.9999e-5):
        assert gm_avar(u, 1.0, 1.0) == pytest.approx(_gm_exact(u), rel=1e-8)
    # continuous across the switch at u = 1e-2, and the rate random walk limit 2u/3
    below, above = gm_avar(0.99999e-2, 1.0, 1.0), gm_avar(1.00001e-2, 1.0, 1.0)
    assert above == pytest.approx(below, rel=1e-4)
    assert gm_avar(1e-6, 3.0, 1.0) == pytest.approx(9.0 * 2e-6 / 3.0, rel=1e-5)


def test_gm_avar_is_accurate_on_both_sides_of_the_series_switch():
    for u in (1.01e-4, 2e-4, 5e-4, 1e-3, 9.99e-3, 1.001e-2, 2e-2, 0.1):
        assert gm_avar(u, 1.0, 1.0) == pytest.approx(_gm_exact(u), rel=1e-6)


# ---------------------------------------------------------------------------------------------
# core.static_detect

RATE, WIN_N = 100.0, 100               # 1 s windows
G = 9.81


def static_channels(duration=120.0, seed=0):
    rng = np.random.default_rng(seed)
    n = int(duration * RATE)
    t = np.arange(n) / RATE
    x = np.empty((n, 6))
    x[:, :3] = 1e-3 * rng.standard_normal((n, 3)) + [1e-5, -2e-5, 5e-5]   # gyro [rad/s]
    x[:, 3:] = 0.01 * rng.standard_normal((n, 3)) + [0.02, -0.01, -G]    # accel, FRD
    return t, x


def detect(t, x, chunk=1000, **kwargs):
    stats = WindowStats(WIN_N)
    for k in range(0, len(t), chunk):
        stats.add(t[k:k + chunk], x[k:k + chunk])
    return stats, find_static(stats, **kwargs)


def test_static_record_is_one_stretch_with_no_margin_loss():
    t, x = static_channels()
    stats, res = detect(t, x, chunk=777)
    assert len(stats.arrays()[0]) == 120
    assert not res.moving.any()
    assert res.stretches == [(t[0], t[-1])]
    assert res.short == []
    assert res.reasons == {'vibration': 0, 'turning': 0, 'accel_step': 0}
    assert res.static_time == pytest.approx(t[-1] - t[0])


def test_window_stats_do_not_depend_on_chunking():
    t, x = static_channels(30.0)
    a = detect(t, x, chunk=37)[0].arrays()
    b = detect(t, x, chunk=len(t))[0].arrays()
    for u, v in zip(a, b):
        np.testing.assert_allclose(u, v, rtol=1e-12, atol=1e-15)
    np.testing.assert_allclose(a[2][0], x[:WIN_N].mean(axis=0), rtol=1e-12)
    np.testing.assert_allclose(a[3][0], x[:WIN_N].std(axis=0), rtol=1e-12)


def test_vibration_splits_into_two_stretches_with_one_window_margin():
    t, x = static_channels()
    mid = (t >= 50.0) & (t < 70.0)
    x[mid] = x[mid].mean(axis=0) + 10.0 * (x[mid] - x[mid].mean(axis=0))   # std x10
    _, res = detect(t, x)
    assert res.reasons['vibration'] == 20
    assert np.array_equal(np.flatnonzero(res.moving), np.arange(50, 70))
    # windows 49 and 70 border the motion and are dropped
    assert res.stretches == [pytest.approx((0.0, 48.99)), pytest.approx((71.0, 119.99))]
    assert res.short == []


def test_steady_turn_is_caught_as_turning():
    t, x = static_channels()
    turn = (t >= 40.0) & (t < 60.0)
    x[turn, 2] += math.radians(1.0)
    _, res = detect(t, x)
    assert res.reasons['turning'] == 20
    assert res.reasons['vibration'] == 0 and res.reasons['accel_step'] == 0
    assert res.stretches == [pytest.approx((0.0, 38.99)), pytest.approx((61.0, 119.99))]


def test_accel_step_is_caught():
    t, x = static_channels()
    x[t >= 60.0, 3] += 0.2                       # tilt change on x
    _, res = detect(t, x)
    assert res.reasons == {'vibration': 0, 'turning': 0, 'accel_step': 1}
    assert np.flatnonzero(res.moving).tolist() == [60]
    assert res.stretches == [pytest.approx((0.0, 58.99)), pytest.approx((62.0, 119.99))]


def test_stretches_under_min_stretch_go_to_short():
    t, x = static_channels()
    for lo, hi in ((30.0, 40.0), (47.0, 60.0)):
        sel = (t >= lo) & (t < hi)
        x[sel] = x[sel].mean(axis=0) + 10.0 * (x[sel] - x[sel].mean(axis=0))   # vibration
    _, res = detect(t, x)
    assert res.short == [pytest.approx((41.0, 45.99))]
    assert res.stretches == [pytest.approx((0.0, 28.99)), pytest.approx((61.0, 119.99))]
    _, res5 = detect(t, x, min_stretch=4.0)
    assert pytest.approx((41.0, 45.99)) in res5.stretches and res5.short == []


def test_gap_ends_a_stretch_without_margin():
    t, x = static_channels(60.0)
    t = np.where(t >= 30.0, t + 100.0, t)        # 100 s gap after 30 s
    stats = WindowStats(WIN_N)
    stats.add(t[:3000], x[:3000])
    stats.break_window()
    stats.add(t[3000:], x[3000:])
    res = find_static(stats)
    assert not res.moving.any()
    assert res.stretches == [pytest.approx((0.0, 29.99)), pytest.approx((130.0, 159.99))]


def test_find_static_of_no_windows():
    res = find_static(WindowStats(WIN_N))
    assert res.stretches == [] and res.short == [] and len(res.moving) == 0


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


def test_white_noise_alone_still_gives_the_filter_a_bias_process():
    """
    Nothing above the white noise: the Gauss-Markov is the floor's upper bound.

    Never a zero process noise.
    """
    tau, adev, rel = analytic_curve(N_ARW, 0.0, 0.0, 600.0)
    fit = allan_fit.fit_axis(tau, adev, rel, 600.0)
    sigma_b, t_b = allan_fit.gauss_markov(fit)
    assert any('too short' in w for w in fit.warnings)
    assert sigma_b > 0.0 and math.isfinite(t_b) and t_b > 0.0
