"""
The integrity_monitor node and `gnss-ins-fusion stack` over real DDS.

Each run in a private network namespace, as test_fusion_node.py.
"""

import math
import signal
import subprocess
import sys
import threading
import time

import pytest
from test_fusion_node import _result, _run, HERE

STACK_YAML = HERE.parent / 'config' / 'stack.yaml'
UP_LINES = ('fusion_node up', 'integrity_monitor up')


def _faulty_bag(tmp_path, nav, step=60.0):
    """40 s drive, 2 Hz tables, a pseudorange step on the third satellite for 20-30 s."""
    from gnss_ins_fusion.core.gnss import obs_table
    from gnss_ins_fusion.core.nav.imu_grades import preset
    from gnss_ins_fusion.sim import (RawGnssConfig, car_drive, simulate_imu,
                                     simulate_raw_gnss)
    from gnss_ins_fusion.drivers.sim_bag import write_bag
    truth = car_drive(duration=40.0, rate=100.0)
    cfg = RawGnssConfig(nav_file=str(nav), rate=2.0)
    clean = simulate_raw_gnss(truth, cfg, seed=5)
    sat = obs_table.sat_ids(clean.tables[40])[2]
    raw = simulate_raw_gnss(truth, cfg.replace(faults=((sat, 20.0, 30.0, step, 0.0),)), seed=5)
    bag = tmp_path / 'faulty'
    write_bag(bag, truth, simulate_imu(truth, preset('industrial'), seed=4), raw=raw)
    return bag, sat, truth


@pytest.fixture(scope='module')
def bags(tmp_path_factory):
    """
    Make each simulated bag once for the module (by name, with its maker and arguments).

    A bag is simulated and written once, in its own directory, and played read only.
    """
    made = {}

    def get(name, make, *args):
        if name not in made:
            made[name] = make(tmp_path_factory.mktemp(name), *args)
        return made[name]
    return get


def _jump_bag(tmp_path):
    """60 s drive, 1 Hz fixes, a jump of 500 m north and 500 m east for 40-45 s."""
    from gnss_ins_fusion.core.nav.imu_grades import preset
    from gnss_ins_fusion.sim import GnssConfig, car_drive, simulate_gnss, simulate_imu
    from gnss_ins_fusion.drivers.sim_bag import write_bag
    truth = car_drive(duration=60.0, rate=100.0)
    gnss = simulate_gnss(truth, GnssConfig(rate=1.0, steps=((40.0, 45.0, (500.0, 500.0, 0.0)),)),
                         seed=3)
    bag = tmp_path / 'jump'
    write_bag(bag, truth, simulate_imu(truth, preset('industrial'), seed=4), gnss)
    return bag, truth


# one action a run over DDS (a stack run costs 15-25 s): the satellite flagged (the filter
# must leave out what the table flags), the fix jump removed (the default); both actions of
# both kinds on the monitor's outputs: test_monitor_outputs
@pytest.mark.parametrize('action', ['flag'])
def test_stack_excludes_a_faulty_satellite_before_the_filter(bags, shared_data, action):
    """
    Exclude a faulty satellite in the stack before the filter.

    One process, one YAML: the monitor finds the 60 m step in its first epoch, names the
    satellite in integrity/events and /diagnostics, removes (or flags) it in the screened
    tables, and the filter, which reads only those, never sees it.
    """
    nav = shared_data / 'gsdc2022' / 'brdc1190.21n'
    bag, sat, truth = bags('faulty', _faulty_bag, nav)
    r = _result(_run(HERE / 'dds' / 'stack_check.py', str(bag), str(nav), str(STACK_YAML),
                     action, 'tight', timeout=180))
    assert r['monitor_inputs']['observations'] == r['sent']['/gnss/observations'] == 81
    # every epoch reaches the filter, screened, once (tables are never lost)
    assert r['fusion_inputs']['observations'] == 81 == len(r['screened'])
    faulty = [s for s in r['screened'] if 1020.0 <= s['t'] < 1030.0]
    clean = [s for s in r['screened'] if s['t'] < 1019.0 or s['t'] >= 1031.0]
    assert len(faulty) == 20
    if action == 'remove':
        assert all(sat not in s['sats'] for s in faulty)
        assert all(not s['flagged'] for s in r['screened'])
    else:
        assert all(s['flagged'] == [sat] for s in faulty)
    # no exclusion outside the fault (the start is snapshot RAIM: no INS yet)
    assert all(sat in s['sats'] and not s['flagged'] for s in clean)
    assert r['excluded_by_sat'] == {sat: 20}
    assert r['monitor'].get('snapshot_ok', 0) >= 1
    assert r['monitor']['ins_clock_free_excluded'] == 20
    # events: the change to 'excluded sat' at the fault's first epoch, and back
    first = next(e for e in r['events'] if e['excluded'] != '-')
    assert first['excluded'] == sat and float(first['stamp']) == pytest.approx(1020.0)
    assert first['level'] == 1 and sat in first['message']
    assert r['events'][-1]['excluded'] == '-' and r['events'][-1]['level'] == 0
    # /diagnostics: counts per satellite, the last verdict's statistic and levels
    assert r['diag'][f'excluded_count {sat}'] == '20'
    assert float(r['diag']['test_statistic']) <= float(r['diag']['threshold'])
    assert math.isfinite(float(r['diag']['hpl_m'])) and r['diag']['datum_known'] == 'True'
    c = r['counters']
    assert c['gnss_raw_accepted'] >= 50 and c.get('gnss_raw_rejected', 0) <= 2
    assert c.get('resets', 0) == 0 and not r['rejected']


