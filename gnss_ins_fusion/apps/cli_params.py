"""
The command line's parameters: a ``--config`` file and the options that set registry keys.

Every option here is a shortcut for one key of `gnss_ins_fusion.core.params` (its help says
which); an option given overrides the file.  The values are checked where they are used
(`replay`, `monitor_bag`: one line naming key, unit and range).  `check_outputs` checks the
output files (``--json``, ``--plot``) before the work.
"""

import pathlib
import sys


def load_params(path, node_names=('fusion_node',)):
    """
    Read the parameters of a ``--config`` file for ``node_names`` (none without a file).

    A ROS parameter file's ``/**`` and named sections, or a plain nested mapping; keys no
    program knows are left out with a warning each (a key of another program is ignored
    where it does not apply, silently).
    """
    from gnss_ins_fusion.core.params import PARAM_BY_NAME
    from gnss_ins_fusion.msgs.param_file import read_param_file
    params = read_param_file(path, node_names) if path else {}
    unknown = sorted(k for k in params if k not in PARAM_BY_NAME)
    for key in unknown[:MAX_UNKNOWN_LINES]:
        print(f'warning: unknown parameter {key!r} ignored', file=sys.stderr)
    if len(unknown) > MAX_UNKNOWN_LINES:
        print(f'warning: {len(unknown) - MAX_UNKNOWN_LINES} more unknown parameters ignored',
              file=sys.stderr)
    return {k: v for k, v in params.items() if k in PARAM_BY_NAME}


# unknown keys warned about one by one, the rest counted (red-team rt16 N8: a file of 300,000
# unknown keys printed 300,000 lines)
MAX_UNKNOWN_LINES = 20

# command-line shortcuts: (option, registry key, how the option's value becomes the key's)
_SHORTCUTS = {
    '--imu-topic': ('topics.imu', None), '--fix-topic': ('topics.fix', None),
    '--vel-topic': ('topics.vel', None), '--obs-topic': ('topics.observations', None),
    '--odom-topic': ('topics.wheel_odom', None),
    '--imu-mount-rpy': ('input.imu_mount_rpy_deg', list),
    '--output-interval': ('output.publish_rate', lambda s: 1.0 / s if s else 0.0),
    '--systems': ('tight.systems', None),
}


def shortcut(parser, option, text, **kwargs):
    """Add an option that sets a registry key (said so in --help); None when not given."""
    key = _SHORTCUTS[option][0]
    parser.add_argument(option, default=None, help=f'{text}: sets {key} (overrides --config)',
                        **kwargs)


def params_from_args(a, node_names):
    """Return the ``--config`` file's parameters with the options given on top."""
    params = load_params(a.config, node_names)
    for option, (key, convert) in _SHORTCUTS.items():
        value = getattr(a, option[2:].replace('-', '_'), None)
        if value is not None:
            params[key] = convert(value) if convert else value
    if getattr(a, 'odom_topic', None):
        params['input.use_wheel_odom'] = True
    if a.tight:
        params['gnss.mode'] = 'tight'
    if a.nav:
        params['input.nav_file'] = a.nav[0]
    return params


def tight_and_nav(parser):
    """Add the --tight and --nav options (replay, monitor)."""
    parser.add_argument('--tight', action='store_true',
                        help='tightly coupled: the observation tables, not the fixes: sets '
                        'gnss.mode tight')
    parser.add_argument('--nav', action='append', metavar='RINEX_NAV',
                        help='RINEX navigation file for tables without satellite states: sets '
                        'input.nav_file (repeated: further files)')


def check_outputs(a):
    """
    Check that ``--json`` and ``--plot`` can be written, before the work (OSError).

    Neither may be the input bag or lie inside it: a command never destroys what it reads
    (the output bag's own check: `replay_output.TempOutput`).  Nor may they be one file, or
    be (or lie inside) the output bag ``--out`` or its ``OUT.partial``.
    """
    from gnss_ins_fusion.drivers.replay_output import check_not_input, check_writable
    files = [(path, what) for path, what in ((getattr(a, 'json', None), '--json'),
                                             (getattr(a, 'plot', None), '--plot')) if path]
    out = getattr(a, 'out', None)
    bags = [pathlib.Path(out).resolve()] if out else []
    bags += [b.with_name(b.name + '.partial') for b in bags]
    for path, what in files:
        check_not_input(path, getattr(a, 'in_bag', None), f'{what} file')
        where = pathlib.Path(path).resolve()
        if any(where == b or b in where.parents for b in bags):
            raise FileExistsError(f'{what} {path} is the output bag --out {out} or lies '
                                  'inside it: not written')
    if len(files) == 2 and (pathlib.Path(files[0][0]).resolve()
                            == pathlib.Path(files[1][0]).resolve()):
        raise FileExistsError(f'--json and --plot are the same file: {files[0][0]}')
    for path, what in files:
        check_writable(path, f'{what} file')
    if getattr(a, 'plot', None):
        try:
            import matplotlib  # noqa: F401 (only whether it is there)
        except ImportError:
            raise ValueError('--plot needs matplotlib, which is not installed') from None
