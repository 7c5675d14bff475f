"""Implausible header stamps (before 2000, a day ahead, negative): rejected, counted, reported."""

from gnss_ins_fusion.msgs.input_guard import EPOCH_2000, IMPLAUSIBLE, InputGuard
import pytest

NOW = 1_797_000_000.0          # [s] a wall clock of December 2026
WRAPPED_1963 = -220_000_000    # [s] a year-2100 stamp wrapped through int32: 1963


def _sec(t):
    return int(t // 1), int(round((t % 1) * 1e9))


@pytest.mark.parametrize('stamp', [WRAPPED_1963, 12.5, EPOCH_2000 - 1.0, NOW + 2 * 86400.0,
                                   4_102_444_800.0])
def test_live_clock_rejects_implausible_stamps_with_one_fixed_key(stamp):
    """On a real receiving clock: 1963, the zero-based, 1999, two days ahead, 2100."""
    lines = []
    guard = InputGuard(max_ahead=1e9, warn=lines.append)   # the lead rule out of the way
    for k in range(3):
        assert guard.header('gnss/fix', *_sec(stamp - k), 'gps', received=NOW) == IMPLAUSIBLE
        guard.reject('gnss/fix', guard.header('gnss/fix', *_sec(stamp - k), 'gps', NOW))
    key = f'gnss/fix: {IMPLAUSIBLE}'
    assert guard.rejected == {key: 3}                     # fixed key: no value in it
    assert len(lines) == 1 and IMPLAUSIBLE in lines[0]    # rate-limited warning
    assert guard.diagnostics()[f'rejected {key}'].startswith('3 (last: ')


def test_plausible_stamps_and_zero_based_clocks_are_taken():
    """A stamp of today; and on a clock before 2000 (sim time from 0, a simulator's bag)."""
    guard = InputGuard(max_ahead=1.0)
    assert guard.header('gnss/fix', *_sec(NOW - 0.2), 'gps', received=NOW) == ''
    assert guard.header('a', *_sec(12.5), 'gps', received=13.0) == ''     # sim time
    assert guard.header('b', *_sec(1012.5), 'gps', received=1013.0) == ''  # a sim bag
    assert guard.header('c', *_sec(12.5), 'gps', received=None) == ''     # clock not running
    assert guard.header('d', *_sec(12.5), 'gps', received=0.0) == ''
    assert guard.header('e', *_sec(WRAPPED_1963), 'gps', received=None) == IMPLAUSIBLE
    assert guard.header('f', *_sec(WRAPPED_1963), 'gps', received=13.0) == IMPLAUSIBLE


def test_imu_plausibility_uses_its_own_clock_argument():
    """The IMU's lead is tested later (``received`` None); its plausibility by ``clock``."""
    guard = InputGuard(max_ahead=1.0)
    assert guard.header('imu', *_sec(12.5), None, None, clock=NOW) == IMPLAUSIBLE
    assert guard.header('imu', *_sec(NOW + 5.0), None, None, clock=NOW) == ''   # `ahead`
    assert guard.header('imu', *_sec(12.5), None, None, clock=13.0) == ''
