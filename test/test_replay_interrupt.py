"""
An interrupted replay: SIGINT, SIGTERM and kill -9 at 30, 60 and 90 % of the input.

Each replay runs the command line (`cli.main`) in a forked child of this process (a process
of its own, as a shell would start it, without the 1.5 s of imports of a new interpreter),
with its helper process (`bag_input.HelperReader`).  The tests wait on its progress lines,
never on fixed sleeps, then check: no process left (the helper's pid is gone), the output
opens with rosbags (or, after kill -9, is absent), and the rerun into the same output works.

No wall-clock race: the replay stops itself (SIGSTOP) when it prints the progress line
asked for (`replay_pause.PauseAt`, its stderr), the test sends the signal to the stopped
process, waits until the kernel holds it pending for the replay, then continues it
(SIGCONT).  A loaded machine once let the replay reach 100 % before a signal sent at 90 %
landed.
"""

import os
import pathlib
import signal
import subprocess
import sys
import time

from gnss_ins_fusion.apps import cli
from gnss_ins_fusion.drivers import bag_input, replay_output
import pytest
from replay_pause import PauseAt
from rosbags.highlevel import AnyReader
from sim_helpers import drive_bag

_WAIT = 120.0       # [s] a generous bound on any wait (a failure, never the normal path)
HERE = pathlib.Path(__file__).resolve().parent
# `python -m gnss_ins_fusion.apps.cli ...` with stderr stopping it at a progress line:
# argv [test dir, percent, the command's arguments ...]
_RUN_PAUSED = ('import runpy, sys; sys.path.insert(0, sys.argv.pop(1)); '
               'from replay_pause import PauseAt; '
               'sys.stderr = PauseAt(sys.stderr, int(sys.argv.pop(1))); '
               "runpy.run_module('gnss_ins_fusion.apps.cli', run_name='__main__')")


@pytest.fixture(scope='module')
def bag(tmp_path_factory):
    return drive_bag(tmp_path_factory.mktemp('interrupt') / 'in')


def _start(argv, err, pause_at=None):
    """
    Fork a child running ``cli.main(argv)`` with the helper process; its stderr in err.

    ``pause_at``: the child stops itself at its first progress line of that percentage.
    """
    err.write_text('')
    pid = os.fork()
    if pid == 0:                                  # the child: never returns
        rc = 99
        try:
            os.setsid()                           # its own process group, as a shell job
            signal.signal(signal.SIGINT, signal.default_int_handler)
            signal.signal(signal.SIGTERM, signal.SIG_DFL)
            sys.stdout = open(os.devnull, 'w')
            sys.stderr = open(err, 'a', buffering=1)
            if pause_at is not None:
                sys.stderr = PauseAt(sys.stderr, pause_at)
            bag_input.helper_useful = lambda: True   # the helper process even on one core
            rc = cli.main(argv)
        except BaseException as exc:              # a test failure, said in the file
            print(f'child raised {exc!r}', file=sys.stderr)
        finally:
            sys.stderr.flush()
            os._exit(rc)
    return pid


def _children(pid):
    """Return the pids of the processes whose parent is ``pid``."""
    out = []
    for stat in pathlib.Path('/proc').glob('[0-9]*/stat'):
        try:
            fields = stat.read_text().rsplit(')', 1)[1].split()
        except OSError:
            continue
        if int(fields[1]) == pid:
            out.append(int(stat.parent.name))
    return out


def _running(pid):
    """Whether ``pid`` is a live process (not gone, not a zombie)."""
    try:
        state = pathlib.Path(f'/proc/{pid}/stat').read_text().rsplit(')', 1)[1].split()[0]
    except OSError:
        return False
    return state != 'Z'


def _wait_for(predicate, what):
    deadline = time.monotonic() + _WAIT
    while not predicate():
        assert time.monotonic() < deadline, f'timed out waiting for {what}'
        time.sleep(0.01)


def _wait_stopped(pid, err):
    """
    Wait until the child ``pid`` has stopped itself (`PauseAt`); return the helper's pid.

    ``err``: its stderr, a path or a file object, read for the message of a failure.
    """
    _, status = os.waitpid(pid, os.WUNTRACED)
    if not os.WIFSTOPPED(status):
        text = err.read_text() if hasattr(err, 'read_text') else err.read()
        raise AssertionError(f'the replay ended early: {text}')
    helpers = _children(pid)
    assert len(helpers) == 1, helpers
    return helpers[0]


