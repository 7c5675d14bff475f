"""
The replay's output paths (issue 16, red-team findings F1-F5): nothing lost, nothing hangs.

F1: a full disk while writing the output bag (sqlite's 'database or disk is full',
injected into the writer) is one line and exit code 2, in the helper process (whose parent
once hung for ever at its exit, the output queue's feeder blocked on the full pipe) and in
--single-process; the output is removed, as for any failed replay.  F3: --overwrite removes
only a bag.  F4: an ``OUT.partial`` a replay did not leave is refused, never removed.
F5: --json, --plot and --out are three different paths, checked before the work.
(F2, the interrupted --overwrite, is in test_replay_interrupt.py.)
"""

import os
import pathlib
import sqlite3
import subprocess
import sys

from gnss_ins_fusion.apps import cli
from gnss_ins_fusion.drivers import bag_output, replay_output
import pytest
from sim_helpers import drive_bag

_WAIT = 120.0       # [s] a generous bound on the wait for the exit (a hang fails, slowly)
_DISK_FULL = 'database or disk is full'
# `python -m gnss_ins_fusion.apps.cli ...` with the output bag's sqlite insert failing as on
# a full disk, and small odometry batches: the replay puts many batches (a backlog of more
# than a pipe's 64 KB) after its helper stopped reading; argv: the command's arguments
_RUN_DISK_FULL = (
    'import runpy, sqlite3, sys\n'
    'from gnss_ins_fusion.drivers import bag_input, bag_output\n'
    'def full(*args, **kwargs):\n'
    f'    raise sqlite3.OperationalError({_DISK_FULL!r})\n'
    'bag_output._BagWriter.write_many = full\n'
    'bag_output._BATCH = 100\n'
    'bag_input.helper_useful = lambda: True\n'
    "runpy.run_module('gnss_ins_fusion.apps.cli', run_name='__main__')\n")


@pytest.fixture(scope='module')
def bag(tmp_path_factory):
    return drive_bag(tmp_path_factory.mktemp('outputs') / 'in')


def _session_processes(sid):
    """Return the pids of the live processes of session ``sid``."""
    pids = []
    for stat in pathlib.Path('/proc').glob('[0-9]*/stat'):
        try:
            fields = stat.read_text().rsplit(')', 1)[1].split()
        except OSError:
            continue
        if int(fields[3]) == sid and fields[0] != 'Z':
            pids.append(int(stat.parent.name))
    return pids


def _error_lines(text):
    return [ln for ln in text.splitlines() if not ln.startswith(('  replay:', 'warning'))]


def test_a_full_disk_in_the_helper_is_one_line_exit_2_no_hang(bag, tmp_path):
    out = tmp_path / 'out'
    p = subprocess.Popen([sys.executable, '-c', _RUN_DISK_FULL, 'replay', str(bag), '--out',
                          str(out), '--quiet'], stdout=subprocess.DEVNULL,
                         stderr=subprocess.PIPE, text=True, start_new_session=True)
    try:
        _, err = p.communicate(timeout=_WAIT)
    except subprocess.TimeoutExpired:
        os.killpg(p.pid, 9)
        p.wait()
        pytest.fail('the replay hung after its helper failed')
    assert p.returncode == 2, err
    assert 'Traceback' not in err
    lines = _error_lines(err)
    assert len(lines) == 1 and _DISK_FULL in lines[0] and 'error:' in lines[0], err
    assert _session_processes(p.pid) == []              # the helper is gone too
    assert sorted(tmp_path.iterdir()) == []             # removed, as for any failed replay


def test_a_full_disk_in_a_single_process_is_one_line_exit_2(bag, tmp_path, capsys,
                                                            monkeypatch):
    def full(*args, **kwargs):
        raise sqlite3.OperationalError(_DISK_FULL)
    monkeypatch.setattr(bag_output._BagWriter, 'write_many', full)
    out = tmp_path / 'out'
    assert cli.main(['replay', str(bag), '--out', str(out), '--quiet',
                     '--single-process']) == 2
    lines = _error_lines(capsys.readouterr().err)
    assert len(lines) == 1 and _DISK_FULL in lines[0], lines
    assert sorted(tmp_path.iterdir()) == []


def _bag_dir(path, *names):
    path.mkdir()
    for name in names:
        (path / name).write_text('x')
    return path


