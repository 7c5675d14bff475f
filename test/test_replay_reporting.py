"""
Replay on bags it was not configured for: topics auto-selected, runs that never navigate.

Bags from the simulator (a 40 s car drive that stands still for its first 10 s), copied
with their topics renamed or left out: the replay chooses the IMU, fix and velocity topics
it finds, says so, reports position accuracy against a NavSatFix-only truth, writes
/diagnostics before navigation starts (the GNSS starts 12 s after the IMU: no start-up can
navigate sooner), and explains a run without a solution (exit 3).
"""

import dataclasses
import json
import math
import struct
import types

from gnss_ins_fusion.apps import cli
from gnss_ins_fusion.apps.plots import plot_replay
from gnss_ins_fusion.core.config import engine_config
from gnss_ins_fusion.core.engine import runner
from gnss_ins_fusion.core.engine.ins_engine import InsEngine
from gnss_ins_fusion.core.nav.imu_grades import preset
from gnss_ins_fusion.core.params import defaults, validate
from gnss_ins_fusion.drivers.bag_stream import BagMessages, RawBagWriter
from gnss_ins_fusion.drivers.bag_topics import choose_topics
from gnss_ins_fusion.drivers.replay import replay, summary
from gnss_ins_fusion.drivers.replay_report import (final_status, never_navigated, replay_status,
                                                   Track)
from gnss_ins_fusion.drivers.scenario_bag import diag_level
from gnss_ins_fusion.sim import car_drive, GnssConfig, simulate_gnss, simulate_imu
from gnss_ins_fusion.sim.experiment import gnss_measurements
import pytest
from rosbags.highlevel import AnyReader
from rosbags.typesys import get_typestore, Stores
from sim_helpers import drive_bag

IMU, FIX = 'sensor_msgs/msg/Imu', 'sensor_msgs/msg/NavSatFix'
VEL = 'geometry_msgs/msg/TwistWithCovarianceStamped'
ODOM = 'nav_msgs/msg/Odometry'
# the simulator's topics under names no default matches; no Odometry truth
RENAMED = {'/imu/data': '/sensors/imu', '/gnss/fix': '/rx/fix', '/gnss/vel': '/rx/vel',
           '/ground_truth/fix': '/reference/navsat', '/ground_truth/odometry': None}


@pytest.fixture(scope='module')
def sim_bag(tmp_path_factory):
    return drive_bag(tmp_path_factory.mktemp('bags') / 'sim', seeds=(5, 6))


def _copy(src, dst, rename, limit=None, skip=None):
    """
    Copy a bag with its topics renamed (``rename``: {old: new, or None to leave out}).

    ``limit``: the first messages only; ``skip(topic, bag time [s])``: True leaves one out.
    """
    with BagMessages(src) as msgs:
        types = {rename.get(t, t): ty for t, ty in msgs.types.items() if rename.get(t, t)}
        w = RawBagWriter(dst, types)
        n = 0
        for topic, stamp, raw in msgs:
            if skip is not None and skip(topic, stamp * 1e-9):
                continue
            if rename.get(topic, topic) and (limit is None or n < limit):
                w.write(rename.get(topic, topic), stamp, raw)
                n += 1
        w.close()
    return dst


@pytest.fixture(scope='module')
def renamed_bag(sim_bag, tmp_path_factory):
    # no GNSS for the first 12 s of IMU data (sim time 0 is stamp 1000 s)
    return _copy(sim_bag, tmp_path_factory.mktemp('bags') / 'renamed', RENAMED,
                 skip=lambda topic, t: topic.startswith('/gnss/') and t < 1012.0)


def _diagnostics(path):
    """Return [(stamp [s], level, message)] of the /diagnostics and the first odometry stamp."""
    out, first_odom = [], None
    with AnyReader([path], default_typestore=get_typestore(Stores.ROS2_JAZZY)) as r:
        for c, t, raw in r.messages():
            if c.topic == '/diagnostics':
                st = r.deserialize(raw, c.msgtype).status[0]
                level = diag_level(st.level)
                out.append((t * 1e-9, level, st.message))
            elif c.topic == '/gnss_ins/odometry' and first_odom is None:
                first_odom = t * 1e-9
    return out, first_odom


def _choose(bag, **params):
    p, _ = validate(params, 'replay')
    return choose_topics(bag, p, defaults(), p['replay.truth_match'])


