"""
An accelerometer stuck at its rail is a failed sensor, not a clipped peak (red-team F8).

A 16 g accelerometer held at its rail for 2 s on a parked car: the covariance booked for a
clipped peak (motion just past the rail) is about 11 m/s of velocity sigma against 300 m/s
of velocity error; main before went 359 m off at WARN.  Now a saturated run of
`imu_guard.SAT_FAIL` makes /diagnostics ERROR and the first sample below the rails aligns
the engine again (its samples are never aligned on).
"""

import math

from engine_chaos import _fix, _G, _ZERO, clean, CONFIG, DT, LAT, R_EARTH
from gnss_ins_fusion.core.config import engine_config
from gnss_ins_fusion.core.engine.imu_guard import SAT_RESET
from gnss_ins_fusion.core.engine.ins_engine import InsEngine
from gnss_ins_fusion.msgs.health import engine_status, ERROR
import pytest

RAIL = 16.0 * 9.80665     # [m/s^2] a 16 g accelerometer's rail


def _north(eng):
    nav = eng.nav_state()
    return None if nav is None else (nav.lat - LAT) * R_EARTH


@pytest.mark.parametrize('stuck', [2.0, 0.2])
def test_a_long_saturated_run_is_an_error_and_aligns_again(stuck):
    eng = InsEngine(engine_config(CONFIG))
    t, _ = clean(eng, 100.0, 20.0)
    levels = []
    for k in range(int(round(stuck / DT))):
        t += DT
        eng.add_imu(t, _ZERO, [RAIL, 0.0, -9.8])
        if k % 10 == 0:
            eng.add_measurement(_fix(t))
            levels.append(engine_status(eng, t)[0])
    worst = 0.0
    for k in range(1000):           # 10 s parked again
        t += DT
        eng.add_imu(t, _ZERO, _G)
        if k % 10 == 0:
            eng.add_measurement(_fix(t))
        if k > 500 and _north(eng) is not None:
            worst = max(worst, abs(_north(eng)))
    assert eng.counters['imu_saturated'] == int(round(stuck / DT)) - 1   # the first: no repeat yet
    if stuck > 1.0:
        assert eng.counters['imu_saturation_failures'] == 1
        assert ERROR in levels[-5:]
        assert any(r[2] == SAT_RESET for r in eng.recoveries) or eng.counters['resets'] >= 1
        assert eng.kf is not None and worst < 5.0
    else:
        # a clipped peak: booked in the covariance, no reset
        assert eng.counters['imu_saturation_failures'] == 0
        assert eng.counters['resets'] == 0
        assert math.isfinite(worst)