def test_only_a_bag_is_a_bag(tmp_path):
    assert replay_output.is_bag(_bag_dir(tmp_path / 'a', 'metadata.yaml', 'a.db3'))
    assert replay_output.is_bag(_bag_dir(tmp_path / 'b', 'metadata.yaml', 'b_0.mcap'))
    assert replay_output.is_bag(_bag_dir(tmp_path / 'z', 'metadata.yaml', 'z_0.db3.zstd'))
    assert replay_output.is_bag(_bag_dir(tmp_path / 'c', 'metadata.yaml', 'c.db3',
                                         'c.db3-journal'))
    for name, files in (('yaml', ('fusion.yaml', 'stack.yaml', 'metadata.yaml')),
                        ('no_meta', ('d.db3',)), ('no_storage', ('metadata.yaml',)),
                        ('other', ('metadata.yaml', 'e.db3', 'notes.txt')), ('empty', ())):
        assert not replay_output.is_bag(_bag_dir(tmp_path / name, *files)), name
    sub = _bag_dir(tmp_path / 'sub', 'metadata.yaml', 'f.db3')
    (sub / 'inner').mkdir()
    assert not replay_output.is_bag(sub)


def test_overwrite_refuses_a_config_directory(bag, tmp_path, capsys):
    conf = _bag_dir(tmp_path / 'myconf', 'fusion.yaml', 'husky_test1.yaml', 'stack.yaml')
    assert cli.main(['replay', str(bag), '--out', str(conf), '--overwrite', '--quiet']) == 2
    lines = _error_lines(capsys.readouterr().err)
    assert len(lines) == 1 and 'is not a bag: not overwritten' in lines[0], lines
    assert sorted(p.name for p in conf.iterdir()) == ['fusion.yaml', 'husky_test1.yaml',
                                                      'stack.yaml']
    assert sorted(p.name for p in tmp_path.iterdir()) == ['myconf']


def test_a_partial_output_not_left_by_a_replay_is_kept(bag, tmp_path, capsys):
    res = tmp_path / 'res.partial'
    _bag_dir(res, 'notes.txt')
    _bag_dir(res / 'sub', 'data.csv')
    single = tmp_path / 'res2.partial'
    single.write_text('hi')
    foreign = _bag_dir(tmp_path / 'res3.partial', 'pid', 'notes.txt')    # a pid file, and more
    (foreign / 'pid').write_text('999999999')
    for out, partial in ((tmp_path / 'res', res), (tmp_path / 'res2', single),
                         (tmp_path / 'res3', foreign)):
        assert cli.main(['replay', str(bag), '--out', str(out), '--quiet']) == 2
        lines = capsys.readouterr().err.splitlines()
        assert len(lines) == 1 and f'{partial} exists' in lines[0], lines
        assert 'remove it' in lines[0] and 'removed' not in lines[0]
        assert not out.exists()
    assert (res / 'notes.txt').read_text() == 'x' and (res / 'sub' / 'data.csv').exists()
    assert single.read_text() == 'hi' and (foreign / 'notes.txt').exists()


def test_what_a_killed_replay_leaves_is_recognised(tmp_path):
    left = _bag_dir(tmp_path / 'o.partial', 'pid')
    assert replay_output.is_replay_partial(left, 'o')              # killed before the bag
    _bag_dir(left / 'o', 'o.db3', 'o.db3-journal')
    assert replay_output.is_replay_partial(left, 'o')              # killed while writing
    assert not replay_output.is_replay_partial(left, 'other')      # another output's
    (left / 'o' / 'notes.txt').write_text('x')
    assert not replay_output.is_replay_partial(left, 'o')
    assert not replay_output.is_replay_partial(_bag_dir(tmp_path / 'p.partial', 'p.db3'), 'p')


@pytest.mark.parametrize('argv, said', [
    (['--json', '{out}'], '--json {out} is the output bag'),
    (['--json', '{out}/m.json'], '--json {out}/m.json is the output bag'),
    (['--json', '{out}.partial/m.json'], 'is the output bag'),
    (['--plot', '{out}'], '--plot {out} is the output bag'),
    (['--json', '{dir}/same.png', '--plot', '{dir}/same.png'], 'are the same file'),
])
def test_json_plot_and_out_are_different_paths_checked_first(bag, tmp_path, capsys, argv,
                                                             said):
    out = tmp_path / 'o2'
    fill = {'out': out, 'dir': tmp_path}
    assert cli.main(['replay', str(bag), '--out', str(out), '--quiet',
                     *(a.format(**fill) for a in argv)]) == 2
    lines = capsys.readouterr().err.splitlines()
    assert len(lines) == 1 and said.format(**fill) in lines[0], lines
    assert sorted(tmp_path.iterdir()) == []           # refused before the work
