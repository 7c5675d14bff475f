"""
One YAML file drives replay and the node alike (issue 14, "Done means" 3).

config/husky_test1.yaml (with the IMU mount and the topic names) through `replay --config`
alone and through `fusion_node --params-file` over DDS, fed by the paced player: the same
solution at the same stamps.  And the node takes integers for float parameters.
"""

import json
import math
import pathlib

from gnss_ins_fusion.apps import cli
from gnss_ins_fusion.drivers.replay import replay, summary
import numpy as np
import pytest
from rosbags.highlevel import AnyReader
from rosbags.typesys import get_typestore, Stores
from test_fusion_node import _netns_available, _result, _run, HERE

pytestmark = pytest.mark.skipif(not _netns_available(),
                                reason='needs unshare -n (a private network namespace)')
HUSKY_YAML = HERE.parent / 'config' / 'husky_test1.yaml'


def _bag_odometry(path):
    out = []
    with AnyReader([pathlib.Path(path)], default_typestore=get_typestore(Stores.ROS2_JAZZY)) as r:
        conns = [c for c in r.connections if c.topic == '/gnss_ins/odometry']
        for conn, _, raw in r.messages(connections=conns):
            m = r.deserialize(raw, conn.msgtype)
            p = m.pose.pose.position
            out.append((m.header.stamp.sec + m.header.stamp.nanosec * 1e-9, p.x, p.y, p.z))
    return np.array(out)


def test_husky_yaml_gives_the_same_solution_in_replay_and_in_the_node(shared_data, tmp_path):
    bag = shared_data / 'rosbag1' / 'test1.bag'
    res = replay(bag, tmp_path / 'out', cli.load_params(HUSKY_YAML))
    doc = summary(res)
    assert doc['distance_travelled_m'] == pytest.approx(488.0, abs=5.0)
    assert 'gnss_pos_rejected' not in res.counters
    offline = _bag_odometry(tmp_path / 'out')
    r = _result(_run(HERE / 'dds' / 'husky_check.py', str(bag), str(HUSKY_YAML), timeout=600))
    # nothing lost or refused between the player and the node
    assert r['inputs']['imu'] == r['sent']['imu'] == res.counters['imu']
    assert r['inputs']['fix'] == r['sent']['fix'] and not r['rejected'], r['rejected']
    assert r['odom_sent'] == len(r['odom'])
    assert r['counters'] == res.counters
    live = np.array(r['odom'])
    assert len(live) == len(offline) > 11000
    np.testing.assert_array_equal(live[:, 0], offline[:, 0])          # the same stamps
    diff = np.abs(live[:, 1:] - offline[:, 1:]).max()
    print(f'node vs replay: {len(live)} odometry messages, largest difference {diff:.2e} m')
    assert diff < 1e-6
    (tmp_path / 'compare.json').write_text(json.dumps({'n': len(live), 'max_diff_m': diff}))


def test_node_takes_integers_for_float_parameters(tmp_path):
    """
    Take imu.arw:=1 on the command line and arw: 1 in a parameter file.

    ROS would type them as integers and refuse them for a float key.
    """
    path = tmp_path / 'p.yaml'
    path.write_text('/**:\n  ros__parameters:\n    imu:\n      arw: 1\n    output:\n'
                    '      publish_rate: 20\n')
    r = _result(_run(HERE / 'dds' / 'node_check.py', '--params-file', str(path),
                     '-p', 'init.heading_deg:=30', '-p', 'imu.vrw:=1',
                     '-p', 'output.diagnostics_rate:=20'))
    assert r['counters']['starts'] == 1 and r['counters']['imu'] == r['imu_sent']
    w, x, y, z = r['quat']
    yaw_enu = math.degrees(math.atan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z)))
    assert yaw_enu == pytest.approx(60.0, abs=1.0)        # the integer heading was taken
    assert r['received'] > 50
