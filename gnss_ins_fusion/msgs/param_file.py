"""
Read a ROS 2 parameter file into the registry's flat dotted keys.

The file is the one the nodes take with ``--ros-args --params-file``: sections named by node
(``/**``, ``fusion_node``, ``/integrity_monitor``...) each holding ``ros__parameters``, the
keys nested by their dots.  A plain nested mapping (no sections) is read as one section
where ``strict`` is off (``replay --config``).  A file that is not YAML, or is YAML but not
such a mapping, is a ValueError in one line naming the file.
"""

import re

from gnss_ins_fusion.core.params import PARAM_BY_NAME
import yaml

WILDCARDS = ('/**', '**', '/*', '*')


class _Loader(yaml.SafeLoader):
    """
    Read YAML as rcl does: ``1e-5`` and ``5e0`` are numbers; a key twice is an error.

    PyYAML follows YAML 1.1, where a float needs a dot, and reads them as strings; it takes
    the last of two equal keys silently (``grade: industrial`` then ``grade: consumer``) and
    expands aliases, which rcl refuses ("Will not support aliasing"; red-team rt16 N8: replay
    ran a file the nodes refused).
    """

    def compose_node(self, parent, index):
        """Compose a node; an alias (``*name``) is a `yaml.MarkedYAMLError`, as in rcl."""
        if self.check_event(yaml.AliasEvent):
            raise yaml.composer.ComposerError(
                None, None, 'an alias (*name): rcl does not read YAML aliases',
                self.peek_event().start_mark)
        return super().compose_node(parent, index)

    def construct_mapping(self, node, deep=False):
        """Construct a mapping; a key given twice in it is a `yaml.MarkedYAMLError`."""
        seen = set()
        for key_node, _ in node.value:
            key = self.construct_object(key_node, deep=deep)
            if key in seen:
                raise yaml.constructor.ConstructorError(
                    None, None, f'duplicate key {key!r}', key_node.start_mark)
            seen.add(key)
        return super().construct_mapping(node, deep=deep)


_Loader.add_implicit_resolver(
    'tag:yaml.org,2002:float',
    re.compile(r'^[-+]?(?:[0-9][0-9_]*)?(?:\.[0-9_]*)?[eE][-+]?[0-9]+$'),
    list('-+0123456789.'))


def read_param_file(path, node_names, strict=False):
    """
    Read the parameters of ``path`` for any of ``node_names``: {dotted key: value}.

    Sections apply in file order (a later one wins); ``strict``: the file must have node
    sections with ``ros__parameters`` (what rcl reads; anything else it ignores silently).
    """
    try:
        with open(path, encoding='utf-8') as fh:
            text = fh.read()
    except UnicodeDecodeError:
        raise ValueError(f'{path}: not a parameter file: not UTF-8 text') from None
    try:
        doc = yaml.load(text, Loader=_Loader)
    except yaml.YAMLError as exc:
        mark = getattr(exc, 'problem_mark', None)
        where = f' at line {mark.line + 1}' if mark is not None else ''
        problem = getattr(exc, 'problem', None) or str(exc).splitlines()[0]
        raise ValueError(f'{path}: YAML syntax error{where}: {problem}') from None
    expected = ('a mapping of node names to ros__parameters (e.g. "/**: ros__parameters: '
                'imu: grade: consumer")')
    if doc is None:
        # an empty file (or comments only) is a mistake more often than a choice: say so
        raise ValueError(f'{path}: empty parameter file: no parameter in it (leave the '
                         'option out to run with the defaults)')
    if not isinstance(doc, dict):
        raise ValueError(f'{path}: not a parameter file: {type(doc).__name__} where '
                         f'{expected} was expected')
    sections = [v for v in doc.values() if isinstance(v, dict) and 'ros__parameters' in v]
    names = set(node_names) | {'/' + n.lstrip('/') for n in node_names}
    if not sections:
        # a node section whose ros__parameters level was forgotten is no plain mapping: the
        # nodes refuse it, so replay does too (red-team rt16 N8: it ran on the defaults)
        if strict or any(key in WILDCARDS or key in names for key in doc):
            raise ValueError(f'{path}: not a parameter file: no section with ros__parameters; '
                             f'expected {expected}')
        return _flatten(path, doc)
    out = {}
    for key, section in doc.items():
        if key in WILDCARDS or key in names:
            params = section.get('ros__parameters') if isinstance(section, dict) else None
            if not isinstance(params, dict):
                raise ValueError(f'{path}: section {key!r}: ros__parameters must be a mapping')
            flat = _flatten(path, params)
            # what rcl refuses, refused for every program alike (one file drives them all)
            _one_type_lists(path, flat)
            _no_empty_values(path, flat)
            out.update(flat)
    return out


def _one_type_lists(path, flat):
    """Refuse what rcl refuses in one line: a list mixing integers and decimals."""
    for key, value in flat.items():
        if isinstance(value, list):
            types = {type(v) for v in value}
            if types == {int, float}:
                fixed = [float(v) for v in value]
                raise ValueError(f'{path}: invalid parameter {key}={value}: a ROS parameter '
                                 f'list has one type; write every number with a decimal '
                                 f'point: {fixed}')


def _no_empty_values(path, flat):
    """Refuse a key without a value (YAML ``~``, ``null`` or nothing): rcl cannot read it."""
    for key, value in flat.items():
        if value is None:
            spec = PARAM_BY_NAME.get(key)
            must = '' if spec is None or spec.default is None else f'; must be {spec.expected()}'
            raise ValueError(f'{path}: invalid parameter {key}=None: no value (a ROS parameter '
                             f'file needs one; leave the key out for its default){must}')


def _flatten(path, doc):
    out = {}

    def walk(d, prefix):
        for k, v in d.items():
            if isinstance(v, dict):
                walk(v, f'{prefix}{k}.')
            else:
                out[f'{prefix}{k}'] = v
    walk(doc, '')
    return out


def params_files(args):
    """Return the ``--params-file`` paths of a ROS command line."""
    args = list(args or ())
    return [args[k + 1] for k, a in enumerate(args[:-1]) if a == '--params-file']
