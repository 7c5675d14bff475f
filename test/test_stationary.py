"""Stationary detector on simulated IMU data (own noise model, no other modules)."""

import time

from gnss_ins_fusion.core.init import stationary
from gnss_ins_fusion.core.init.stationary import StationaryDetector
import numpy as np
import pytest

RATE = 200.0
G = 9.80665


def _static(n, rng, t0=0.0, accel_sigma=0.02, gyro_sigma=1e-3):
    """Simulate a level IMU at rest (FRD: specific force -g on z), small constant gyro bias."""
    t = t0 + np.arange(n) / RATE
    acc = np.array([0.05, -0.03, -G]) + rng.normal(0, accel_sigma, (n, 3))
    gyr = np.array([2e-3, -1e-3, 3e-3]) + rng.normal(0, gyro_sigma, (n, 3))
    return t, gyr, acc


def _driving(n, rng, t0=0.0):
    """Vehicle vibration plus manoeuvres: accel and gyro energy well above the thresholds."""
    t = t0 + np.arange(n) / RATE
    acc = np.array([0.0, 0.0, -G]) + rng.normal(0, 0.4, (n, 3))
    acc[:, 0] += 1.5 * np.sin(2 * np.pi * 0.5 * t)
    gyr = rng.normal(0, 0.02, (n, 3))
    gyr[:, 2] += 0.2 * np.sin(2 * np.pi * 0.7 * t)
    return t, gyr, acc


def _run(det, t, gyr, acc):
    return np.array([det.update(t[k], gyr[k], acc[k]) for k in range(len(t))])


def _detector(**kw):
    args = {'window_s': 0.5, 'accel_std_thresh': 0.1, 'gyro_std_thresh': 0.01}
    args.update(kw)
    return StationaryDetector(**args)


def test_detects_static_imu_after_window_fills():
    rng = np.random.default_rng(0)
    det = _detector()
    out = _run(det, *_static(600, rng))
    t = np.arange(600) / RATE
    assert not out[t < 0.5 - 1e-9].any()          # window not full yet
    assert out[t >= 0.5].all()
    assert det.is_stationary and det.ready
    # vector std of white noise ~ sqrt(3) sigma
    assert det.accel_std == pytest.approx(np.sqrt(3) * 0.02, rel=0.25)
    assert det.gyro_std == pytest.approx(np.sqrt(3) * 1e-3, rel=0.25)


def test_rejects_moving_imu():
    rng = np.random.default_rng(1)
    det = _detector()
    out = _run(det, *_driving(2000, rng))
    assert not out.any()
    assert det.accel_std > 0.3 and det.gyro_std > 0.02


def test_steady_turn_needs_the_mean_rate_test():
    rng = np.random.default_rng(2)
    n = 400
    t = np.arange(n) / RATE
    gyr = np.array([0.0, 0.0, 0.3]) + rng.normal(0, 1e-3, (n, 3))
    acc = np.array([0.0, 1.5, -G]) + rng.normal(0, 0.02, (n, 3))   # constant centripetal
    assert _run(_detector(), t, gyr, acc)[-1]                       # std-only: fooled
    assert not _run(_detector(gyro_mean_thresh=0.05), t, gyr, acc).any()
    assert not _run(_detector(gravity_tol=0.05), t, gyr, acc).any()  # |f| = 9.92 m/s^2


def test_transitions_min_duration_and_quick_exit():
    rng = np.random.default_rng(3)
    parts = [_static(400, rng, 0.0), _driving(400, rng, 2.0), _static(600, rng, 4.0)]
    t, gyr, acc = (np.concatenate([p[i] for p in parts]) for i in range(3))
    det = _detector(min_static_s=0.3)
    out = _run(det, t, gyr, acc)
    assert not out[t < 0.8 - 1e-9].any() and out[(t >= 0.8) & (t < 2.0)].all()
    onset = np.argmax(t >= 2.0)
    assert not out[onset + 3:np.argmax(t >= 4.0)].any()       # left within 3 samples
    # back at rest at 4.0 s: window clean at 4.5 s, plus 0.3 s minimum duration
    assert not out[(t >= 4.0) & (t < 4.8 - 1e-9)].any()
    assert out[t >= 4.85].all()


