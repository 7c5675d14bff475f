"""
A callback error never ends a node (issue 16): the real fusion node over DDS.

An error injected into the engine inside the IMU and the fix callbacks, and into the
/diagnostics timer (test/dds/crash_check.py): the node stays up, takes every Imu message,
reports ERROR with the reason at once, and navigates again after the recovery's reset.
The integrity monitor's fix test raising once (test/dds/monitor_crash_check.py): a new
session, the later fixes screened.
Only a bad parameter at start-up ends a node.
"""

import os
import subprocess
import sys

import pytest
from test_fusion_node import _result, _run, HERE, pytestmark  # noqa: F401  (netns skip)


@pytest.mark.parametrize('where,callback', [('fix', 'on_fix'), ('imu', 'on_imu'),
                                            ('diag', 'on_diag')])
def test_an_error_in_a_callback_is_reported_and_the_node_navigates_again(where, callback):
    r = _result(_run(HERE / 'dds' / 'crash_check.py', where, timeout=120))
    n = 3 if where == 'fix' else 1
    assert r['callback_errors'] == {callback: n}
    assert r['imu_in'] == r['imu_sent']                # the node stayed up to the end
    # ERROR at once, the reason in the message and under fixed keys
    t, level, message, count, last = r['first_error_report']
    assert level == 2 and message.startswith(f'callback error in {callback} (')
    assert count == '1' and last.startswith(f'{callback}: ')
    # the recovery: the engine reset, aligned again, navigating; the output resumed
    assert r['counters']['resets'] >= 1 and r['counters']['starts'] == 2
    assert r['status'] == 'NAVIGATING' and r['odom_after_crash'] > 40
    assert r['last_report'][1] < 2                     # no longer ERROR
    assert r['last_report'][3] == str(n)               # the count stays in the report


def test_the_integrity_monitor_reports_a_callback_error_and_screens_again():
    # its fix test raises once (inside the flush timer): a new session, the fixes after it
    # screened (the stack runs these two node classes, in one process or two)
    r = _result(_run(HERE / 'dds' / 'monitor_crash_check.py', timeout=120))
    assert sum(r['callback_errors'].values()) == 1 and r['new_session']
    level, message, count = r['first_error_report']
    assert level == 2 and message.startswith('callback error in ') and count == '1'
    assert r['fix_in'] == 10 and r['screened'] == 9          # all but the one that raised
    assert r['last_report'][0] < 2 and r['last_report'][2] == '1'


def test_a_bad_parameter_still_ends_the_node_at_start_with_one_line():
    # issue 16's reproduction: accepted at start-up, the node died at the first fix with an
    # unknown covariance; now refused at start (rc 2, one line), as any bad parameter
    env = dict(os.environ, PYTHONPATH=str(HERE.parent))
    cmd = 'ip link set lo up && exec "$0" "$@"'
    p = subprocess.run(['unshare', '-n', 'bash', '-c', cmd, sys.executable, '-m',
                        'gnss_ins_fusion.ros.entry', 'fusion_node', '--ros-args', '-p',
                        'input.default_fix_sigma_m:=[5.0]'], capture_output=True, text=True,
                       timeout=120, env=env)
    assert p.returncode == 2, p.stderr
    lines = p.stderr.strip().splitlines()
    assert len(lines) == 1 and 'parameter error' in lines[0]
    assert 'input.default_fix_sigma_m' in lines[0]
