"""
The engine guards its own state; a callback error is caught, counted, reported, recovered.

Issue 16: a state blown up between two watchdog checks (v = 4e10 m/s, a sigma of 1e138
after a position reset, IMU stamps 0.5 s back and a late fix) raised `math domain error`
out of ``add_imu``, which ended the node.  Here: that reproduction, the seeded chaos cases
of `engine_chaos` (2,000 of them in ``bench/engine_chaos.py``), a carried estimate that is
NaN, and `msgs.callback_errors` without ROS.
"""

import math

from engine_chaos import _G, _ZERO, clean, CONFIG, DT, recovered, run_case
from gnss_ins_fusion.core.aiding.gnss import GnssPosition
from gnss_ins_fusion.core.config import engine_config
from gnss_ins_fusion.core.engine.carry import Carry
from gnss_ins_fusion.core.engine.ins_engine import InsEngine
from gnss_ins_fusion.core.engine.state_guard import NUMERICAL_ERROR
from gnss_ins_fusion.core.engine.updater import Updater
from gnss_ins_fusion.msgs.callback_errors import CALLBACK_ERROR, CallbackErrors
import numpy as np
import pytest

N_CASES = 200       # seeded chaos cases here (~10 s CPU); bench/engine_chaos.py runs 2,000


def _navigating():
    eng = InsEngine(engine_config(CONFIG))
    t, ok = clean(eng, 100.0, 2.0, stop=lambda: eng.kf is not None)
    assert ok
    return eng, t


def _blow_up(eng):
    """Set the issue's fuzz state: v = 4e10 m/s north, every sigma times 1e138."""
    nom = eng.propagator.nominal
    pva = list(nom.pva)
    pva[3] = 4e10
    nom.pva = tuple(pva) if isinstance(nom.pva, tuple) else np.array(pva)
    eng.kf.P = eng.kf.P * 1e276


def test_the_issue_reproduction_resets_with_a_reason_and_navigates_again():
    eng, t = _navigating()
    _blow_up(eng)
    # IMU stamps 0.5 s back, then on, and a late fix: nothing raises
    assert eng.add_imu(t - 0.5, _ZERO, _G) is False
    used = [eng.add_imu(t + k * DT, _ZERO, _G) for k in range(1, 4)]
    eng.add_measurement(GnssPosition(t - 0.3, math.radians(45.0),
                                     math.radians(7.0), 300.0, np.eye(3)))
    assert eng.counters['numerical_errors'] == 1 and eng.counters['resets'] == 1
    assert used[0] is False                  # the sample that raised: not used
    reason = f'{NUMERICAL_ERROR} add_imu'
    assert eng.degraded[0] == reason and eng.kf is None
    assert eng.last_event.startswith(f'reset: {reason} (ValueError: math domain error')
    assert eng.state_guard.last_error == ('add_imu', 'ValueError: math domain error')
    # clean input again: navigating on the fixes within a couple of seconds
    t, ok = clean(eng, t + 0.1, 3.0, stop=lambda: recovered(eng))
    assert ok and eng.counters['numerical_errors'] == 1


def test_an_error_in_a_measurement_update_resets_too(monkeypatch):
    eng, t = _navigating()

    def singular(updater, meas):
        raise np.linalg.LinAlgError('Singular matrix')
    monkeypatch.setattr(Updater, 'apply', singular)
    fix = GnssPosition(t, math.radians(45.0), math.radians(7.0), 300.0, np.eye(3))
    assert eng.add_measurement(fix) is False
    assert eng.degraded[0] == f'{NUMERICAL_ERROR} add_measurement'
    assert eng.counters['numerical_errors'] == 1


def test_a_broken_estimate_is_not_carried_over_a_reset():
    carry = Carry()
    carry.keep(np.array([1.0, 0.0, 0.0, 0.0]), np.eye(2))
    assert carry.held
    for value, cov in ((np.array([math.nan, 0.0, 0.0, 0.0]), np.eye(2)),
                       (np.array([1.0, 0.0, 0.0, 0.0]), np.full((2, 2), math.inf)),
                       ((np.zeros(3), np.full(3, math.nan), None), None)):
        carry.keep(value, cov)
        assert not carry.held
    carry.keep((np.zeros(3), np.zeros(3), None), None)     # None parts: fine
    assert carry.held


@pytest.mark.parametrize('block', range(4))
def test_seeded_chaos_never_raises_and_the_engine_navigates_again(block):
    """A quarter of the cases a test: no exception escapes; every case navigates again."""
    n = N_CASES // 4
    results = [run_case(seed) for seed in range(block * n, (block + 1) * n)]
    assert [r['seed'] for r in results if not r['recovered']] == []
    # the guard itself was needed: a blown-up state raised inside the engine
    assert sum(r['numerical_errors'] for r in results) > 0


@pytest.mark.parametrize('seed', (653, 1994))
def test_an_ins_velocity_the_fixes_contradict_is_aligned_again(seed):
    """
    A burst left the parked INS at 223 or 25 m/s with a sigma of 2 m/s, beyond ZUPT's speed.

    The clean fixes agree with each other and move unlike the INS: refused as a position
    (a reset would keep the velocity), then, after filter.reset_confirm_time with no speed
    observation, the engine aligns again (main before: 25 s of fixes refused, WARN only).
    """
    r = run_case(seed)
    assert r['recovered'] and 19.0 < r['recovery_s'] < 25.0, r
    assert r['resets'] >= 2


def test_callback_errors_are_caught_counted_reported_once_and_recovered():
    lines, reasons = [], []
    errors = CallbackErrors(lines.append, reasons.append)

    def on_fix(msg):
        if msg == 'bad':
            raise ValueError('math domain error')
        return msg
    cb = errors.wrap(on_fix)
    assert cb('good') == 'good' and errors.values() == {}
    assert errors.status(0, 'navigating') == (0, 'navigating')
    for _ in range(3):
        assert cb('bad') is None                 # never raised
    assert errors.counts == {'on_fix': 3} and reasons == [f'{CALLBACK_ERROR} on_fix'] * 3
    assert len(lines) == 1 and lines[0].startswith(f'{CALLBACK_ERROR} on_fix (1 so far')
    assert errors.values() == {'callback_errors': '3',
                               'last_callback_error': 'on_fix: ValueError: math domain error'}
    level, message = errors.status(0, 'navigating')
    assert level == 2 and message.startswith(f'{CALLBACK_ERROR} on_fix (ValueError')
    assert errors.status(0, 'navigating') == (0, 'navigating')     # reported once


def test_a_failing_recovery_is_counted_not_raised():
    def recover(reason):
        raise RuntimeError('no')
    errors = CallbackErrors(None, recover)
    errors.wrap(lambda: 1 / 0, name='on_diag')()
    assert errors.recovery_failures == 1
    assert errors.values()['callback_recovery_failures'] == '1'
    assert 'recovery failed: RuntimeError: no' in errors.values()['last_callback_error']
