"""Offline replay: a simulated bag with truth (accuracy), the real Husky bag (end to end)."""

import json
import pathlib
import subprocess
import sys

from gnss_ins_fusion.apps import cli
from gnss_ins_fusion.core.nav.imu_grades import preset
from gnss_ins_fusion.drivers.bag_eval import detect_outages, evaluate_bags
from gnss_ins_fusion.drivers.replay import replay, replay_topics, summary
from gnss_ins_fusion.drivers.sim_bag import write_bag
from gnss_ins_fusion.sim import car_drive, GnssConfig, simulate_gnss, simulate_imu
import numpy as np
import pytest
from rosbags.highlevel import AnyReader
from rosbags.typesys import get_typestore, Stores


@pytest.fixture(scope='module')
def sim_bag(tmp_path_factory):
    path = tmp_path_factory.mktemp('bags') / 'sim'
    truth = car_drive(duration=150.0, rate=100.0)
    imu = simulate_imu(truth, preset('industrial'), seed=3, misalignment=False)
    gnss = simulate_gnss(truth, GnssConfig(rate=1.0, latency=0.15, outages=((100.0, 130.0),)),
                         seed=4)
    write_bag(path, truth, imu, gnss, odom_rate=20.0)
    return path


def test_replay_simulated_bag_accuracy_and_outputs(sim_bag, tmp_path):
    out = tmp_path / 'out'
    res = replay(sim_bag, out, {'imu.grade': 'industrial', 'output.publish_rate': 20.0},
                 eval_start=30.0)
    m = res.metrics
    assert m is not None and m.horiz_rmse_m < 1.0 and 1.0 < m.nees_pos_mean < 6.0
    assert len(m.outage_drift_m) == 1 and m.outage_drift_m[0] < 5.0
    assert res.counters['gnss_pos_accepted'] > 100 and res.counters.get('resets', 0) == 0
    # the output bag holds odometry at 20 Hz, the fused fix and 1 Hz diagnostics
    with AnyReader([out], default_typestore=get_typestore(Stores.ROS2_JAZZY)) as r:
        counts = {c.topic: c.msgcount for c in r.connections}
        odo = next(r.deserialize(raw, c.msgtype) for c, _, raw in r.messages()
                   if c.topic == '/gnss_ins/odometry')
    assert counts['/gnss_ins/odometry'] > 20 * 100 and counts['/diagnostics'] > 100
    assert odo.header.frame_id == 'map' and odo.child_frame_id == 'base_link'
    cov = np.array(odo.pose.covariance).reshape(6, 6)
    assert np.all(np.diag(cov) > 0.0)
    doc = summary(res)
    for key in ('horizontal_rmse_m', 'vertical_rmse_m', 'heading_rmse_deg',
                'outage_max_horizontal_drift_m', 'nees_mean', 'imu_samples_per_second'):
        assert doc[key] is not None, key
    # read back from the output bag alone (as for a recorded live run), the same accuracy
    # and, from the published covariances, the same position NEES
    ev = evaluate_bags(out, sim_bag, eval_start=30.0)
    assert ev.outages == res.outages
    assert ev.metrics.horiz_rmse_m == pytest.approx(m.horiz_rmse_m, rel=0.05)
    assert ev.metrics.heading_rmse_deg == pytest.approx(m.heading_rmse_deg, rel=0.1)
    assert ev.metrics.nees_pos_mean == pytest.approx(m.nees_pos_mean, rel=0.1)
    assert ev.metrics_outside_outages.horiz_rmse_m < ev.metrics.horiz_rmse_m
    # the wrong truth: an output bag (no truth topic; rosbags read every connection for none,
    # its /diagnostics taken for fixes), a file that is no bag: one clear error (rt16 N13)
    with pytest.raises(ValueError, match='no ground truth'):
        evaluate_bags(out, out)
    (tmp_path / 'text').write_text('not a bag\n')
    with pytest.raises(ValueError, match='cannot read the bag .*text'):
        evaluate_bags(out, tmp_path / 'text')


def _bag_messages(path):
    with AnyReader([path]) as r:
        return [(c.topic, t, bytes(raw)) for c, t, raw in r.messages()]


