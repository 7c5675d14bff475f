"""
A replay's output that is not finished (red-team finding N6).

Interrupted: marked incomplete, replaced by the rerun of the same command, or none when no
message was written; a ``--json`` failing at the end: named, and the new bag not kept.

The replay runs in this process (`cli.main`), its stderr a stream that sends this process a
SIGINT when a given line is printed (`SignalAt`): the replay's own handler
(`interrupts.StopSignals`) takes it, and the loop stops at its next batch.  No timing: the
signal comes at a line, whatever the machine's speed.
"""

import os
import re
import shutil
import signal
import sys

from gnss_ins_fusion.apps import cli
from gnss_ins_fusion.drivers import bag_input, replay_output
import pytest
from rosbags.highlevel import AnyReader
from sim_helpers import drive_bag


class SignalAt:
    """A stream that sends this process SIGINT once a line matching ``pattern`` is written."""

    def __init__(self, stream, pattern):
        self.stream, self.pattern = stream, pattern

    def write(self, text):
        """Write ``text``; the first time it matches, send SIGINT to this process."""
        n = self.stream.write(text)
        if self.pattern is not None and re.search(self.pattern, text):
            self.pattern = None
            os.kill(os.getpid(), signal.SIGINT)
        return n

    def __getattr__(self, name):
        return getattr(self.stream, name)


@pytest.fixture(scope='module')
def bag(tmp_path_factory):
    return drive_bag(tmp_path_factory.mktemp('incomplete') / 'in')


def _replay(monkeypatch, tmp_path, argv, signal_at=None):
    """Run ``replay argv`` here; return (exit code, stderr lines but progress lines)."""
    err = tmp_path / 'err.txt'
    with open(err, 'w') as stream:
        monkeypatch.setattr(sys, 'stderr', SignalAt(stream, signal_at))
        rc = cli.main(['replay', *map(str, argv)])
        monkeypatch.setattr(sys, 'stderr', sys.__stderr__)
    lines = [ln for ln in err.read_text().splitlines() if not ln.startswith('  replay:')]
    err.unlink()
    return rc, lines


def _odometry(out):
    with AnyReader([out]) as r:
        return sum(c.msgcount for c in r.connections if c.topic == '/gnss_ins/odometry')


@pytest.mark.parametrize('mode', ['--single-process', 'helper'])
def test_an_interrupted_output_is_marked_and_the_same_command_replaces_it(
        bag, tmp_path, monkeypatch, mode):
    monkeypatch.setattr(bag_input, 'helper_useful', lambda: True)
    out = tmp_path / 'out'
    argv = [bag, '--out', out, *([mode] if mode != 'helper' else [])]
    rc, lines = _replay(monkeypatch, tmp_path, argv, signal_at=r'replay: +[3-9]\d%')
    assert rc == 130, lines
    assert len(lines) == 1 and lines[0].startswith('gnss-ins-fusion replay: interrupted by '
                                                   'SIGINT at '), lines
    assert (f'the output so far is the readable bag {out}, marked incomplete '
            '(gnss_ins_fusion.complete: false in its metadata' in lines[0]), lines
    marks = replay_output.read_marks(out)
    assert marks['gnss_ins_fusion.complete'] == 'false'
    assert re.fullmatch(r'\d+ of \d+ messages, [3-9]\d %', marks['gnss_ins_fusion.input_read'])
    part = _odometry(out)
    assert part > 0
    # the same command again: no --overwrite needed, one line says so; marked complete
    rc, lines = _replay(monkeypatch, tmp_path, [*argv, '--quiet'])
    assert rc == 0, lines
    assert lines == [f'warning: {out} is the incomplete output of an interrupted replay '
                     f'(input read: {marks["gnss_ins_fusion.input_read"]}): replaced once '
                     'this replay is finished'], lines
    assert replay_output.read_marks(out)['gnss_ins_fusion.complete'] == 'true'
    assert _odometry(out) > part
    assert sorted(p.name for p in tmp_path.iterdir()) == ['out']
    # a complete output is refused without --overwrite, as is a bag a replay did not mark
    foreign = shutil.copytree(bag, tmp_path / 'foreign')      # a bag without our marks
    for target in (out, foreign):
        rc, lines = _replay(monkeypatch, tmp_path, [bag, '--out', target, '--quiet'])
        assert rc == 2 and lines == [f'gnss-ins-fusion replay: error: output bag exists: '
                                     f'{target} (--overwrite replaces it)'], lines


def test_an_interrupted_replay_that_wrote_nothing_leaves_nothing(bag, tmp_path,
                                                                 monkeypatch):
    """SIGINT before the first batch (at the topic lines): no message written, no bag."""
    out = tmp_path / 'out'
    rc, lines = _replay(monkeypatch, tmp_path, [bag, '--out', out, '--single-process'],
                        signal_at=r'replay: topic')
    assert rc == 130, lines
    assert len(lines) == 1 and lines[0].endswith(
        f': no output message written yet, so no output bag {out}'), lines
    assert list(tmp_path.iterdir()) == []
    # over a complete bag (--overwrite): that bag is left as it was
    assert _replay(monkeypatch, tmp_path, [bag, '--out', out, '--quiet'])[0] == 0
    before = {p.name: p.read_bytes() for p in out.iterdir()}
    rc, lines = _replay(monkeypatch, tmp_path, [bag, '--out', out, '--single-process',
                                                '--overwrite'], signal_at=r'replay: topic')
    assert rc == 130 and len(lines) == 1 and lines[0].endswith(
        f': no output message written yet, so the bag {out} is left as it was'), lines
    assert {p.name: p.read_bytes() for p in out.iterdir()} == before
    assert [p.name for p in tmp_path.iterdir()] == ['out']


@pytest.mark.skipif(not os.path.exists('/dev/full'), reason='needs /dev/full')
def test_a_json_failing_at_the_end_names_it_and_the_bag_is_not_kept(bag, tmp_path,
                                                                    monkeypatch):
    out = tmp_path / 'out'
    argv = [bag, '--out', out, '--quiet', '--single-process']
    rc, lines = _replay(monkeypatch, tmp_path, [*argv, '--json', '/dev/full'])
    assert rc == 2 and lines == ['gnss-ins-fusion replay: error: writing the --json file '
                                 '/dev/full: No space left on device'], lines
    assert list(tmp_path.iterdir()) == []          # a failed replay removes what it made
    # the corrected command works; with --overwrite a failing --json keeps the bag there
    json_file = tmp_path / 'm.json'
    assert _replay(monkeypatch, tmp_path, [*argv, '--json', json_file])[0] == 0
    before = {p.name: p.read_bytes() for p in out.iterdir()}
    rc, lines = _replay(monkeypatch, tmp_path, [*argv, '--json', '/dev/full', '--overwrite'])
    assert rc == 2 and len(lines) == 1 and '/dev/full' in lines[0], lines
    assert {p.name: p.read_bytes() for p in out.iterdir()} == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ['m.json', 'out']
