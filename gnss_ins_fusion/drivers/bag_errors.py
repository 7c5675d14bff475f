"""
An input bag that cannot be read: one error type, one line naming the bag.

rosbags raises its own errors (``AnyReaderError``, the ROS 1 and ROS 2 ``ReaderError``) and
lets the sqlite storage's through (``apsw.CorruptError`` on a bag damaged while it is read,
an input on a share or a disk that goes away).  `reading` turns these, and only these, into
`BagError`, a ValueError (the command line's one line and exit code 2), in the replay's
process as in its helper (`bag_input`); any other exception passes unchanged.

The texts (`describe`) are one line: a broken ``metadata.yaml`` gives the file, the line and
the YAML problem; rosbags' tuple reprs become their text; a ROS 1 bag without a usable index
(a recorder killed before it wrote one) gets the hint that ``rosbag reindex`` rebuilds it.
`check_bag_path` says "not a bag" for a directory without ``metadata.yaml``.
"""

import contextlib
import pathlib
import re

_METADATA = 'metadata.yaml'
_REINDEX_HINT = ('a ROS 1 bag whose recorder was killed has no index: `rosbag reindex {bag}` '
                 'can rebuild it')
_TUPLE_REPR = re.compile(r"""\((['"])(.*?)\1,\)""")     # ('text',) -> text


class BagError(ValueError):
    """An input bag that cannot be read (damaged, not a bag); the message is one line."""


def _reader_errors():
    """Return the exception types of rosbags and of its sqlite storage (apsw)."""
    from rosbags.highlevel import AnyReaderError
    from rosbags.rosbag1 import ReaderError as Reader1Error
    from rosbags.rosbag2 import ReaderError as Reader2Error
    types = [AnyReaderError, Reader1Error, Reader2Error]
    try:
        import apsw
        types.append(apsw.Error)
    except ImportError:           # an older rosbags, on the standard library's sqlite3
        pass
    return tuple(types)


def check_bag_path(path):
    """Raise `BagError` when ``path`` (existing) is a directory without metadata.yaml."""
    path = pathlib.Path(path)
    if path.is_dir() and not (path / _METADATA).is_file():
        raise BagError(f'not a bag: {path} has no {_METADATA}')


def _yaml_error(exc):
    """Return the ruamel YAML error behind ``exc`` (its context chain), or None."""
    while exc is not None:
        if getattr(exc, 'problem_mark', None) is not None:
            return exc
        exc = exc.__context__
    return None


def describe(exc, bag):
    """Return the one-line text of the reader error ``exc`` of the bag ``bag``."""
    bag = pathlib.Path(bag)
    yaml = _yaml_error(exc)
    if yaml is not None:
        mark = yaml.problem_mark
        return (f'{bag / _METADATA}, line {mark.line + 1}, column {mark.column + 1}: not valid '
                f'YAML: {yaml.problem}')
    text = ' '.join(str(exc).split()) or type(exc).__name__
    text = _TUPLE_REPR.sub(lambda m: m.group(2), text)
    line = f'cannot read the bag {bag}: {text}'
    if bag.suffix == '.bag' and 'index' in text.lower():
        line += f' ({_REINDEX_HINT.format(bag=bag)})'
    return line


@contextlib.contextmanager
def reading(bag):
    """Raise rosbags' and the storage's errors in this block as `BagError` (`describe`)."""
    errors = _reader_errors()
    try:
        yield
    except errors as exc:
        raise BagError(describe(exc, bag)) from exc
