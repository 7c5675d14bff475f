"""A Ctrl-C (or SIGTERM) at any time of a node's start-up ends it: exit 0, no traceback."""

import os
import signal
import subprocess
import sys
import time

import pytest
from test_fusion_node import pytestmark  # noqa: F401  (needs unshare -n)

_ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
_WAIT = 60.0    # [s] a generous bound: the node ends at once, or the test fails


@pytest.mark.parametrize('after, sig', [(0.3, signal.SIGINT), (0.8, signal.SIGINT),
                                        (1.5, signal.SIGINT), (1.0, signal.SIGTERM)])
def test_signal_during_fusion_node_start_up_ends_it(after, sig):
    """
    Send the signal ``after`` seconds into the start-up (the imports take 1.5-4 s here).

    On main, a Ctrl-C in the first 1.5 s was lost: the node came up and ran on.
    """
    env = {**os.environ, 'PYTHONPATH': _ROOT, 'ROS_DOMAIN_ID': '77'}
    p = subprocess.Popen(['unshare', '-n', 'bash', '-c', 'ip link set lo up && exec "$0" "$@"',
                          sys.executable, '-m', 'gnss_ins_fusion.ros.entry', 'fusion_node'],
                         stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, env=env)
    time.sleep(after)                    # the moment of the Ctrl-C, not a wait for an event
    p.send_signal(sig)
    try:
        rc = p.wait(timeout=_WAIT)
    except subprocess.TimeoutExpired:
        p.kill()
        p.wait()
        pytest.fail(f'{sig.name} at {after} s was lost: the node still ran {_WAIT} s later')
    out = p.stdout.read()
    assert rc == 0 and 'Traceback' not in out, out
