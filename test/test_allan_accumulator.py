"""
Allan deviation: the overlapping estimator against a brute-force reference.

analysis.allan (`AllanAccumulator`, `allan_deviation`): fine and decimated coarse taus,
chunking, segments, offsets, bad input.
"""

import math

from gnss_ins_fusion.analysis.allan import allan_deviation, AllanAccumulator
import numpy as np
import pytest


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
