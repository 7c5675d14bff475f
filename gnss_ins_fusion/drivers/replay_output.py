"""
The replay's output paths: checked before the work, written under a temporary name.

The output bag ``OUT`` is written as ``OUT.partial/OUT`` (beside ``OUT``, so the rename stays
on one file system) and renamed to ``OUT`` when it is finished: at the end of the input, or
after SIGINT or SIGTERM (`interrupts`: the bag so far, with its metadata).  So ``OUT`` is
always a readable bag, or absent:

- a replay that fails (a missing topic, a truncated input, a ``--json`` that cannot be
  written: the metrics files come before the rename) removes ``OUT.partial``, and the
  corrected rerun starts clean;
- after kill -9 (or a power cut) ``OUT.partial`` is left without metadata; the next replay
  into ``OUT`` removes it, with a warning, unless the replay that wrote it still runs
  (its pid is in ``OUT.partial/pid``).  The messages the killed run had committed are in its
  ``.db3`` (one sqlite transaction per odometry batch): ``ros2 bag reindex`` recovers them.
  Only what a replay leaves is removed (`is_replay_partial`: the pid file and bag
  directories of bag files); any other ``OUT.partial`` (a file, a directory without our pid
  file, other files) is refused: the user removes it;
- ``--overwrite`` (``overwrite=True``) replaces an existing ``OUT``, only when it is a bag
  (`is_bag`: metadata.yaml and its .db3/.mcap storage files, nothing else), and only once
  the new one is finished: at the input's end, or when interrupted (the bag so far; the
  interruption's line then says that the previous bag was replaced, `TempOutput.commit`).

Every bag a replay commits says in its metadata's custom_data whether it is complete
(`marks`: ``gnss_ins_fusion.complete`` ``'true'`` at the input's end, ``'false'`` when
interrupted, and ``gnss_ins_fusion.input_read``: how much of the input was read).  An
interrupted replay that wrote no message leaves nothing (`TempOutput.finish_interrupted`).
The rerun of the same command replaces an output marked incomplete without --overwrite
(once the new one is finished, and says so in one line); a complete one, or a bag without
our mark, is still refused without --overwrite.

`check_writable` checks the other outputs (``--json``, ``--plot``) before the work starts.
"""

import errno
import os
import pathlib
import shutil
import sys

_METADATA = 'metadata.yaml'
# a bag's storage files: plain, or compressed per file (rosbag2's --compression-mode file)
_STORAGE = ('.db3', '.mcap', '.db3.zstd', '.mcap.zstd')
_SIDECARS = ('.db3-journal', '.db3-wal', '.db3-shm')    # sqlite's, beside a .db3
_PID_FILE = 'pid'
COMPLETE = 'gnss_ins_fusion.complete'       # custom_data: 'true' or 'false'
INPUT_READ = 'gnss_ins_fusion.input_read'   # custom_data: how much of the input was read
_REPLACED = 'replaced'      # the old bag during --overwrite's rename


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
    """
    Whether ``path`` is a rosbag2 directory (what --overwrite may remove).

    Its metadata.yaml, at least one storage file (.db3, .mcap), sqlite's journal files, and
    nothing else: a directory of other .yaml files (a config directory) is not a bag.
    """
    path = pathlib.Path(path)
    if not path.is_dir() or path.is_symlink():
        return False
    names = {f.name for f in path.iterdir() if f.is_file() and not f.is_symlink()}
    if len(names) != len(list(path.iterdir())):      # a subdirectory, a link, a device
        return False
    storage = {n for n in names if n.endswith(_STORAGE)}
    return (_METADATA in names and bool(storage)
            and all(n == _METADATA or n in storage or n.endswith(_SIDECARS) for n in names))


def is_replay_partial(partial, out_name):
    """
    Whether the directory ``partial`` holds only what a replay into ``out_name`` leaves.

    Its pid file, and the bag being written (``out_name``) or the bag being replaced
    (``replaced``, `TempOutput.commit`), each a directory of files of a bag (with or
    without metadata: after kill -9 it has none).
    """
    entries = list(pathlib.Path(partial).iterdir())
    pid = pathlib.Path(partial) / _PID_FILE
    if pid not in entries or not pid.is_file() or pid.is_symlink():
        return False
    for e in entries:
        if e == pid:
            continue
        if e.name not in (out_name, _REPLACED) or e.is_symlink() or not e.is_dir():
            return False
        for f in e.iterdir():
            if (f.is_symlink() or not f.is_file()
                    or not (f.name == _METADATA or f.name.endswith(_STORAGE + _SIDECARS))):
                return False
    return True


