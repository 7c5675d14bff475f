"""The fusion node over real DDS, in a private network namespace (ROS2_ON_PYPI.md)."""

import json
import math
import os
import pathlib
import random
import shutil
import subprocess
import sys

import pytest

HERE = pathlib.Path(__file__).resolve().parent


def _netns_available():
    if shutil.which('unshare') is None:
        return False
    r = subprocess.run(['unshare', '-n', 'true'], capture_output=True)
    return r.returncode == 0


pytestmark = pytest.mark.skipif(not _netns_available(),
                                reason='needs unshare -n (a private network namespace)')


def _run(script, *args, timeout=60):
    env = dict(os.environ, ROS_DOMAIN_ID=str(random.randint(1, 200)),
               ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST')
    cmd = 'ip link set lo up && exec "$0" "$@"'
    return subprocess.run(['unshare', '-n', 'bash', '-c', cmd, sys.executable, str(script),
                           *args], capture_output=True, text=True, timeout=timeout, env=env)


def _result(proc):
    lines = [ln for ln in proc.stdout.splitlines() if ln.startswith('RESULT ')]
    assert lines, proc.stdout + proc.stderr
    return json.loads(lines[-1][7:])


def test_node_publishes_odometry_with_frames_and_covariance():
    r = _result(_run(HERE / 'dds' / 'node_check.py', '-p', 'init.heading_deg:=30.0',
                     '-p', 'output.publish_rate:=20.0', '-p', 'output.diagnostics_rate:=20.0'))
    assert r['counters']['starts'] == 1
    # no IMU sample lost between the publisher and the node
    assert r['counters']['imu'] == r['imu_sent']
    assert r['frame_id'] == 'map' and r['child_frame_id'] == 'base_link'
    # static at the start point: within a metre of the datum, heading 30 deg from north is
    # ROS yaw 60 deg (ENU, from east, counter-clockwise)
    assert math.hypot(*r['position'][:2]) < 1.0
    w, x, y, z = r['quat']
    yaw_enu = math.degrees(math.atan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z)))
    assert yaw_enu == pytest.approx(60.0, abs=1.0)
    assert all(v > 0.0 for v in r['pose_cov_diag'])
    assert r['received'] > 50
    assert r['stamp'] > 1000.0                     # header stamps, not arrival times
    # /diagnostics: alignment state, covariance health, counters, input counts and rates,
    # the age of the last fix
    d = r['diag']
    assert d['alignment'] == 'NAVIGATING' and d['covariance'] == 'ok'
    assert int(d['gnss_pos_accepted']) > 10 and int(d['input_imu']) > 100
    assert r['max_rate_imu_hz'] > 50.0 and float(d['gnss_fix_age_s']) < 10.0
    # the node's own processing time per IMU sample
    assert 0.0 < float(d['imu_processing_mean_us']) < 1e4
    # the max is printed to 0.01 ms: it may round below a mean of, say, 91 us
    assert float(d['imu_processing_max_ms']) >= float(d['imu_processing_mean_us']) * 1e-3 - 0.005


def test_node_takes_the_heading_from_the_imu_orientation_with_ahrs_enabled():
    # no heading given and a static industrial IMU (no gyrocompassing, no course): only the
    # driver's orientation can give it
    r = _result(_run(HERE / 'dds' / 'node_check.py', '--orientation',
                     '-p', 'ahrs.enable:=true'))
    assert r['counters']['starts'] == 1 and r['counters']['heading_accepted'] > 100
    w, x, y, z = r['quat']
    yaw_enu = math.degrees(math.atan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z)))
    assert yaw_enu == pytest.approx(60.0, abs=2.0)


def test_node_remapping():
    r = _result(_run(HERE / 'dds' / 'node_check.py', '-p', 'init.heading_deg:=30.0',
                     '-r', 'imu/data:=remapped/imu'))
    assert r['counters']['imu'] == r['imu_sent'] and r['received'] > 50


def test_bad_parameter_is_one_clear_line(tmp_path):
    bad = tmp_path / 'bad.yaml'
    bad.write_text('/**:\n  ros__parameters:\n    imu:\n      grade: bogus\n')
    p = subprocess.run(['unshare', '-n', sys.executable, '-m', 'gnss_ins_fusion.ros.fusion_node',
                        '--ros-args', '--params-file', str(bad)],
                       capture_output=True, text=True, timeout=60)
    assert p.returncode == 2
    assert 'imu.grade' in p.stderr and 'Traceback' not in p.stderr
    p = subprocess.run(['unshare', '-n', sys.executable, '-m', 'gnss_ins_fusion.ros.fusion_node',
                        '--ros-args', '-p', 'filter.max_delay:=fast'],
                       capture_output=True, text=True, timeout=60)
    assert p.returncode == 2 and 'Traceback' not in p.stderr
    p = subprocess.run(['unshare', '-n', sys.executable, '-m', 'gnss_ins_fusion.ros.fusion_node',
                        '--ros-args', '-p', 'input.imu_queue_depth:=0'],
                       capture_output=True, text=True, timeout=60)
    assert p.returncode == 2 and 'input.imu_queue_depth' in p.stderr
    assert 'Traceback' not in p.stderr


def test_node_starts_with_the_documented_parameter_file():
    yaml = HERE.parent / 'config' / 'fusion.yaml'
    from test_bad_files import run_node_until_up
    out = run_node_until_up(['--ros-args', '--params-file', str(yaml)])
    assert 'fusion_node up' in out, out
    # no warning but the state a node with no input is in: up longer on a loaded machine,
    # it says so ('waiting for IMU', after input.imu_timeout; run 3 of five fresh clones)
    warnings = [ln for ln in out.splitlines()
                if 'warn' in ln.lower() and 'waiting for IMU: no Imu message yet' not in ln]
    assert 'Traceback' not in out and not warnings, out


