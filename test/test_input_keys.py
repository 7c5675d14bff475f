"""
Fixed message keys and the node's state (`msgs.input_guard`, `msgs.node_state`), no ROS.

Issue 15: rejection messages carried the measured value in the key ('stamp 1.463 s ahead'):
3,370 warning lines in 20 s and /diagnostics of 3,377 keys.
"""

import math
import re
import types

from gnss_ins_fusion.core.config import engine_config
from gnss_ins_fusion.core.engine.ins_engine import InsEngine
from gnss_ins_fusion.msgs import input_guard, node_state
from gnss_ins_fusion.msgs.health import FusionReport
from gnss_ins_fusion.msgs.input_guard import InputGuard
import pytest
from scipy.stats import chi2


def test_values_are_in_the_text_not_in_the_key():
    lines = []
    guard = InputGuard({}, max_ahead=1.0, warn=lines.append)
    for k in range(3000):
        # stamps ahead by a different amount each, another frame_id each
        why = guard.header('imu', 2000 + k, 0, 'imu', received=1000.0 + k * 0.01)
        guard.reject('imu', why)
        why = guard.header('fix', 100, k, f'frame_{k}' if k else 'gnss')
        if why:
            guard.reject('fix', why)
    assert dict(guard.rejected) == {
        f'imu: {input_guard.AHEAD}': 3000, f'fix: {input_guard.OTHER_FRAME}': 2999}
    # one line per key (the rate limit is 5 s of wall time), with the last value in it
    assert len(lines) == 2 and 'ahead (1 so far)' in lines[0]
    diag = guard.diagnostics()
    assert len(diag) == 2
    assert diag[f'rejected imu: {input_guard.AHEAD}'].startswith('3000 (last: ')


def test_keys_stay_bounded_whatever_a_caller_passes():
    guard = InputGuard()
    for k in range(5000):
        guard.reject('observations', f'observation table: point_step {k}')
    # MAX_KEYS, then one '<topic>: other'
    assert len(guard.rejected) == input_guard.MAX_KEYS + 1
    assert guard.rejected['observations: other'] == 5000 - input_guard.MAX_KEYS
    assert len(guard.diagnostics()) == input_guard.MAX_KEYS + 1
    assert sum(guard.rejected.values()) == 5000


def test_another_frame_id_alone_for_the_switch_time_is_taken_and_reported():
    lines = []
    guard = InputGuard({}, warn=lines.append, switch_time=1.0)
    assert guard.header('fix', 100, 0, 'gnss') == ''
    t = 100.0
    got = []
    for k in range(1, 10):
        t = 100.0 + 0.5 * k
        got.append(guard.header('fix', int(t), int((t % 1) * 1e9), 'gnss_renamed'))
    # rejected for 1 s of its own stamps, then the one in use
    assert got[:2] == [input_guard.OTHER_FRAME] * 2 and got[2:] == [''] * 7
    assert guard.frame_changes['fix'] == 1 and any('frame_id changed' in ln for ln in lines)
    # the old one is now the other one
    assert guard.header('fix', 106, 0, 'gnss') == input_guard.OTHER_FRAME


