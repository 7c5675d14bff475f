"""A node's normal shutdown (SIGINT, SIGTERM) leaves no FastDDS shared-memory file behind."""

import os
import subprocess
import sys

import pytest

_ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
_WAIT = 120.0    # [s] a generous bound on the whole script

# in a private network and mount namespace, on a /dev/shm of its own: other processes' files
# (other tests, killed nodes) are not seen; the node runs as a job (set -m: SIGINT not ignored)
_SCRIPT = r"""
set -m
mount -t tmpfs tmpfs /dev/shm && ip link set lo up || exit 90
"$0" -m gnss_ins_fusion.ros.entry fusion_node > "$1" 2>&1 &
pid=$!
until grep -q 'fusion_node up' "$1"; do kill -0 $pid 2> /dev/null || exit 91; sleep 0.05; done
echo "during $(ls /dev/shm | grep -c fastrtps)"
kill -"$2" $pid
wait $pid
echo "rc $?"
echo "after $(ls /dev/shm | grep -c fastrtps)"
"""


def _namespaces_available():
    r = subprocess.run(['unshare', '-n', '-m', 'sh', '-c', 'mount -t tmpfs tmpfs /dev/shm'],
                       capture_output=True)
    return r.returncode == 0


@pytest.mark.skipif(not _namespaces_available(),
                    reason='needs unshare -n -m and a tmpfs mount (root)')
@pytest.mark.parametrize('sig', ['INT', 'TERM'])
def test_normal_shutdown_leaves_no_shared_memory_files(sig, tmp_path):
    log = tmp_path / 'node.log'
    r = subprocess.run(['unshare', '-n', '-m', 'bash', '-c', _SCRIPT, sys.executable, str(log),
                        sig], capture_output=True, text=True, timeout=_WAIT,
                       env={**os.environ, 'PYTHONPATH': _ROOT})
    lines = dict(ln.split(' ', 1) for ln in r.stdout.splitlines())
    assert r.returncode == 0 and lines.get('rc') == '0', (r.stdout, r.stderr, log.read_text())
    assert int(lines['during']) > 0          # the node did use shared memory
    assert lines['after'] == '0'
