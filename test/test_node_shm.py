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


# ``stack --processes 2`` killed outright: its two node processes must not run on (red-team
# rt16 N2: both kept publishing, re-parented to init)
_STACK = r"""
set -m
mount -t tmpfs tmpfs /dev/shm && ip link set lo up || exit 90
"$0" -m gnss_ins_fusion.apps.cli stack --processes 2 > "$1" 2>&1 &
pid=$!
until [ "$(grep -c -e 'fusion_node up' -e 'integrity_monitor up' "$1")" = 2 ]; do
  kill -0 $pid 2> /dev/null || exit 91; sleep 0.05
done
kids=$(pgrep -P $pid)
echo "nodes $(echo $kids | wc -w)"
kill -9 $pid
for i in $(seq 600); do
  alive=0; for k in $kids; do kill -0 $k 2> /dev/null && alive=1; done
  [ $alive = 0 ] && break; sleep 0.05
done
left=0; for k in $kids; do kill -0 $k 2> /dev/null && left=$((left + 1)) && kill -9 $k; done
echo "left $left"
echo "after $(ls /dev/shm | grep -c fastrtps)"
"""


@pytest.mark.skipif(not _namespaces_available(),
                    reason='needs unshare -n -m and a tmpfs mount (root)')
def test_a_killed_stack_takes_its_node_processes_with_it(tmp_path):
    log = tmp_path / 'stack.log'
    r = subprocess.run(['unshare', '-n', '-m', 'bash', '-c', _STACK, sys.executable, str(log)],
                       capture_output=True, text=True, timeout=_WAIT,
                       env={**os.environ, 'PYTHONPATH': _ROOT})
    lines = dict(ln.split(' ', 1) for ln in r.stdout.splitlines())
    assert r.returncode == 0 and lines.get('nodes') == '2', (r.stdout, r.stderr, log.read_text())
    # each shut down on its SIGTERM (within 30 s), its shared-memory files removed
    assert lines['left'] == '0' and lines['after'] == '0', (r.stdout, log.read_text())
