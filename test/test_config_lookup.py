"""
`stack` finds its parameter file wherever the package is installed (issue 17, item 5).

A plain colcon install puts the package under install/gnss_ins_fusion/lib/python3.X/
site-packages and config/ under install/gnss_ins_fusion/share/gnss_ins_fusion, not under
sys.prefix: it failed there with "Couldn't parse params file".
"""

import pathlib

from gnss_ins_fusion.apps import cli

SITE = pathlib.Path('lib') / 'python3.11' / 'site-packages' / 'gnss_ins_fusion' / 'apps'
SHARE = pathlib.Path('share') / 'gnss_ins_fusion' / 'config'


def _installed(prefix, marker=False):
    (prefix / SHARE).mkdir(parents=True)
    (prefix / SHARE / 'stack.yaml').write_text('/**:\n  ros__parameters: {}\n')
    if marker:
        index = prefix / 'share' / 'ament_index' / 'resource_index' / 'packages'
        index.mkdir(parents=True)
        (index / 'gnss_ins_fusion').write_text('')
    return prefix / SITE / 'cli.py'


def test_the_source_tree_first():
    got = cli.config_file('stack.yaml')
    assert got == pathlib.Path(__file__).resolve().parents[1] / 'config' / 'stack.yaml'


def test_a_colcon_install_space(tmp_path, monkeypatch):
    monkeypatch.delenv('AMENT_PREFIX_PATH', raising=False)
    prefix = tmp_path / 'install' / 'gnss_ins_fusion'
    module = _installed(prefix)
    assert cli.config_file('stack.yaml', module) == prefix / SHARE / 'stack.yaml'


def test_a_package_of_the_ament_index(tmp_path, monkeypatch):
    other = _installed(tmp_path / 'other', marker=False)          # not a package of the index
    prefix = tmp_path / 'ws' / 'install'
    _installed(prefix, marker=True)
    (other.parents[5] / SHARE / 'stack.yaml').unlink()             # nothing where it runs from
    monkeypatch.setenv('AMENT_PREFIX_PATH', f'{tmp_path / "nowhere"}:{prefix}')
    assert cli.config_file('stack.yaml', other) == prefix / SHARE / 'stack.yaml'


def test_nowhere_names_the_install_place(tmp_path, monkeypatch):
    monkeypatch.delenv('AMENT_PREFIX_PATH', raising=False)
    module = tmp_path / 'pfx' / SITE / 'cli.py'
    assert cli.config_file('stack.yaml', module) == tmp_path / 'pfx' / SHARE / 'stack.yaml'
