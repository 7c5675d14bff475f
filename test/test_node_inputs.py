"""
Both nodes' inputs over DDS (issue 16, red-team F11, F16, F9): test/dds/input_check.py.

A parameter set while a node runs (its set_parameters service: ``ros2 param set``) is refused
with the reason, not answered "successful" and left unapplied; serialized junk on the fix
topic and a fix delivered three times are counted under fixed keys, not taken or dropped; a
publisher of another type on the IMU topic is named (red-team rt16 N14).
"""

from gnss_ins_fusion.msgs.input_guard import DUPLICATE, UNDECODABLE
from gnss_ins_fusion.ros.guarded_node import MISTYPED
from gnss_ins_fusion.ros.node_common import AT_START_ONLY
from test_fusion_node import _result, _run, HERE, pytestmark  # noqa: F401  (netns skip)


def test_run_time_parameters_refused_junk_and_repeats_counted_in_both_nodes():
    r = _result(_run(HERE / 'dds' / 'input_check.py', timeout=120))
    asked = {'bogus': 'output.diagnostics_rate', 'good': 'output.diagnostics_rate',
             'use_sim_time': 'use_sim_time', 'grade': 'imu.grade'}
    for name in ('fusion_node', 'integrity_monitor'):
        s = r['set'][name]
        for key in set(s) - {'after'}:
            assert s[key] == [[False, f'{asked[key]}: {AT_START_ONLY}']], (name, key)
        assert s['after'][:2] == [1.0, False]          # the start-up values
        assert r['rejected'][name] == {f'fix: {UNDECODABLE}': 3, f'fix: {DUPLICATE}': 2}
        assert r['inputs'][name]['fix'] == 6
    assert r['set']['fusion_node']['after'][2] == 'industrial'       # imu.grade unchanged
    assert r['callback_errors'] == 0
    # a NavSatFix publisher on imu/data is named, and /diagnostics is WARN (red-team N14)
    assert r['mistyped'] == {'/imu/data': ['sensor_msgs/msg/NavSatFix']}
    assert r['status'] == [1, f'{MISTYPED}: /imu/data (sensor_msgs/msg/NavSatFix)']
