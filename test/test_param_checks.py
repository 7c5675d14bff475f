"""
Every kind of bad parameter value is refused at start with one line naming key, unit, range.

The same cases for `replay --config`, the offline `monitor --config`, `fusion_node
--params-file` (over DDS, in a private network namespace), `integrity_monitor` and `stack`:
exit code 2, one line on stderr, no traceback (issue 14, "Done means" 4).
"""

import subprocess
import sys

import pytest
from test_fusion_node import _netns_available

# (case, YAML body under ros__parameters, what the one line must say)
CASES = [
    ('out_of_range', 'filter:\n  max_imu_gap: -1\n',
     ['filter.max_imu_gap=-1', '[0.001, 60]', '(unit: s)']),
    ('wrong_type', 'filter:\n  cov_interval: fast\n',
     ["filter.cov_interval='fast'", 'a number in [0.0001, 1]', '(unit: s)']),
    ('wrong_length', 'input:\n  imu_mount_rpy_deg: [90.0, 0.0]\n',
     ['input.imu_mount_rpy_deg=[90.0, 0.0]', 'a list of 3 finite numbers in [-360, 360]',
      '(unit: deg)']),
    ('nan', 'input:\n  imu_mount_rpy_deg: [.nan, 0.0, 0.0]\n',
     ['input.imu_mount_rpy_deg=[nan, 0.0, 0.0]', 'a list of 3 finite numbers',
      '(unit: deg)']),
    ('zero_rate', 'output:\n  diagnostics_rate: 0.0\n',
     ['output.diagnostics_rate=0.0', '[0.01, 1000]', '(unit: Hz)']),
    ('negative_rate', 'output:\n  publish_rate: -5.0\n',
     ['output.publish_rate=-5.0', '[0, 10000]', '(unit: Hz)']),
    ('unknown_choice', 'imu:\n  grade: bogus\n',
     ["imu.grade='bogus'", "one of ['consumer', 'industrial'", '(unit: -)']),
    ('integer_out_of_range', 'input:\n  imu_queue_depth: 0\n',
     ['input.imu_queue_depth=0', 'a whole number in [1, 100000]', '(unit: messages)']),
    ('null_value', 'output:\n  publish_rate: ~\n',
     ['output.publish_rate=None', '[0, 10000]', '(unit: Hz)']),
    ('bad_topic_name', 'topics:\n  fix: "bad topic!"\n',
     ["topics.fix='bad topic!'", 'must be a ROS topic name']),
    ('datum_out_of_range', 'output:\n  datum_lat_lon_h: [200.0, 500.0, 10.0]\n',
     ['output.datum_lat_lon_h=[200.0, 500.0, 10.0]', '[-90, 90], [-180, 180]',
      '(unit: deg, deg, m)']),
]
FILE_CASES = [
    ('plain_text', 'just some words, not parameters\n', ['not a parameter file']),
    ('yaml_syntax', '/**:\n  ros__parameters:\n    imu: [grade\n', ['YAML syntax error at line']),
    ('empty_file', '', ['empty parameter file']),
    ('comments_only', '# imu:\n#   grade: consumer\n', ['empty parameter file']),
    # the ros__parameters level forgotten; aliases (rcl refuses them): red-team rt16 N8
    ('no_ros_parameters', '/**:\n  imu:\n    grade: consumer\n',
     ['no section with ros__parameters']),
    ('alias', '/**:\n  ros__parameters:\n    imu: &a\n      grade: consumer\n'
     '    mount: *a\n', ['YAML syntax error at line 5', 'alias']),
]


def _file(tmp_path, body, raw=False):
    path = tmp_path / 'p.yaml'
    if raw:
        path.write_text(body)
    else:
        indented = ''.join('    ' + ln + '\n' for ln in body.splitlines())
        path.write_text('/**:\n  ros__parameters:\n' + indented)
    return path


def _one_line(p, words):
    assert p.returncode == 2, (p.returncode, p.stdout, p.stderr)
    assert 'Traceback' not in p.stderr, p.stderr
    lines = [ln for ln in p.stderr.strip().splitlines() if 'parameter' in ln or 'error' in ln]
    assert len(lines) == 1, p.stderr
    for w in words:
        assert w in lines[0], (w, lines[0])


