"""
Soak: memory, CPU and message counts over a long replay and a long live run.

    python bench/soak.py [--part replay|live|both] [--duration S] [--keep DIR]
        [--replay-duration 3600] [--rate 1000] [--bag EXISTING_BAG] [--attribution]
        [--trace [FRACTION]]
        [--live-duration 600] [--live-rate 400]
    # the live part over DDS, in a private network namespace with only loopback:
    unshare -n bash -c 'ip link set lo up; python bench/soak.py --part live'

``--duration`` sets the duration of every selected part (quick checks; results of other
durations or rates than the defaults go to soak_replay_<D>s_<R>hz.json and
soak_live_<D>s_<R>hz.json).

1. Replay (``bench/results/soak_replay.json``): `gnss-ins-fusion simulate` writes a drive of
   ``--replay-duration`` s with a ``--rate`` Hz IMU (default 1 h at 1 kHz: 3.6 M samples;
   its wall time and peak memory are measured too; past about 2500 s the CLI's drive cannot
   be planned, and the same CLI runs with the drive's laps repeated as intended, see
   `_car_segments`), then `gnss-ins-fusion replay BAG --out
   OUT --json J` replays it (defaults: odometry at every IMU sample, the bag read and the
   output written by a forked helper process).  Sampled every second from /proc of the
   replay process and its children: VmRSS, VmHWM, Pss (/proc/PID/smaps_rollup: the forked
   helper shares pages with its parent) and user+sys CPU.  Start = ``--settle`` s (10) after
   the process started, and not before its 10 % progress line (the start-up); end = its
   100 % line (the last batch read; what follows is the final write, the accuracy metrics
   and the JSON); the growth is also scaled to one hour of drive.  Messages in: the input
   bag's counts (metadata.yaml); IMU lost: bag IMU - the engine's 'imu' counter - the IMU
   rejected; odometry out: rows of the output bag (sqlite), against the input IMU samples
   stamped from the first odometry on (the replay outputs at every sample once navigating).
   ``--attribution``: the replay again without the bag's ground truth, and without outputs
   too: which process grows with what.
   ``--trace``: the same replay again in one process under tracemalloc (the first FRACTION
   of the bag, default 0.2; slow: about 30 x), the growth between 10 % of it and its end by
   source line.
2. Live (``bench/results/soak_live.json``): `python -m gnss_ins_fusion.ros.fusion_node`
   (industrial preset, odometry at every IMU sample) for ``--live-duration`` s, fed by the
   publisher of `live_latency` (a simulated drive's Imu at ``--live-rate`` Hz in real time,
   NavSatFix at 5 Hz) and watched by a receiver here (odometry stamps, /diagnostics).  The
   node's VmRSS and CPU are sampled every ``--live-interval`` s (2); start = 30 s after the
   first Imu was published, end = the last one.  IMU lost: published - the node's
   /diagnostics 'input_imu' (and the engine's 'imu'); odometry lost: Imu published from the
   first odometry stamp on without an odometry at their stamp.

Target of both: memory growth under 10 MB between start and end.  CPU is user+sys seconds
of the process tree over wall seconds (1.0 = one core), on a 2-core machine that may be
shared: noisy.
"""

import argparse
import json
import math
import os
import pathlib
import random
import re
import shutil
import sqlite3
import subprocess
import sys
import tempfile
import threading
import time

from _common import ROOT, write
import numpy as np

HERE = pathlib.Path(__file__).resolve().parent
CLK_TCK = os.sysconf('SC_CLK_TCK')
MB = 1024.0                     # kB per MB (the /proc figures are kB)


# ------------------------------------------------------------------ /proc sampling
def _read(path):
    try:
        with open(path) as fh:
            return fh.read()
    except OSError:
        return None


def proc_mem(pid):
    """{'VmRSS', 'VmHWM'} [kB] of one process; None when it is gone (or a zombie)."""
    txt = _read(f'/proc/{pid}/status')
    if txt is None:
        return None
    out = {}
    for line in txt.splitlines():
        if line.startswith(('VmRSS:', 'VmHWM:')):
            key, val = line.split(':', 1)
            out[key] = int(val.split()[0])
    return out if len(out) == 2 else None


def proc_pss(pid):
    """Proportional set size [kB] (shared pages split between their users)."""
    txt = _read(f'/proc/{pid}/smaps_rollup')
    for line in (txt or '').splitlines():
        if line.startswith('Pss:'):
            return int(line.split()[1])
    return None


def proc_cpu(pid):
    """user+sys seconds of the process plus those of its children it has reaped."""
    txt = _read(f'/proc/{pid}/stat')
    if txt is None:
        return None
    f = txt[txt.rindex(')') + 2:].split()     # f[0] is field 3 (state); utime is field 14
    return sum(int(x) for x in f[11:15]) / CLK_TCK


def proc_tree(pid):
    """``pid`` and its descendants (from /proc/PID/task/TID/children)."""
    out, todo = [], [pid]
    while todo:
        p = todo.pop()
        out.append(p)
        try:
            tasks = os.listdir(f'/proc/{p}/task')
        except OSError:
            continue
        for tid in tasks:
            txt = _read(f'/proc/{p}/task/{tid}/children')
            todo.extend(int(c) for c in (txt or '').split())
    return out


