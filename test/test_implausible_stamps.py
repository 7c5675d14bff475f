"""Implausible header stamps (negative, 1980-2000, a day ahead): rejected, counted, reported."""

from gnss_ins_fusion.msgs.input_guard import EPOCH_2000, IMPLAUSIBLE, InputGuard
import pytest

NOW = 1_797_000_000.0          # [s] a wall clock of December 2026
WRAPPED_1963 = -220_000_000    # [s] a year-2100 stamp wrapped through int32: 1963


def _sec(t):
    return int(t // 1), int(round((t % 1) * 1e9))


@pytest.mark.parametrize('stamp', [WRAPPED_1963, EPOCH_2000 - 1.0, 600_000_000.0,
                                   NOW + 2 * 86400.0, 4_102_444_800.0])
def test_live_clock_rejects_implausible_stamps_with_one_fixed_key(stamp):
    """1963 (negative), 1999, 1989, two days ahead, 2100: rejected under one fixed key."""
    lines = []
    guard = InputGuard(max_ahead=1e9, warn=lines.append)   # the lead rule out of the way
    for k in range(3):
        why = guard.header('gnss/fix', *_sec(stamp - k), 'gps', received=NOW)
        assert why == IMPLAUSIBLE
        guard.reject('gnss/fix', why)
    key = f'gnss/fix: {IMPLAUSIBLE}'
    assert guard.rejected == {key: 3}                     # fixed key: no value in it
    assert len(lines) == 1 and IMPLAUSIBLE in lines[0]    # rate-limited warning
    assert guard.diagnostics()[f'rejected {key}'].startswith('3 (last: ')


def test_a_real_clock_that_falls_back_to_the_seventies_is_rejected():
    """Once a topic's stamps were after 2000, any stamp before 2000 is implausible there."""
    guard = InputGuard(max_ahead=1.0)
    assert guard.header('gnss/fix', *_sec(NOW - 0.2), 'gps', received=NOW) == ''
    assert guard.header('gnss/fix', *_sec(12.5), 'gps', received=NOW) == IMPLAUSIBLE
    assert guard.header('gnss/vel', *_sec(12.5), 'gps', received=NOW) == ''   # its own


def test_zero_based_clocks_are_taken():
    """Sim time from 0, the simulator's streams from 1000 s, also on a wall-clock node."""
    guard = InputGuard(max_ahead=1.0)
    assert guard.header('a', *_sec(12.5), 'gps', received=13.0) == ''     # sim time
    assert guard.header('b', *_sec(1012.5), 'gps', received=1013.0) == ''  # a sim bag
    assert guard.header('c', *_sec(12.5), 'gps', received=None) == ''     # clock not running
    assert guard.header('d', *_sec(1012.5), 'gps', received=NOW) == ''    # wall-clock node
    assert guard.header('e', *_sec(WRAPPED_1963), 'gps', received=None) == IMPLAUSIBLE
    assert guard.header('f', *_sec(WRAPPED_1963), 'gps', received=13.0) == IMPLAUSIBLE


def test_imu_plausibility_uses_its_own_clock_argument():
    """The IMU's lead is tested later (``received`` None); the day ahead by ``clock``."""
    guard = InputGuard(max_ahead=1.0)
    assert guard.header('imu', *_sec(NOW + 2 * 86400.0), None, None, clock=NOW) == IMPLAUSIBLE
    assert guard.header('imu', *_sec(NOW + 5.0), None, None, clock=NOW) == ''   # `ahead`
    assert guard.header('imu', *_sec(12.5), None, None, clock=NOW) == IMPLAUSIBLE


def test_a_receiving_clock_before_2000_is_no_base_for_the_lead_of_calendar_stamps():
    """
    A recorder without a real-time clock logged at 1000 s; its drivers stamped 2026 (F15).

    56 years 'ahead', past the largest input.max_stamp_ahead: every message was refused.
    Without a common time base there is no lead to test; on one, the lead rule holds.
    """
    guard = InputGuard(max_ahead=1.0)
    assert guard.header('gnss/fix', *_sec(NOW), 'gps', received=1000.0) == ''
    assert guard.ahead(NOW, 1000.0) == ''
    assert guard.header('gnss/vel', *_sec(NOW + 5.0), 'gps', received=NOW) != ''
    assert guard.header('gnss/odd', *_sec(1012.5), 'gps', received=1000.0) != ''   # 12.5 s
