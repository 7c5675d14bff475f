"""
Issue 15, done-mean 2 through the product: GNSS glitches via replay and a plain fusion_node.

The scenarios `parked_glitches` and `drive_glitches` (seed 0), in the two slices of
`bench/glitch_product.SLICES` (70 s and 65 s, two glitches each), are written as bags logged
at their arrival times (`drivers.scenario_bag`) and run through ``gnss-ins-fusion replay``
and through a plain fusion_node over DDS (sim time, in ``unshare -n``), configured with only
``imu.grade`` and ``gnss.lever_arm``.  Each glitch is checked on the output's odometry and
/diagnostics (`scenario_bag.glitch_figures`): the horizontal error within 5 m in the window
and the 5 s after it, with no output gap over 1 s; /diagnostics WARN or ERROR in the window
(a detection delay of 2 s allowed); and the error over the whole run within 5 m.

Each run is made once and shared by the checks (`_run`).
"""

import importlib
import math
import pathlib
import sys

from gnss_ins_fusion.core.nav import earth
from gnss_ins_fusion.drivers import bag_eval, scenario_bag
from gnss_ins_fusion.sim import scenario_set
import numpy as np
import pytest

BENCH = pathlib.Path(__file__).resolve().parent.parent / 'bench'
if str(BENCH) not in sys.path:
    sys.path.insert(0, str(BENCH))
gp = importlib.import_module('glitch_product')   # bench/ is not a package

SCENARIOS = ('parked_glitches', 'drive_glitches')
# each glitch window and the slice (bench/glitch_product.SLICES) holding it
GLITCHES = (('spike 707 m', 0), ('spike 30 m after 1 s IMU dropout', 0),
            ('step 50 m for 10 s', 1), ('null island 15 s', 1))
PATHS = ('replay', 'node')
_CACHE = {}


def _scenario(name):
    if name not in _CACHE:
        _CACHE[name] = scenario_set.build(name, 0)
    return _CACHE[name]


def _bag(name, k, factory):
    """Return (bag path, glitch windows in bag time) of slice ``k`` of ``name``, written once."""
    key = ('bag', name, k)
    if key not in _CACHE:
        path = factory.mktemp(f'{name}_{k}') / 'in'
        _CACHE[key] = (path, gp.write_bag(_scenario(name), path, gp.SLICES[k]))
    return _CACHE[key]


def _run(path, name, k, factory):
    """Return (figures, extra) of slice ``k`` of ``name`` through ``path``, run once."""
    key = (path, name, k)
    if key not in _CACHE:
        bag, windows = _bag(name, k, factory)
        work = factory.mktemp(f'{path}_{name}_{k}')
        fn = gp.via_replay if path == 'replay' else gp.via_node
        _CACHE[key] = fn(bag, _scenario(name), windows, work)
        print(f'{name} slice {k} via {path}:')
        print('\n'.join(scenario_bag.figure_lines(_CACHE[key][0])))
    return _CACHE[key]


def _cases(check, items):
    out = []
    for path in PATHS:
        for name in SCENARIOS:
            for item in items:
                marks = []
                if path == 'node':
                    marks.append(pytest.mark.skipif(not gp.netns_available(),
                                                    reason='needs unshare -n'))
                out.append(pytest.param(path, name, item, marks=marks,
                                        id=f'{path}-{name}-{item}'))
    return out


def _window(path, name, label, factory):
    k = dict(GLITCHES)[label]
    fig, _ = _run(path, name, k, factory)
    return next(w for w in fig['windows'] if w['label'] == label)


@pytest.mark.parametrize('path, name, label', _cases('error', [g for g, _ in GLITCHES]))
def test_fused_position_stays_within_5_m_through_each_glitch(path, name, label,
                                                             tmp_path_factory):
    w = _window(path, name, label, tmp_path_factory)
    assert w['max_output_gap_s'] <= scenario_bag.MAX_OUTPUT_GAP, w
    assert w['max_error_m'] <= 5.0, w


@pytest.mark.parametrize('path, name, label', _cases('diagnostics', [g for g, _ in GLITCHES]))
def test_diagnostics_warn_or_error_while_the_gnss_disagrees(path, name, label,
                                                            tmp_path_factory):
    w = _window(path, name, label, tmp_path_factory)
    assert w['levels'], w
    assert w['warned'], w


