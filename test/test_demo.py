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


def test_grade_presets():
    assert set(PRESETS) >= {'consumer', 'industrial', 'tactical', 'navigation'}
    # grades are ordered: every noise figure shrinks from consumer to navigation
    order = [preset(g) for g in ('consumer', 'industrial', 'tactical', 'navigation')]
    for a, b in zip(order, order[1:]):
        assert b.arw < a.arw and b.gyro_bias_instability < a.gyro_bias_instability
    with pytest.raises(ValueError, match='unknown IMU grade'):
        preset('bogus')
