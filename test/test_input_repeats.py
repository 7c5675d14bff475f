"""
Node and replay inputs of issue 16 (red-team F9, F7, F16, F11), without DDS.

F9: a GNSS fix (velocity, observation table, wheel odometry) delivered again with the same
stamp is rejected under one fixed key, in the node's guard and in the replay alike, and the
start fit never raises on fixes at one time.  F7: a nanosec outside [0, 1e9) is a malformed
stamp, never a clock jump.  F16: serialized bytes that do not decode are counted.  F11: a
parameter change at run time is refused with the reason (test_node_params.py: over DDS).
"""

from gnss_ins_fusion.core.aiding.gnss import GnssPosition
from gnss_ins_fusion.core.init.heading_free import consistent_cluster
from gnss_ins_fusion.core.nav.imu_grades import preset
from gnss_ins_fusion.drivers.replay import replay
from gnss_ins_fusion.drivers.sim_bag import write_bag
from gnss_ins_fusion.msgs.input_guard import (AHEAD, DUPLICATE, InputGuard, MALFORMED, RECENT,
                                              UNDECODABLE)
from gnss_ins_fusion.sim import car_drive, GnssConfig, simulate_gnss, simulate_imu
import numpy as np
import pytest
from rosbags.rosbag2 import Reader, Writer
from rosbags.typesys import get_typestore, Stores

NOW = 1_797_000_000.0          # [s] a wall clock of December 2026


def test_a_repeated_fix_stamp_is_rejected_under_one_key_and_warned_once():
    lines = []
    guard = InputGuard(max_ahead=1.0, warn=lines.append)
    sec = int(NOW) - 1
    assert guard.header('fix', sec, 500, 'gps', NOW, once=True) == ''
    for _ in range(4):                           # the same message four more times
        why = guard.header('fix', sec, 500, 'gps', NOW, once=True)
        assert why == DUPLICATE
        guard.reject('fix', why)
    assert guard.rejected == {f'fix: {DUPLICATE}': 4}
    assert len(lines) == 1 and DUPLICATE in lines[0]          # rate-limited
    # the next stamp is taken; a stamp is a repeat on its own topic only
    assert guard.header('fix', sec, 600, 'gps', NOW, once=True) == ''
    assert guard.header('vel', sec, 600, 'gps', NOW, once=True) == ''
    # without ``once`` (the IMU: `imu_streams` judges its repeats) nothing is remembered
    assert guard.header('imu', sec, 600, None, clock=NOW) == ''
    assert guard.header('imu', sec, 600, None, clock=NOW) == ''


def test_a_copy_re_sent_after_newer_fixes_is_a_repeat_too():
    """A, B, A, C, B: each copy rejected (red-team rt16 N5: used twice, NEES 0.97 -> 1.49)."""
    guard = InputGuard(max_ahead=1.0)
    sec = int(NOW) - 100
    verdicts = [guard.header('fix', sec + k, 0, 'gps', NOW, once=True) for k in (0, 1, 0, 2, 1)]
    assert verdicts == ['', '', DUPLICATE, '', DUPLICATE]
    # a stamp older than the last RECENT ones is no longer remembered (bounded memory)
    for k in range(3, 3 + RECENT):
        assert guard.header('fix', sec + k, 0, 'gps', NOW, once=True) == ''
    assert guard.header('fix', sec, 0, 'gps', NOW, once=True) == ''


def test_a_rejected_message_is_not_the_stamp_a_repeat_is_tested_against():
    guard = InputGuard({'fix': 'gps'}, max_ahead=1.0)
    sec = int(NOW) - 1
    assert guard.header('fix', sec, 0, 'other', NOW, once=True) != ''   # wrong frame_id
    assert guard.header('fix', sec, 0, 'gps', NOW, once=True) == ''     # then the right one


def test_the_node_guard_message_checks_repeats():
    class Stamp:
        sec, nanosec = int(NOW) - 1, 7

    class Header:
        stamp, frame_id = Stamp(), 'gps'

    class Msg:
        header = Header()

    guard = InputGuard(max_ahead=1.0)
    assert guard.message('fix', Msg(), NOW) == ''
    assert guard.message('fix', Msg(), NOW) == DUPLICATE
    assert guard.rejected == {f'fix: {DUPLICATE}': 1}


@pytest.mark.parametrize('nanosec', [1_000_000_000, 4_000_000_000, -1])
def test_a_nanosec_out_of_range_is_a_malformed_stamp_not_a_stamp_ahead(nanosec):
    lines = []
    guard = InputGuard(max_ahead=1.0, warn=lines.append)
    sec = int(NOW)
    for topic, frame, kwargs in (('imu', None, {'clock': NOW}),
                                 ('fix', 'gps', {'received': NOW, 'once': True})):
        why = guard.header(topic, sec, nanosec, frame, **kwargs)
        assert why == MALFORMED and why != AHEAD
        guard.reject(topic, why)
    assert guard.rejected == {f'imu: {MALFORMED}': 1, f'fix: {MALFORMED}': 1}
    assert f'nanosec {nanosec}' in lines[0]
    assert guard.header('imu', sec, 999_999_999, None, clock=NOW + 1.0) == ''