def test_topic_choice_rules():
    """Choose the configured topic, the default, or the only one of a type; else say why."""
    sim = {'/imu/data': IMU, '/gnss/fix': FIX, '/gnss/vel': VEL, '/ground_truth/fix': FIX,
           '/ground_truth/odometry': ODOM}
    c = _choose(sim)
    assert c.topics == {'imu': '/imu/data', 'fix': '/gnss/fix', 'vel': '/gnss/vel',
                        'obs': None, 'wheel_odom': None, 'truth_fix': '/ground_truth/fix',
                        'truth_odom': '/ground_truth/odometry'}
    # the only fix besides a truth-named one is taken; the truth is found by its name
    c = _choose({'/imu': IMU, '/fix': FIX, '/reference/fix': FIX, '/odom/truth': ODOM})
    assert (c.topics['imu'], c.topics['fix'], c.topics['vel']) == ('/imu', '/fix', None)
    assert (c.topics['truth_fix'], c.topics['truth_odom']) == ('/reference/fix', '/odom/truth')
    assert any('auto-selected' in line and '/fix' in line for line in c.lines)
    assert any(line.startswith('GNSS velocity: none') for line in c.lines)
    # several of a type: one line naming them and the parameter
    with pytest.raises(ValueError, match=r'several sensor_msgs/msg/NavSatFix topics in the '
                       r'bag: /a/fix, /b/fix; set topics.fix \(--fix-topic\)'):
        _choose({'/imu': IMU, '/a/fix': FIX, '/b/fix': FIX})
    # ... unless one is configured, or the default is there
    assert _choose({'/imu': IMU, '/a/fix': FIX, '/b/fix': FIX},
                   **{'topics.fix': '/b/fix'}).topics['fix'] == '/b/fix'
    assert _choose({'/imu/data': IMU, '/imu2': IMU, '/gnss/fix': FIX}).topics['imu'] == \
        '/imu/data'
    # a configured topic the bag does not have is an error, GNSS and truth as the IMU
    for key, what in (('topics.fix', 'GNSS fix'), ('topics.vel', 'GNSS velocity'),
                      ('topics.truth_fix', 'truth position'), ('topics.imu', 'IMU')):
        with pytest.raises(ValueError, match=f"no {what} topic '/nope' \\({key}\\)"):
            _choose(sim, **{key: '/nope'})
    # several truth candidates: a warning, no truth; '' turns the truth and auto-detection off
    c = _choose({'/imu': IMU, '/fix': FIX, '/truth/a': FIX, '/truth/b': FIX})
    assert c.topics['truth_fix'] is None and 'several' in c.warnings[0]
    assert _choose(sim, **{'topics.truth_fix': ''}).topics['truth_fix'] is None
    c = _choose({'/imu': IMU, '/fix': FIX, '/reference/fix': FIX},
                **{'replay.truth_match': '', 'topics.fix': '/fix'})
    assert c.topics['truth_fix'] is None
    with pytest.raises(ValueError, match='several'):      # no name says which is the truth
        _choose({'/imu': IMU, '/fix': FIX, '/reference/fix': FIX}, **{'replay.truth_match': ''})
    # a wrong type under the configured name; no IMU at all
    with pytest.raises(ValueError, match='is a sensor_msgs/msg/NavSatFix, not a'):
        _choose({'/imu/data': FIX})
    with pytest.raises(ValueError, match='no IMU topic'):
        _choose({'/gnss/fix': FIX})


