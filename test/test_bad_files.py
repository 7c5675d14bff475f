"""
Broken files and parameter files.

A clear one-line error (exit code 2), never a stack trace, and a parameter file's unknown
keys warned about, missing ones defaulted.
"""

import signal
import subprocess
import sys
import time

from gnss_ins_fusion.core.nav.imu_grades import preset
from gnss_ins_fusion.drivers.sim_bag import write_bag
from gnss_ins_fusion.sim import car_drive, GnssConfig, simulate_gnss, simulate_imu
import pytest
from test_fusion_node import _netns_available


def run_node_until_up(args, timeout=90.0):
    """
    Start fusion_node (private network namespace), stop it with SIGINT once it is up.

    Return everything it printed.  Waiting for the line, not a fixed time: a loaded machine
    takes more than 4 s to import the package (seen in a full run).
    """
    proc = subprocess.Popen(['unshare', '-n', sys.executable, '-m',
                             'gnss_ins_fusion.ros.fusion_node', *args],
                            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    lines = []
    deadline = time.monotonic() + timeout
    try:
        for line in proc.stdout:
            lines.append(line)
            if 'fusion_node up' in line or time.monotonic() > deadline:
                proc.send_signal(signal.SIGINT)
                break
        rest, _ = proc.communicate(timeout=30)
    finally:
        if proc.poll() is None:
            proc.kill()
    return ''.join(lines) + (rest or '')


def _cli(*args):
    return subprocess.run([sys.executable, '-m', 'gnss_ins_fusion.apps.cli', *map(str, args)],
                          capture_output=True, text=True, timeout=120)


@pytest.fixture(scope='module')
def bag(tmp_path_factory):
    truth = car_drive(duration=30.0, rate=50.0)
    path = tmp_path_factory.mktemp('bags') / 'ok'
    write_bag(path, truth, simulate_imu(truth, preset('industrial'), seed=1),
              simulate_gnss(truth, GnssConfig(rate=1.0), seed=2))
    return path


def _truncated_sqlite(bag, tmp_path):
    out = tmp_path / 'trunc'
    out.mkdir()
    (out / 'metadata.yaml').write_bytes((bag / 'metadata.yaml').read_bytes())
    db = next(bag.glob('*.db3'))
    data = db.read_bytes()
    (out / db.name).write_bytes(data[:len(data) // 3])
    return out


@pytest.mark.parametrize('case, message', [
    ('truncated', 'malformed'),
    ('garbage', 'magic'),
    ('missing', 'no such bag'),
    ('no_topics', "no IMU topic '/nope'"),
    ('ros1_truncated', 'damaged'),
])
def test_replay_of_a_broken_bag_is_one_clear_error(bag, tmp_path, request, case, message):
    if case == 'truncated':
        args = [_truncated_sqlite(bag, tmp_path)]
    elif case == 'garbage':
        (tmp_path / 'x.bag').write_bytes(b'not a bag at all\n' * 100)
        args = [tmp_path / 'x.bag']
    elif case == 'missing':
        args = [tmp_path / 'nothing']
    elif case == 'no_topics':
        args = [bag, '--imu-topic', '/nope']
    else:
        shared = request.getfixturevalue('shared_data')       # the real Husky bag
        data = (shared / 'rosbag1' / 'test1.bag').read_bytes()
        (tmp_path / 'cut.bag').write_bytes(data[:len(data) // 2])
        args = [tmp_path / 'cut.bag']
    p = _cli('replay', *args, '--quiet')
    assert p.returncode == 2, p.stdout + p.stderr
    lines = p.stderr.strip().splitlines()
    assert len(lines) == 1 and message in lines[0] and 'Traceback' not in p.stderr, p.stderr


def test_replay_config_unknown_keys_warn_bad_values_fail(bag, tmp_path):
    good = tmp_path / 'p.yaml'
    # the heading is given: this bag's start-up finds none (it navigates too late, issue
    # 15), and a replay that never navigates exits 3
    good.write_text('/**:\n  ros__parameters:\n    imu:\n      grade: consumer\n'
                    '      no_such_key: 3\n    init:\n      heading_deg: 0.0\n')
    p = _cli('replay', bag, '--config', good, '--quiet')
    assert p.returncode == 0, p.stderr
    assert "unknown parameter 'imu.no_such_key' ignored" in p.stderr
    bad = tmp_path / 'b.yaml'
    bad.write_text('/**:\n  ros__parameters:\n    filter:\n      max_imu_gap: -1\n')
    p = _cli('replay', bag, '--config', bad, '--quiet')
    assert p.returncode == 2 and 'filter.max_imu_gap' in p.stderr
    assert 'Traceback' not in p.stderr


@pytest.mark.skipif(not _netns_available(), reason='needs unshare -n')
def test_node_warns_about_unknown_parameters_and_defaults_the_rest(tmp_path):
    f = tmp_path / 'p.yaml'
    f.write_text('/**:\n  ros__parameters:\n    imu:\n      grade: tactical\n'
                 '      grde: consumer\n    input:\n      imu_topic_typo: x\n')
    out = run_node_until_up(['--ros-args', '--params-file', str(f)])
    assert 'fusion_node up: tactical IMU' in out, out
    assert "unknown parameter 'imu.grde' ignored" in out
    assert "unknown parameter 'input.imu_topic_typo' ignored" in out
    assert 'Traceback' not in out