class Sampler(threading.Thread):
    """
    Samples a process tree every ``interval`` s until `stop`: per sample the monotonic
    time, VmRSS/VmHWM/Pss [kB] of the root and summed over its descendants, and the tree's
    user+sys CPU seconds (live processes, each with its reaped children).
    """

    def __init__(self, pid, interval=1.0, pss=True):
        super().__init__(daemon=True)
        self.pid, self.interval, self.pss = pid, interval, pss
        self.samples = []
        self._stop_evt = threading.Event()
        self.max_procs = 1

    def sample(self):
        t = time.monotonic()
        rec = {'t': t, 'rss_kb': 0, 'rss_main_kb': 0, 'hwm_main_kb': 0, 'hwm_max_kb': 0,
               'pss_kb': 0, 'cpu_s': 0.0, 'procs': 0}
        for p in proc_tree(self.pid):
            mem, cpu = proc_mem(p), proc_cpu(p)
            if mem is None or cpu is None:
                continue
            rec['procs'] += 1
            rec['rss_kb'] += mem['VmRSS']
            rec['hwm_max_kb'] = max(rec['hwm_max_kb'], mem['VmHWM'])
            rec['cpu_s'] += cpu
            if p == self.pid:
                rec['rss_main_kb'], rec['hwm_main_kb'] = mem['VmRSS'], mem['VmHWM']
            if self.pss:
                rec['pss_kb'] += proc_pss(p) or 0
        if rec['procs']:
            self.max_procs = max(self.max_procs, rec['procs'])
            self.samples.append(rec)

    def run(self):
        nxt = time.monotonic()
        while not self._stop_evt.is_set():
            self.sample()
            nxt += self.interval
            self._stop_evt.wait(max(0.0, nxt - time.monotonic()))

    def stop(self):
        self._stop_evt.set()
        self.join()


def run_sampled(cmd, interval=1.0, pss=True, log=None, **kw):
    """
    Run ``cmd``, sampled (`Sampler`); its stderr lines are kept with their monotonic
    times (and copied to ``log``).  Returns (returncode, samples, stderr lines, rusage dict,
    t_start, t_end, stdout).
    """
    t0 = time.monotonic()
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, **kw)
    sampler = Sampler(proc.pid, interval, pss)
    sampler.start()
    lines, out = [], []

    def pump(stream, sink, stamp):
        for line in stream:
            sink.append((time.monotonic(), line.rstrip('\n')) if stamp else line)
            if log is not None and stamp:
                log.write(line)
                log.flush()
    threads = [threading.Thread(target=pump, args=(proc.stderr, lines, True), daemon=True),
               threading.Thread(target=pump, args=(proc.stdout, out, False), daemon=True)]
    for th in threads:
        th.start()
    # wait4: the rusage of the process and every descendant it waited for (its helper)
    _, status, ru = os.wait4(proc.pid, 0)
    t1 = time.monotonic()
    proc.returncode = os.waitstatus_to_exitcode(status)
    sampler.stop()
    for th in threads:
        th.join(timeout=10.0)
    rusage = {'user_s': ru.ru_utime, 'sys_s': ru.ru_stime, 'maxrss_kb': ru.ru_maxrss}
    return proc.returncode, sampler.samples, lines, rusage, t0, t1, ''.join(out)


def replay_window(lines, t0, t1, settle):
    """
    (t_start, t_end, fraction of the bag's messages read in between) of a replay from its
    progress lines ``replay:  10% (n/total messages)``: from ``settle`` s after the start but
    not before the 10 % line (the helper's start-up), to the 100 % line.
    """
    prog = []
    for t, line in lines:
        m = re.search(r'replay:\s+\d+% \((\d+)/(\d+) messages\)', line)
        if m:
            prog.append((t, int(m.group(1)) / int(m.group(2))))
    if not prog:
        return t0 + settle, t1, None
    t_end = prog[-1][0] if prog[-1][1] >= 1.0 else t1
    t_start = max(t0 + settle, prog[0][0])
    if t_start >= t_end:
        t_start = prog[0][0]
    ts, fs = zip(*prog)
    return t_start, t_end, float(np.interp(t_end, ts, fs) - np.interp(t_start, ts, fs))


def window_stats(samples, t_start, t_end, key='rss_kb'):
    """Start, end, growth, slope [MB, MB/min] of ``key`` over [t_start, t_end]."""
    win = [s for s in samples if t_start <= s['t'] <= t_end]
    if len(win) < 2:
        return None
    a, b = win[0], win[-1]
    t = np.array([s['t'] for s in win])
    y = np.array([s[key] for s in win]) / MB
    slope = float(np.polyfit(t - t[0], y, 1)[0] * 60.0) if len(win) > 2 else math.nan
    return {'start_mb': a[key] / MB, 'end_mb': b[key] / MB,
            'growth_mb': (b[key] - a[key]) / MB, 'slope_mb_per_min': slope,
            'max_in_window_mb': float(y.max()), 't_start_s': a['t'], 't_end_s': b['t']}


