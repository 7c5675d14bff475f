"""Soak helpers: /proc sampling of a process tree, its memory windows, and the bags' counts."""

import math
import os
import pathlib
import re
import sqlite3
import subprocess
import threading
import time

import numpy as np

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
    Sample a process tree every ``interval`` s until `stop`.

    Per sample the monotonic time, VmRSS/VmHWM/Pss [kB] of the root and summed over its
    descendants, and the tree's user+sys CPU seconds (live processes, each with its reaped
    children).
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
    Run ``cmd``, sampled (`Sampler`).

    Its stderr lines are kept with their monotonic times (and copied to ``log``).  Returns
    (returncode, samples, stderr lines, rusage dict, t_start, t_end, stdout).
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
    Return the measuring window of a replay from its progress lines.

    (t_start, t_end, fraction of the bag's messages read in between) from the progress lines
    ``replay:  10% (n/total messages)``: from ``settle`` s after the start but not before
    the 10 % line (the helper's start-up), to the 100 % line.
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


def rel(stats, t0):
    if stats:
        stats['t_start_s'] = round(stats['t_start_s'] - t0, 1)
        stats['t_end_s'] = round(stats['t_end_s'] - t0, 1)
    return stats


def series(samples, t0, keys=('rss_kb', 'rss_main_kb', 'pss_kb', 'cpu_s'), every=1):
    """Return a thinned time series for the JSON: [t - t0, key...] rows (MB for the kB keys)."""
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
    Count the rows of the output odometry against the input IMU samples.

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


def du_mb(path):
    return sum(f.stat().st_size for f in pathlib.Path(path).rglob('*') if f.is_file()) / 2**20
