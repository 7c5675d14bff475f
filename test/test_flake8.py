"""ament_flake8 over the package, its tests and benchmarks, as `ros2 pkg create` sets it up."""

import os
import pathlib

from ament_flake8.main import main_with_errors
import pytest

ROOT = pathlib.Path(__file__).resolve().parents[1]


@pytest.mark.flake8
@pytest.mark.linter
def test_flake8(monkeypatch):
    monkeypatch.chdir(ROOT)
    rc, errors = main_with_errors(argv=['gnss_ins_fusion', 'test', 'bench', 'setup.py'])
    assert rc == 0, \
        'Found %d code style errors / warnings:\n' % len(errors) + '\n'.join(errors)
    assert os.path.isfile('setup.py')