def test_auto_selected_topics_and_navsatfix_truth(renamed_bag, tmp_path, capsys):
    """
    Replay a bag whose topics match no default, with no option.

    Every input is found (one of each type), said once per topic, and the accuracy is
    scored against the position-only truth (a NavSatFix named /reference/...); /diagnostics
    is written while aligning (WARN) before the first odometry, at the same 1 s cadence.
    """
    out, js = tmp_path / 'out', tmp_path / 'r.json'
    assert cli.main(['replay', str(renamed_bag), '--out', str(out), '--json', str(js),
                     '--quiet', '--output-interval', '0.1']) == 0
    text = capsys.readouterr().out
    for line in ('topic IMU: /sensors/imu (auto-selected', 'topic GNSS fix: /rx/fix (auto-',
                 'topic GNSS velocity: /rx/vel (auto-', 'topic truth position: '
                 '/reference/navsat (auto-', 'position against the truth (/reference/navsat '
                 '(position only)'):
        assert line in text, line
    doc = json.loads(js.read_text())
    assert doc['topics'] == {'imu': '/sensors/imu', 'fix': '/rx/fix', 'vel': '/rx/vel',
                             'truth_fix': '/reference/navsat'}
    assert doc['messages_read_per_topic']['/rx/fix'] == 41 - 12
    acc = doc['position_accuracy']
    assert acc['n_epochs'] > 50 and acc['horizontal_rmse_m'] < 5.0
    assert acc['horizontal_rmse_m'] <= acc['horizontal_p95_m'] * 1.5
    assert acc['horizontal_p95_m'] <= acc['horizontal_max_m'] and acc['vertical_rmse_m'] < 5
    assert 'horizontal_rmse_m' not in doc          # no full truth: no attitude metrics
    # no GNSS for 12 s: not navigating at first; the fix it starts from, at least, counted
    assert doc['time_aligning_s'] > 11.5 and doc['time_navigating_s'] > 15.0
    assert doc['aligning_periods'] == 1
    assert 0 < doc['received_while_aligning']['gnss_pos'] < 29
    assert doc['final_health']['level'] in ('OK', 'WARN') and doc['never_navigated'] is None
    diags, first_odom = _diagnostics(out)
    before = [d for d in diags if d[0] < first_odom]
    # WARN, in the node's words (`node_state`): waiting for GNSS, then aligning
    assert len(before) >= 12 and all(lv == 1 and ('aligning' in m or m.startswith(
        'waiting for GNSS')) for _, lv, m in before)
    assert any(lv == 0 for _, lv, _ in diags)          # then OK, navigating
    gaps = [b[0] - a[0] for a, b in zip(diags, diags[1:])]
    assert max(gaps) < 1.0 + 0.011 and min(gaps) >= 1.0 - 1e-9     # 100 Hz samples
    assert doc['messages_written']['/diagnostics'] == len(diags)


def test_ambiguous_and_missing_topics_exit_2(renamed_bag, tmp_path, capsys):
    two = _copy(renamed_bag, tmp_path / 'two', {'/reference/navsat': '/rx2/fix'}, limit=200)
    assert cli.main(['replay', str(two), '--quiet']) == 2
    err = capsys.readouterr().err
    assert err.count('\n') == 1 and '/rx/fix, /rx2/fix' in err and 'set topics.fix' in err
    assert cli.main(['replay', str(renamed_bag), '--fix-topic', '/gnss/none', '--quiet']) == 2
    assert "no GNSS fix topic '/gnss/none' (topics.fix)" in capsys.readouterr().err


def test_imu_only_bag_never_navigates_exit_3(sim_bag, tmp_path, capsys):
    """
    Say why nothing was written, exit 3, and still write /diagnostics and the plot.

    With no GNSS at all the engine never navigates, whatever the start-up does.
    """
    bag = _copy(sim_bag, tmp_path / 'imu_only', {'/gnss/fix': None, '/gnss/vel': None})
    out, js, png = tmp_path / 'out', tmp_path / 'r.json', tmp_path / 'r.png'
    assert cli.main(['replay', str(bag), '--out', str(out), '--json', str(js), '--plot',
                     str(png), '--quiet']) == cli.EXIT_NEVER_NAVIGATED
    cap = capsys.readouterr()
    assert 'never navigated: waiting for a GNSS fix' in cap.err
    assert 'set topics.fix' in cap.err and 'wrote: /diagnostics' in cap.out
    doc = json.loads(js.read_text())
    assert doc['never_navigated'].startswith('never navigated') and doc['resets'] == 0
    assert doc['time_navigating_s'] == 0.0 and doc['time_aligning_s'] > 35.0
    assert doc['final_health']['level'] == 'WARN'
    assert doc['position_accuracy'] == {'truth': '/ground_truth/fix', 'n_epochs': 0,
                                        'truth_span_s': [1000.0, 1040.0]}    # no output
    assert png.stat().st_size > 1000
    diags, first_odom = _diagnostics(out)
    assert first_odom is None and len(diags) >= 35
    assert all(lv == 1 and m.startswith('waiting for GNSS: no GNSS fix yet') for _, lv, m in diags)
    # the API says the same
    res = replay(bag, None, {})
    assert res.never_navigated and summary(res)['messages_written'] == {}


def test_missing_truth_topic_is_an_error(sim_bag, tmp_path, capsys):
    cfg = tmp_path / 'c.yaml'
    cfg.write_text('/**:\n  ros__parameters:\n    topics:\n      truth_fix: /gt/nope\n')
    assert cli.main(['replay', str(sim_bag), '--config', str(cfg), '--quiet']) == 2
    assert "no truth position topic '/gt/nope'" in capsys.readouterr().err


