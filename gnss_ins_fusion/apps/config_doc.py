"""
The documented parameter files, generated from the registry (`gnss_ins_fusion.core.params`).

    python -m gnss_ins_fusion.apps.config_doc > config/fusion.yaml
    python -m gnss_ins_fusion.apps.config_doc stack > config/stack.yaml

``config/fusion.yaml`` lists every key of every program under ``/**`` (one file for the
fusion node, the monitor, ``replay --config`` and ``monitor --config``); a key that not
every program reads says which do.  ``config/stack.yaml`` puts what both nodes read under
``/**`` and the rest under each node's name.  `test_config_doc` keeps both files in step.
"""

import math
import sys

from gnss_ins_fusion.core.nav.imu_grades import preset
from gnss_ins_fusion.core.param_spec import FUSION_NODE, MONITOR_NODE, PROGRAMS
from gnss_ins_fusion.core.params import ENGINE_KEYS, PARAM_BY_NAME, PARAMS


def yaml_value(v):
    """Write a value as YAML text that PyYAML and rcl read back the same."""
    if isinstance(v, bool):
        return 'true' if v else 'false'
    if isinstance(v, str):
        return v if v else "''"
    if isinstance(v, list):
        return '[' + ', '.join(yaml_value(x) for x in v) + ']'
    if isinstance(v, float) and math.isinf(v):
        return '.inf'
    if isinstance(v, float) and math.isnan(v):
        return '.nan'
    text = repr(v)
    if isinstance(v, float) and 'e' in text and '.' not in text:
        # YAML 1.1 (PyYAML) reads 2e-19 as a string; 2.0e-19 is a float everywhere
        text = text.replace('e', '.0e')
    return text


def _doc(spec):
    """Document one key: unit, description, range or choices, the programs."""
    if spec.choices is not None:
        rng = f'; one of {list(spec.choices)}'
    elif isinstance(spec.lo, tuple):
        rng = '; ranges ' + ', '.join(f'[{a:g}, {b:g}]' for a, b in zip(spec.lo, spec.hi))
    elif spec.lo is not None:
        rng = f'; range [{spec.lo:g}, {spec.hi:g}]'
    else:
        rng = ''
    if spec.length is not None:
        rng += f'; {spec.length} values'
    quiet = spec.name in ENGINE_KEYS or set(spec.uses) == set(PROGRAMS)
    users = '' if quiet else f' (read by {", ".join(spec.uses)})'
    return f'# [{spec.unit}] {spec.description}{rng}{users}'


def _line(spec, indent):
    leaf = spec.name.rpartition('.')[2]
    head = spec.name.rpartition('.')[0]
    doc = _doc(spec)
    grade = preset(PARAM_BY_NAME['imu.grade'].default)
    if spec.default is None and head == 'imu' and hasattr(grade, leaf):
        return (f'{indent}# {leaf}: {yaml_value(getattr(grade, leaf))}  {doc} '
                f'(default: from imu.grade; {grade.name} shown)')
    if spec.default is None:
        return f'{indent}# {leaf}:  {doc} (default: unset)'
    return f'{indent}{leaf}: {yaml_value(spec.default)}  {doc}'


def yaml_document(specs, node_name='/**', header=()):
    """Write one node section of a parameter file: ``specs`` nested by their dots."""
    tree = {}
    for spec in specs:
        node = tree
        for part in spec.name.split('.')[:-1]:
            node = node.setdefault(part, {})
        node[spec.name] = spec
    lines = [*header, f'{node_name}:', '  ros__parameters:']

    def emit(node, depth):
        indent = '    ' + '  ' * depth
        for key, item in node.items():
            if isinstance(item, dict):
                lines.append(f'{indent}{key}:')
                emit(item, depth + 1)
            else:
                lines.append(_line(item, indent))
    emit(tree, 0)
    return '\n'.join(lines) + '\n'


FUSION_HEADER = (
    '# gnss_ins_fusion parameters, every program: generated from gnss_ins_fusion/core/params.py',
    '# (python -m gnss_ins_fusion.apps.config_doc > config/fusion.yaml).  Units are in [].',
    '# The same file drives fusion_node (--ros-args --params-file), integrity_monitor,',
    '# gnss-ins-fusion replay --config and monitor --config; each reads its own keys.  The',
    '# engine keys are read by fusion_node, replay and monitor (integrity_monitor: gnss.*,',
    '# tight.*, integrity.*); a key that other programs read says which.')


def fusion_document():
    """Write config/fusion.yaml: every parameter, default, unit, range, description."""
    return yaml_document(PARAMS, header=FUSION_HEADER)


def stack_document():
    """Write config/stack.yaml: what both nodes read under ``/**``, the rest per node."""
    def reads(spec, program):
        return program in spec.uses
    head = ('# gnss-ins-fusion stack: fusion_node and integrity_monitor from one file; generated',
            '# (python -m gnss_ins_fusion.apps.config_doc stack > config/stack.yaml).  Units '
            'in [].',
            '# What both nodes read (the GNSS models, the integrity settings, shared inputs):')
    both = [p for p in PARAMS if reads(p, FUSION_NODE) and reads(p, MONITOR_NODE)]
    fusion = [p for p in PARAMS if reads(p, FUSION_NODE) and not reads(p, MONITOR_NODE)]
    monitor = [p for p in PARAMS if reads(p, MONITOR_NODE) and not reads(p, FUSION_NODE)]
    return (yaml_document(both, '/**', head)
            + yaml_document(fusion, FUSION_NODE, ('# the filter:',))
            + yaml_document(monitor, MONITOR_NODE, ('# the monitor:',)))


def main(argv=None):
    """Print config/fusion.yaml, or config/stack.yaml with the argument ``stack``."""
    argv = sys.argv[1:] if argv is None else argv
    print(stack_document() if argv == ['stack'] else fusion_document(), end='')
    return 0


if __name__ == '__main__':
    sys.exit(main())