def test_helper_process_and_single_process_give_the_same_replay(sim_bag, tmp_path):
    """
    Give the same replay with the helper process as in one process.

    Reading, and writing the output bag, in a helper process (the default on two cores)
    changes nothing but speed: the same solution, and the same output bag byte for byte.
    """
    a = replay(sim_bag, tmp_path / 'a', {'imu.grade': 'industrial'}, helper=True)
    b = replay(sim_bag, tmp_path / 'b', {'imu.grade': 'industrial'}, helper=False)
    assert a.counters == b.counters and a.rejected_inputs == b.rejected_inputs
    for key in ('t', 'lat', 'lon', 'h', 'vel_ned', 'quat_nb', 'P'):
        np.testing.assert_array_equal(a.solution[key], b.solution[key])
    assert a.metrics.horiz_rmse_m == b.metrics.horiz_rmse_m
    assert a.messages_written == b.messages_written
    assert a.messages_written['/gnss_ins/odometry'] > 10_000
    assert _bag_messages(tmp_path / 'a') == _bag_messages(tmp_path / 'b')
    # an output bag that cannot be created is an error in both, not a hang
    (tmp_path / 'a_file').write_text('')
    for helper in (True, False):
        with pytest.raises((ValueError, OSError), match='Not a directory'):
            replay(sim_bag, tmp_path / 'a_file' / 'out', {}, helper=helper)
    with pytest.raises(ValueError, match='no IMU topic'):
        replay(sim_bag, None, {'topics.imu': '/nope'}, helper=True)


def test_batched_bag_writes_equal_per_message_writes(tmp_path):
    """
    Write the same bag in one batch as one message at a time.

    `_BagWriter.write_many` (one sqlite executemany) gives the bag that one
    `Writer.write` per message gives: the same messages, stamps, counts and time range.
    """
    from gnss_ins_fusion.drivers import bag_output
    stamps = [1_000_000_000 + k for k in range(50)]
    datas = [bytes([k]) * 8 for k in range(50)]

    def write(path, batched):
        w = bag_output._BagWriter(path, replay_topics())
        w.write('/gnss_ins/fix', 5.0, b'fix')
        if batched:
            w.write_many('/gnss_ins/odometry', stamps, datas)
            w.write_many('/gnss_ins/odometry', [], [])
        else:
            for ns, data in zip(stamps, datas):
                w.write('/gnss_ins/odometry', ns * 1e-9, data)
        counts = w.close()
        with AnyReader([path]) as r:
            msgs = [(c.topic, t, bytes(raw)) for c, t, raw in r.messages()]
            meta = (r.start_time, r.end_time, r.message_count)
        return counts, msgs, meta

    a = write(tmp_path / 'batched', True)
    b = write(tmp_path / 'single', False)
    assert a == b
    assert a[0] == {'/gnss_ins/fix': 1, '/gnss_ins/odometry': 50}
    assert a[2] == (1_000_000_000, 5_000_000_000 + 1, 51)


def test_cli_replay_and_errors(sim_bag, tmp_path, capsys):
    js = tmp_path / 'm.json'
    assert cli.main(['replay', str(sim_bag), '--json', str(js), '--quiet']) == 0
    assert 'Horizontal position RMSE' in capsys.readouterr().out
    assert json.loads(js.read_text())['horizontal_rmse_m'] < 2.0     # outage included
    assert cli.main(['replay', str(tmp_path / 'missing')]) == 2
    assert 'no such bag' in capsys.readouterr().err
    assert cli.main(['replay', str(sim_bag), '--imu-topic', '/nope', '--quiet']) == 2
    assert 'no IMU topic' in capsys.readouterr().err
    (tmp_path / 'a_file').write_text('')
    assert cli.main(['replay', str(sim_bag), '--out', str(tmp_path / 'a_file' / 'o'),
                     '--quiet']) == 2
    assert 'Not a directory' in capsys.readouterr().err


def test_detect_outages():
    t = np.r_[np.arange(0, 10, 1.0), np.arange(40, 50, 1.0)]
    assert detect_outages(t) == ((9.0, 40.0),)
    assert detect_outages(np.arange(0, 10, 1.0)) == ()


def test_husky_bag_replays_end_to_end(shared_data, tmp_path):
    """
    Replay the real Husky ROS 1 bag end to end with its YAML file alone.

    The real ROS 1 bag (Clearpath Husky, low-cost IMU mounted y-up, SBAS fixes) replays
    with config/husky_test1.yaml alone (its mount and topics, no other option): no reset, no
    fix rejected, a continuous trajectory of the 488 m driven (issue 14: 3,521 m when the
    mount written in the YAML was ignored).
    """
    bag = shared_data / 'rosbag1' / 'test1.bag'
    params = cli.load_params(pathlib.Path(__file__).parent.parent / 'config' /
                             'husky_test1.yaml')
    res = replay(bag, tmp_path / 'out', params)
    doc = summary(res)
    assert res.counters['imu'] > 11000 and res.counters['gnss_pos_accepted'] > 900
    assert res.counters.get('resets', 0) == 0 and 'gnss_pos_rejected' not in res.counters
    assert doc['largest_output_step_m'] < 5.0          # no jump between 0.1 s outputs
    assert doc['distance_travelled_m'] == pytest.approx(488.0, abs=5.0)
    # the CLI: the same file, no warning, the same distance
    p = subprocess.run([sys.executable, '-m', 'gnss_ins_fusion.apps.cli', 'replay', str(bag),
                        '--config', str(pathlib.Path(__file__).parent.parent / 'config' /
                                        'husky_test1.yaml'), '--quiet'],
                       capture_output=True, text=True, timeout=300)
    assert p.returncode == 0 and 'warning' not in p.stderr, p.stderr
    assert f"distance travelled {doc['distance_travelled_m']:.1f} m" in p.stdout


