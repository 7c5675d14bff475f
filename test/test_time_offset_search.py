"""The time-offset search's speed term, its samples and its history (`engine.toff_search`)."""

import types

from gnss_ins_fusion.core.aiding.gnss import GnssVelocity
from gnss_ins_fusion.core.config import engine_config
from gnss_ins_fusion.core.engine.time_offset import SHORT_SEARCH, TimeOffset
from gnss_ins_fusion.core.engine.toff_search import RATE_SPAN, search
import numpy as np
import pytest

IMU_RATE, GNSS_RATE = 100.0, 5.0
SIGMA_VEL = 0.1            # [m/s] per axis


def _drive_off(offset, seed, t_end=16.0, gap=None):
    """
    Stand 10 s, then 2 m/s^2 north for 4 s, then cruise: straight, level, no turn.

    Stamps: the IMU's true time, the GNSS's ``offset`` behind (t_gnss = t - offset).  The
    GNSS velocity has a 0.1 m/s white noise per axis.  ``gap``: (t0, t1) without IMU samples.
    Returns the `TimeOffset` fed up to ``t_end`` (online estimate reported, not applied).
    """
    rng = np.random.default_rng(seed)
    tof = TimeOffset(engine_config({'gnss.time_offset_estimate': 'report'}))

    def speed(t):
        return 2.0 * float(np.clip(t - 10.0, 0.0, 4.0))
    n_imu = int(round(IMU_RATE / GNSS_RATE))
    for k in range(int(t_end * IMU_RATE)):
        t = k / IMU_RATE
        if gap is None or not gap[0] <= t < gap[1]:
            accel = 2.0 if 10.0 <= t < 14.0 else 0.0
            tof.add_imu(t, (0.0, 0.0, 0.0), (accel + 0.01 * rng.standard_normal(), 0.0,
                                             -9.80665))
        if k % n_imu == 0 and t >= offset:
            vel = [speed(t) + SIGMA_VEL * rng.standard_normal(),
                   SIGMA_VEL * rng.standard_normal(), 0.0]
            tof.take(GnssVelocity(t - offset, vel, np.eye(3) * SIGMA_VEL ** 2))
    return tof


def _short(tof):
    ht, hp, hu = tof._history()
    return search(SHORT_SEARCH, (ht, hp, hu), tof.course, tof.speeds)


@pytest.mark.parametrize('seed', [1, 2, 3])
def test_a_drive_off_gives_the_offset_seconds_after_it(seed):
    """
    No turn at all: the speed term alone finds 0.3 s from a drive-off.

    Measured (seeds 1-3): 6 s after it (both ends of the 4 s of acceleration) 0.275-0.286 s,
    sigma 0.017-0.020 s, quality 10-13; 3 s after it (the start only) 0.22-0.26 +- 0.025 s,
    biased low by 2-3 sigma (the free scale trades against the onset).
    """
    tau, sigma, quality, _ = _short(_drive_off(0.3, seed, t_end=16.0))
    assert abs(tau - 0.3) < max(3.0 * sigma, 0.03)
    assert sigma < 0.03 and quality >= 5.0
    tau, sigma, quality, _ = _short(_drive_off(0.3, seed, t_end=13.0))
    assert abs(tau - 0.3) < 0.1 and sigma < 0.05 and quality >= 2.0


@pytest.mark.parametrize('seed', [1, 4, 6])
def test_the_first_search_finds_a_drive_off_two_seconds_after_it(seed):
    """
    The engine's first search (+-SHORT_SEARCH, its edge RATE_SPAN), 2 s after the drive-off.

    Its fine grid takes the samples its own candidates find in the history (52 here, 44 for
    the whole grid's), and the speed's scale is 1 +- SCALE_SIGMA: measured (seeds 1-6) quality
    3.5-6.4, sigma 0.023-0.030 s, tau 0.24-0.31 s; with a free scale and the newest samples
    waiting 1.5 s, quality 1.7-2.3 (not confident), sigma 0.030-0.045 s, tau 0.21-0.42 s.
    """
    tof = _drive_off(0.3, seed, t_end=12.0)
    ht, hp, hu = tof._history()
    tau, sigma, quality, n = search(SHORT_SEARCH, (ht, hp, hu), tof.course, tof.speeds,
                                    RATE_SPAN)
    assert n >= 50 and quality >= 3.0 and sigma < 0.035
    assert abs(tau - 0.3) < 0.08


@pytest.mark.parametrize('seed', [1, 2, 3])
def test_no_offset_reads_as_none(seed):
    """
    Zero offset: no lead from the speed at rest.

    The norm of a velocity at rest is biased (0.125 m/s for this noise); taken as the speed it
    read as the GNSS leading the drive-off by 0.14 s.  The velocity along the track is not.
    """
    tau, sigma, _, _ = _short(_drive_off(0.0, seed, t_end=13.0))
    assert abs(tau) < max(3.0 * sigma, 0.03)


def test_standing_still_gives_no_confident_estimate():
    tof = _drive_off(0.3, 1, t_end=9.5)
    est = _short(tof)
    assert est is None or not (est[1] < 0.05 and est[2] >= 2.0)


def test_an_imu_gap_drops_the_samples_before_it():
    """A 1 s IMU gap: one constant does not fit across it, the samples before it go."""
    assert min(s[0] for s in _drive_off(0.3, 1, t_end=11.9).speeds) < 2.0
    tof = _drive_off(0.3, 1, t_end=14.0, gap=(12.0, 13.0))
    assert tof.speeds and min(s[0] for s in tof.speeds) >= 13.0 - 0.3 - 1e-9


def test_a_start_replay_keeps_the_history_a_clock_jump_does_not():
    """The samples a start replays were taken already; a clock that went back restarts."""
    startup = types.SimpleNamespace(replaying=False)
    engine = types.SimpleNamespace(startup=startup, kf=None)
    tof = TimeOffset(engine_config({}), engine)
    for k in range(300):
        tof.add_imu(k / IMU_RATE, (0.0, 0.0, 0.01), (0.0, 0.0, -9.80665))
    kept = tof.n_hist
    startup.replaying = True
    for k in range(200, 300):
        tof.add_imu(k / IMU_RATE, (0.0, 0.0, 0.01), (0.0, 0.0, -9.80665))
    assert tof.n_hist == kept and tof.t_last == pytest.approx(2.99)
    startup.replaying = False
    tof.add_imu(1.0, (0.0, 0.0, 0.01), (0.0, 0.0, -9.80665))
    assert tof.n_hist == 0


def test_shift_moves_the_samples_and_restarts_the_estimate():
    tof = _drive_off(0.3, 1, t_end=13.0)
    before = [s[0] for s in tof.speeds]
    tof.estimate = (0.3, 0.02, 3.0, 60)
    tof.shift(0.3)
    assert tof.applied == pytest.approx(0.3) and tof.estimate is None
    assert [s[0] for s in tof.speeds] == pytest.approx([t + 0.3 for t in before])
    assert tof.carry is False
