"""
Which topics of a bag the replay reads: the configured ones, or the only one of their type.

For the IMU (sensor_msgs/Imu), the GNSS fixes (sensor_msgs/NavSatFix) and the GNSS velocity
(geometry_msgs/TwistWithCovarianceStamped):

* a topic set to anything but its registry default is used as it is; when the bag does not
  have it, that is an error (the CLI's exit code 2) listing the bag's topics of that type;
* a topic left at its default: the default when the bag has it; else the only topic of
  that type in the bag (auto-selected, and said so); several of that type: an error listing
  them and the parameter to set; none: the input is not read (the IMU: an error).

Ground truth (``topics.truth_fix``, NavSatFix: position; ``topics.truth_odometry``,
nav_msgs/Odometry: attitude and velocity) follows the same rules, except that only topics
whose name matches ``replay.truth_match`` (a regular expression, case-insensitive; default
``truth|reference``) are candidates, several candidates are a warning (no truth), and a
topic is never both the GNSS input and the truth.  Wheel odometry (``input.use_wheel_odom``)
and the observation tables (``gnss.mode`` tight) are never auto-selected: a missing one is an
error when configured, a note at its default.

`choose_topics` works on ``{topic: message type}`` alone (no bag needed);
`choose_bag_topics` on a bag.
"""

import dataclasses
import re

from gnss_ins_fusion.core.params import defaults
from gnss_ins_fusion.drivers import bag_errors
from gnss_ins_fusion.drivers.bag_eval import open_bag

IMU_TYPE = 'sensor_msgs/msg/Imu'
FIX_TYPE = 'sensor_msgs/msg/NavSatFix'
VEL_TYPE = 'geometry_msgs/msg/TwistWithCovarianceStamped'
ODOM_TYPE = 'nav_msgs/msg/Odometry'
OBS_TYPE = 'sensor_msgs/msg/PointCloud2'

# role: (registry key, CLI option, message type, what it is)
ROLES = {
    'imu': ('topics.imu', '--imu-topic', IMU_TYPE, 'IMU'),
    'fix': ('topics.fix', '--fix-topic', FIX_TYPE, 'GNSS fix'),
    'vel': ('topics.vel', '--vel-topic', VEL_TYPE, 'GNSS velocity'),
    'obs': ('topics.observations', '--obs-topic', OBS_TYPE, 'GNSS observation'),
    'wheel_odom': ('topics.wheel_odom', '--odom-topic', ODOM_TYPE, 'wheel odometry'),
    'truth_fix': ('topics.truth_fix', None, FIX_TYPE, 'truth position'),
    'truth_odom': ('topics.truth_odometry', None, ODOM_TYPE, 'truth odometry'),
}


def bag_topic(name):
    """Return a topic parameter as a bag topic: relative names from the root, '' unused."""
    return None if not name else name if name.startswith('/') else '/' + name


@dataclasses.dataclass
class TopicChoice:
    """The topics chosen per role (None: not read) and one line per role saying why."""

    topics: dict
    lines: list
    warnings: list


def _set_by(role):
    key, option = ROLES[role][:2]
    return f'{key} ({option})' if option else key


def _choose(role, value, default, bag, taken, auto, match=None):
    """Return (topic or None, line, error or None, warning or None) for one role."""
    key, _, typ, what = ROLES[role]
    wanted = bag_topic(value)
    of_type = sorted(t for t, ty in bag.items() if ty == typ and t not in taken)
    if wanted is None:
        return None, f'{what}: none ({key} is empty)', None, None
    if wanted in bag:
        if bag[wanted] != typ:
            return None, '', (f'{what} topic {wanted!r} ({key}) is a {bag[wanted]}, not a '
                              f'{typ}; {typ} topics in the bag: {of_type}; set '
                              f'{_set_by(role)}'), None
        return wanted, f'{what}: {wanted} ({key})', None, None
    if wanted != bag_topic(default):
        return None, '', (f'no {what} topic {wanted!r} ({key}) in the bag; {typ} topics in '
                          f'the bag: {of_type}; set {_set_by(role)}'), None
    if match is not None:
        of_type = [t for t in of_type if match.search(t)]
    if not auto or not of_type:
        other = (')' if not auto else ', nor another one)' if match is None
                 else f', nor one named like {match.pattern!r})')
        return None, f'{what}: none (no {typ} topic {wanted} in the bag{other}', None, None
    if len(of_type) > 1:
        why = (f'several {typ} topics in the bag: {", ".join(of_type)}; set {_set_by(role)} '
               f'to the one to use')
        if match is not None:                    # truth is optional: a warning, no truth
            return None, f'{what}: none ({why})', None, why
        return None, '', why, None
    return (of_type[0], f'{what}: {of_type[0]} (auto-selected: the only {typ}; {key} '
            f'{wanted} is not in the bag)', None, None)


def choose_topics(bag, params, defaults, truth_match='truth|reference'):
    """
    Choose the topics to read from ``bag`` ({topic: type}); see the module docstring.

    ``params``: the checked replay parameters; ``defaults``: {key: registry default}.
    Returns a `TopicChoice`; raises ValueError, one line, on a missing or ambiguous input.
    """
    match = re.compile(truth_match, re.IGNORECASE) if truth_match else None
    tight = params['gnss.mode'] == 'tight'
    # a truth-named topic is never auto-selected as an input
    truthy = {t for t in bag if match is not None and match.search(t)}
    plan = [('imu', True), ('fix', not tight), ('vel', params['input.use_gnss_velocity']),
            ('obs', tight), ('wheel_odom', params['input.use_wheel_odom']),
            ('truth_fix', True), ('truth_odom', True)]
    topics, lines, warnings, errors = {}, [], [], []
    for role, used in plan:
        key = ROLES[role][0]
        if not used:
            topics[role] = None
            continue
        taken = {t for t in topics.values() if t}
        is_truth = role.startswith('truth_')
        auto = role in ('imu', 'fix', 'vel') or (is_truth and match is not None)
        topic, line, error, warning = _choose(
            role, params[key], defaults[key], bag, taken | (set() if is_truth else truthy),
            auto, match if is_truth else None)
        if error:
            errors.append(error)
        if warning:
            warnings.append(warning)
        topics[role] = topic
        if line:
            lines.append(line)
    if topics['imu'] is None and not errors:
        errors.append(f'no IMU topic {bag_topic(params["topics.imu"])!r} and no other '
                      f'{IMU_TYPE} in the bag; topics in the bag: {sorted(bag)}; set '
                      f'{_set_by("imu")}')
    if errors:
        raise ValueError('; '.join(errors))
    return TopicChoice(topics, lines, warnings)


def choose_bag_topics(in_bag, params):
    """
    Return the `bag_topics.TopicChoice` for ``in_bag`` and the checked ``params``.

    Raises ValueError (one line) on a configured topic the bag does not have, or several
    candidates of one type.
    """
    with bag_errors.reading(in_bag), open_bag(in_bag) as reader:   # one line when damaged
        types = {c.topic: c.msgtype for c in reader.connections}
    pattern = params['replay.truth_match']
    try:
        re.compile(pattern)
    except re.error as exc:
        raise ValueError(f'replay.truth_match={pattern!r}: not a regular expression ({exc})')
    return choose_topics(types, params, defaults(), pattern)
