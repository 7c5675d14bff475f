"""``--help`` of every executable: usage and parameters, exit code 0, no node started."""

from gnss_ins_fusion.apps import cli
from gnss_ins_fusion.core.params import program_params
from gnss_ins_fusion.ros import fusion_node, integrity_node
import pytest


@pytest.mark.parametrize('args', [['--help'], ['-h'], ['--ros-args', '--help'],
                                  ['--ros-args', '-p', 'imu.grade:=tactical', '--help']])
@pytest.mark.parametrize('node, program', [(fusion_node, 'fusion_node'),
                                           (integrity_node, 'integrity_monitor')])
def test_node_help_prints_usage_and_parameters_and_starts_nothing(node, program, args, capsys):
    """Print the usage and every parameter of the node, exit 0 (rclpy is never initialised)."""
    assert node.main(args) == 0
    out = capsys.readouterr().out
    assert out.startswith(f'usage: {program} ')
    for spec in program_params(program):
        assert f'  {spec.name} = ' in out, spec.name
    import rclpy
    assert not rclpy.ok()          # no context: the node did not start


@pytest.mark.parametrize('command', [['replay'], ['play'], ['simulate'], ['evaluate'],
                                     ['convert'], ['convert', 'rinex'], ['convert', 'gsdc'],
                                     ['stack'], ['monitor'], ['allan'], []])
def test_every_subcommand_has_help(command, capsys):
    with pytest.raises(SystemExit) as e:
        cli.main([*command, '--help'])
    assert e.value.code == 0
    assert 'usage: gnss-ins-fusion' in capsys.readouterr().out


def test_stack_help_after_ros_args_is_help_not_an_error(capsys):
    """``stack --ros-args --help`` gives the stack's usage, as ``stack --help`` does."""
    with pytest.raises(SystemExit) as e:
        cli.main(['stack', '--ros-args', '--help'])
    assert e.value.code == 0
    assert 'usage: gnss-ins-fusion stack' in capsys.readouterr().out


def test_demo_help(capsys):
    with pytest.raises(SystemExit) as e:
        cli.main(['demo', '--help'])
    assert e.value.code == 0
    assert 'usage' in capsys.readouterr().out


@pytest.mark.parametrize('module', ['gnss_ins_fusion.ros.fusion_node',
                                    'gnss_ins_fusion.ros.integrity_node'])
def test_help_into_a_closed_pipe_ends_quietly(module):
    """``fusion_node --help | head -1``: exit 0, no BrokenPipeError (red-team rt16 N7)."""
    import subprocess
    import sys
    p = subprocess.Popen([sys.executable, '-m', module, '--help'], stdout=subprocess.PIPE,
                         stderr=subprocess.PIPE)
    p.stdout.close()                       # the reader is gone before the first line
    err = p.stderr.read().decode()
    assert p.wait(timeout=60) == 0 and 'Traceback' not in err, err