def _rel(stats, t0):
    if stats:
        stats['t_start_s'] = round(stats['t_start_s'] - t0, 1)
        stats['t_end_s'] = round(stats['t_end_s'] - t0, 1)
    return stats


def _series(samples, t0, keys=('rss_kb', 'rss_main_kb', 'pss_kb', 'cpu_s'), every=1):
    """A thinned time series for the JSON: [t - t0, key...] rows (MB for the kB keys)."""
    rows = []
    for s in samples[::every]:
        rows.append([round(s['t'] - t0, 1)] + [round(s[k] / MB, 2) if k.endswith('_kb')
                                               else round(s[k], 2) for k in keys])
    return {'columns': ['t_s'] + [k.replace('_kb', '_mb') for k in keys], 'rows': rows}


# ------------------------------------------------------------------ bags
def bag_counts(bag):
    """Messages per topic from a rosbag2 metadata.yaml."""
    import yaml
    meta = yaml.safe_load((pathlib.Path(bag) / 'metadata.yaml').read_text())
    info = meta['rosbag2_bagfile_information']
    return {t['topic_metadata']['name']: t['message_count']
            for t in info['topics_with_message_count']}


def _db(bag):
    return sqlite3.connect(next(pathlib.Path(bag).glob('*.db3')))


def odometry_check(in_bag, out_bag, imu_topic='/imu/data', odom_topic='/gnss_ins/odometry'):
    """
    Rows of the output odometry (all, distinct stamps, first stamp) and the input IMU
    samples from that stamp on (the simulator logs IMU at their header stamps).
    """
    with _db(out_bag) as db:
        n, n_distinct, first = db.execute(
            'SELECT COUNT(*), COUNT(DISTINCT m.timestamp), MIN(m.timestamp) FROM messages m '
            'JOIN topics t ON m.topic_id = t.id WHERE t.name = ?', (odom_topic,)).fetchone()
    with _db(in_bag) as db:
        (n_imu_after,) = db.execute(
            'SELECT COUNT(*) FROM messages m JOIN topics t ON m.topic_id = t.id '
            'WHERE t.name = ? AND m.timestamp >= ?', (imu_topic, first or 0)).fetchone()
    return {'odometry_rows': n, 'odometry_distinct_stamps': n_distinct,
            'first_odometry_stamp_s': first * 1e-9 if first else None,
            'imu_from_first_odometry': n_imu_after,
            'odometry_missing': n_imu_after - n_distinct}


def _du_mb(path):
    return sum(f.stat().st_size for f in pathlib.Path(path).rglob('*') if f.is_file()) / 2**20


# ------------------------------------------------------------------ part 1: replay
_LAP_BUG = 'a car climb needs a positive speed'
_ORIGINAL = {}


def _car_segments(seed=None, duration=600.0):
    """
    `sim.scenarios.car_segments` (reference profile) with its laps repeated as its comment
    says, "without the initial standstill": there ``lap = lap[1:]`` inside the loop drops one
    more leading segment every lap, so that lap 6 starts with a climb at rest (ValueError
    from about 2500 s on) and a long enough duration never returns.
    """
    from gnss_ins_fusion.sim import scenarios
    if seed is not None:
        raise ValueError('the soak replaces only the reference profile (seed None)')
    first = _ORIGINAL.get('car_segments', scenarios.car_segments)(None, 600.0)  # lap 1 + 2
    stops = [i for i, seg in enumerate(first) if seg.kind == 'stop']
    lap = first[:stops[1] + 1]                           # the lap ends with its second stop
    segments, total, this = [], 0.0, lap
    while True:
        for seg in this:
            if total + seg.duration + 17.0 > duration:
                segments.append(scenarios.S('stop', 12.0, climb_rate=0.0))
                segments.append(scenarios.S('cruise', max(duration - total - 12.0, 1.0)))
                return segments
            segments.append(seg)
            total += seg.duration
        this = lap[1:]


def simulate_role(argv):
    from gnss_ins_fusion.apps import cli
    from gnss_ins_fusion.sim import scenarios
    _ORIGINAL['car_segments'] = scenarios.car_segments
    scenarios.car_segments = _car_segments
    return cli.main(argv)