@pytest.mark.parametrize('path, name, k', _cases('run', [0, 1]))
def test_fused_position_stays_within_5_m_over_the_run(path, name, k, tmp_path_factory):
    fig, _ = _run(path, name, k, tmp_path_factory)
    assert fig['n_odom'] > 0
    assert fig['max_error_m'] <= 5.0, fig['max_error_m']


# ------------------------------------------------------------------ the harness itself
def _messages(bag):
    """Return {topic: [(log time [s], message)]} of a bag."""
    out = {}
    with bag_eval.open_bag(bag) as reader:
        for conn, log_ns, raw in reader.messages():
            out.setdefault(conn.topic, []).append(
                (log_ns * 1e-9, reader.deserialize(raw, conn.msgtype)))
    return out


def _stamp(msg):
    return msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9


def test_scenario_bag_logs_at_arrival_times(tmp_path):
    # the rover with its IMU clock 4.6 s ahead and velocities from fix differences
    sc = scenario_set.build('rover_offset', 0)
    counts = scenario_bag.write_scenario_bag(tmp_path / 'b', sc, window=(0.0, 12.0),
                                             odom_rate=10.0)
    got = _messages(tmp_path / 'b')
    imu, fix, vel = got['/imu/data'], got['/gnss/fix'], got['/gnss/vel']
    assert counts['/imu/data'] == len(imu) == int(np.sum(sc.imu.t_true < 12.0))
    # IMU: stamped and logged on its own clock, true time + 4.6 s
    assert all(abs(log - _stamp(m)) < 1e-6 for log, m in imu)
    assert _stamp(imu[0][1]) == pytest.approx(1000.0 + sc.imu.t_true[0] + 4.6, abs=1e-6)
    # GNSS: stamped at the measurement (GNSS clock), logged at its arrival on the IMU clock
    assert len(fix) == 12 and all(m.status.status == 0 for _, m in fix)
    assert all(log - _stamp(m) == pytest.approx(4.6, abs=1e-6) for log, m in fix)
    assert [_stamp(m) for _, m in fix] == pytest.approx(1000.0 + sc.gnss.t[:12], abs=1e-6)
    # the first epoch has no fix difference, so no velocity
    assert len(vel) == 11 and _stamp(vel[0][1]) == pytest.approx(_stamp(fix[1][1]))
    # the truth on the clock of the fused outputs (the IMU's); log times in order
    truth = got['/ground_truth/fix']
    assert _stamp(truth[0][1]) == pytest.approx(1000.0 + sc.truth.t[0] + 4.6, abs=1e-6)
    assert len(got['/ground_truth/odometry']) == len(truth) == 120
    logs = [log for msgs in got.values() for log, _ in msgs]
    assert max(logs) <= 1000.0 + 12.0 + 4.6 + 1e-6


def test_null_island_fixes_have_status_fix_and_the_claimed_covariance(tmp_path):
    sc = _scenario('parked_glitches')
    scenario_bag.write_scenario_bag(tmp_path / 'b', sc, window=(138.0, 158.0), odom_rate=1.0)
    fix = _messages(tmp_path / 'b')['/gnss/fix']
    null = [m for _, m in fix if 1140.0 <= _stamp(m) < 1155.0]
    others = [m for _, m in fix if not 1140.0 <= _stamp(m) < 1155.0]
    assert len(null) == 15 and len(others) == 5
    for m in null:
        assert (m.latitude, m.longitude, m.altitude) == (0.0, 0.0, 0.0)
        assert m.status.status == m.status.STATUS_FIX
        assert m.position_covariance_type == m.COVARIANCE_TYPE_KNOWN
        # the receiver's nominal claim: 1.5 m horizontal, 3 m vertical (ENU)
        assert np.diag(np.reshape(m.position_covariance, (3, 3))) == pytest.approx(
            [1.5 ** 2, 1.5 ** 2, 3.0 ** 2])
    assert all(abs(math.degrees(sc.truth.lat[0]) - m.latitude) < 1e-3 for m in others)
    assert scenario_bag.bag_glitch_windows(sc, (138.0, 158.0)) == (
        (1140.0, 1155.0, 'null island 15 s'),)


def test_each_slice_holds_its_glitches():
    for name in SCENARIOS:
        for k, window in enumerate(gp.SLICES):
            labels = [w[2] for w in scenario_bag.bag_glitch_windows(_scenario(name), window)]
            assert labels == [g for g, kk in GLITCHES if kk == k]
            # each window inside the slice, with the slice's lead before it
            for t0, t1, _ in scenario_bag.bag_glitch_windows(_scenario(name), window):
                assert 1000.0 + window[0] + 15.0 <= t0 and t1 + 5.0 <= 1000.0 + window[1]


