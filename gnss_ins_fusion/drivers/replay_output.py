"""
The replay's output paths: checked before the work, written under a temporary name.

The output bag ``OUT`` is written as ``OUT.partial/OUT`` (beside ``OUT``, so the rename stays
on one file system) and renamed to ``OUT`` when it is finished: at the end of the input, or
after SIGINT or SIGTERM (`interrupts`: the bag so far, with its metadata).  So ``OUT`` is
always a readable bag, or absent:

- a replay that fails (a missing topic, a truncated input) removes ``OUT.partial``, and the
  corrected rerun starts clean;
- after kill -9 (or a power cut) ``OUT.partial`` is left without metadata; the next replay
  into ``OUT`` removes it, with a warning, unless the replay that wrote it still runs
  (its pid is in ``OUT.partial/pid``).  The messages the killed run had committed are in its
  ``.db3`` (one sqlite transaction per odometry batch): ``ros2 bag reindex`` recovers them;
- ``--overwrite`` (``overwrite=True``) replaces an existing ``OUT``, only when it is a bag (a
  directory of bag files: metadata.yaml, .db3, .mcap), and only once the new one is finished.

`check_writable` checks the other outputs (``--json``, ``--plot``) before the work starts.
"""

import errno
import os
import pathlib
import shutil
import sys

_BAG_FILES = ('.db3', '.mcap', '.yaml', '-journal', '-wal', '-shm')
_PID_FILE = 'pid'


def check_writable(path, what):
    """Raise OSError unless a file can be created at ``path`` (its directory exists)."""
    path = pathlib.Path(path)
    if path.is_dir():
        raise IsADirectoryError(errno.EISDIR, f'{what} is a directory', str(path))
    _check_directory(path.parent, what)
    if path.exists() and not os.access(path, os.W_OK):
        raise PermissionError(errno.EACCES, f'{what} not writable', str(path))


def check_not_input(path, in_bag, what):
    """Raise OSError when ``path`` is the input bag ``in_bag``, lies inside it or holds it."""
    if not in_bag:
        return
    out, src = pathlib.Path(path).resolve(), pathlib.Path(in_bag).resolve()
    if out == src or src in out.parents or out in src.parents:
        raise FileExistsError(errno.EEXIST, f'{what} would overwrite the input bag', str(path))


def _check_directory(parent, what):
    if not parent.exists():
        raise FileNotFoundError(errno.ENOENT, f'no directory for the {what}', str(parent))
    if not parent.is_dir():
        raise NotADirectoryError(errno.ENOTDIR, 'Not a directory', str(parent))
    if not os.access(parent, os.W_OK | os.X_OK):
        raise PermissionError(errno.EACCES, f'directory of the {what} not writable',
                              str(parent))


def is_bag(path):
    """Whether ``path`` is a directory holding bag files only (what --overwrite may remove)."""
    path = pathlib.Path(path)
    if not path.is_dir():
        return False
    files = list(path.iterdir())
    return bool(files) and all(f.is_file() and f.name.endswith(_BAG_FILES) for f in files)


def _running(pid):
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:          # someone else's process
        return True
    return True


class TempOutput:
    """
    The output bag ``out`` written at ``path`` (``OUT.partial/OUT``) until `commit`.

    Checks at construction (before any work): ``out``'s directory exists and is writable;
    ``out`` does not exist, or ``overwrite`` and it is a bag; no live replay writes it; it
    is not the input bag ``source`` (nor inside it, nor holding it), --overwrite or not.
    """

    def __init__(self, out, overwrite=False, source=None):
        self.out = pathlib.Path(out)
        check_not_input(self.out, source, 'output bag')
        _check_directory(self.out.parent, 'output bag')
        if self.out.exists() and not overwrite:
            raise FileExistsError(f'output bag exists: {self.out} (--overwrite replaces it)')
        if self.out.exists() and not is_bag(self.out):
            raise FileExistsError(f'{self.out} exists and is not a bag: not overwritten')
        self.partial = self.out.with_name(self.out.name + '.partial')
        pid_file = self.partial / _PID_FILE
        if self.partial.exists():
            try:
                pid = int(pid_file.read_text())
            except (OSError, ValueError):
                pid = None
            if pid is not None and pid != os.getpid() and _running(pid):
                raise FileExistsError(f'another replay (pid {pid}) is writing {self.out}')
            print(f'warning: removed {self.partial}, left by an interrupted replay',
                  file=sys.stderr)
            shutil.rmtree(self.partial)
        self.partial.mkdir()
        pid_file.write_text(str(os.getpid()))
        self.path = self.partial / self.out.name

    def commit(self):
        """Move the finished bag to ``out`` (replacing the old one: --overwrite)."""
        if self.out.exists():
            os.rename(self.out, self.partial / 'replaced')
        os.rename(self.path, self.out)
        shutil.rmtree(self.partial, ignore_errors=True)

    def discard(self):
        """Remove what this replay created (a failed replay)."""
        shutil.rmtree(self.partial, ignore_errors=True)
