"""
Fault scenarios through the real fusion node over DDS (test/dds/fault_check.py).

The node never crashes, counts and reports what it rejected, and is navigating again
within the documented time (README, "Bad input and faults"), with its error reported.
"""

import pytest
from test_fusion_node import _result, _run, HERE, pytestmark  # noqa: F401  (netns skip)

T_FAULT = 40.0


@pytest.fixture(scope='module', params=['gnss_reboot', 'sensor_reboot', 'clock_reset',
                                        'nan_burst', 'zero_stamps', 'wrong_frame'])
def scenario(request):
    r = _result(_run(HERE / 'dds' / 'fault_check.py', request.param, '120', timeout=240))
    return request.param, r


def test_node_survives_and_navigates_again(scenario):
    name, r = scenario
    c = r['counters']
    # every Imu message reached the node (the publisher is paced by it); it ends navigating
    # with a solution within the fix noise
    assert r['imu_in'] == r['imu_sent']
    assert r['status'] == 'NAVIGATING'
    assert r['error_10s_after_m'] < 3.0 and r['error_end_m'] < 3.0, r
    if name in ('sensor_reboot', 'clock_reset'):
        # the solution is dropped (no extrapolation on stale data), the loss reported as
        # ERROR 'degraded', and the node aligns again in motion within 5 s
        assert c['resets'] == 1 and c['starts'] == 2
        assert [2, 'degraded'] in r['diag_levels']
        assert r['output_resumed_s'] is not None and r['output_resumed_s'] < 5.0
        assert r['recoveries'][-1][1] == 'navigating again'
    else:
        assert c.get('resets', 0) == 0 and c['starts'] == 1
        assert [2, 'degraded'] not in r['diag_levels']


def test_rejections_are_counted_by_reason(scenario):
    name, r = scenario
    rej, c = r['rejected'], r['counters']
    n_imu = 200                      # 2 s at 100 Hz
    want = {'nan_burst': {'imu: non-finite IMU field': n_imu},
            'zero_stamps': {'imu: zero stamp (header not filled)': n_imu,
                            'fix: zero stamp (header not filled)': 10},
            'wrong_frame': {}}
    assert rej == want.get(name, {})
    if name == 'wrong_frame':
        # the only stream on the topic for input.stream_switch_time (1 s) under its new
        # frame_id: taken, with the samples held meanwhile (none lost), and again when the
        # old frame_id comes back (issue 15: a renamed frame_id no longer locks the driver
        # out); each change is reported
        assert r['imu_stream_switches'] == 2 and c.get('imu_gap', 0) == 0
    elif name in want:
        # the 2 s without usable IMU data is bridged, and reported as a gap
        assert c['imu_gap'] == 1 and c['imu_gap_bridged'] == 1
        assert r['output_resumed_s'] < 0.1
    if name == 'gnss_reboot':
        # 30 s dead-reckoned on the industrial IMU, then the fixes 450 m on are accepted
        # (one of them at most rejected: its NIS 16.2-17.0 against a 16.3 gate with or
        # without vehicle.kind ground; the covariance after the outage is a little small)
        assert r['error_at_fault_end_m'] < 10.0 and c.get('gnss_pos_rejected', 0) <= 1
    if name == 'clock_reset':
        assert c['imu_time_jumps'] == 1
