"""
The demo: a short simulated drive through the real fusion node over DDS.

In a private network namespace, as every DDS test here; and what it writes.
"""

import json
import os
import random
import subprocess
import sys

from gnss_ins_fusion.core.nav.imu_grades import preset, PRESETS
import pytest
from test_fusion_node import pytestmark  # noqa: F401  (needs unshare -n)


def test_demo_through_the_node_over_dds(tmp_path):
    env = dict(os.environ, ROS_DOMAIN_ID=str(random.randint(1, 200)))
    p = subprocess.run(['unshare', '-n', 'bash', '-c', 'ip link set lo up && exec "$0" "$@"',
                        sys.executable, '-m', 'gnss_ins_fusion.apps.cli', 'demo', '--out',
                        str(tmp_path), '--duration', '180', '--imu-rate', '50'],
                       capture_output=True, text=True, timeout=180, env=env)
    assert p.returncode == 0, p.stdout + p.stderr
    assert '9001 IMU messages published, 9001 received (0 lost)' in p.stdout
    assert p.stdout.count('Horizontal position RMSE') == 2       # with and without outage
    doc = json.loads((tmp_path / 'metrics.json').read_text())
    assert 0.0 < doc['outside_outage']['horiz_rmse_m'] < 1.5
    assert doc['all']['outage_drift_max_m'] < 10.0
    # the 40 m fault was caught by the gate (not averaged into the solution)
    assert doc['node']['counters']['gnss_pos_rejected'] >= 3
    assert doc['node']['recorded']['/gnss_ins/odometry'] > 1000
    assert (tmp_path / 'fusion_bag' / 'metadata.yaml').exists()
    assert (tmp_path / 'sim_bag' / 'metadata.yaml').exists()
    assert (tmp_path / 'trajectory.png').stat().st_size > 20000


@pytest.mark.parametrize('sig', ['SIGINT', 'SIGTERM'])
def test_an_interrupted_demo_says_so_and_keeps_a_readable_bag(tmp_path, sig):
    """
    Red-team rt16 N18: a traceback, and a fusion_bag without metadata.yaml.

    The signal goes when the demo reports its first 10,000 IMU messages through the node, of
    30,001 (an event, not a delay: the rest takes seconds on any machine).
    """
    import signal
    from rosbags.rosbag2 import Reader
    env = dict(os.environ, ROS_DOMAIN_ID=str(random.randint(1, 200)))
    p = subprocess.Popen(['unshare', '-n', 'bash', '-c', 'ip link set lo up && exec "$0" "$@"',
                          sys.executable, '-m', 'gnss_ins_fusion.apps.demo', '--out',
                          str(tmp_path), '--duration', '150', '--imu-rate', '200'],
                         stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True, env=env)
    lines = []
    for line in p.stderr:
        lines.append(line)
        if '10000 IMU messages through the node' in line:
            p.send_signal(getattr(signal, sig))
            break
    lines += p.stderr.readlines()
    err = ''.join(lines)
    assert p.wait(timeout=120) == 130 and 'Traceback' not in err, err
    assert 'interrupted' in lines[-1]
    with Reader(tmp_path / 'fusion_bag') as r:       # readable, with what came so far
        assert sum(c.msgcount for c in r.connections) > 0


def test_grade_presets():
    assert set(PRESETS) >= {'consumer', 'industrial', 'tactical', 'navigation'}
    # grades are ordered: every noise figure shrinks from consumer to navigation
    order = [preset(g) for g in ('consumer', 'industrial', 'tactical', 'navigation')]
    for a, b in zip(order, order[1:]):
        assert b.arw < a.arw and b.gyro_bias_instability < a.gyro_bias_instability
    with pytest.raises(ValueError, match='unknown IMU grade'):
        preset('bogus')
