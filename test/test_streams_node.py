"""
Several publishers, clocks and stopped inputs through the real fusion node over DDS.

Sim time on /clock (test/dds/streams_check.py): every figure is on the node's clock, the
same on any machine.  Issue 15, "never silent" and "several publishers and clocks".
"""

import json

import pytest
from test_fusion_node import _run, HERE, pytestmark  # noqa: F401  (netns skip)

T0, T_EVENT, DURATION = 1000.0, 5.0, 10.0


SCENARIOS = ['imu_stop', 'gnss_stop', 'behind', 'stray_first', 'frame_change', 'ten_back',
             'flood']


@pytest.fixture(scope='module')
def runs():
    # one process for all (the imports alone take seconds), a new node per scenario
    proc = _run(HERE / 'dds' / 'streams_check.py', *SCENARIOS, timeout=600)
    results = {}
    for ln in proc.stdout.splitlines():
        if ln.startswith('RESULT '):
            r = json.loads(ln[7:])
            results[r['scenario']] = r
    logs = {}
    for part in proc.stderr.split('SCENARIO ')[1:]:
        name, _, text = part.partition('\n')
        logs[name.strip()] = text
    assert set(results) == set(SCENARIOS), proc.stdout[-2000:] + proc.stderr[-3000:]
    return results, logs


@pytest.fixture(params=SCENARIOS)
def run(request, runs):
    return request.param, runs[0][request.param], runs[1].get(request.param, '')


def _max_gap(stamps, after=T0 + 1.0, before=T0 + DURATION):
    s = [t for t in stamps if after <= t <= before]
    assert len(s) > 100, len(s)
    return max(b - a for a, b in zip(s, s[1:]))


def _first(diag, level, key, after):
    for d in diag:
        if d['stamp'] >= after and d['level'] == level and d['message'].startswith(key):
            return d['stamp']
    return None


def test_fix_age_is_never_negative_and_diagnostics_stay_small(run):
    name, r, _ = run
    ages = [float(d['values']['gnss_fix_age_s']) for d in r['diag']
            if d['values'].get('gnss_fix_age_s', 'never') != 'never']
    assert ages and min(ages) >= 0.0
    # fixed keys: a bounded /diagnostics whatever came in
    assert max(len(d['values']) for d in r['diag']) < 80
    assert max(d['size'] for d in r['diag']) < 6000


def test_a_stopped_input_is_reported_on_the_node_clock(run):
    name, r, log = run
    if name == 'imu_stop':
        # ERROR within 1 s of the last Imu message, on the node's (sim) clock, while the
        # fixes go on; the filter's own clock froze at the last sample
        t_err = _first(r['diag'], 2, 'IMU stopped', r['last_imu'])
        assert t_err is not None and t_err - r['last_imu'] <= 1.0, r['diag'][-3:]
        assert 'IMU stopped' in log
    elif name == 'gnss_stop':
        # WARN once no fix came for input.gnss_timeout (3 s), within the watch period
        t_warn = _first(r['diag'], 1, 'GNSS stopped', T0 + T_EVENT)
        assert t_warn is not None and t_warn - (T0 + T_EVENT) <= 3.0 + 0.5
        assert 'GNSS stopped' in log
    else:
        assert _first(r['diag'], 1, 'GNSS stopped', T0) is None
        # the IMU stops for good at the end of the data: reported too
        assert _first(r['diag'], 2, 'IMU stopped', T0 + DURATION) is not None


def test_navigation_goes_on_through_publishers_and_clocks(run):
    name, r, log = run
    c = r['counters']
    assert c['starts'] == 1 and c.get('resets', 0) == 0, c
    assert r['imu_in'] == r['imu_sent'] and r['odom_received'] > 100
    end = T0 + (T_EVENT if name == 'imu_stop' else DURATION)
    # navigating from about 1 s to the end of the data, no output gap above 2 s (the
    # odometry at 50 Hz: 0.02 s)
    gap = _max_gap(r['odom'], before=end)
    assert max(r['odom']) > end - 0.1
    if name == 'ten_back':
        # ten samples 0.1 s back: dropped, the stream goes on (no reset, no stall)
        assert gap < 0.2 and c.get('imu_time_jumps', 0) == 0
    else:
        assert gap < 0.1, gap
    if name == 'behind':
        # the second publisher (same frame_id, 1.5 s behind) is rejected by its stamps
        assert r['switches'] == 0
        assert r['rejected']['imu: sample of another stream'] > 500
    if name == 'stray_first':
        assert r['active_frame'] == 'imu_link' and r['switches'] == 1
        assert c['imu'] >= int(DURATION * 100) - 1
    if name == 'frame_change':
        # the new frame_id, the only stream for 1 s, is taken; held meanwhile, nothing lost
        assert r['active_frame'] == 'imu_link_2' and r['switches'] == 1
        assert 'IMU frame_id changed' in log
        assert c['imu'] == r['imu_sent']


def test_warnings_and_keys_stay_bounded_under_a_flood(runs):
    r, log = runs[0]['flood'], runs[1]['flood']
    assert r['n_bad'] == 3000
    rej = r['rejected']
    assert sum(rej.values()) >= 2000 and len(rej) <= 6, rej
    # at most one warning per key every 5 s (wall time), whatever the values
    warnings = [ln for ln in log.splitlines() if 'WARN' in ln and 'rejected' in ln]
    assert len(warnings) <= 40, len(warnings)
    last = r['diag'][-1]['values']
    assert sum(1 for k in last if k.startswith('rejected')) <= 6
