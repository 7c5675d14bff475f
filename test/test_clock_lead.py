"""GNSS stamps that stay ahead of the IMU clock after its jump back (`engine.clock_lead`)."""

import copy

from engine_chaos import _fix, _G, _ZERO, clean, CONFIG, DT
from gnss_ins_fusion.core.config import engine_config
from gnss_ins_fusion.core.engine import runner
from gnss_ins_fusion.core.engine.clock_lead import (LeadRun, MIN_SPAN, REALIGNED,
                                                    REALIGNED_HOLD, RUN)
from gnss_ins_fusion.core.engine.ins_engine import InsEngine
from gnss_ins_fusion.sim import scenario_set
import numpy as np

JUMP_AT, JUMP = 60.0, 3.0       # [s] the IMU clock alone jumps back by JUMP at JUMP_AT


def _drive(imu_jump=True, imu_stops=False):
    """car_vibration seed 0, IMU clock moved back by JUMP from JUMP_AT (GNSS not)."""
    sc = scenario_set.build('car_vibration', 0)
    eng = InsEngine(engine_config({'imu.grade': sc.grade, 'gnss.lever_arm': list(sc.lever_arm)}))
    meas = sorted(sc.measurements, key=lambda e: e[0])
    j, nav_after = 0, []
    for k, t in enumerate(sc.imu.t):
        if imu_stops and t >= JUMP_AT:
            break
        while j < len(meas) and meas[j][0] <= t:
            eng.add_measurement(copy.copy(meas[j][1]))
            j += 1
        t_imu = t - JUMP if imu_jump and t >= JUMP_AT else t
        eng.add_imu(float(t_imu), sc.imu.gyro[k].tolist(), sc.imu.accel[k].tolist())
        if t >= JUMP_AT:
            nav_after.append((t, eng.kf is not None))
    while imu_stops and j < len(meas):           # GNSS goes on, the IMU does not
        eng.add_measurement(copy.copy(meas[j][1]))
        j += 1
    return eng, nav_after


def test_navigation_resumes_when_only_the_imu_clock_jumped_back():
    eng, nav_after = _drive()
    assert eng.counters['resets'] >= 1                    # the jump back itself
    assert eng.counters['gnss_clock_realigned'] == 1
    back = [t for t, on in nav_after if on and t > JUMP_AT + 1.0]
    assert back and back[0] - JUMP_AT < 15.0, back[:1]
    assert nav_after[-1][1]                               # and to the end
    assert abs(eng.time_offset.applied + JUMP) < 0.5, eng.time_offset.applied


def test_a_stopped_imu_is_never_taken_for_a_clock_jump():
    eng, _ = _drive(imu_jump=False, imu_stops=True)
    assert eng.counters['gnss_pos_from_future'] > RUN
    assert eng.counters['gnss_clock_realigned'] == 0
    assert eng.time_offset.applied == 0.0


def test_the_run_needs_agreeing_leads_and_an_advancing_imu():
    lead = LeadRun()
    for k in range(RUN - 1):
        assert lead.add(10.0 + k, 3.0 + 0.01 * k) is None
    assert abs(lead.add(10.0 + RUN, 3.02) - 3.02) < 0.03
    for k in range(RUN):                                  # leads growing 1 s a fix
        assert lead.add(20.0 + k, 3.0 + k) is None
    lead.clear()
    for k in range(RUN):                                  # the IMU clock did not advance
        assert lead.add(30.0 + 0.1 * MIN_SPAN * k / RUN, 3.0) is None


def test_fixes_held_before_a_realignment_move_onto_the_new_clock():
    """rover_offset (IMU 4.6 s ahead, heading-free): the held fixes move with the clock."""
    sc = scenario_set.build('rover_offset', 1)
    eng = InsEngine(engine_config({'imu.grade': sc.grade, 'gnss.lever_arm': list(sc.lever_arm)}))
    n_imu = int(np.searchsorted(sc.imu.t, 20.0))
    runner.run(eng, sc.imu.t[:n_imu], sc.imu.gyro[:n_imu], sc.imu.accel[:n_imu],
               [m for m in sc.measurements if m[0] < sc.imu.t[n_imu - 1]], interval=1.0)
    assert eng.counters['gnss_clock_realigned'] == 1 and eng.kf is None
    ini = eng.initializer
    # 1 Hz fixes with no latency: on the IMU clock each one is at most 1 s old
    t_fix = [f[0] for f in ini.track.fixes]
    assert len(t_fix) >= 10
    assert max(np.diff(t_fix)) < 1.5, np.diff(t_fix)          # old clock: a 5.6 s gap
    assert eng.time - 1.5 < ini.free.t <= eng.time
    assert eng.time - 1.5 < t_fix[-1] <= eng.time
    assert t_fix[0] >= ini.track.samples[0][0]


def test_a_flush_of_old_fixes_realigns_the_clock_with_a_warning():
    """
    2 s of fixes stamped 30 s old (a receiver flushing its buffer; red-team F10).

    They realign the GNSS clock like a clock offset would, and the good fixes after them
    realign it back; /diagnostics stayed OK through both.  Now each realignment is WARN
    for `REALIGNED_HOLD` s of IMU time (the engine's ``health.warning``).
    """
    eng = InsEngine(engine_config(CONFIG))
    t, _ = clean(eng, 100.0, 20.0)
    warnings = []
    for k in range(int(round(6.0 / DT))):
        t += DT
        eng.add_imu(t, _ZERO, _G)
        if k % 20 == 0:             # 5 Hz: stale for the first 2 s, then on time
            eng.add_measurement(_fix(t - 30.0 if k * DT < 2.0 else t))
            warnings.append(eng.health.warning)
    assert eng.counters['gnss_clock_realigned'] == 2
    assert REALIGNED in warnings
    t_end = t
    t, _ = clean(eng, t, REALIGNED_HOLD + 1.0)
    assert eng.health.warning is None and t > t_end
