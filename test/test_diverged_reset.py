"""
Fixes only, and the INS diverges: the position reset follows fixes that agree with each other.

A gyro bias stepping to 2 deg/s about the down axis at 60 s (unmodelled: an industrial IMU's
bias sigma is far smaller), position fixes only, NHC off: the heading runs away, the INS
accelerates away from the fixes and they are rejected.  int12 refused the reset ('fixes move
unlike the INS': the offset is no straight line) and ended 900 m off; `lockout.diverged`
takes the cubic growth of the offset from the last accepted fix for a diverged INS.  Its
plausibility test still refuses held jumps, 50 m staircases and fixes that start too fast.
"""

import math

from gnss_ins_fusion.core.config import engine_config
from gnss_ins_fusion.core.engine import lockout
from gnss_ins_fusion.core.engine.ins_engine import InsEngine
from gnss_ins_fusion.core.nav import earth
from gnss_ins_fusion.core.nav.imu_grades import preset
from gnss_ins_fusion.msgs.health import engine_status, OK
from gnss_ins_fusion.sim import scenarios
from gnss_ins_fusion.sim.experiment import gnss_measurements
from gnss_ins_fusion.sim.gnss_sim import GnssConfig, simulate_gnss
from gnss_ins_fusion.sim.imu_sim import simulate_imu
import numpy as np

from sim_helpers import feed


def _fixes(offsets, var=1.0):
    return tuple((float(i), tuple(z), (var,) * 3, False) for i, z in enumerate(offsets))


def test_diverged_offsets_pass_and_glitches_do_not():
    anchor = (-1.0, (0.0, 0.0, 0.0))
    v = lockout.reset_verdict
    for seed in range(5):
        e = np.random.default_rng(seed).normal(0.0, 1.0, (30, 3))
        s = np.arange(1.0, 31.0)
        # an accelerating INS error (0.5 m/s^2, growing): no straight line, yet one track
        div = np.c_[0.3 * s + 0.25 * s * s + 0.02 * s ** 3, 0.1 * s * s, 0.0 * s] + 2.0 * e
        for n in (10, 20, 30):
            assert v(anchor, _fixes(div[:n], var=4.0), 10, 0.2, 20.0) == (True, 'diverged')
        rate = lockout.diverged(anchor, _fixes(div[:20], var=4.0), lockout.max_drift(0.2))
        true_rate = 0.3 + 0.5 * 20.0 + 0.06 * 400.0
        assert abs(rate[0] - true_rate) < 0.15 * true_rate and abs(rate[1] - 4.0) < 1.5
        # a 50 m step held, a 50 m staircase, fixes moving at 30 m/s: still refused
        step = np.array([50.0, 0.0, 0.0]) + e
        stair = np.c_[50.0 * s, 0.0 * s, 0.0 * s] + e
        fast = np.c_[30.0 * (s - 1.0), 0.0 * s, 0.0 * s] + e
        assert v(anchor, _fixes(step[:15]), 10, 0.1, 20.0) == (False, 'jump the INS did not make')
        assert v(anchor, _fixes(stair[:15]), 10, 0.5, 20.0)[0] is False
        assert v(anchor, _fixes(fast[:21]), 10, 0.1, 20.0) == (False, 'fixes move unlike the INS')
        jump = np.array([30.0, 0.0, 0.0]) + 0.5 * e         # default covariance: still a jump
        assert v(anchor, _fixes(jump[:10], var=25.0), 10, 0.5, 20.0)[0] is False


def _diverging_drive(bias_deg_s):
    """
    Return (truth, engine, its drive): 150 s, fixes only at 1 Hz, NHC off.

    The industrial IMU's gyro bias about down steps by ``bias_deg_s`` [deg/s] at 60 s (not
    modelled); the drive is `sim_helpers.feed`'s (index, stamp) per IMU sample.
    """
    truth = scenarios.car_drive(duration=150.0, rate=100.0)
    imu = simulate_imu(truth, preset('industrial'), seed=3)
    imu.gyro[imu.t >= 60.0, 2] += math.radians(bias_deg_s)
    meas = sorted(gnss_measurements(simulate_gnss(truth, GnssConfig(rate=1.0), seed=4),
                                    velocity=False), key=lambda m: m[0])
    e = InsEngine(engine_config({'imu.grade': 'industrial', 'nhc.enable': False}))
    return truth, e, feed(e, imu, meas)


def test_fixes_only_drive_whose_ins_diverges_is_recovered():
    truth, e, drive = _diverging_drive(2.0)
    err = []
    for k, t in drive:
        if t >= 130.0 and k % 100 == 0:
            n = e.nav_state()
            d = earth.lla_to_ned(n.lat, n.lon, n.h, truth.lat[k], truth.lon[k], truth.h[k])
            err.append(math.hypot(d[0], d[1]))
    assert e.counters['watchdog_position_resets'] >= 1 and e.counters['resets'] == 0
    # int12: 898 m off over the last 20 s; with the reset within 5 m (fixes 1.5 m)
    assert max(err) < 10.0
    assert e.counters['gnss_pos_rejected'] < 40          # int12: 61 of 133


def test_slow_divergence_of_fixes_only_heading_is_caught():
    """
    A 0.5 deg/s unmodelled gyro bias from 60 s, fixes only, NHC off: caught, and not OK.

    Fixes pass the gate now and then as the gap grows slowly, so no streak of rejections
    forms; the windowed NIS of the fixes (accepted ones too) is high and its innovations
    share one offset (`fix_watch.coherence`): the heading is widened (``watchdog_diverged``).
    55b0bf9: 346 m off at 150 s (RMSE 113 m), /diagnostics WARN by the NIS only; now 0.5 m
    at the end, 29 m at most, OK in none of the epochs more than 3 sigma + 2 m off.
    """
    truth, e, drive = _diverging_drive(0.5)
    err, ok_when_off = [], 0
    for k, t in drive:
        if t >= 60.0 and k % 100 == 0:
            n = e.nav_state()
            d = earth.lla_to_ned(n.lat, n.lon, n.h, truth.lat[k], truth.lon[k], truth.h[k])
            err.append(math.hypot(d[0], d[1]))
            P = e.covariance()
            p = e.idx.POS.start
            off = err[-1] > 3.0 * math.sqrt(P[p, p] + P[p + 1, p + 1]) + 2.0
            ok_when_off += off and engine_status(e, t)[0] == OK
    assert e.counters['watchdog_diverged'] >= 1 and e.counters['resets'] == 0
    assert max(err[-20:]) < 5.0 and max(err) < 60.0
    assert ok_when_off == 0
