"""
A bag whose sensors stamp in GPS time while the recorder's clock runs 18 s behind.

Every stamp is then 18 s ahead of its log time: the default ``input.max_stamp_ahead`` (1 s)
rejects every message, and the replay must say so (counted per topic and reason, rc 3, the
IMU named as well as the GNSS); with ``input.max_stamp_ahead`` above the lead (set in the
YAML the node uses too) the same bag navigates.
"""

import json

from gnss_ins_fusion.apps import cli
from gnss_ins_fusion.core.nav.imu_grades import preset
from gnss_ins_fusion.drivers.sim_bag import sim_records, TOPIC_TYPES, write_records
from gnss_ins_fusion.sim import car_drive, GnssConfig, simulate_gnss, simulate_imu
import pytest

LEAD_NS = 18_000_000_000      # GPS time ahead of UTC in 2026 (18 leap seconds)


@pytest.fixture(scope='module')
def lagging_log_bag(tmp_path_factory):
    truth = car_drive(duration=30.0, rate=100.0)
    imu = simulate_imu(truth, preset('industrial'), seed=5, misalignment=False)
    gnss = simulate_gnss(truth, GnssConfig(rate=1.0), seed=6)
    records = [(log_ns - LEAD_NS, topic, raw)
               for log_ns, topic, raw in sim_records(imu, gnss, truth, 1_800_000_000.0)]
    path = tmp_path_factory.mktemp('bags') / 'gps_time'
    write_records(path, records, TOPIC_TYPES)
    return path


def test_every_message_ahead_of_its_log_time_is_a_reasoned_failure(
        lagging_log_bag, tmp_path, capsys):
    js = tmp_path / 'r.json'
    rc = cli.main(['replay', str(lagging_log_bag), '--out', str(tmp_path / 'out'),
                   '--json', str(js), '--quiet'])
    err = capsys.readouterr()
    assert rc == 3
    report = json.loads(js.read_text())
    rejected = report['rejected_inputs']
    ahead = 'stamp ahead of the receiving clock'
    assert rejected[f'/imu/data: {ahead}'] == 3001, rejected     # every sample, counted
    assert rejected[f'/gnss/fix: {ahead}'] == 31, rejected
    text = err.out + err.err
    assert 'max_stamp_ahead' in text, text
    last = text.strip().splitlines()[-1]
    assert 'never navigated' in last and 'every IMU sample failed' in last, last


def test_a_lead_allowed_by_the_parameter_navigates(lagging_log_bag, tmp_path):
    cfg = tmp_path / 'clock.yaml'
    cfg.write_text('fusion_node:\n  ros__parameters:\n    input.max_stamp_ahead: 30.0\n')
    js = tmp_path / 'r.json'
    rc = cli.main(['replay', str(lagging_log_bag), '--out', str(tmp_path / 'out'),
                   '--config', str(cfg), '--json', str(js), '--quiet'])
    assert rc == 0
    report = json.loads(js.read_text())
    assert not report['rejected_inputs'], report['rejected_inputs']
    acc = report['position_accuracy']
    assert acc['n_epochs'] > 200 and acc['horizontal_rmse_m'] < 2.0, acc