@pytest.mark.parametrize('action', ['remove'])
def test_stack_keeps_a_707_m_fix_jump_from_the_filter(bags, shared_data, action):
    """
    Keep a 707 m fix jump from the filter in the stack.

    Loosely coupled, 1 Hz NavSatFix: a jump of 500 m north and 500 m east for 5 s is held
    back (removed, or passed as NO_FIX, which the filter refuses); the published odometry
    does not follow it.
    """
    bag, truth = bags('jump', _jump_bag)
    r = _result(_run(HERE / 'dds' / 'stack_check.py', str(bag), '', str(STACK_YAML), action,
                     'loose', timeout=180))
    assert r['monitor_inputs']['fix'] == r['sent']['/gnss/fix'] == 61
    in_jump = [f for f in r['fixes'] if 1040.0 <= f['t'] < 1045.0]
    if action == 'remove':
        assert not in_jump and len(r['fixes']) == 56
    else:
        assert len(in_jump) == 5 and all(f['status'] == -1 for f in in_jump)
        assert r['fusion_rejected'] == {'fix: status NO_FIX': 5}
    assert r['excluded_by_sat'] == {'fix': 5}
    assert any(e['excluded'] == 'fix' and e['level'] == 1 for e in r['events'])
    # every odometry message the node published reached the watcher
    assert r['odom'] == r['odom_sent'] > 3000
    # the published track against the truth, less its mean offset over the 10 s before the
    # jump (the datum is the first solution, so the track is offset by that fix's error):
    # within a few metres through and after the jump (not 707 m)
    from gnss_ins_fusion.core.nav import earth

    def truth_enu(stamp):
        k = min(range(len(truth.t)), key=lambda i: abs(truth.t[i] + 1000.0 - stamp))
        return earth.lla_to_enu(truth.lat[k], truth.lon[k], truth.h[k],
                                truth.lat[0], truth.lon[0], truth.h[0])
    offsets = [(t, x - e[0], y - e[1]) for t, x, y in r['odom_xy'] if t >= 1030.0
               for e in [truth_enu(t)]]
    before = [(dx, dy) for t, dx, dy in offsets if t < 1040.0]
    mean_dx = sum(d[0] for d in before) / len(before)
    mean_dy = sum(d[1] for d in before) / len(before)
    errors = [math.hypot(dx - mean_dx, dy - mean_dy) for t, dx, dy in offsets]
    assert len(before) >= 90 and len(errors) >= 290 and max(errors) < 5.0
    assert r['counters'].get('resets', 0) == 0


def test_stack_starts_in_two_processes_and_stops_on_sigint():
    """
    Stop both stack processes on SIGINT, even when started from a background job.

    Started as from a background shell job (SIGINT inherited as ignored), it still
    stops both nodes on SIGINT.
    """
    cmd = 'ip link set lo up && exec "$0" -m gnss_ins_fusion.apps.cli stack --processes 2'
    p = subprocess.Popen(['unshare', '-n', 'bash', '-c', cmd, sys.executable],
                         stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
                         preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_IGN))
    # SIGINT once both nodes say they are up (not after a fixed sleep: on a loaded machine
    # the interpreters may still be importing, and a child that inherited SIGINT ignored
    # and has not yet installed rclpy's handler would never see it)
    lines = []
    reader = threading.Thread(target=lambda: lines.extend(p.stdout), daemon=True)
    reader.start()
    deadline = time.monotonic() + 120.0
    while not all(any(w in ln for ln in list(lines)) for w in UP_LINES):
        assert p.poll() is None and time.monotonic() < deadline, ''.join(lines)
        time.sleep(0.1)
    p.send_signal(signal.SIGINT)
    p.wait(timeout=120)
    reader.join(timeout=10)
    out = ''.join(lines)
    assert 'Traceback' not in out and p.returncode == 0


def test_monitor_refuses_a_bad_parameter_in_one_line():
    p = subprocess.run(['unshare', '-n', sys.executable, '-m',
                        'gnss_ins_fusion.ros.integrity_node', '--ros-args', '-p',
                        'output.excluded_action:=drop'],
                       capture_output=True, text=True, timeout=60)
    assert p.returncode == 2 and 'output.excluded_action' in p.stderr
    assert 'Traceback' not in p.stderr
