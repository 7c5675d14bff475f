"""The demo runs end to end and writes what it promises (short drive)."""

import json

import pytest

from gnss_ins_fusion import demo
from gnss_ins_fusion.core.imu_grades import PRESETS, preset


def test_demo_short_drive(tmp_path, capsys):
    assert demo.main(['--out', str(tmp_path), '--duration', '90', '--no-bag']) == 0
    text = capsys.readouterr().out
    assert 'Horizontal position RMSE' in text
    m = json.loads((tmp_path / 'metrics.json').read_text())
    assert 0.0 < m['horiz_rmse_m'] < 1.5
    assert (tmp_path / 'trajectory.png').stat().st_size > 10000


def test_grade_presets():
    assert set(PRESETS) >= {'consumer', 'industrial', 'tactical', 'navigation'}
    # grades are ordered: every noise figure shrinks from consumer to navigation
    order = [preset(g) for g in ('consumer', 'industrial', 'tactical', 'navigation')]
    for a, b in zip(order, order[1:]):
        assert b.arw < a.arw and b.gyro_bias_instability < a.gyro_bias_instability
    with pytest.raises(ValueError, match='unknown IMU grade'):
        preset('bogus')
