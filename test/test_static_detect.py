"""Static-stretch detection: analysis.static_detect (`WindowStats`, `find_static`)."""

import math

from gnss_ins_fusion.analysis.static_detect import find_static, WindowStats
import numpy as np
import pytest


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
