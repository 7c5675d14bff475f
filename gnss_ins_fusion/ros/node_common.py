"""What both nodes share: the parameter error, ROS defaults, the navigation file, params."""

import math

from gnss_ins_fusion.core.gnss.ephemeris import load_navigation

# node parameters both nodes have, with the same meaning: name: (default, unit, description)
COMMON_NODE_PARAMS = {
    'input.default_fix_sigma_m': ([5.0, 10.0], 'm',
                                  'horizontal, vertical sigma for fixes with unknown covariance'),
    'input.nav_file': ('', 'path', 'RINEX navigation file: satellite orbits and clocks in '
                       'gnss.mode tight when the observation table carries none'),
}


class ParameterError(ValueError):
    """A parameter that cannot be used (reported in one line at start)."""


def ros_default(value):
    """Return the value a ROS parameter is declared with (None becomes NaN: 'unset')."""
    return math.nan if value is None else value


def load_nav(path):
    """
    Load ``input.nav_file`` (`ephemeris.load_navigation`); (None, None) for none.

    A file that cannot be read is a `ParameterError`.
    """
    if not path:
        return None, None
    try:
        return load_navigation(path)
    except (OSError, ValueError) as exc:
        raise ParameterError(f'input.nav_file: {exc}') from None