def _pending(pid):
    """Return the signals pending for process ``pid`` (a set of numbers)."""
    mask = 0
    for line in pathlib.Path(f'/proc/{pid}/status').read_text().splitlines():
        if line.startswith(('SigPnd:', 'ShdPnd:')):
            mask |= int(line.split()[1], 16)
    return {k + 1 for k in range(64) if mask >> k & 1}


def _signal_stopped(pid, target, sig):
    """Send ``sig`` to ``target`` while ``pid`` is stopped; continue it once it holds it."""
    os.kill(target, sig) if target > 0 else os.killpg(-target, sig)
    if sig != signal.SIGKILL:
        # (to the helper alone: passed on to the replay by its handler, `watch_parent`)
        _wait_for(lambda: sig in _pending(pid), f'{sig.name} pending for the replay')
        os.kill(pid, signal.SIGCONT)


def _exit_code(pid):
    _, status = os.waitpid(pid, 0)
    return os.waitstatus_to_exitcode(status)


def _read(out):
    """Return the messages per topic of a bag, read in full (so it is readable)."""
    with AnyReader([out]) as r:
        counts = {c.topic: 0 for c in r.connections}
        for c, _, _ in r.messages():
            counts[c.topic] += 1
        assert counts == {c.topic: c.msgcount for c in r.connections}   # metadata agrees
    return counts


def _run_to_end(bag, out, argv, err):
    pid = _start(['replay', str(bag), '--out', str(out), *argv], err)
    assert _exit_code(pid) == 0, err.read_text()
    assert not out.with_name(out.name + '.partial').exists()
    return _read(out)


@pytest.mark.parametrize('how', ['SIGINT', 'SIGTERM', 'SIGKILL'])
def test_interrupted_replay_leaves_a_readable_bag_or_none_and_no_process(bag, tmp_path, how):
    """
    Interrupt the replay at 30, 60, 90 %, each run the rerun of the one before; then complete.

    SIGINT goes to the process group (a Ctrl-C in a terminal reaches the helper too),
    SIGTERM to the replay alone (``timeout``), to the group (systemd), to the helper alone
    (passed on to the replay); kill -9 to the replay alone: the helper must die with it.
    The reruns (--overwrite) replace the bag before them by the bag so far, and say so; the
    last one, without --overwrite, replaces the bag marked incomplete by the complete one.
    """
    out, err = tmp_path / 'out', tmp_path / 'err.txt'
    partial = out.with_name('out.partial')
    sig = getattr(signal, how)
    odometry = []
    overwrite = [] if how == 'SIGKILL' else ['--overwrite']
    for k, percent in enumerate((30, 60, 90)):
        pid = _start(['replay', str(bag), '--out', str(out), *(overwrite if k else [])], err,
                     pause_at=percent)
        helper = _wait_stopped(pid, err)
        if how == 'SIGINT':
            _signal_stopped(pid, -pid, sig)
        elif how == 'SIGTERM':              # the replay alone, its group, the helper alone
            _signal_stopped(pid, (pid, -pid, helper)[k], sig)
        else:
            _signal_stopped(pid, pid, sig)
        rc = _exit_code(pid)
        _wait_for(lambda: not _running(helper), f'the end of the helper {helper}')
        text = err.read_text()
        assert 'Traceback' not in text
        if how == 'SIGKILL':
            assert rc == -signal.SIGKILL
            assert not out.exists() and partial.is_dir()     # left for the next run
            if k:
                assert 'left by an interrupted replay' in text
            continue
        assert rc == 128 + sig, text
        lines = [ln for ln in text.splitlines() if not ln.startswith(('  replay:', 'warning'))]
        assert lines == [lines[0]] and f'interrupted by {how}' in lines[0], text
        # an interrupted --overwrite says that the bag before it was replaced (F2)
        assert ('the previous bag there was replaced (--overwrite)' in lines[0]) == (k > 0)
        assert not partial.exists()
        counts = _read(out)
        odometry.append(counts['/gnss_ins/odometry'])
        assert counts['/diagnostics'] > 0
    if how != 'SIGKILL':
        assert 0 < odometry[0] < odometry[1] < odometry[2]
        # the bag so far is marked incomplete: the same command replaces it (N6)
        assert replay_output.read_marks(out)[replay_output.COMPLETE] == 'false'
    full = _run_to_end(bag, out, [], err)
    assert not odometry or full['/gnss_ins/odometry'] > odometry[2]
    assert replay_output.read_marks(out)[replay_output.COMPLETE] == 'true'