def test_plot_of_a_short_solution(renamed_bag, tmp_path):
    """Plot a solution of one epoch, and none, against a position-only truth: no crash."""
    res = replay(renamed_bag, None, {})
    assert len(res.solution['t']) > 100 and res.never_navigated is None
    for n in (1, 0):
        short = dataclasses.replace(res, solution={k: v[:n] for k, v in res.solution.items()})
        png = tmp_path / f'short{n}.png'
        plot_replay(short, png)
        assert png.stat().st_size > 1000


def test_replay_diagnostics_say_lost_and_recovered_as_the_node_does():
    """The replay's /diagnostics take the node's state: 'lost' (ERROR), 'recovered' (WARN)."""
    truth = car_drive(duration=40.0, rate=50.0)
    imu = simulate_imu(truth, preset('industrial'), seed=1)
    meas = gnss_measurements(simulate_gnss(truth, GnssConfig(rate=1.0), seed=2))
    eng = InsEngine(engine_config({'imu.grade': 'industrial'}))
    runner.run(eng, imu.t, imu.gyro, imu.accel, meas, interval=0.5)
    t = eng.time
    assert replay_status(eng, t, t - 0.5, {}, 3.0)[0] == 0
    assert final_status(eng, t - 0.5, {}, 3.0) == ('OK', 'navigating')
    pos = eng.idx.POS
    eng.kf.P[pos, pos] *= 1e6                 # a long dead reckoning
    level, message, values = replay_status(eng, t, t - 0.5, {}, 3.0)
    assert (level, values['state']) == (2, 'lost') and message.startswith('lost: horizontal')
    assert final_status(eng, t - 0.5, {}, 3.0)[0] == 'ERROR'
    eng.kf.P[pos, pos] *= 1e-6
    eng.health.recovered_at = t - 2.0         # as `startup.started` marks a recovery
    assert replay_status(eng, t, t - 0.5, {}, 3.0)[2]['state'] == 'recovered'
    assert replay_status(eng, t, t - 5.0, {}, 3.0)[2]['state'] == 'GNSS stopped'
    # the input ending with the IMU 5 s past the last fix: judged at the last fix, said so
    # (main: WARN 'GNSS stopped', an artefact of the bag's end)
    eng.health.recovered_at = None
    level, message = final_status(eng, t - 5.0, {}, 3.0)
    assert level == 'OK' and message.startswith('navigating (at the last GNSS fix; the IMU '
                                                'went on 5.0 s after it')


def test_largest_step_is_not_measured_across_an_output_gap():
    """A step across a gap in the output is travel (distance), not a jump (largest step)."""
    track = Track()
    lat0, lon0 = 0.7, 0.2
    for k in range(10):                       # 1 m per 0.1 s
        track.add(0.1 * k, lat0 + k * 1.0 / 6.37e6, lon0, 100.0)
    track.add(7.9, lat0 + 80.0 / 6.37e6, lon0, 100.0)   # 7 s without output, 71 m on
    assert track.largest == pytest.approx(1.0, rel=0.01)
    assert track.distance == pytest.approx(80.0, rel=0.01)
    track.add(8.0, lat0 + 110.0 / 6.37e6, lon0, 100.0)  # a 30 m jump in 0.1 s
    assert track.largest == pytest.approx(30.0, rel=0.01)


def test_fixes_that_stay_ahead_realign_the_gnss_clock(sim_bag, tmp_path, capsys):
    """
    Fixes 30 s ahead of the IMU all along (`engine.clock_lead`): realigned, navigating.

    (Before the realignment they were all dropped and replay ended with the never-navigated
    hint 'check gnss.time_offset'.)
    """
    yaml = tmp_path / 'offset.yaml'
    yaml.write_text('gnss:\n  time_offset: 30.0\n')
    code = cli.main(['replay', str(sim_bag), '--out', str(tmp_path / 'out'), '--config',
                     str(yaml)])
    out = capsys.readouterr()
    assert code == 0, out.err
    assert "'gnss_clock_realigned': 1" in out.out + out.err


def test_every_fix_failing_the_input_checks_is_named_not_the_topic():
    """Fixes on the right topic, all NaN (red team): the hint names the checks, not topics."""
    eng = InsEngine(engine_config({'imu.grade': 'industrial'}))
    for k in range(100):
        eng.add_imu(0.01 * k, [0.0, 0.0, 0.0], [0.0, 0.0, -9.8])
    topics = types.SimpleNamespace(imu='/imu', fix='/fix', obs=None)
    line = never_navigated(eng, topics, {'gnss_vel': 40}, {'/fix: non-finite fix': 40})
    assert 'every fix failed the input checks (/fix: non-finite fix 40)' in line
    assert 'set topics.fix' not in line
    assert 'set topics.fix' in never_navigated(eng, topics, {}, {})    # nothing came at all
    # tight mode reads observation tables: the hint names their topic (red-team rt16 N16)
    tight = InsEngine(engine_config({'imu.grade': 'industrial', 'gnss.mode': 'tight'}))
    line = never_navigated(tight, types.SimpleNamespace(imu='/imu', fix=None, obs=None), {}, {})
    assert 'set topics.observations (--obs-topic)' in line and 'topics.fix' not in line


