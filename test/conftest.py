"""Test configuration: make the shared helpers importable, and the shared-data rule."""

import os
import pathlib
import sys

import pytest

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parent))

SHARED_DATA = pathlib.Path(__file__).resolve().parent.parent.parent / 'shared' / 'data'


@pytest.fixture
def shared_data():
    """Path of ../shared/data: skip when absent, fail when GNSS_INS_REQUIRE_SHARED_DATA=1."""
    if not SHARED_DATA.is_dir():
        if os.environ.get('GNSS_INS_REQUIRE_SHARED_DATA') == '1':
            pytest.fail(f'shared data required but missing: {SHARED_DATA}')
        pytest.skip(f'shared data not found at {SHARED_DATA}')
    return SHARED_DATA


@pytest.fixture(scope='module')
def fuzz_dir(tmp_path_factory):
    """Make a directory for the files one fuzz example writes (each overwrites its file)."""
    return tmp_path_factory.mktemp('fuzz')
