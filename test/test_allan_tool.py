"""
`gnss-ins-fusion allan` end to end.

Simulated static bags and CSV files of a known IMU, a recording that moves, bad input,
and the real Husky bag's IMU.
"""

import json
import math
import subprocess
import sys

from gnss_ins_fusion.apps import allan_report, allan_tool
from gnss_ins_fusion.core.nav.imu_grades import preset
from gnss_ins_fusion.drivers.allan_input import ImuSource, InputError
from gnss_ins_fusion.drivers.static_bag import write_static
from gnss_ins_fusion.msgs import cdr
import numpy as np
import pytest

HUSKY = 'rosbag1/test1.bag'


@pytest.fixture(scope='module')
def industrial_bag(tmp_path_factory):
    """30 min of the industrial preset at 100 Hz (flicker bias)."""
    bag = tmp_path_factory.mktemp('allan') / 'static'
    write_static(bag, preset('industrial'), 1800.0, 100.0, seed=3)
    return bag


def test_static_writer_bytes_are_the_imu_messages_rosbags_reads(industrial_bag):
    from rosbags.highlevel import AnyReader
    with AnyReader([industrial_bag]) as reader:
        conn, _, raw = next(iter(reader.messages()))
        msg = reader.deserialize(raw, conn.msgtype)
    sec, nsec, values = cdr.decode_imu(raw)
    assert (sec, nsec) == (msg.header.stamp.sec, msg.header.stamp.nanosec) == (1000, 0)
    assert msg.header.frame_id == 'imu_link' and msg.orientation_covariance[0] == -1.0
    w, a = msg.angular_velocity, msg.linear_acceleration
    assert values[13:16] == (w.x, w.y, w.z) and values[25:28] == (a.x, a.y, a.z)
    # FLU at rest and level: +g up on z
    assert a.z == pytest.approx(9.80, abs=0.05)
    assert msg.angular_velocity_covariance[0] > 0.0


def test_recovers_the_simulated_industrial_imu(industrial_bag):
    rep = allan_tool.analyse(industrial_bag)
    spec = preset('industrial')
    assert rep.result.n_samples == 180000 and rep.rate == pytest.approx(100.0)
    assert not rep.static.moving.any() and rep.gaps == 0
    s = allan_report.summary(rep)
    for f in s['gyro']:
        assert f['random_walk'] == pytest.approx(spec.arw, rel=0.05)
        assert f['bias_instability'] == pytest.approx(spec.gyro_bias_instability, rel=0.5)
        assert f['random_walk_tau'][0] <= 1.0 <= f['random_walk_tau'][1]
    for f in s['accel']:
        assert f['random_walk'] == pytest.approx(spec.vrw, rel=0.05)
        assert f['bias_instability'] == pytest.approx(spec.accel_bias_instability, rel=0.5)
    cfg = s['config']
    assert cfg['imu.arw'] == max(f['random_walk'] for f in s['gyro'])
    # the fitted Gauss-Markov of the axis with the largest sigma, its hump no earlier than
    # the longest analysed tau
    i = int(np.argmax([f['gm_sigma'] for f in s['gyro']]))
    assert cfg['imu.gyro_bias_instability'] == s['gyro'][i]['gm_sigma']
    assert cfg['imu.gyro_bias_corr_time'] == s['gyro'][i]['gm_corr_time']
    t_hi = s['gyro'][i]['bias_instability_tau'][1]
    assert cfg['imu.gyro_bias_corr_time'] >= t_hi / 1.8926 * (1.0 - 1e-9)