def test_husky_bag_with_wheel_odometry(shared_data, tmp_path):
    """
    Replay the Husky bag with its wheel odometry as well, with no reset and no jump.

    The same bag with the Husky's wheel odometry as well: its speed is used (the skid-steer
    settings of config/husky_test1.yaml), with no reset and no jump.
    """
    bag = shared_data / 'rosbag1' / 'test1.bag'
    params = cli.load_params(pathlib.Path(__file__).parent.parent / 'config' /
                             'husky_test1.yaml')
    res = replay(bag, None, {**params, 'input.use_wheel_odom': True})
    doc = summary(res)
    assert res.counters['odom_accepted'] > 3500 and res.counters['gnss_pos_accepted'] > 900
    assert res.counters.get('resets', 0) == 0
    assert doc['largest_output_step_m'] < 5.0


def test_tight_replay_of_a_raw_bag(shared_data, tmp_path):
    """
    Replay a simulated bag of observation tables only, tightly coupled.

    replay --tight over a simulated bag with observation tables only (no fixes), orbits
    from the RINEX navigation file, an urban-canyon window of 3 satellites.
    """
    nav = str(shared_data / 'gsdc2022' / 'brdc1190.21n')
    bag = tmp_path / 'raw'
    assert cli.main(['simulate', '--out', str(bag), '--duration', '150', '--raw', nav,
                     '--raw-only', '--canyon', '80', '120', '3']) == 0
    res = replay(bag, tmp_path / 'out', {'gnss.mode': 'tight',
                                         'tight.iono_model_error': 0.2}, nav_files=[nav],
                 eval_start=30.0)
    c = res.counters
    assert c['starts'] == 1 and c['gnss_raw_clock_starts'] == 1 and c.get('resets', 0) == 0
    assert c['gnss_raw_accepted'] > 100 and 'gnss_pos_accepted' not in c
    assert res.metrics.horiz_rmse_m < 3.0 and res.metrics.nees_pos_mean < 9.35
    # without the navigation file the tables have no satellites: nothing to start from
    none = replay(bag, None, {'gnss.mode': 'tight'})
    assert none.counters.get('starts', 0) == 0 and none.counters['gnss_raw_invalid'] == 151


def test_husky_bag_with_no_option_says_what_it_did(shared_data, tmp_path, capsys):
    """
    Replay the Husky bag with no option at all: it says which topics it used and the outcome.

    Its fixes are on /fix (not the default gnss/fix): the only NavSatFix, auto-selected.  It
    either navigates with a continuous track (issue 15, done-mean 5) or exits 3 with the
    engine's reason, never 0 with nothing written.
    """
    out, js = tmp_path / 'out', tmp_path / 'r.json'
    code = cli.main(['replay', str(shared_data / 'rosbag1' / 'test1.bag'), '--out', str(out),
                     '--json', str(js), '--quiet'])
    cap = capsys.readouterr()
    assert 'topic IMU: /imu/data (topics.imu)' in cap.out
    assert 'topic GNSS fix: /fix (auto-selected: the only sensor_msgs/msg/NavSatFix' in cap.out
    doc = json.loads(js.read_text())
    assert doc['topics'] == {'imu': '/imu/data', 'fix': '/fix'}
    assert doc['messages_read_per_topic'] == {'/imu/data': 11865, '/fix': 989}
    assert doc['messages_written']['/diagnostics'] > 300        # in every state
    if code == 0:
        assert doc['never_navigated'] is None and doc['largest_output_step_m'] < 5.0
        assert doc['messages_written']['/gnss_ins/odometry'] > 10000
    else:
        assert code == cli.EXIT_NEVER_NAVIGATED
        assert 'gnss-ins-fusion replay: never navigated: ' in cap.err
        assert doc['never_navigated'] in cap.err and '/gnss_ins/odometry' not in \
            doc['messages_written']
        assert doc['received_while_aligning']['gnss_pos'] == 989