def replay_part(a, work):
    py = sys.executable
    res = {'duration_s': a.replay_duration, 'imu_rate_hz': a.rate}
    bag = pathlib.Path(a.bag) if a.bag else work / 'drive'
    if not a.bag:
        args = ['simulate', '--out', str(bag), '--duration', str(a.replay_duration), '--rate',
                str(a.rate)]
        cmd = [py, '-m', 'gnss_ins_fusion.apps.cli', *args]
        print(f'$ {" ".join(cmd[1:])}', flush=True)
        rc, smp, err, ru, t0, t1, out = run_sampled(cmd, 1.0, pss=False, cwd=ROOT)
        cli_error = None
        if rc and any(_LAP_BUG in line for _, line in err):
            # the CLI's drive cannot be planned past ~2500 s (`_car_segments`): the same CLI
            # with the lap repeated as intended
            cli_error = ' '.join(line for _, line in err)
            if bag.exists():
                shutil.rmtree(bag)
            cmd = [py, __file__, '--role', 'simulate', '--', *args]
            print(f'simulate failed: {cli_error}\n$ {" ".join(cmd[1:])}', flush=True)
            rc, smp, err, ru, t0, t1, out = run_sampled(cmd, 1.0, pss=False, cwd=ROOT)
        if rc:
            raise SystemExit(f'simulate failed ({rc}): {out}' + '\n'.join(x for _, x in err))
        peak = max([s['rss_kb'] for s in smp] + [ru['maxrss_kb']]) / MB
        res['simulate'] = {'command': ' '.join(cmd[1:]), 'cli_error': cli_error,
                           'wall_s': t1 - t0, 'output': out.strip(),
                           'cpu_s': ru['user_s'] + ru['sys_s'], 'peak_rss_mb': peak,
                           'bag_mb': _du_mb(bag), 'rss_series': _series(
                               smp, t0, ('rss_kb',), every=max(1, len(smp) // 300))}
        print(f'simulate: {t1 - t0:.0f} s wall, peak RSS {peak:.0f} MB, bag '
              f'{res["simulate"]["bag_mb"]:.0f} MB', flush=True)
    counts_in = bag_counts(bag)
    res['bag'] = {'path': str(bag), 'counts': counts_in, 'mb': _du_mb(bag)}
    out_bag, jpath = work / 'out', work / 'replay.json'
    if out_bag.exists():
        shutil.rmtree(out_bag)
    cmd = [py, '-m', 'gnss_ins_fusion.apps.cli', 'replay', str(bag), '--out', str(out_bag),
           '--json', str(jpath)]
    if a.output_interval:
        cmd += ['--output-interval', str(a.output_interval)]
    print(f'$ {" ".join(cmd[1:])}', flush=True)
    with open(work / 'replay.log', 'w') as log:
        rc, smp, lines, ru, t0, t1, out = run_sampled(cmd, 1.0, pss=True, cwd=ROOT, log=log)
    if rc:
        raise SystemExit(f'replay failed ({rc}): {out}\n' + '\n'.join(x for _, x in lines))
    doc = json.loads(jpath.read_text())
    t_start, t_stream_end, frac = replay_window(lines, t0, t1, a.settle)
    mem = {k: _rel(window_stats(smp, t_start, t_stream_end, k), t0)
           for k in ('rss_kb', 'rss_main_kb', 'pss_kb')}
    mem_children = None
    if mem['rss_kb'] and mem['rss_main_kb']:
        mem_children = {x: mem['rss_kb'][x] - mem['rss_main_kb'][x]
                        for x in ('start_mb', 'end_mb', 'growth_mb', 'slope_mb_per_min')}
    last = smp[-1] if smp else {}
    cpu_window = [s for s in smp if t_start <= s['t'] <= t_stream_end]
    imu_in = counts_in.get('/imu/data', 0)
    imu_engine = doc['counters'].get('imu', 0)
    imu_rejected = sum(n for k, n in doc['rejected_inputs'].items() if k.startswith('/imu/data'))
    odo = odometry_check(bag, out_bag)
    res['replay'] = {
        'command': ' '.join(cmd[1:]), 'wall_s': t1 - t0, 'start_s': t_start - t0,
        'stream_s': t_stream_end - t0, 'fraction_of_bag_in_window': frac,
        'growth_per_hour_of_drive_mb': (mem['rss_kb']['growth_mb'] / frac * 3600.0
                                        / a.replay_duration if frac and mem['rss_kb']
                                        else None),
        'cpu_user_s': ru['user_s'], 'cpu_sys_s': ru['sys_s'],
        'cpu_cores': (ru['user_s'] + ru['sys_s']) / (t1 - t0),
        'cpu_cores_streaming': ((cpu_window[-1]['cpu_s'] - cpu_window[0]['cpu_s'])
                                / (cpu_window[-1]['t'] - cpu_window[0]['t'])
                                if len(cpu_window) > 1 else None),
        'processes': max((s['procs'] for s in smp), default=0),
        'memory_rss_tree': mem['rss_kb'], 'memory_rss_main': mem['rss_main_kb'],
        'memory_rss_children': mem_children, 'memory_pss_tree': mem['pss_kb'],
        'peak_rss_tree_mb': max((s['rss_kb'] for s in smp), default=0) / MB,
        'peak_pss_tree_mb': max((s['pss_kb'] for s in smp), default=0) / MB,
        'vmhwm_main_mb': last.get('hwm_main_kb', 0) / MB,
        'vmhwm_max_process_mb': max((s['hwm_max_kb'] for s in smp), default=0) / MB,
        'maxrss_wait4_mb': ru['maxrss_kb'] / MB,
        'final_rss_tree_mb': last.get('rss_kb', 0) / MB,
        'messages_in': {'read': doc['messages_read'], **counts_in},
        'imu_in_bag': imu_in, 'imu_engine': imu_engine, 'imu_rejected': imu_rejected,
        'imu_lost': imu_in - imu_engine - imu_rejected,
        'messages_out': doc['messages_written'], 'output_bag_mb': _du_mb(out_bag),
        'odometry': odo, 'counters': doc['counters'], 'rejected_inputs': doc['rejected_inputs'],
        'imu_samples_per_second': doc['imu_samples_per_second'],
        'progress': [[round(t - t0, 1), line.strip()] for t, line in lines if '%' in line],
        'rss_series': _series(smp, t0, every=max(1, len(smp) // 600))}
    for k in ('horizontal_rmse_m', 'vertical_rmse_m', 'n_epochs', 'nees_mean'):
        res['replay'][k] = doc.get(k)
    r = res['replay']
    m = r['memory_rss_tree']
    print(f'replay: {r["wall_s"]:.0f} s wall ({r["stream_s"]:.0f} s to the last batch), CPU '
          f'{r["cpu_user_s"] + r["cpu_sys_s"]:.0f} s = {r["cpu_cores"]:.2f} cores; '
          f'{r["processes"]} processes')
    if m:
        print(f'  RSS (tree) {m["start_mb"]:.1f} MB at {m["t_start_s"]} s -> {m["end_mb"]:.1f} '
              f'MB at {m["t_end_s"]} s: growth {m["growth_mb"]:+.1f} MB '
              f'({m["slope_mb_per_min"]:+.2f} MB/min); main '
              f'{r["memory_rss_main"]["growth_mb"]:+.1f} MB, children '
              f'{mem_children["growth_mb"]:+.1f} MB, Pss '
              f'{r["memory_pss_tree"]["growth_mb"]:+.1f} MB; peak RSS tree '
              f'{r["peak_rss_tree_mb"]:.0f} MB (VmHWM main {r["vmhwm_main_mb"]:.0f} MB)')
        if frac:
            print(f'  the window holds {100 * frac:.0f} % of the bag: '
                  f'{r["growth_per_hour_of_drive_mb"]:+.0f} MB per hour of drive')
    print(f'  in: {r["messages_in"]}; IMU lost {r["imu_lost"]} (engine {imu_engine}, '
          f'rejected {imu_rejected}); out: {r["messages_out"]}; odometry missing '
          f'{odo["odometry_missing"]} of {odo["imu_from_first_odometry"]}', flush=True)
    return res


_VARIANTS = {
    'no_truth': 'the bag without its ground-truth topics (nothing collected for the metrics '
                'in the helper; the 10 Hz solution still kept in the main process)',
    'no_truth_no_output': 'no ground truth and no output bag (the filter and the 10 Hz '
                          'solution only)',
}


def variant_role(a):
    """One replay of the attribution (`_VARIANTS`), through the API, as the CLI runs it."""
    from gnss_ins_fusion.drivers.replay import replay
    params = {}
    if a.variant.startswith('no_truth'):
        params = {'topics.truth_fix': '', 'topics.truth_odometry': ''}
    out = None if a.variant.endswith('no_output') else a.out
    r = replay(a.bag, out, params, progress=True)
    m = r.metrics
    print(json.dumps({'written': r.messages_written, 'imu': r.counters.get('imu'),
                      'horizontal_rmse_m': m.horiz_rmse_m if m else None,
                      'nees_full_mean': m.nees_full_mean if m else None}))


def attribution_part(bag, work, settle):
    """The replay again in the `_VARIANTS`: growth of the main process and of its helper."""
    res = {}
    for name, what in _VARIANTS.items():
        out = work / f'out_{name}'
        if out.exists():
            shutil.rmtree(out)
        cmd = [sys.executable, __file__, '--role', 'variant', '--variant', name, '--bag',
               str(bag), '--out', str(out)]
        print(f'$ {" ".join(cmd[1:])}', flush=True)
        rc, smp, lines, _, t0, t1, stdout = run_sampled(cmd, 1.0, pss=True, cwd=ROOT)
        if rc:
            res[name] = {'what': what, 'error': '\n'.join(x for _, x in lines[-5:])}
            print(f'  {name} failed: {res[name]["error"]}', flush=True)
            continue
        ts, te, frac = replay_window(lines, t0, t1, settle)
        tree = _rel(window_stats(smp, ts, te, 'rss_kb'), t0)
        main = _rel(window_stats(smp, ts, te, 'rss_main_kb'), t0)
        doc = json.loads(stdout.strip().splitlines()[-1])
        res[name] = {'what': what, 'wall_s': t1 - t0, 'fraction_of_bag_in_window': frac,
                     'memory_rss_tree': tree,
                     'memory_rss_main': main,
                     'children_growth_mb': tree['growth_mb'] - main['growth_mb'], **doc}
        print(f'  {name}: tree {tree["growth_mb"]:+.1f} MB, main {main["growth_mb"]:+.1f} MB, '
              f'children {tree["growth_mb"] - main["growth_mb"]:+.1f} MB ({t1 - t0:.0f} s); '
              f'{doc}', flush=True)
        shutil.rmtree(out, ignore_errors=True)
    return res


def trace_part(bag, work, fraction):
    out = work / 'trace_out'
    if out.exists():
        shutil.rmtree(out)
    jpath = work / 'trace.json'
    cmd = [sys.executable, __file__, '--role', 'trace', '--bag', str(bag), '--out', str(out),
           '--fraction', str(fraction), '--json-out', str(jpath)]
    print(f'$ {" ".join(cmd[1:])}', flush=True)
    subprocess.run(cmd, check=True, cwd=ROOT)
    doc = json.loads(jpath.read_text())
    for row in doc['top'][:12]:
        print(f'  {row["size_diff_mb"]:+8.2f} MB {row["count_diff"]:+9d} blocks  {row["where"]}: '
              f'{row["code"][:60]}')
    shutil.rmtree(out, ignore_errors=True)
    return doc


def trace_role(a):
    """
    The replay in this process (no helper) under tracemalloc: snapshots at 10 % and at
    the end of the first ``fraction`` of the bag; the growth between them by source line.
    """
    import linecache
    import tracemalloc
    from gnss_ins_fusion.drivers import bag_input
    from gnss_ins_fusion.drivers.replay import replay
    tracemalloc.start(1)
    snaps = {}
    read_events = bag_input.read_events

    def traced(*args, **kw):
        for n_read, total, events in read_events(*args, **kw):
            if 'a' not in snaps and n_read >= 0.1 * a.fraction * total:
                snaps['a'] = (n_read, time.monotonic(), tracemalloc.take_snapshot())
            yield n_read, total, events
            if n_read >= a.fraction * total:
                snaps['b'] = (n_read, time.monotonic(), tracemalloc.take_snapshot())
                return
    bag_input.read_events = traced
    replay(a.bag, a.out, helper=False)
    (na, ta, sa), (nb, tb, sb) = snaps['a'], snaps['b']
    print(f'tracemalloc: snapshots {tb - ta:.0f} s apart')
    stats = sb.compare_to(sa, 'lineno')
    top = [{'where': f'{pathlib.Path(s.traceback[0].filename).name}:{s.traceback[0].lineno}',
            'file': s.traceback[0].filename, 'size_diff_mb': s.size_diff / 2**20,
            'count_diff': s.count_diff, 'size_mb': s.size / 2**20,
            'code': linecache.getline(s.traceback[0].filename, s.traceback[0].lineno).strip()}
           for s in stats[:25]]
    total = sum(s.size_diff for s in stats) / 2**20
    doc = {'fraction_of_bag': a.fraction, 'messages_a': na, 'messages_b': nb,
           'traced_growth_mb': total, 'top': top,
           'note': 'one process (helper=False): reading, filter and writing together'}
    pathlib.Path(a.json_out).write_text(json.dumps(doc, indent=2))
    print(f'tracemalloc: {total:+.1f} MB traced growth between message {na} and {nb}')


# ------------------------------------------------------------------ part 2: live
def receiver_role(a):
    """
    Counts odometry stamps and Imu on DDS, keeps the node's /diagnostics counts, until
    the file ``a.stop`` exists.
    """
    import struct
    import rclpy
    from diagnostic_msgs.msg import DiagnosticArray
    from nav_msgs.msg import Odometry
    from rclpy.qos import qos_profile_sensor_data
    from sensor_msgs.msg import Imu
    rclpy.init()
    node = rclpy.create_node('soak_receiver')
    stamp = struct.Struct('<iI')
    got = {'odom': set(), 'odom_msgs': 0, 'imu': 0, 'diag': []}

    def key(raw):
        sec, nsec = stamp.unpack_from(raw, 4)
        return sec * 1_000_000_000 + nsec

    def on_odom(raw):
        got['odom'].add(key(raw))
        got['odom_msgs'] += 1

    def on_imu(raw):
        got['imu'] += 1

    def on_diag(m):
        for st in m.status:
            if st.name == 'gnss_ins_fusion: fusion_node':
                d = {kv.key: kv.value for kv in st.values}
                got['diag'].append([time.monotonic(), d])
    node.create_subscription(Imu, '/imu/data', on_imu, qos_profile_sensor_data, raw=True)
    node.create_subscription(Odometry, '/gnss_ins/odometry', on_odom, 1000, raw=True)
    node.create_subscription(DiagnosticArray, '/diagnostics', on_diag, 10)
    n = 0
    while True:
        rclpy.spin_once(node, timeout_sec=0.01)
        n += 1
        if n % 50 == 0 and os.path.exists(a.stop):
            break
    diag = got['diag']
    keep = {'input_imu', 'imu', 'input_fix', 'input_vel', 'gnss_pos_accepted',
            'gnss_pos_rejected', 'alignment', 'imu_processing_mean_us', 'imu_processing_max_ms'}
    with open(a.out, 'w') as fh:
        json.dump({'odom': sorted(got['odom']), 'odom_msgs': got['odom_msgs'],
                   'imu': got['imu'], 'diag_last': diag[-1][1] if diag else {},
                   'diag': [[t, {k: v for k, v in d.items() if k in keep}] for t, d in diag]},
                  fh)
    node.destroy_node()
    rclpy.shutdown()


def live_part(a, work):
    py = sys.executable
    env = dict(os.environ, ROS_DOMAIN_ID=str(random.randint(1, 200)),
               ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST')
    pub_out, rec_out, stop = work / 'pub.json', work / 'rec.json', work / 'stop'
    from gnss_ins_fusion.sim import car_drive
    heading = math.degrees(car_drive(duration=1.0, rate=10.0).euler[0, 2])
    cmd = [py, '-m', 'gnss_ins_fusion.ros.fusion_node', '--ros-args', '-p', 'imu.grade:=industrial',
           '-p', f'init.heading_deg:={heading}']
    print(f'$ {" ".join(cmd[1:])}  (ROS_DOMAIN_ID={env["ROS_DOMAIN_ID"]})', flush=True)
    node_log = open(work / 'node.log', 'w')
    t0 = time.monotonic()
    node = subprocess.Popen(cmd, env=env, cwd=ROOT, stdout=node_log, stderr=subprocess.STDOUT)
    sampler = Sampler(node.pid, a.live_interval, pss=False)
    sampler.start()
    rec = subprocess.Popen([py, __file__, '--role', 'receiver', '--out', str(rec_out),
                            '--stop', str(stop)], env=env)
    time.sleep(2.0)
    pcmd = [py, str(HERE / 'live_latency.py'), '--role', 'publisher', '--rate', str(a.live_rate),
            '--duration', str(a.live_duration), '--out', str(pub_out)]
    print(f'$ {" ".join(pcmd[1:])}', flush=True)
    pub = subprocess.run(pcmd, env=env)
    time.sleep(3.5)                       # the node's last /diagnostics (1 Hz) after the end
    stop.touch()
    rec.wait(timeout=60.0)
    sampler.stop()
    node.send_signal(2)
    try:
        node.wait(timeout=20.0)
    except subprocess.TimeoutExpired:
        node.kill()
        node.wait()
    node_log.close()
    if pub.returncode or rec.returncode:
        raise SystemExit('publisher or receiver failed')
    p = json.loads(pub_out.read_text())
    r = json.loads(rec_out.read_text())
    keys, sent = p['keys'], p['sent']
    t_first, t_last = sent[0], sent[-1]
    smp = sampler.samples
    t_start = t_first + a.warmup
    mem = _rel(window_stats(smp, t_start, t_last + a.live_interval, 'rss_kb'), t0)
    win = [s for s in smp if t_start <= s['t'] <= t_last + a.live_interval]
    cpu = ((win[-1]['cpu_s'] - win[0]['cpu_s']) / (win[-1]['t'] - win[0]['t'])
           if len(win) > 1 else None)
    allw = [s for s in smp if t_first <= s['t'] <= t_last + a.live_interval]
    cpu_all = ((allw[-1]['cpu_s'] - allw[0]['cpu_s']) / (allw[-1]['t'] - allw[0]['t'])
               if len(allw) > 1 else None)
    diag = r['diag_last']
    node_in = int(diag.get('input_imu', -1))
    node_used = int(diag.get('imu', -1))
    odom = set(r['odom'])
    first_odom = min(odom) if odom else None
    after = [k for k in keys if first_odom is not None and k >= first_odom]
    missing = [k for k in after if k not in odom]
    key_set = set(keys)
    res = {
        'command': ' '.join(cmd[1:]), 'publisher': ' '.join(pcmd[1:]),
        'imu_rate_hz': a.live_rate, 'gnss_rate_hz': 5.0, 'duration_s': a.live_duration + 5.0,
        'publish_wall_s': t_last - t_first, 'warmup_s': a.warmup,
        'sample_interval_s': a.live_interval, 'memory_rss': mem,
        'peak_rss_mb': max((s['rss_kb'] for s in smp), default=0) / MB,
        'vmhwm_mb': smp[-1]['hwm_main_kb'] / MB if smp else None,
        'cpu_cores_after_warmup': cpu, 'cpu_cores_while_publishing': cpu_all,
        'imu_published': len(keys), 'imu_received_by_node': node_in,
        'imu_used_by_engine': node_used, 'imu_lost': len(keys) - node_in,
        'imu_received_by_receiver': r['imu'],
        'odometry_received': len(odom), 'odometry_messages': r['odom_msgs'],
        'odometry_not_for_a_published_imu': len(odom - key_set),
        'first_odometry_s': (first_odom * 1e-9 - 1000.0) if first_odom else None,
        'imu_from_first_odometry': len(after), 'odometry_lost': len(missing),
        'odometry_lost_at_s': [round(k * 1e-9 - 1000.0, 4) for k in missing[:200]],
        'node_diagnostics_last': diag,
        'diagnostics_series': [[round(t - t0, 1), d] for t, d in r['diag'][::10]],
        'rss_series': _series(smp, t0, ('rss_kb', 'cpu_s'))}
    print(f'live: {len(keys)} Imu published at {a.live_rate:.0f} Hz over '
          f'{t_last - t_first:.0f} s; node counted {node_in} (lost {len(keys) - node_in}), '
          f'engine {node_used}; odometry received {len(odom)} of {len(after)} due '
          f'(lost {len(missing)})')
    if mem:
        print(f'  node RSS {mem["start_mb"]:.1f} MB at {mem["t_start_s"]} s -> '
              f'{mem["end_mb"]:.1f} MB at {mem["t_end_s"]} s: growth {mem["growth_mb"]:+.2f} '
              f'MB ({mem["slope_mb_per_min"]:+.3f} MB/min), peak {res["peak_rss_mb"]:.1f} MB; '
              f'CPU {cpu:.2f} of one core after warm-up', flush=True)
    return res


# ------------------------------------------------------------------ main
def main():
    ap = argparse.ArgumentParser()
    ap.add_argument('--part', choices=('replay', 'live', 'both'), default='both')
    ap.add_argument('--duration', type=float, help='duration of every selected part [s]')
    ap.add_argument('--replay-duration', type=float, default=3600.0)
    ap.add_argument('--rate', type=float, default=1000.0, help='replay IMU rate [Hz]')
    ap.add_argument('--bag', help='replay this simulated bag (no simulate step)')
    ap.add_argument('--output-interval', type=float, default=0.0)
    ap.add_argument('--settle', type=float, default=10.0)
    ap.add_argument('--trace', type=float, nargs='?', const=0.2, default=None,
                    metavar='FRACTION')
    ap.add_argument('--live-duration', type=float, default=600.0)
    ap.add_argument('--live-rate', type=float, default=400.0)
    ap.add_argument('--live-interval', type=float, default=2.0)
    ap.add_argument('--warmup', type=float, default=30.0)
    ap.add_argument('--keep', help='work directory to keep (bags, logs); default a temporary one')
    ap.add_argument('--attribution', action='store_true',
                    help='replay again without the ground truth, and without outputs too: '
                    'whose memory grows')
    ap.add_argument('--role', choices=('receiver', 'trace', 'simulate', 'variant'))
    ap.add_argument('--variant', choices=tuple(_VARIANTS))
    ap.add_argument('--out')
    ap.add_argument('--stop')
    ap.add_argument('--fraction', type=float)
    ap.add_argument('--json-out')
    ap.add_argument('rest', nargs='*', help=argparse.SUPPRESS)
    a = ap.parse_args()
    if a.role == 'receiver':
        return receiver_role(a)
    if a.role == 'trace':
        return trace_role(a)
    if a.role == 'simulate':
        return simulate_role(a.rest)
    if a.role == 'variant':
        return variant_role(a)
    if a.duration:
        a.replay_duration = a.live_duration = a.duration
    if a.keep:
        work = pathlib.Path(a.keep)
        work.mkdir(parents=True, exist_ok=True)
        tmp = None
    else:
        tmp = tempfile.TemporaryDirectory(prefix='soak_')
        work = pathlib.Path(tmp.name)
    when = time.strftime('%Y-%m-%dT%H:%M:%S')
    git = subprocess.run(['git', 'status', '--porcelain', '--untracked-files=no'], cwd=ROOT,
                         capture_output=True, text=True).stdout.split('\n')
    head = subprocess.run(['git', 'rev-parse', 'HEAD'], cwd=ROOT, capture_output=True,
                          text=True).stdout.strip()
    common = {'date': when, 'git_head': head,
              'git_modified': [x[3:] for x in git if x.strip()], 'host_cpus': os.cpu_count(),
              'load_average_at_start': os.getloadavg(),
              'note': 'CPU = user+sys s of the process tree / wall s; 2 shared cores: noisy'}
    # quick checks (other durations) do not overwrite the results of the full soak
    name_replay = 'soak_replay' + ('' if a.replay_duration == 3600.0 and a.rate == 1000.0
                                   else f'_{a.replay_duration:.0f}s_{a.rate:.0f}hz')
    name_live = 'soak_live' + ('' if a.live_duration == 600.0 and a.live_rate == 400.0
                               else f'_{a.live_duration:.0f}s_{a.live_rate:.0f}hz')
    try:
        if a.part in ('replay', 'both'):
            res = replay_part(a, work)
            print(f'wrote {write(name_replay, {**common, **res})}', flush=True)
            bag = pathlib.Path(res['bag']['path'])
            if a.attribution:
                res['attribution'] = attribution_part(bag, work, a.settle)
                print(f'wrote {write(name_replay, {**common, **res})}', flush=True)
            if a.trace:
                res['tracemalloc'] = trace_part(bag, work, a.trace)
                print(f'wrote {write(name_replay, {**common, **res})}', flush=True)
        if a.part in ('live', 'both'):
            res = live_part(a, work)
            print(f'wrote {write(name_live, {**common, **res})}', flush=True)
    finally:
        if tmp is not None:
            tmp.cleanup()
    return 0


if __name__ == '__main__':
    sys.exit(main())
