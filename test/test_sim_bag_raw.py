"""Simulated bags with raw GNSS observations (/gnss/observations, PointCloud2) round trip."""

import functools

from gnss_ins_fusion.apps import cli
from gnss_ins_fusion.core.gnss import obs_table
from gnss_ins_fusion.core.nav.imu_grades import preset
from gnss_ins_fusion.drivers.bag_eval import open_bag
from gnss_ins_fusion.drivers.sim_bag import DEFAULT_TIME_OFFSET, write_bag
from gnss_ins_fusion.msgs import obs_cloud
from gnss_ins_fusion.sim import (car_drive, GnssConfig, RawGnssConfig, simulate_gnss, simulate_imu,
                                 simulate_raw_gnss)
import numpy as np
import pytest

OFFSET = 500.0
TOPIC = '/gnss/observations'
WINDOW = (20.0, 30.0, 4)          # (t0, t1, satellites kept)


def _nav(shared_data):
    return shared_data / 'gsdc2022' / 'brdc1190.21n'


def _ns(t):
    return int(round(t * 1e9))


def _read(path):
    """{topic: [(log time ns, message)]} through rosbags' AnyReader."""
    out = {}
    with open_bag(path) as reader:
        for conn, log_ns, data in reader.messages():
            out.setdefault(conn.topic, []).append((log_ns, reader.deserialize(data,
                                                                              conn.msgtype)))
    return out


def _check_tables(msgs, raw, offset, check_log=True):
    """
    Check the bag's observation-table messages against the simulated epochs.

    One message per epoch, header stamps raw.t + offset, log times arrival_t + offset,
    decoded tables equal raw.tables field by field (NaNs included).
    """
    assert len(msgs) == len(raw) == len(raw.tables)
    for k, (log_ns, msg) in enumerate(msgs):
        assert msg.header.frame_id == 'gnss_link'
        stamp_ns = msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec
        assert stamp_ns == _ns(raw.t[k] + offset)
        if check_log:
            assert log_ns == _ns(raw.arrival_t[k] + offset)
        table, why = obs_cloud.obs_table_from_pointcloud2(msg)
        assert table is not None, why
        want = raw.tables[k]
        assert table.dtype == want.dtype == obs_table.DTYPE
        assert len(table) == len(want)
        for name in obs_table.DTYPE.names:
            np.testing.assert_array_equal(table[name], want[name], err_msg=f'{k}: {name}')


@functools.lru_cache(maxsize=None)
def _sim_60():
    truth = car_drive(duration=60.0, rate=50.0)
    imu = simulate_imu(truth, preset('industrial'), seed=3)
    gnss = simulate_gnss(truth, GnssConfig(rate=1.0, latency=0.1), seed=3)
    return truth, imu, gnss


@functools.lru_cache(maxsize=None)
def _raw_60(nav):
    cfg = RawGnssConfig(nav_file=nav, rate=1.0, latency=0.1, windows=(WINDOW,))
    return simulate_raw_gnss(_sim_60()[0], cfg, seed=5)


@pytest.fixture
def sim_60():
    return _sim_60()


@pytest.fixture
def raw_60(shared_data):
    """60 s of raw observations, 0.1 s latency, the WINDOW visibility window (cached)."""
    return _raw_60(str(_nav(shared_data)))


@pytest.mark.parametrize('storage', ['sqlite3', 'mcap'])
def test_raw_round_trip(tmp_path, sim_60, raw_60, storage):
    truth, imu, gnss = sim_60
    raw = raw_60
    path = tmp_path / f'raw_{storage}'
    counts = write_bag(path, truth, imu, gnss, storage=storage, time_offset=OFFSET,
                       odom_rate=10.0, raw=raw)
    msgs = _read(path)
    assert counts == {k: len(v) for k, v in msgs.items()}
    # the existing topics are still there, the raw topic added
    assert set(msgs) == {'/imu/data', '/gnss/fix', '/gnss/vel', '/ground_truth/odometry',
                         '/ground_truth/fix', TOPIC}
    assert len(msgs['/gnss/fix']) == len(gnss.t)
    assert counts[TOPIC] == len(raw) == 61
    _check_tables(msgs[TOPIC], raw, OFFSET)
    # arrival after the stamp (latency 0.1 s): written at arrival, as the fixes
    assert np.all(raw.arrival_t - raw.t == pytest.approx(0.1))
    # the bag's messages are in log-time order
    with open_bag(path) as reader:
        logs = [log_ns for _, log_ns, _ in reader.messages()]
    assert logs == sorted(logs)
    # the comparison covered NaN fields (no satellite states simulated) and finite ones
    assert np.all(np.isnan(raw.tables[0]['sat_x']))
    assert np.all(np.isfinite(raw.tables[0]['pseudorange']))