def test_hysteresis_keeps_state_between_enter_and_exit_thresholds():
    rng = np.random.default_rng(4)
    quiet = _static(300, rng, 0.0)
    # noise 1.25x the enter threshold (vector std ~ 0.125 m/s^2), below the 1.5x exit one
    noisy = _static(400, rng, 1.5, accel_sigma=0.125 / np.sqrt(3))
    t, gyr, acc = (np.concatenate([quiet[i], noisy[i]]) for i in range(3))
    keep = _run(_detector(exit_factor=1.5), t, gyr, acc)
    assert keep[t >= 0.5].all()
    drop = _run(_detector(exit_factor=1.0), t, gyr, acc)
    assert not drop[t >= 2.1].any()
    # starting in the noisy regime never enters
    assert not _run(_detector(exit_factor=1.5), *noisy).any()


def test_min_moving_delay_and_gap_reset():
    rng = np.random.default_rng(5)
    t, gyr, acc = _static(300, rng)
    det = _detector(min_moving_s=0.05)
    assert _run(det, t, gyr, acc)[-1]
    tm, gm, am = _driving(20, rng, t0=1.5)
    out = _run(det, tm, gm, am)
    assert out[:5].all() and not out[-1]                     # held ~0.05 s then released
    det2 = _detector()
    _run(det2, t, gyr, acc)
    assert det2.is_stationary
    assert not det2.update(t[-1] + 2.0, gyr[0], acc[0])      # 2 s gap restarts the window
    assert not det2.ready
    assert not det2.update(t[-1] - 5.0, gyr[0], acc[0])      # time going backwards too


def test_running_sums_match_numpy_after_many_samples(monkeypatch):
    monkeypatch.setattr(stationary, 'RESUM_EVERY', 500)
    rng = np.random.default_rng(6)
    n = 3000
    t, gyr, acc = _static(n, rng, t0=1.0e5)                  # large timestamps
    acc[:, 2] += np.linspace(0.0, 5.0, n)                     # drifting level stresses sums
    det = _detector(accel_std_thresh=10.0)
    _run(det, t, gyr, acc)
    win = t > t[-1] - 0.5
    a = acc[win]
    w = gyr[win]
    assert det.accel_std == pytest.approx(np.sqrt(((a - a.mean(0)) ** 2).sum(1).mean()), rel=1e-9)
    assert det.gyro_std == pytest.approx(np.sqrt(((w - w.mean(0)) ** 2).sum(1).mean()), rel=1e-9)
    assert det.gyro_mean_norm == pytest.approx(np.linalg.norm(w.mean(0)), rel=1e-9)
    assert len(det._buf) == win.sum()


def test_per_sample_cost_is_small():
    rng = np.random.default_rng(7)
    t, gyr, acc = _static(20000, rng)
    gl, al = gyr.tolist(), acc.tolist()
    det = _detector()
    start = time.perf_counter()
    for k in range(len(t)):
        det.update(float(t[k]), gl[k], al[k])
    assert (time.perf_counter() - start) / len(t) < 1e-4     # well under 100 us per sample


def test_quiet_level_thresholds_follow_the_quietest_window_within_bounds():
    from gnss_ins_fusion.core.init.quiet_level import QuietLevel
    q = QuietLevel(floor=(0.05, 0.005), cap=(0.3, 0.02), factor=3.0, block_s=2.0,
                   memory_s=10.0)
    assert q.thresholds() == (0.3, 0.02)               # nothing seen yet: the caps
    assert q.update(0.0, 0.04, 0.003) == pytest.approx((0.12, 0.009))
    # a noisier window does not raise the quiet level; a quieter one lowers it to the floor
    assert q.update(1.0, 0.5, 0.05) == pytest.approx((0.12, 0.009))
    assert q.update(3.0, 0.001, 0.0001) == pytest.approx((0.05, 0.005))
    # motion for longer than the memory: the quiet level is the motion's, capped
    for k in range(20):
        th = q.update(4.0 + k, 0.6, 0.05)
    assert th == (0.3, 0.02)