def test_play_publishes_a_bag_with_clock(tmp_path):
    from gnss_ins_fusion.core.nav.imu_grades import preset
    from gnss_ins_fusion.sim import GnssConfig, car_drive, simulate_gnss, simulate_imu
    from gnss_ins_fusion.drivers.sim_bag import write_bag
    truth = car_drive(duration=4.0, rate=50.0)
    bag = tmp_path / 'b'
    write_bag(bag, truth, simulate_imu(truth, preset('industrial'), seed=1),
              simulate_gnss(truth, GnssConfig(rate=5.0), seed=2), odom_rate=10.0)
    r = _result(_run(HERE / 'dds' / 'play_check.py', str(bag)))
    assert r['counts']['/imu/data'] == 201
    assert r['got']['imu'] == 201 and r['got']['fix'] == r['counts']['/gnss/fix']
    assert r['got']['clock'] >= 201
    assert r['got']['last_imu_stamp'] == pytest.approx(1000.0 + 4.0, abs=1e-6)


def test_sim_time_and_a_clock_that_jumps_back(tmp_path):
    """
    Run on sim time with a clock that jumps back.

    use_sim_time:=true with `play` publishing /clock; the bag played twice, so stamps and
    the clock jump back: the node resets once, starts again, and keeps publishing.
    """
    from gnss_ins_fusion.core.nav.imu_grades import preset
    from gnss_ins_fusion.sim import GnssConfig, simulate_gnss, simulate_imu, static
    from gnss_ins_fusion.drivers.sim_bag import write_bag
    heading = 30.0
    truth = static(duration=6.0, rate=100.0, heading=math.radians(heading))
    bag = tmp_path / 'b'
    write_bag(bag, truth, simulate_imu(truth, preset('industrial'), seed=1),
              simulate_gnss(truth, GnssConfig(rate=5.0, sigma_h=0.5, sigma_v=1.0), seed=2))
    r = _result(_run(HERE / 'dds' / 'sim_time_check.py', str(bag), str(heading), timeout=90))
    first, second = r['passes']
    assert r['imu_in'] == r['imu_sent'] == 2 * 601
    assert first['counters']['starts'] == 1 and first['counters'].get('resets', 0) == 0
    # the jump back: one reset, a second start, odometry again
    assert second['counters']['resets'] == 1 and second['counters']['starts'] == 2
    assert second['odom'] > first['odom'] + 100
    # the node's clock is the bag's: diagnostics stamped within the bag's time span
    assert r['diag_stamps'] and all(1000.0 <= t <= 1006.5 for t in r['diag_stamps'])
    assert 1000.0 <= r['sim_time'] <= 1006.5


def test_tight_mode_over_dds(tmp_path, shared_data):
    """
    Run gnss.mode tight over DDS.

    Observation tables (PointCloud2) and a RINEX navigation file; the node starts from the
    tables' own fix, absorbs the receiver clock and publishes an odometry that ends where
    the truth does.
    """
    from gnss_ins_fusion.core.nav import earth
    from gnss_ins_fusion.core.nav.imu_grades import preset
    from gnss_ins_fusion.sim import (RawGnssConfig, car_drive, simulate_imu,
                                     simulate_raw_gnss)
    from gnss_ins_fusion.drivers.sim_bag import write_bag
    nav = shared_data / 'gsdc2022' / 'brdc1190.21n'
    truth = car_drive(duration=40.0, rate=100.0)
    raw = simulate_raw_gnss(truth, RawGnssConfig(nav_file=str(nav), rate=2.0), seed=5)
    bag = tmp_path / 'tight'
    write_bag(bag, truth, simulate_imu(truth, preset('industrial'), seed=4), raw=raw)
    r = _result(_run(HERE / 'dds' / 'tight_check.py', str(bag), str(nav), timeout=120))
    c = r['counters']
    assert r['inputs']['imu'] == r['sent']['/imu/data'] == 4001
    assert r['inputs']['observations'] == r['sent']['/gnss/observations'] == 81
    assert c['starts'] == 1 and c['gnss_raw_clock_starts'] == 1 and c.get('resets', 0) == 0
    assert c['gnss_raw_accepted'] >= 50 and not r['rejected']
    assert int(r['diag']['gnss_raw_accepted']) >= 40
    # the published displacement (ENU, first to last odometry) against the truth's
    assert r['odom'] > 100

    def truth_enu(stamp):
        k = min(range(len(truth.t)), key=lambda i: abs(truth.t[i] + 1000.0 - stamp))
        assert abs(truth.t[k] + 1000.0 - stamp) < 0.02
        return earth.lla_to_enu(truth.lat[k], truth.lon[k], truth.h[k],
                                truth.lat[0], truth.lon[0], truth.h[0])
    moved = truth_enu(r['last_stamp']) - truth_enu(r['first_stamp'])
    got = [r['last_xy'][i] - r['first_xy'][i] for i in (0, 1)]
    assert math.hypot(moved[0], moved[1]) > 50.0
    assert math.hypot(got[0] - moved[0], got[1] - moved[1]) < 5.0


def test_two_nodes_of_one_name_warn_and_say_so():
    # a second fusion_node started by mistake: topics, parameters and /diagnostics collide
    r = _result(_run(HERE / 'dds' / 'twin_check.py'))
    assert r['twins'] == [True, True, False]
    assert [s[0] for s in r['status']] == [1, 1, 0]
    assert r['status'][0][1].startswith(r['reason'])
    assert r['names'] == ['gnss_ins_fusion: fusion_node', 'gnss_ins_fusion: fusion_node_b']
    assert r['after'] is False
