"""
Fixes that move unlike the INS (issue 16's chaos seeds 653 and 1994; `fix_watch`).

A position reset is refused while the fixes move away from the INS faster than its velocity
sigma explains (a spoofer dragging them, or an INS velocity a start left wrong).  Which one
is wrong is told by what else observes the speed: a parked INS whose ZUPT is accepted holds
its position however long the fixes are dragged; with nothing observing the speed the fixes
that agree with each other win after ``filter.reset_confirm_time``, as a held jump does.
"""

import math

from engine_chaos import _fix, _G, _ZERO, clean, CONFIG, DT, LAT, R_EARTH
from gnss_ins_fusion.core.config import engine_config
from gnss_ins_fusion.core.engine.ins_engine import InsEngine


def _dragged(zupt, seconds=40.0, speed=5.0):
    """Park 30 s, then drag the fixes north at ``speed``; return (engine, largest north)."""
    eng = InsEngine(engine_config(dict(CONFIG, **{'zupt.enable': zupt})))
    t, _ = clean(eng, 100.0, 30.0)
    worst = 0.0
    for k in range(int(round(seconds / DT))):
        t += DT
        eng.add_imu(t, _ZERO, _G)
        if k % 10 == 0:
            eng.add_measurement(_fix(t, north=speed * k * DT))
            nav = eng.nav_state()
            if nav is not None:
                worst = max(worst, abs(nav.lat - LAT) * R_EARTH)
    return eng, worst


def test_a_parked_ins_with_zupt_never_follows_dragged_fixes():
    eng, worst = _dragged(True)
    assert worst < 1.0
    assert eng.health.warning == 'GNSS position reset refused: fixes move unlike the INS'
    assert eng.counters['watchdog_velocity_realigns'] == 0
    assert eng.counters['resets'] == 0


def test_with_nothing_observing_the_speed_the_fixes_win_after_the_confirmation_time():
    eng, worst = _dragged(False)
    assert eng.counters['watchdog_velocity_realigns'] == 1
    assert eng.counters['resets'] == 1
    assert not math.isclose(worst, 0.0)