def test_cli_writes_a_report_whose_yaml_the_filter_accepts(industrial_bag, tmp_path):
    from gnss_ins_fusion.apps.cli import load_params
    from gnss_ins_fusion.core import config
    from gnss_ins_fusion.core import params as registry
    out = tmp_path / 'rep'
    proc = subprocess.run([sys.executable, '-m', 'gnss_ins_fusion.apps.cli', 'allan',
                           str(industrial_bag), '--out', str(out)],
                          capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr
    assert 'deg/sqrt(h)' in proc.stdout and 'm/s/sqrt(h)' in proc.stdout
    for name in ('report.txt', 'fusion_imu.yaml', 'allan.csv', 'allan.json',
                 'allan_gyro.png', 'allan_accel.png'):
        assert (out / name).stat().st_size > 0
    params = load_params(out / 'fusion_imu.yaml')
    assert set(params) == {'imu.arw', 'imu.vrw', 'imu.gyro_bias_instability',
                           'imu.gyro_bias_corr_time', 'imu.accel_bias_instability',
                           'imu.accel_bias_corr_time'}
    _, unknown = registry.validate(params)
    assert not unknown
    cfg = config.engine_config({'imu.grade': 'consumer', **params})
    assert cfg is not None
    summary = json.loads((out / 'allan.json').read_text())
    assert summary['config']['imu.arw'] == pytest.approx(params['imu.arw'], rel=1e-3)
    curve = np.loadtxt(out / 'allan.csv', delimiter=',', skiprows=1)
    assert curve.shape[1] == 9 and np.all(np.diff(curve[:, 0]) > 0)


def test_csv_input_gives_the_bag_result(industrial_bag, tmp_path):
    csv = tmp_path / 'static.csv'
    write_static(csv, preset('industrial'), 1800.0, 100.0, seed=3)
    a = allan_tool.analyse(industrial_bag)
    b = allan_tool.analyse(csv)
    assert a.result.n_samples == b.result.n_samples
    # the CSV keeps 10 significant digits
    np.testing.assert_allclose(a.result.adev, b.result.adev, rtol=1e-6)


def test_short_recording_warns_for_the_bias_instability(tmp_path):
    bag = tmp_path / 'short'
    write_static(bag, preset('tactical'), 120.0, 100.0, seed=4)
    rep = allan_tool.analyse(bag)
    assert any('too short for the bias instability' in w for w in rep.warnings)
    text = allan_report.yaml_snippet(rep, 'test')
    assert 'upper bound' in text


def test_motion_is_detected_and_only_static_stretches_analysed(tmp_path):
    """
    Detect the motion and analyse only the static stretches.

    Static 300 s, then 60 s of vibration and turning, then static 300 s: a warning, two
    stretches, and the random walk still recovered.
    """
    from gnss_ins_fusion.sim.static_imu import StaticImu
    spec = preset('industrial')
    t, gyro, accel = StaticImu(spec, 100.0, seed=5).record(660.0)
    moving = (t >= 300.0) & (t < 360.0)
    rng = np.random.default_rng(6)
    gyro[moving] += 0.2 * rng.standard_normal((moving.sum(), 3)) + [0.0, 0.0, 0.3]
    accel[moving] += 1.0 * rng.standard_normal((moving.sum(), 3))
    csv = tmp_path / 'moving.csv'
    with open(csv, 'w') as f:
        f.write('t,gx,gy,gz,ax,ay,az\n')
        np.savetxt(f, np.column_stack((t, gyro, accel)), delimiter=',', fmt='%.10g')
    rep = allan_tool.analyse(csv)
    assert any(w.startswith('not static: motion detected') for w in rep.warnings)
    assert len(rep.static.stretches) == 2 and rep.result.segments == 2
    (a0, a1), (b0, b1) = rep.static.stretches
    assert a0 == 0.0 and 297.0 <= a1 < 300.0 and 360.0 <= b0 <= 362.0 and b1 > 659.0
    arw = allan_report.summary(rep)['gyro'][0]['random_walk']
    assert arw == pytest.approx(spec.arw, rel=0.05)
    # the same data read as one static piece would be ruined by the motion
    assert rep.result.n_samples < 0.93 * len(t)


def test_bad_rows_gaps_and_stamps_are_counted(tmp_path):
    from gnss_ins_fusion.sim.static_imu import StaticImu
    t, gyro, accel = StaticImu(preset('consumer'), 50.0, seed=7).record(200.0)
    rows = [f'{a:.6f},' + ','.join(f'{v:.9e}' for v in (*g, *c))
            for a, g, c in zip(t, gyro, accel)]
    rows[100] = 'garbage,row'
    rows[200] = rows[200].replace(rows[200].split(',')[2], 'nan', 1)
    rows[300] = rows[299]                     # a repeated stamp
    del rows[5000:5100]                       # a 2 s gap
    csv = tmp_path / 'bad.csv'
    csv.write_text('t,gx,gy,gz,ax,ay,az\n' + '\n'.join(rows) + '\n')
    rep = allan_tool.analyse(csv)
    assert rep.dropped == {'CSV row that does not parse': 1, 'non-finite value': 1,
                           'stamp not after the last one': 1}
    # the three dropped rows are single lost samples: bridged and counted; the 2 s deletion
    # is a gap that no cluster spans
    assert rep.missing == 3 and rep.gaps == 1 and rep.result.segments == 2
    assert rep.result.n_samples == 10000 - 100 - 3
    assert any('samples dropped' in w and 'line 102' in w for w in rep.warnings)
    assert any('1 gaps' in w for w in rep.warnings)
    assert any('3 samples missing' in w for w in rep.warnings)


def _csv_text(t, gyro, accel, fmt='{:.6f}'):
    return [fmt.format(a) + ',' + ','.join(f'{v:.9e}' for v in (*g, *c))
            for a, g, c in zip(t, gyro, accel)]


def test_lost_messages_and_stamp_jitter_do_not_cut_the_recording(tmp_path):
    """
    Keep the recording whole through lost messages and stamp jitter.

    0.5 % of the messages lost at random and +-30 % stamp jitter: one segment, and the
    same figures as the clean recording.
    """
    from gnss_ins_fusion.sim.static_imu import StaticImu
    spec = preset('industrial')
    t, gyro, accel = StaticImu(spec, 100.0, seed=8).record(1800.0)
    rng = np.random.default_rng(9)
    keep = rng.random(len(t)) > 0.005
    jitter = t + rng.uniform(-0.003, 0.003, len(t))
    csv = tmp_path / 'rough.csv'
    csv.write_text('t,gx,gy,gz,ax,ay,az\n' + '\n'.join(
        _csv_text(jitter[keep], gyro[keep], accel[keep])) + '\n')
    rep = allan_tool.analyse(csv)
    assert rep.gaps == 0 and rep.result.segments == 1
    # counted from the spans: the interval, estimated from jittered stamps, limits it
    assert rep.missing == pytest.approx((~keep).sum(), rel=0.25)
    s = allan_report.summary(rep)
    for f in s['gyro']:
        assert f['random_walk'] == pytest.approx(spec.arw, rel=0.05)
        assert f['bias_instability'] == pytest.approx(spec.gyro_bias_instability, rel=0.5)
    # a correlation time of minutes (the hump at the longest tau), not seconds
    assert s['config']['imu.gyro_bias_corr_time'] > 100.0


def test_csv_with_bom_quotes_text_column_and_trailing_commas(tmp_path):
    from gnss_ins_fusion.sim.static_imu import StaticImu
    t, gyro, accel = StaticImu(preset('consumer'), 50.0, seed=10).record(100.0)
    rows = [f'imu_link,{r},' for r in _csv_text(t, gyro, accel)]
    csv = tmp_path / 'excel.csv'
    csv.write_bytes(b'\xef\xbb\xbf' + ('"frame","t","gx","gy","gz","ax","ay","az",\r\n'
                                       + '\r\n'.join(rows)).encode())
    rep = allan_tool.analyse(csv)
    assert rep.result.n_samples == len(t) and not rep.dropped


def test_a_constant_channel_is_reported_and_the_others_analysed(tmp_path):
    from gnss_ins_fusion.sim.static_imu import StaticImu
    t, gyro, accel = StaticImu(preset('consumer'), 100.0, seed=11).record(600.0)
    gyro[:, 2] = 0.0                          # a driver that fills a missing axis with 0
    csv = tmp_path / 'flat.csv'
    csv.write_text('t,gx,gy,gz,ax,ay,az\n' + '\n'.join(_csv_text(t, gyro, accel)) + '\n')
    rep = allan_tool.analyse(csv)
    assert any('gyro z: no noise' in w for w in rep.warnings)
    assert rep.fits['gyro'][0].white.found and not rep.fits['gyro'][2].white.found
    assert all(f.white.found for f in rep.fits['accel'])


def test_a_lone_corrupt_stamp_drops_one_sample_not_the_rest(tmp_path):
    from gnss_ins_fusion.sim.static_imu import StaticImu
    t, gyro, accel = StaticImu(preset('consumer'), 50.0, seed=12).record(100.0)
    t = t + 1000.0
    t[3] = 1e9
    csv = tmp_path / 'spike.csv'
    csv.write_text('t,gx,gy,gz,ax,ay,az\n' + '\n'.join(_csv_text(t, gyro, accel)) + '\n')
    rep = allan_tool.analyse(csv)
    assert rep.dropped == {'lone stamp ahead of the stream': 1}
    assert rep.result.n_samples == len(t) - 1 and rep.missing == 1


def test_zero_stamps_in_a_bag_say_so(tmp_path):
    from rosbags.rosbag2 import Writer
    from rosbags.typesys import Stores, get_typestore
    from gnss_ins_fusion.drivers.static_bag import _template, encode_chunk
    ts = get_typestore(Stores.ROS2_JAZZY)
    bag = tmp_path / 'zero'
    buf = encode_chunk(_template(preset('consumer'), 0.01), np.zeros(500, np.int64),
                       np.zeros((500, 3)), np.zeros((500, 3)))
    with Writer(bag, version=9) as w:
        conn = w.add_connection('/imu/data', 'sensor_msgs/msg/Imu', typestore=ts)
        for k in range(500):
            w.write(conn, 10_000_000 * (k + 1), buf[k].tobytes())
    with pytest.raises(InputError, match='500 zero stamp.*header stamps set'):
        allan_tool.analyse(bag)


def test_unusable_inputs_exit_2_with_one_line(tmp_path, industrial_bag):
    (tmp_path / 'no_header.csv').write_text('1,2,3\n4,5,6\n')
    for args in (['allan', str(tmp_path / 'missing')],
                 ['allan', str(tmp_path / 'no_header.csv')]):
        proc = subprocess.run([sys.executable, '-m', 'gnss_ins_fusion.apps.cli', *args],
                              capture_output=True, text=True, timeout=60)
        assert proc.returncode == 2
        assert proc.stderr.startswith('error: ') and len(proc.stderr.splitlines()) == 1
    with pytest.raises(InputError, match='no such file'):
        ImuSource(tmp_path / 'missing.bag')
    with pytest.raises(InputError, match="no sensor_msgs/Imu topic '/imu/other'"):
        ImuSource(industrial_bag, '/imu/other')


def test_husky_bag_static_stretch_is_found_and_called_too_short(shared_data):
    """
    Find the real Husky bag's static stretch and call it too short.

    The real Husky bag drives nearly all its 395 s: the tool finds its one stop, analyses
    it, and says the stretch is too short for a bias instability.
    """
    rep = allan_tool.analyse(shared_data / HUSKY, '/imu/data')
    assert rep.rate == pytest.approx(30.0, rel=0.01)
    assert rep.static.moving.sum() > 0.9 * len(rep.static.moving)
    assert len(rep.static.stretches) >= 1 and rep.static.static_time < 30.0
    assert any(w.startswith('not static: motion detected') for w in rep.warnings)
    assert any('too short for the bias instability' in w for w in rep.warnings)
    # the random walk is still read off the short stretch, at tau below a second or so
    arw = [f.white.value for f in rep.fits['gyro']]
    assert sum(math.isfinite(v) for v in arw) >= 2