def test_failed_replay_removes_its_output_and_outputs_are_checked_first(bag, tmp_path, capsys):
    """A failed replay leaves nothing; --json and --plot paths fail before any work."""
    out = tmp_path / 'out'
    assert cli.main(['replay', str(bag), '--out', str(out), '--imu-topic', '/nope',
                     '--quiet']) == 2
    assert 'no IMU topic' in capsys.readouterr().err
    assert list(tmp_path.iterdir()) == []
    for option in ('--json', '--plot'):
        t0 = time.process_time()
        assert cli.main(['replay', str(bag), '--out', str(out), option,
                         str(tmp_path / 'no_dir' / 'x'), '--quiet']) == 2
        assert 'no directory' in capsys.readouterr().err and not out.exists()
        assert time.process_time() - t0 < 0.5     # no replay ran (0.05 s; a replay: 1 s)
    (tmp_path / 'notes').mkdir()
    (tmp_path / 'notes' / 'a.txt').write_text('keep me')
    assert cli.main(['replay', str(bag), '--out', str(tmp_path / 'notes'), '--overwrite',
                     '--quiet']) == 2
    assert 'not a bag' in capsys.readouterr().err
    assert (tmp_path / 'notes' / 'a.txt').read_text() == 'keep me'


def test_a_dead_helper_is_an_error_not_a_hang(bag, tmp_path):
    """Kill the helper alone (-9): the replay says so (exit code 2), its output is removed."""
    out, err = tmp_path / 'out', tmp_path / 'err.txt'
    pid = _start(['replay', str(bag), '--out', str(out)], err, pause_at=30)
    helper = _wait_stopped(pid, err)
    os.kill(helper, signal.SIGKILL)
    _wait_for(lambda: not _running(helper), f'the end of the helper {helper}')
    os.kill(pid, signal.SIGCONT)
    assert _exit_code(pid) == 2
    assert 'reader process of the replay ended' in err.read_text()
    assert not out.exists() and not out.with_name('out.partial').exists()


def test_ctrl_c_of_the_command_is_one_line_and_exit_code_130(bag, tmp_path):
    """The console command itself (a new interpreter), Ctrl-C at 50 %: one line, rc 130."""
    out = tmp_path / 'out'
    # the command's module as `python -m` runs it, its stderr stopping it at 50 % (`PauseAt`)
    p = subprocess.Popen([sys.executable, '-c', _RUN_PAUSED, str(HERE), '50', 'replay',
                          str(bag), '--out', str(out)], stdout=subprocess.DEVNULL,
                         stderr=subprocess.PIPE, text=True, start_new_session=True)
    helper = _wait_stopped(p.pid, p.stderr)
    _signal_stopped(p.pid, -p.pid, signal.SIGINT)
    rest = p.stderr.read().splitlines()
    assert p.wait(timeout=_WAIT) == 130, rest
    rest = [ln for ln in rest if not ln.startswith('  replay:')]
    assert len(rest) == 1 and 'interrupted by SIGINT' in rest[0], rest
    assert not _running(helper)
    assert _read(out)['/gnss_ins/odometry'] > 0


def test_no_output_may_be_the_input_bag(bag, tmp_path, capsys):
    """--out, --json, --plot naming the input bag (or inside it) fail first: it is kept."""
    before = sorted((p.name, p.stat().st_size) for p in bag.iterdir())
    inner = bag / 'report.json'
    for argv in (['--out', str(bag), '--overwrite'], ['--out', str(tmp_path / 'o'), '--json',
                                                      str(bag)],
                 ['--out', str(tmp_path / 'o'), '--json', str(inner)],
                 ['--out', str(bag.parent), '--overwrite']):
        assert cli.main(['replay', str(bag), *argv, '--quiet']) == 2
        err = capsys.readouterr().err
        assert 'would overwrite the input bag: ' in err
        assert 'Errno' not in err and "'" not in err         # plain words, no reprs (N9)
    assert sorted((p.name, p.stat().st_size) for p in bag.iterdir()) == before
    assert not (tmp_path / 'o').exists()