def test_stray_frames_then_the_real_driver():
    guard = InputGuard({}, switch_time=1.0)
    assert guard.header('vel', 99, 0, 'stray') == ''
    results = [guard.header('vel', 100 + k // 10, (k % 10) * 100_000_000, 'gnss')
               for k in range(11)]
    # the stray frame_id silent, the driver's taken after 1 s of its stamps
    assert results[:10] == [input_guard.OTHER_FRAME] * 10 and results[10] == ''
    assert guard.header('vel', 101, 1, 'gnss') == ''


def test_a_configured_frame_id_is_never_replaced():
    guard = InputGuard({'fix': 'gnss'})
    for k in range(100):
        assert guard.header('fix', 100 + k, 0, 'other') == input_guard.WRONG_FRAME


def _engine(navigating=True):
    eng = InsEngine(engine_config({'imu.grade': 'industrial', 'init.heading_deg': 0.0}))
    if navigating:
        from gnss_ins_fusion.core.aiding.gnss import GnssPosition
        import numpy as np
        lat, lon = math.radians(45.0), math.radians(7.0)
        for k in range(400):
            t = 100.0 + 0.01 * k
            eng.add_imu(t, [0.0, 0.0, 0.0], [0.0, 0.0, -9.80])
            if k % 20 == 0:
                eng.add_measurement(GnssPosition(t, lat, lon, 300.0, np.eye(3)))
        assert eng.kf is not None
    return eng


def test_node_state_follows_the_input_ages_not_the_filter_clock():
    eng = _engine()
    state = node_state.node_state
    assert state(eng, None, None, 0.5, 3.0)[1] == 'waiting for IMU'
    assert state(eng, 0.01, 0.1, 0.5, 3.0)[:2] == (node_state.OK, 'navigating')
    assert state(eng, 0.6, 0.1, 0.5, 3.0)[:2] == (node_state.ERROR, 'IMU stopped')
    assert state(eng, 0.01, 3.5, 0.5, 3.0)[:2] == (node_state.WARN, 'GNSS stopped')
    assert state(eng, 0.01, 0.1, 0.5, 3.0, since_recovery=2.0)[1] == 'recovered'
    p = eng.kf.P.copy()
    p[eng.idx.POS, eng.idx.POS] *= 1e6
    eng.kf.P = p
    assert state(eng, 0.01, 30.0, 0.5, 3.0)[:2] == (node_state.ERROR, 'lost')
    fresh = _engine(navigating=False)
    assert state(fresh, 0.01, None, 0.5, 3.0)[1] == 'waiting for GNSS'


def test_windowed_nis_names_the_inconsistent_kind():
    rec = types.SimpleNamespace
    eng = types.SimpleNamespace(time=10.0, records=[
        rec(kind='gnss_vel', time=9.0 - 0.1 * k, nis=12.0, dof=3) for k in range(30)] + [
        rec(kind='gnss_pos', time=9.0 - 0.1 * k, nis=3.0, dof=3) for k in range(30)])
    if not node_state._HEALTH_NIS:
        nis = node_state.windowed_nis(eng)
        assert nis['gnss_vel'] == (4.0, 20) and nis['gnss_pos'] == (1.0, 20)
        level, text = node_state.nis_verdict(nis)
        assert level == node_state.WARN and 'gnss_vel 4.0' in text
    assert node_state.nis_verdict({'gnss_pos': (1.1, 20)}) == (node_state.OK, '')
    assert node_state.nis_verdict({'gnss_vel': (15.0, 20)})[0] == node_state.ERROR
    # 1 % over its bound reads over it (the demo printed "2.0 over 30 (bound 2.0)")
    bound = float(chi2.isf(node_state.P_NIS, 30)) / 30
    text = node_state.nis_verdict({'gnss_pos': (1.01 * bound, 30)})[1]
    shown = re.search(r'gnss_pos ([0-9.]+) over 30 \(above its bound ([0-9.]+)\)', text)
    assert shown and float(shown.group(1)) > float(shown.group(2))


def test_each_change_is_logged_once_and_a_reset_always():
    info, warn = [], []
    log = node_state.StateLog(info.append, warn.append)
    eng = _engine()
    for _ in range(100):
        log.update(eng, (node_state.OK, 'navigating', 'navigating'), 1.0)
    assert info == ['navigating'] and not warn
    log.update(eng, (node_state.ERROR, 'IMU stopped', 'no Imu message for 0.6 s'), 2.0)
    log.update(eng, (node_state.ERROR, 'IMU stopped', 'no Imu message for 0.9 s'), 2.3)
    assert warn == ['IMU stopped: no Imu message for 0.6 s']
    eng.reset('time jumped back by 6.000 s')
    log.update(eng, (node_state.ERROR, 'degraded', 'aligning again'), 3.0)
    assert warn[1] == 'reset: time jumped back by 6.000 s'
    # back to navigating: 'recovered', then the state itself (rate-limited: not again)
    eng2 = _engine()
    eng2.counters['resets'] = 1
    log.update(eng2, (node_state.OK, 'navigating', 'navigating'), 5.0)
    assert warn[-1].startswith('recovered: navigating again after time jumped back')


def test_the_engine_keeps_the_time_since_navigating_again():
    eng = _engine()
    assert eng.since_recovery() is None                   # started, never reset
    nav, P = eng.nav_state(), eng.kf.P.copy()
    eng.reset('time jumped back by 6.000 s')
    assert eng.since_recovery() is None                   # reset, not navigating again
    nav.t = eng.time
    eng.initialize(nav, P)
    t0 = eng.time
    for k in range(1, 201):
        eng.add_imu(t0 + 0.01 * k, [0.0, 0.0, 0.0], [0.0, 0.0, -9.80])
    assert eng.since_recovery() == pytest.approx(2.0, abs=0.011)
    assert eng.since_recovery(t0 + 0.5) == pytest.approx(0.5)
    level, key, _ = node_state.node_state(eng, 0.01, 0.1, 0.5, 3.0, eng.since_recovery())
    assert key == 'recovered' and level == node_state.WARN


def test_the_report_takes_the_node_state_and_never_a_negative_age():
    eng = _engine()
    guard = InputGuard()
    level, message, values = FusionReport()(
        eng, 1e9, {'imu': 400}, 50.0, guard, (0, 0.0, 0.0),
        (node_state.ERROR, 'IMU stopped', 'no Imu message for 0.6 s'),
        {'imu': 0.6, 'fix': -3.0})
    assert level == node_state.ERROR and message.startswith('IMU stopped: ')
    assert values['gnss_fix_age_s'] == '0.00' and values['imu_age_s'] == '0.60'
    assert values['state'] == 'IMU stopped'
