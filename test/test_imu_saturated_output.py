"""
A sample at the rail is never integrated as if it were good (red team N3).

An accelerometer stuck at its rail on a parked car, the fixes going on at 10 Hz: before,
every sample of the run was integrated and its error booked as range/2 per sample,
independent, at the next covariance epoch; the output went hundreds of metres off at a sigma
of a few metres (sim120: 749 m at 28 m, status FIX).  Now a run's first `SAT_CLIP` is a clip
(integrated, the whole reading over the run booked at once), later samples are rejected
(``add_imu`` False: nothing published for them) and their span is a gap.  A brief clip (a
pothole at a 16 g rail) is integrated: no rejection, no reset.
"""

import math

from engine_chaos import _fix, _G, _ZERO, clean, CONFIG, DT, LAT, R_EARTH
from gnss_ins_fusion.core.config import engine_config
from gnss_ins_fusion.core.engine.ins_engine import InsEngine
import pytest

RAIL = 16.0 * 9.80665     # [m/s^2] a 16 g accelerometer's rail


def _published(eng):
    """Return (north error [m], north sigma [m]) of the output now (the truth: parked)."""
    row = eng.output_row()
    P = eng.covariance(eng.cfg.cov_interval, copy=False)
    pos = eng.idx.POS
    return abs((row[1][0] - LAT) * R_EARTH), math.sqrt(P[pos, pos][0, 0])


def _run(cfg, bad, n_bad):
    """Park 20 s, then ``bad(k)`` as the specific force for ``n_bad`` samples, then 10 s."""
    eng = InsEngine(engine_config(cfg))
    t, _ = clean(eng, 100.0, 20.0)
    assert eng.kf is not None
    worst = 0.0                      # the largest error / sigma of an output
    refused = 0                      # samples add_imu said it did not use
    for k in range(n_bad + 1000):
        t += DT
        used = eng.add_imu(t, _ZERO, bad(k) if k < n_bad else _G)
        refused += not used
        if k % 10 == 0:
            eng.add_measurement(_fix(t))
        if used and eng.has_output:
            err, sigma = _published(eng)
            worst = max(worst, err / sigma)
    # every rejected sample is refused to the caller (the node and replay publish nothing
    # for it, and count it); none passed for a stamp jump held ahead of a still stream
    assert refused == eng.counters['imu_saturated_rejected']
    assert eng.counters['imu_stamp_outliers'] == eng.counters['imu_time_jumps'] == 0
    return eng, worst


@pytest.mark.parametrize('value, params', [(1500.0, {}), (RAIL, {}),
                                           (RAIL, {'imu.accel_range': 16.0})])
def test_a_stuck_accelerometer_is_never_published_as_good(value, params):
    eng, worst = _run({**CONFIG, **params}, lambda k: [value, 0.0, -9.8], 200)
    # every output covers its error: before 1500 m/s^2 left 10-40 sigma (red team N3)
    assert worst < 3.0
    assert eng.counters['imu_saturated_rejected'] >= 195
    assert eng.counters['imu_saturation_failures'] == 1
    assert eng.counters['imu_gap'] >= 1


@pytest.mark.parametrize('params', [{}, {'imu.accel_range': 16.0}])
def test_a_brief_clip_is_integrated_and_booked_without_a_reset(params):
    # a pothole: two samples at the down axis's rail (the first found by its repeat when the
    # range is unknown), then the rebound below it
    def pothole(k):
        return [0.0, 0.0, -RAIL] if k < 2 else [0.0, 0.0, RAIL - 2.0 * 9.8 - 0.1 * k]
    eng, worst = _run({**CONFIG, **params}, pothole, 4)
    assert eng.counters['imu_saturated'] == (2 if params else 1)
    assert eng.counters['imu_saturated_rejected'] == 0
    assert eng.counters['resets'] == 0 and eng.kf is not None
    assert worst < 3.0


def test_a_late_fix_replays_a_rejected_run_the_same_way():
    # a 0.3 s run (rejected from SAT_CLIP on: a gap, bridged, no reset), and a fix stamped in
    # it that arrives after it: the replay of the history bridges the gap from the rates below
    # the rails too, never from the clip's
    eng = InsEngine(engine_config(CONFIG))
    t, _ = clean(eng, 100.0, 20.0)
    t_late, worst = t + 0.15, 0.0
    for k in range(30 + 500):
        t += DT
        used = eng.add_imu(t, _ZERO, [RAIL, 0.0, -9.8] if k < 30 else _G)
        if k == 32:
            eng.add_measurement(_fix(t_late))     # 0.17 s late: applied in a replay
        elif k % 10 == 0 and k >= 30:
            eng.add_measurement(_fix(t))
        if used and eng.has_output:
            err, sigma = _published(eng)
            worst = max(worst, err / sigma)
    assert eng.counters['imu_saturated_rejected'] >= 25
    assert eng.counters['resets'] == 0 and eng.kf is not None
    assert worst < 3.0
    assert abs(eng.nav_state().vel_ned[0]) < 0.5
