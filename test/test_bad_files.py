"""
Broken files and parameter files.

A clear one-line error (exit code 2), never a stack trace, and a parameter file's unknown
keys warned about, missing ones defaulted.
"""

import signal
import subprocess
import sys
import time

from gnss_ins_fusion.apps import cli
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
    ('ros1_truncated', 'Header could not be read from file. (a ROS 1 bag whose recorder was '
     'killed has no index: `rosbag reindex'),
    ('bad_metadata', 'metadata.yaml, line 2, column 1: not valid YAML: expected the node '
     "content, but found '<stream end>'"),
    ('no_metadata', 'not a bag: {dir} has no metadata.yaml'),
    ('empty_dir', 'not a bag: {dir} has no metadata.yaml'),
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
    elif case in ('bad_metadata', 'no_metadata', 'empty_dir'):
        broken = tmp_path / 'broken'
        broken.mkdir()
        if case != 'empty_dir':
            for f in bag.iterdir():
                (broken / f.name).write_bytes(f.read_bytes())
            (broken / 'metadata.yaml').write_text('garbage: [\n')
            if case == 'no_metadata':
                (broken / 'metadata.yaml').unlink()
        args = [broken]
    else:
        shared = request.getfixturevalue('shared_data')       # the real Husky bag
        data = (shared / 'rosbag1' / 'test1.bag').read_bytes()
        (tmp_path / 'cut.bag').write_bytes(data[:len(data) // 2])
        args = [tmp_path / 'cut.bag']
    p = _cli('replay', *args, '--quiet')
    assert p.returncode == 2, p.stdout + p.stderr
    lines = p.stderr.strip().splitlines()
    message = message.format(dir=args[0])
    assert len(lines) == 1 and message in lines[0] and 'Traceback' not in p.stderr, p.stderr
    assert "('" not in lines[0] and 'Errno' not in lines[0]     # no Python reprs (N9)


def test_an_input_damaged_during_the_read_is_one_line_in_both_modes(bag, tmp_path,
                                                                    monkeypatch):
    """
    The input's storage fails in the middle of the read (apsw.CorruptError, N4).

    As a bag on a share or a USB disk that goes away: one line and exit code 2 with or
    without the helper process; the output removed.
    """
    import apsw
    from gnss_ins_fusion.drivers import bag_input
    from rosbags.highlevel import AnyReader
    messages = AnyReader.messages

    def damaged(self, *args, **kwargs):
        for k, item in enumerate(messages(self, *args, **kwargs)):
            if k == 500:
                raise apsw.CorruptError('database disk image is malformed')
            yield item
    monkeypatch.setattr(AnyReader, 'messages', damaged)
    monkeypatch.setattr(bag_input, 'helper_useful', lambda: True)
    for mode in ([], ['--single-process']):
        err = tmp_path / 'err.txt'
        with open(err, 'w') as stream:
            monkeypatch.setattr(sys, 'stderr', stream)
            rc = cli.main(['replay', str(bag), '--out', str(tmp_path / 'o'), '--quiet', *mode])
        text = err.read_text()
        assert rc == 2, (mode, text)
        assert text.splitlines() == [f'gnss-ins-fusion replay: error: cannot read the bag '
                                     f'{bag}: database disk image is malformed'], (mode, text)
        assert sorted(p.name for p in tmp_path.iterdir()) == ['err.txt']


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


def test_reader_errors_become_one_line_and_only_they_are_wrapped(tmp_path):
    """`bag_errors.reading`: rosbags' and apsw's errors as BagError; any other unchanged."""
    import apsw
    from gnss_ins_fusion.drivers import bag_errors
    from rosbags.highlevel import AnyReaderError
    cut = tmp_path / 'cut.bag'
    with pytest.raises(bag_errors.BagError) as err:
        with bag_errors.reading(cut):
            raise AnyReaderError("Bag index looks damaged: ('Header could not be read from "
                                 "file.',)")
    assert str(err.value) == (
        f'cannot read the bag {cut}: Bag index looks damaged: Header could not be read from '
        f'file. (a ROS 1 bag whose recorder was killed has no index: `rosbag reindex {cut}` '
        'can rebuild it)')
    assert isinstance(err.value, ValueError)              # the CLI's one line, exit code 2
    with pytest.raises(bag_errors.BagError, match=r'^cannot read the bag d: disk I/O error$'):
        with bag_errors.reading('d'):
            raise apsw.IOError('disk I/O\nerror')
    for exc in (KeyError('a programming error'), TypeError('x'), OSError(5, 'EIO')):
        with pytest.raises(type(exc)):
            with bag_errors.reading('d'):
                raise exc