def _fix(t, north=0.0):
    lat = 0.8 + north / 6.4e6
    return GnssPosition(t, lat, 0.1, 100.0, np.eye(3))


def test_start_cluster_of_fixes_at_one_time_is_waiting_not_an_exception():
    """Three fixes with one stamp: the fit's velocity is not determined (was LinAlgError)."""
    x, cov, why = consistent_cluster([_fix(10.0)] * 3, [], False)
    assert x is None and cov is None and 'not determined' in why
    # at rest the velocity is known: fixes at one time are a fit then
    x, cov, why = consistent_cluster([_fix(10.0)] * 3, [], True)
    assert why == '' and np.all(np.isfinite(cov))
    x, cov, why = consistent_cluster([_fix(9.0, -1.0), _fix(10.0), _fix(10.0)], [], False)
    assert why == '' and x[3] == pytest.approx(1.0, abs=0.01)


def test_undecodable_bytes_are_handed_to_the_counter_not_dropped():
    from gnss_ins_fusion.ros.guarded_node import decoded
    from rclpy.serialization import serialize_message
    from sensor_msgs.msg import NavSatFix
    got, bad = [], []

    def on_fix(msg):
        got.append(msg)
    cb = decoded(NavSatFix, on_fix, bad.append)
    assert cb.__name__ == 'on_fix'               # what a callback error is counted under
    cb(bytes(range(256)))
    good = NavSatFix()
    good.latitude = 45.0
    cb(serialize_message(good))
    assert len(bad) == 1 and type(bad[0]).__name__ == 'RMWError'
    assert len(got) == 1 and got[0].latitude == 45.0
    assert UNDECODABLE == 'undecodable'          # the IMU path's key, the same family


def test_a_parameter_change_at_run_time_is_refused_with_the_reason():
    from gnss_ins_fusion.ros.node_common import AT_START_ONLY, refuse_changes
    from rclpy.parameter import Parameter
    said = []

    class Log:
        warning = said.append

    res = refuse_changes([Parameter('imu.grade', value='bogus'),
                          Parameter('output.diagnostics_rate', value=0.0)], Log())
    assert not res.successful
    assert res.reason == f'imu.grade, output.diagnostics_rate: {AT_START_ONLY}'
    assert 'restart the node' in res.reason and said and res.reason in said[0]


@pytest.fixture(scope='module')
def fix_bags(tmp_path_factory):
    """Write a 60 s simulated bag, and its copy with every GNSS fix written three times."""
    root = tmp_path_factory.mktemp('dup')
    clean, dup = root / 'clean', root / 'dup'
    truth = car_drive(duration=60.0, rate=100.0)
    imu = simulate_imu(truth, preset('industrial'), seed=3, misalignment=False)
    gnss = simulate_gnss(truth, GnssConfig(rate=1.0), seed=4)
    write_bag(clean, truth, imu, gnss, odom_rate=20.0)
    with Reader(clean) as r, Writer(dup, version=8) as w:
        ts = get_typestore(Stores.ROS2_JAZZY)
        conns = {c.id: w.add_connection(c.topic, c.msgtype, typestore=ts)
                 for c in r.connections}
        n = 0
        for c, t, raw in r.messages():
            copies = 3 if c.topic == '/gnss/fix' else 1
            n += copies - 1
            for _ in range(copies):
                w.write(conns[c.id], t, raw)
    return clean, dup, n


def test_replay_of_tripled_fixes_rejects_the_copies_and_is_as_accurate(fix_bags):
    clean, dup, n_copies = fix_bags
    params = {'imu.grade': 'industrial'}
    a = replay(clean, None, params, eval_start=20.0, helper=False)
    b = replay(dup, None, params, eval_start=20.0, helper=False)
    assert b.rejected_inputs.get(f'/gnss/fix: {DUPLICATE}') == n_copies > 100
    for key in ('gnss_pos_accepted', 'resets', 'numerical_errors'):
        assert b.counters.get(key, 0) == a.counters.get(key, 0), key
    assert b.metrics.horiz_rmse_m == pytest.approx(a.metrics.horiz_rmse_m, rel=1e-6)


def test_a_clock_that_goes_back_forgets_the_stamps_a_looping_bag_repeats():
    """The IMU clock back 6 s for 10 samples in a row: the same fix stamps are new again."""
    from gnss_ins_fusion.msgs.input_guard import BACK_SAMPLES
    guard = InputGuard(max_ahead=1.0)
    sec = int(NOW) - 100
    assert guard.header('fix', sec, 0, 'gps', NOW, once=True) == ''
    for k in range(20):                                   # the IMU runs on to sec + 6
        assert guard.header('imu', sec + 6, k, None, clock=NOW) == ''
    # a stray publisher 1.5 s behind, interleaved: no run behind, the memory kept
    for k in range(40):
        assert guard.header('imu', sec + 6 - 1.5 * (k % 2), 100 + k, None, clock=NOW) == ''
    assert guard.header('fix', sec, 0, 'gps', NOW, once=True) == DUPLICATE
    for k in range(BACK_SAMPLES):                         # the loop starts again
        assert guard.header('imu', sec, k, None, clock=NOW) == ''
    assert guard.header('fix', sec, 0, 'gps', NOW, once=True) == ''