def _cli(*args):
    return subprocess.run([sys.executable, '-m', 'gnss_ins_fusion.apps.cli', *map(str, args)],
                          capture_output=True, text=True, timeout=120)


ALL = [(c, b, w, False) for c, b, w in CASES] + [(c, b, w, True) for c, b, w in FILE_CASES]
NODE_CASES = [c for c in ALL if c[0] != 'integer_out_of_range'] + [
    c for c in ALL if c[0] == 'integer_out_of_range']


@pytest.mark.parametrize('case, body, words, raw', ALL, ids=[c[0] for c in ALL])
def test_replay_refuses_a_bad_value_in_one_line(tmp_path, case, body, words, raw):
    # the check comes before the bag is opened: no bag needed
    p = _cli('replay', tmp_path / 'no_bag', '--config', _file(tmp_path, body, raw), '--quiet')
    _one_line(p, words)


@pytest.mark.parametrize('case, body, words, raw',
                         [c for c in ALL if c[0] not in ('zero_rate', 'negative_rate',
                                                         'integer_out_of_range')],
                         ids=lambda v: v if isinstance(v, str) and '\n' not in v else '')
def test_offline_monitor_refuses_a_bad_value_in_one_line(tmp_path, case, body, words, raw):
    p = _cli('monitor', tmp_path / 'no_bag', '--config', _file(tmp_path, body, raw))
    _one_line(p, words)


def test_cli_shortcut_overrides_the_file_and_is_checked(tmp_path):
    """--imu-mount-rpy over a YAML mount; a flag's bad value is refused the same way."""
    path = _file(tmp_path, 'output:\n  publish_rate: 10.0\n')
    p = _cli('replay', tmp_path / 'no_bag', '--config', path, '--output-interval', '-0.5',
             '--quiet')
    _one_line(p, ['output.publish_rate=-2.0', '[0, 10000]', '(unit: Hz)'])
    p = _cli('replay', tmp_path / 'no_bag', '--config', path, '--output-interval', '0',
             '--quiet')
    assert p.returncode == 2 and 'no such bag' in p.stderr, p.stderr     # valid, no bag
    p = _cli('replay', tmp_path / 'no_bag', '--imu-mount-rpy', 'nan', '0', '0', '--quiet')
    _one_line(p, ['input.imu_mount_rpy_deg=[nan, 0.0, 0.0]', '(unit: deg)'])
    help_text = ' '.join(_cli('replay', '--help').stdout.split())
    assert 'sets input.imu_mount_rpy_deg' in help_text and 'sets topics.fix' in help_text


needs_netns = pytest.mark.skipif(not _netns_available(),
                                 reason='needs unshare -n (a private network namespace)')


def _ros(module, *args):
    return subprocess.run(['unshare', '-n', sys.executable, '-m', module, *map(str, args)],
                          capture_output=True, text=True, timeout=60)


@needs_netns
@pytest.mark.parametrize('case, body, words, raw', NODE_CASES, ids=[c[0] for c in NODE_CASES])
def test_fusion_node_refuses_a_bad_value_in_one_line(tmp_path, case, body, words, raw):
    p = _ros('gnss_ins_fusion.ros.fusion_node', '--ros-args', '--params-file',
             _file(tmp_path, body, raw))
    _one_line(p, words)


@needs_netns
def test_fusion_node_refuses_bad_command_line_values():
    p = _ros('gnss_ins_fusion.ros.fusion_node', '--ros-args', '-p', 'output.publish_rate:=-1')
    _one_line(p, ['output.publish_rate=-1', '[0, 10000]', '(unit: Hz)'])
    p = _ros('gnss_ins_fusion.ros.fusion_node', '--ros-args', '-p',
             'input.default_fix_sigma_m:=[5.0]')
    _one_line(p, ['input.default_fix_sigma_m', 'a list of 2 finite numbers', '(unit: m)'])


