"""ament_pep257 (the ament convention) over the package, its tests and benchmarks."""

import pathlib

from ament_pep257.main import main
import pytest

ROOT = pathlib.Path(__file__).resolve().parents[1]


@pytest.mark.linter
@pytest.mark.pep257
def test_pep257(monkeypatch):
    monkeypatch.chdir(ROOT)
    rc = main(argv=['gnss_ins_fusion', 'test', 'bench', 'setup.py'])
    assert rc == 0, 'Found code style errors / warnings'