def _imu_clock_ahead(src, dst, jump, after, gnss_until=math.inf):
    """Copy ``src`` with the IMU's header stamps ``jump`` s on from bag time ``after``."""
    with BagMessages(src) as msgs:
        w = RawBagWriter(dst, dict(msgs.types))
        for topic, stamp, raw in msgs:
            t = stamp * 1e-9
            if topic.startswith('/gnss/') and t > gnss_until:
                continue
            if topic == '/imu/data' and t >= after:
                raw = bytearray(raw)                    # CDR LE: header stamp sec at 4
                assert raw[1] == 1
                struct.pack_into('<i', raw, 4, struct.unpack_from('<i', raw, 4)[0] + jump)
                raw = bytes(raw)
            w.write(topic, stamp, raw)
        w.close()
    return dst


def test_an_imu_clock_that_jumps_ahead_alone_is_realigned_or_said(sim_bag, tmp_path, capsys):
    """
    The IMU's stamps 3 s ahead from 1020 s on, the bag's log time and the GNSS going on.

    Red team int11: the input check rejected every later sample as ahead of the log time
    before the IMU clock watch saw it, the output ended at the jump and the final health
    said OK.  Now the watch re-aligns it (the GNSS says the IMU jumped alone); without a
    GNSS fix to judge, the samples are rejected and the final health is ERROR, saying so.
    """
    bag = _imu_clock_ahead(sim_bag, tmp_path / 'jump', 3, 1020.0)
    code = cli.main(['replay', str(bag), '--out', str(tmp_path / 'out'), '--json',
                     str(tmp_path / 'r.json')])
    out = capsys.readouterr()
    assert code == 0, out.err
    rep = json.loads((tmp_path / 'r.json').read_text())
    assert "'imu_clock_jumps': 1" in out.out + out.err
    assert rep['final_health']['level'] == 'WARN', rep['final_health']
    assert 'IMU clock jumped' in rep['final_health']['message']
    bag = _imu_clock_ahead(sim_bag, tmp_path / 'jump_nofix', 3, 1020.0, gnss_until=1019.0)
    code = cli.main(['replay', str(bag), '--out', str(tmp_path / 'out2'), '--json',
                     str(tmp_path / 'r2.json')])
    err = capsys.readouterr().err
    assert code == cli.EXIT_OUTPUT_ENDED and 'the output ended before the input' in err
    rep = json.loads((tmp_path / 'r2.json').read_text())
    assert rep['final_health']['level'] == 'ERROR', rep['final_health']
    assert 'stamp ahead of the receiving clock' in rep['final_health']['message']
    assert 'the output ended before the input' in rep['final_health']['message']


def test_a_truth_on_another_clock_than_the_output_exits_5_with_the_spans(sim_bag, tmp_path,
                                                                         capsys):
    """
    A truth stamped 1e6 s after the drive: it shares no epoch with the output.

    Exit 5 and both time spans, not 'no epoch to compare' at rc 0 (red-team rt16 N11: an IMU
    on a 1970 boot clock, the GNSS clock realigned to it, the truth on UTC).
    """
    bag = tmp_path / 'shifted'
    with BagMessages(sim_bag) as msgs:
        w = RawBagWriter(bag, dict(msgs.types))
        for topic, stamp, raw in msgs:
            if topic.startswith('/ground_truth/'):
                raw = bytearray(raw)                    # CDR LE: header stamp sec at 4
                struct.pack_into('<i', raw, 4, struct.unpack_from('<i', raw, 4)[0] + 1_000_000)
                raw = bytes(raw)
            w.write(topic, stamp, raw)
        w.close()
    code = cli.main(['replay', str(bag), '--out', str(tmp_path / 'out'), '--quiet'])
    err = capsys.readouterr().err
    assert code == 5, err
    line = err.strip().splitlines()[-1]
    assert 'no epoch to compare: the truth spans 1001000.0-1001040.0 s, the output 100' in line
    assert 's apart: on different clocks?), nothing evaluated' in line, line