def marks(n_read, total, complete):
    """Return the custom_data of an output bag: complete or not, the input messages read."""
    return {COMPLETE: 'true' if complete else 'false',
            INPUT_READ: f'{n_read} of {total} messages, {100 * n_read / max(total, 1):.0f} %'}


def read_marks(bag):
    """Return the custom_data of the bag ``bag`` ({} when it has none or is unreadable)."""
    import yaml                   # the package's YAML reader (`msgs.param_file`), lazily
    try:
        doc = yaml.safe_load((pathlib.Path(bag) / _METADATA).read_text())
        data = doc['rosbag2_bagfile_information'].get('custom_data') or {}
    except (OSError, yaml.YAMLError, KeyError, TypeError, AttributeError, UnicodeDecodeError):
        return {}
    return data if isinstance(data, dict) else {}


def is_incomplete_output(path):
    """Whether ``path`` is a bag that a replay marked incomplete (it was interrupted)."""
    return is_bag(path) and read_marks(path).get(COMPLETE) == 'false'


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
    ``out`` does not exist, or it is a bag and ``overwrite`` (or a replay marked it
    incomplete, `is_incomplete_output`); no live replay writes it; it is not the input bag
    ``source`` (nor inside it, nor holding it), --overwrite or not.
    """

    def __init__(self, out, overwrite=False, source=None):
        self.out = pathlib.Path(out)
        self.overwrite = overwrite
        check_not_input(self.out, source, 'output bag')
        _check_directory(self.out.parent, 'output bag')
        # an interrupted replay's output is replaced by its rerun, --overwrite or not
        self.incomplete = is_incomplete_output(self.out)
        if self.out.exists() and not overwrite and not self.incomplete:
            raise FileExistsError(f'output bag exists: {self.out} (--overwrite replaces it)')
        if self.out.exists() and not is_bag(self.out):
            raise FileExistsError(f'{self.out} exists and is not a bag: not overwritten')
        self.partial = self.out.with_name(self.out.name + '.partial')
        pid_file = self.partial / _PID_FILE
        if self.partial.exists() or self.partial.is_symlink():
            if not self.partial.is_dir() or self.partial.is_symlink():
                raise FileExistsError(f'{self.partial} exists and is not a directory a replay '
                                      'left: remove it, then run again')
            try:
                pid = int(pid_file.read_text())
            except (OSError, ValueError):
                pid = None
            if pid is None or not is_replay_partial(self.partial, self.out.name):
                raise FileExistsError(f'{self.partial} exists and was not left by a replay '
                                      '(no pid file of ours, or other files): remove it, '
                                      'then run again')
            if pid != os.getpid() and _running(pid):
                raise FileExistsError(f'another replay (pid {pid}) is writing {self.out}')
            print(f'warning: removed {self.partial}, left by an interrupted replay',
                  file=sys.stderr)
            shutil.rmtree(self.partial)
        self.partial.mkdir()
        pid_file.write_text(str(os.getpid()))
        self.path = self.partial / self.out.name
        if self.incomplete:
            read = read_marks(self.out).get(INPUT_READ, '?')
            print(f'warning: {self.out} is the incomplete output of an interrupted replay '
                  f'(input read: {read}): replaced once this replay is finished',
                  file=sys.stderr)

    def commit(self):
        """
        Move the finished bag to ``out``; return whether it replaced a bag (--overwrite).

        The old bag is moved aside first (``OUT.partial/replaced``) and removed after.
        """
        replaced = self.out.exists()
        if replaced:
            os.rename(self.out, self.partial / _REPLACED)
        os.rename(self.path, self.out)
        shutil.rmtree(self.partial, ignore_errors=True)
        return replaced

    def finish_interrupted(self, written):
        """
        Keep the bag of an interrupted replay (marked incomplete), or none; say which.

        ``written``: the messages written per topic; none at all: the bag is removed (and a
        bag at ``out`` is left as it was).
        """
        if not written or not any(written.values()):
            self.discard()
            if self.out.exists():
                return f'no output message written yet, so the bag {self.out} is left as it was'
            return f'no output message written yet, so no output bag {self.out}'
        replaced = self.commit()
        text = (f'the output so far is the readable bag {self.out}, marked incomplete '
                f'({COMPLETE}: false in its metadata; the same command replaces it)')
        if replaced:
            why = '--overwrite' if self.overwrite else 'it was incomplete'
            text += f'; the previous bag there was replaced ({why})'
        return text

    def discard(self):
        """Remove what this replay created (a failed replay)."""
        shutil.rmtree(self.partial, ignore_errors=True)