@needs_netns
@pytest.mark.parametrize('case, body, words, raw', [
    ('unknown_choice', 'output:\n  excluded_action: drop\n',
     ["output.excluded_action='drop'", "one of ['remove', 'flag']"], False),
    ('zero_rate', 'output:\n  diagnostics_rate: 0\n',
     ['output.diagnostics_rate=0', '[0.01, 1000]', '(unit: Hz)'], False),
    ('nan', 'input:\n  datum_lat_lon_h: [.nan, 10.0, 5.0]\n',
     ['input.datum_lat_lon_h', 'a list of 3 finite numbers'], False),
    FILE_CASES[0][:2] + (FILE_CASES[0][2], True),
], ids=['unknown_choice', 'zero_rate', 'nan', 'plain_text'])
def test_integrity_monitor_refuses_a_bad_value_in_one_line(tmp_path, case, body, words, raw):
    p = _ros('gnss_ins_fusion.ros.integrity_node', '--ros-args', '--params-file',
             _file(tmp_path, body, raw))
    _one_line(p, words)


@needs_netns
@pytest.mark.parametrize('case, body, words, raw',
                         [c for c in ALL if c[0] in ('out_of_range', 'wrong_length', 'nan',
                                                     'zero_rate', 'plain_text',
                                                     'yaml_syntax')],
                         ids=['out_of_range', 'wrong_length', 'nan', 'zero_rate',
                              'plain_text', 'yaml_syntax'])
def test_stack_refuses_a_bad_value_in_one_line(tmp_path, case, body, words, raw):
    p = subprocess.run(['unshare', '-n', sys.executable, '-m', 'gnss_ins_fusion.apps.cli',
                        'stack', '--params-file', str(_file(tmp_path, body, raw))],
                       capture_output=True, text=True, timeout=60)
    _one_line(p, words)


def test_parameter_files_read_numbers_as_rcl_does(tmp_path):
    """Read 5e0 as a number (PyYAML alone reads a float without a dot as a string)."""
    from gnss_ins_fusion.msgs.param_file import read_param_file
    f = _file(tmp_path, 'input:\n  default_fix_sigma_m: [5e0, 1e1]\nimu:\n  arw: 2e-1\n')
    got = read_param_file(f, ('fusion_node',))
    assert got == {'input.default_fix_sigma_m': [5.0, 10.0], 'imu.arw': 0.2}


def test_a_list_mixing_integers_and_decimals_is_one_line_for_every_program(tmp_path):
    """
    Refuse [90.0, 0, 0] in one line (rcl would refuse it in two, no key), replay too.

    One file drives the node, replay and the stack: what rcl refuses, replay refuses (it
    took this list, the node did not: red-team F6).
    """
    from gnss_ins_fusion.msgs.param_file import read_param_file
    f = _file(tmp_path, 'input:\n  imu_mount_rpy_deg: [90.0, 0, 0]\n')
    for strict in (False, True):
        with pytest.raises(ValueError, match=r'input.imu_mount_rpy_deg=\[90.0, 0, 0\].*'
                                             r'\[90.0, 0.0, 0.0\]'):
            read_param_file(f, ('fusion_node',), strict=strict)


@pytest.mark.parametrize('body', ['init:\n  heading_deg: null\n', 'init:\n  heading_deg:\n',
                                  'imu:\n  grade: industrial\n  grade: consumer\n'])
def test_a_key_without_a_value_or_given_twice_is_refused_by_every_program(tmp_path, body):
    """Refuse them: rcl cannot read an empty value; PyYAML took the last of a repeated key."""
    from gnss_ins_fusion.msgs.param_file import read_param_file
    f = _file(tmp_path, body)
    words = 'duplicate key' if 'grade' in body else 'init.heading_deg=None: no value'
    for strict in (False, True):
        with pytest.raises(ValueError, match=words):
            read_param_file(f, ('fusion_node',), strict=strict)


def test_unknown_keys_are_warned_about_twenty_then_counted(tmp_path, capsys):
    """30 unknown keys: 20 warning lines and one count (rt16 N8: 300,000 keys, 300,000 lines)."""
    from gnss_ins_fusion.apps.cli_params import load_params, MAX_UNKNOWN_LINES
    body = ''.join(f'unknown_{k:02d}: 1\n' for k in range(30)) + 'imu:\n  grade: consumer\n'
    params = load_params(_file(tmp_path, body), ('fusion_node',))
    assert params == {'imu.grade': 'consumer'}
    lines = capsys.readouterr().err.splitlines()
    assert len(lines) == MAX_UNKNOWN_LINES + 1 == 21
    assert lines[-1] == 'warning: 10 more unknown parameters ignored'