def test_raw_canyon_window(tmp_path, sim_60, raw_60):
    truth, imu, _ = sim_60
    raw = raw_60
    path = tmp_path / 'raw_canyon'
    write_bag(path, truth, imu, None, time_offset=OFFSET, raw=raw)
    msgs = _read(path)
    assert '/gnss/fix' not in msgs and '/gnss/vel' not in msgs
    t0, t1, n = WINDOW
    inside = 0
    for k, (_, msg) in enumerate(msgs[TOPIC]):
        table, _ = obs_cloud.obs_table_from_pointcloud2(msg)
        if t0 <= raw.t[k] < t1:
            inside += 1
            assert len(table) == n
        else:
            assert len(table) > n
    assert inside == 10


def test_raw_custom_topic(tmp_path, sim_60, raw_60):
    truth, imu, _ = sim_60
    path = tmp_path / 'raw_topic'
    counts = write_bag(path, truth, imu, None, raw=raw_60, raw_topic='/rx/obs')
    assert counts['/rx/obs'] == len(raw_60) and TOPIC not in counts
    msgs = _read(path)
    _check_tables(msgs['/rx/obs'], raw_60, DEFAULT_TIME_OFFSET)


def _cli_raw(nav, seed, windows):
    truth = car_drive(duration=60.0, rate=50.0)
    return simulate_raw_gnss(truth, RawGnssConfig(nav_file=str(nav), rate=1.0,
                                                  windows=windows), seed=seed + 2000)


def test_cli_raw_only(tmp_path, shared_data, capsys):
    nav = _nav(shared_data)
    out = tmp_path / 'tight_only'
    rc = cli.main(['simulate', '--out', str(out), '--duration', '60', '--rate', '50',
                   '--seed', '4', '--raw', str(nav), '--raw-only', '--canyon', '10', '20', '5',
                   '--canyon', '40', '45', '3'])
    assert rc == 0
    printed = capsys.readouterr().out
    assert f'wrote {out}' in printed and TOPIC in printed and 'raw observations: 61' in printed
    msgs = _read(out)
    assert '/gnss/fix' not in msgs and '/gnss/vel' not in msgs
    assert {'/imu/data', '/ground_truth/odometry', '/ground_truth/fix', TOPIC} == set(msgs)
    raw = _cli_raw(nav, 4, ((10.0, 20.0, 5), (40.0, 45.0, 3)))
    _check_tables(msgs[TOPIC], raw, DEFAULT_TIME_OFFSET)
    n = np.array([len(obs_cloud.obs_table_from_pointcloud2(m)[0]) for _, m in msgs[TOPIC]])
    t = raw.t
    assert np.all(n[(t >= 10.0) & (t < 20.0)] == 5)
    assert np.all(n[(t >= 40.0) & (t < 45.0)] == 3)
    assert np.all(n[(t < 10.0) | ((t >= 20.0) & (t < 40.0)) | (t >= 45.0)] > 5)


def test_cli_raw_with_fixes(tmp_path, shared_data):
    nav = _nav(shared_data)
    out = tmp_path / 'both'
    rc = cli.main(['simulate', '--out', str(out), '--duration', '60', '--rate', '50',
                   '--gnss-rate', '2', '--raw', str(nav), '--storage', 'mcap'])
    assert rc == 0
    msgs = _read(out)
    assert len(msgs['/gnss/fix']) == len(msgs['/gnss/vel']) == len(msgs[TOPIC]) == 121
    truth = car_drive(duration=60.0, rate=50.0)
    raw = simulate_raw_gnss(truth, RawGnssConfig(nav_file=str(nav), rate=2.0), seed=2000)
    _check_tables(msgs[TOPIC], raw, DEFAULT_TIME_OFFSET)
    # the fixes and the observations share the epochs
    fix_ns = [m.header.stamp.sec * 1_000_000_000 + m.header.stamp.nanosec
              for _, m in msgs['/gnss/fix']]
    raw_ns = [m.header.stamp.sec * 1_000_000_000 + m.header.stamp.nanosec
              for _, m in msgs[TOPIC]]
    assert fix_ns == raw_ns


@pytest.mark.parametrize('args', [['--raw-only'], ['--canyon', '1', '2', '3'],
                                  ['--raw', 'no_such.nav']])
def test_cli_raw_errors(tmp_path, args, capsys):
    rc = cli.main(['simulate', '--out', str(tmp_path / 'x'), '--duration', '5', '--rate', '50']
                  + args)
    assert rc == 2
    assert 'error' in capsys.readouterr().err
    assert not (tmp_path / 'x').exists()


def test_cli_canyon_bad_count(tmp_path, shared_data):
    rc = cli.main(['simulate', '--out', str(tmp_path / 'x'), '--duration', '5', '--rate', '50',
                   '--raw', str(_nav(shared_data)), '--canyon', '1', '2', '2.5'])
    assert rc == 2