def _synthetic(offset_m, levels):
    """Make the outputs of a parked run at the datum (0.01 s odometry, 1 Hz diagnostics)."""
    datum = (0.7, 0.2, 100.0)
    t = 1000.0 + np.arange(0.0, 30.0, 0.01)
    enu = np.zeros((len(t), 3))
    enu[(t >= 1010.0) & (t < 1012.0), 0] = offset_m
    odom = np.column_stack([t, enu + [3.0, -4.0, 0.0]])     # the ENU origin 5 m away
    lat, lon, h = earth.enu_to_lla(enu, *datum)
    fix = np.column_stack([t, lat, lon, h])[::10]
    diag = [(1000.0 + s, levels.get(s, 0), '') for s in range(30)]
    truth = dict(zip(('lat', 'lon', 'h'), earth.enu_to_lla(np.zeros((30, 3)), *datum)))
    truth['t'] = 1000.0 + np.arange(30.0)
    return scenario_bag.outputs(odom, fix, diag), truth


def test_figures_fail_a_run_that_follows_a_glitch_or_stays_silent():
    windows = ((1010.0, 1012.0, 'step'),)
    out, truth = _synthetic(0.0, {10: 1, 11: 2, 12: 1})
    fig = scenario_bag.glitch_figures(out, truth, windows)
    assert fig['ok'] and fig['max_error_m'] < 1e-6 and fig['datum_mismatch_m'] < 1e-6
    out, truth = _synthetic(10.0, {10: 1, 11: 2, 12: 1})
    fig = scenario_bag.glitch_figures(out, truth, windows)
    assert not fig['ok'] and fig['windows'][0]['max_error_m'] == pytest.approx(10.0)
    assert fig['windows'][0]['warned']
    out, truth = _synthetic(0.0, {})                        # OK throughout
    fig = scenario_bag.glitch_figures(out, truth, windows)
    assert not fig['ok'] and not fig['windows'][0]['warned']
    # WARN only after the detection delay of 2 s: late but allowed for a 2 s window
    out, truth = _synthetic(0.0, {13: 1})
    assert scenario_bag.glitch_figures(out, truth, windows)['ok']
    # a long glitch must stay WARN after the delay
    out, truth = _synthetic(0.0, {10: 1, 11: 1, 12: 1, 13: 0, 14: 1})
    fig = scenario_bag.glitch_figures(out, truth, ((1010.0, 1020.0, 'long'),))
    assert not fig['windows'][0]['warned']
    # no output in the window: a gap
    out, truth = _synthetic(0.0, {10: 1, 11: 1})
    keep = (out['odom'][:, 0] < 1009.0) | (out['odom'][:, 0] > 1013.0)
    out['odom'] = out['odom'][keep]
    fig = scenario_bag.glitch_figures(out, truth, windows)
    assert not fig['ok'] and fig['windows'][0]['max_output_gap_s'] > 2.0


def test_replay_reads_the_scenario_bag_as_the_product_does(tmp_path_factory):
    fig, extra = _run('replay', 'drive_glitches', 0, tmp_path_factory)
    said = '\n'.join(extra['lines'])
    for line in ('IMU: /imu/data', 'GNSS fix: /gnss/fix', 'GNSS velocity: /gnss/vel',
                 'truth position: /ground_truth/fix',
                 'truth odometry: /ground_truth/odometry'):
        assert line in said
    assert extra['code'] == 0 and fig['n_odom'] > 6000
    # the odometry's datum, found from the fused fixes, fits every pair
    assert fig['datum_mismatch_m'] < 1e-3


@pytest.mark.skipif(not gp.netns_available(), reason='needs unshare -n')
def test_node_takes_every_message_played(tmp_path_factory):
    fig, r = _run('node', 'drive_glitches', 0, tmp_path_factory)
    sent = {'/imu/data': 'imu', '/gnss/fix': 'fix', '/gnss/vel': 'vel'}
    assert {sent[t]: n for t, n in r['counts'].items()} == r['sent'] == r['inputs']
    assert r['received'] == r['published'] and not r['rejected']
    assert r['received']['diag'] >= 60 and fig['n_odom'] > 6000
    assert fig['datum_mismatch_m'] < 1e-3
