"""
A replay that is safe to interrupt: SIGINT and SIGTERM stop it cleanly, no process outlives it.

`StopSignals` turns SIGINT (Ctrl-C) and SIGTERM (``timeout``, systemd, docker) into a flag
that the replay's loop reads between batches, so that a signal never lands in the middle of
an sqlite write or of a queue transfer between the processes: the loop ends, the output is
finished as at the end of the input (its metadata written, marked incomplete; none is kept
when no message was written, `replay_output`), and the replay raises
`Interrupted`, which the command line reports in one line with exit code 128 + the signal's
number (130 for SIGINT, 143 for SIGTERM).  A repeated signal more than `FORCE_AFTER` seconds
after the first one takes the signal's default action at once (the partial output is then
left under its temporary name, see `replay_output`).

`watch_parent` is for the replay's helper process (`bag_input.HelperReader`): it ignores
SIGINT (a Ctrl-C reaches the whole process group; the parent finishes the output and tells
the helper), passes a SIGTERM sent to it alone on to the parent (which stops as above), and
dies with its parent: ``prctl(PR_SET_PDEATHSIG, SIGKILL)`` on Linux (`die_with_parent`, which
the node processes of ``stack --processes 2`` use too, with SIGTERM), and `parent_gone` for
the helper's waits everywhere else (a ``getppid()`` poll).
"""

import ctypes
import ctypes.util
import os
import signal
import threading
import time

FORCE_AFTER = 2.0       # [s] a repeated signal later than this forces the exit
_PR_SET_PDEATHSIG = 1   # <linux/prctl.h>
_SIGNALS = (signal.SIGINT, signal.SIGTERM)


class Interrupted(Exception):
    """
    A replay stopped by a signal, its output finished; ``signum``, ``done`` in [0, 1].

    ``output``: what became of the output bag, in words (`replay_output.TempOutput.
    finish_interrupted`); ``written``: the messages written per topic (None: no output).
    """

    def __init__(self, signum, done=None, output='', written=None):
        self.signum, self.done, self.output, self.written = signum, done, output, written
        name = signal.Signals(signum).name
        where = '' if done is None else f' at {100 * done:.0f} % of the input'
        super().__init__(f'interrupted by {name}{where}' + (f': {output}' if output else ''))

    @property
    def exit_code(self):
        """Return the shell's code of a death by this signal (128 + its number)."""
        return 128 + self.signum


class StopSignals:
    """
    While active (a context manager), SIGINT and SIGTERM set ``signum`` instead of acting.

    Outside the main thread (where Python cannot handle signals) it does nothing.
    """

    def __init__(self):
        self.signum = None
        self._first = None
        self._saved = {}

    def __enter__(self):
        if threading.current_thread() is threading.main_thread():
            for s in _SIGNALS:
                self._saved[s] = signal.signal(s, self._handle)
        return self

    def __exit__(self, *exc):
        for s, handler in self._saved.items():
            signal.signal(s, handler)
        self._saved = {}
        return False

    def _handle(self, signum, frame):
        now = time.monotonic()
        if self.signum is None:
            self.signum, self._first = signum, now
        elif now - self._first > FORCE_AFTER:    # asked twice: the default action, now
            signal.signal(signum, signal.SIG_DFL)
            os.kill(os.getpid(), signum)


def watch_parent(parent_pid):
    """In a helper process: SIGINT ignored, SIGTERM passed to the parent, death with it."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)

    def forward(signum, frame):
        if not parent_gone(parent_pid):
            os.kill(parent_pid, signal.SIGTERM)
        else:
            os._exit(128 + signum)
    signal.signal(signal.SIGTERM, forward)
    die_with_parent(signal.SIGKILL, parent_pid)


def die_with_parent(signum, parent_pid):
    """
    Have this process sent ``signum`` when its parent ends; exit at once if it already has.

    ``prctl(PR_SET_PDEATHSIG)`` on Linux (kept across exec: also a ``preexec_fn``); elsewhere
    nothing, and the caller polls `parent_gone`.
    """
    try:
        libc = ctypes.CDLL(ctypes.util.find_library('c') or None, use_errno=True)
        libc.prctl(_PR_SET_PDEATHSIG, int(signum), 0, 0, 0)
    except (OSError, AttributeError):
        pass
    if parent_gone(parent_pid):           # it died before the death signal was set
        os._exit(1)


def parent_gone(parent_pid):
    """Whether the process that started this one has ended (this one was re-parented)."""
    return os.getppid() != parent_pid
