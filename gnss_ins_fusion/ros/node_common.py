"""
What both nodes share: their parameters declared from the registry and checked at start.

Each node declares exactly the keys `core.params` lists for it, with ``dynamic_typing``
(ROS would otherwise fix a parameter's type from its default: ``imu.arw:=1``, an integer,
would be refused for a float key, and an unset key could not be declared); the values are
then checked and converted by the registry's one check (`core.params.validate`).  A bad
value, or a parameter file that is not one, is a `ParameterError` in one line.  They are read
at start-up only: a change while the node runs (``ros2 param set``, the set_parameters
services) is refused with that reason (`refuse_changes`), never answered "successful" and
not applied; use_sim_time too (the receiving clock is chosen at start, `input_guard`).
`help_exit` answers ``--help`` (``-h``, also after ``--ros-args``) before ROS starts.
"""

import array
import os
import sys

from gnss_ins_fusion.core.gnss.ephemeris import load_navigation
from gnss_ins_fusion.core.params import PARAM_BY_NAME, program_params, validate
from gnss_ins_fusion.msgs.param_file import params_files, read_param_file
from rcl_interfaces.msg import ParameterDescriptor, SetParametersResult

AT_START_ONLY = 'read at start-up only: restart the node to change it'


class ParameterError(ValueError):
    """A parameter that cannot be used (reported in one line at start)."""


def declare_params(node, program):
    """Declare ``program``'s keys on ``node``; return their checked values by key."""
    raw = {}
    for spec in program_params(program):
        desc = ParameterDescriptor(
            description=f'[{spec.unit}] {spec.description}; {spec.expected()}',
            dynamic_typing=True)
        value = node.declare_parameter(spec.name, spec.default, desc).value
        raw[spec.name] = list(value) if isinstance(value, (array.array, tuple)) else value
    try:
        values, _ = validate(raw, program)
    except ValueError as exc:
        raise ParameterError(str(exc)) from None
    # rclpy keeps parameter-file values of undeclared names silently: name those that no
    # program knows (a key of another program is not a mistake in a shared file)
    declared = set(node._parameters)
    for name in sorted(set(getattr(node, '_parameter_overrides', {})) - declared):
        if name not in PARAM_BY_NAME:
            node.get_logger().warning(f'unknown parameter {name!r} ignored')
    # from now on (rclpy calls this for declarations too): every change refused
    node.add_on_set_parameters_callback(lambda params: refuse_changes(params, node.get_logger()))
    return values


def refuse_changes(params, logger=None):
    """
    Refuse a change at run time (`AT_START_ONLY`): the nodes' on-set-parameters callback.

    ``params``: the rclpy Parameters asked for; ``logger``: where the refusal is also said.
    """
    names = ', '.join(p.name for p in params)
    reason = f'{names}: {AT_START_ONLY}'
    if logger is not None:
        logger.warning(f'parameter change refused: {reason}')
    return SetParametersResult(successful=False, reason=reason)


def help_exit(name, program, doc, args):
    """
    Print the usage and the parameters of ``program`` if ``args`` ask for help: 0, else None.

    ``--help`` or ``-h`` anywhere in the command line (rcl would take ``--ros-args --help``
    for an unknown ROS argument, and start the node on a plain ``--help``).
    """
    args = sys.argv[1:] if args is None else list(args)
    if not {'--help', '-h'} & set(args):
        return None
    lines = [f'usage: {name} [--ros-args [--params-file FILE] [-p NAME:=VALUE] '
             '[-r FROM:=TO] ...]\n', doc.strip().split('\n\n')[0] + '\n',
             f'parameters ({len(program_params(program))}; config/*.yaml documents them too):']
    for spec in program_params(program):
        unit = f' [{spec.unit}]' if spec.unit and spec.unit != '-' else ''
        lines.append(f'  {spec.name} = {spec.default!r}{unit}: {spec.description}')
    try:
        print('\n'.join(lines), flush=True)
    except BrokenPipeError:      # `--help | head`: the reader had enough [Python docs, signal]
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
    return 0


def check_params_files(name, args, node_names):
    """
    Check the ``--params-file`` files of ``args``: None, or 2 after one line on stderr.

    rcl takes a file of plain text silently; its values are checked here too.
    """
    args = sys.argv[1:] if args is None else args
    try:
        for path in params_files(args):
            values = read_param_file(path, node_names, strict=True)
            validate({k: v for k, v in values.items() if k in PARAM_BY_NAME})
    except (OSError, ValueError) as exc:
        print(f'{name}: parameter error: {exc}', file=sys.stderr)
        return 2
    return None


def load_nav(path):
    """
    Load ``input.nav_file`` (`ephemeris.load_navigation`), (None, None) for none.

    A file that cannot be read is a `ParameterError`.
    """
    if not path:
        return None, None
    try:
        return load_navigation(path)
    except (OSError, ValueError) as exc:
        raise ParameterError(f'input.nav_file: {exc}') from None
