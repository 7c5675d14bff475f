"""Soak part 1: a long simulated drive replayed, its memory and message counts (`soak`)."""

import json
import os
import pathlib
import shutil
import subprocess
import sys
import time

from _common import ROOT
from soak_proc import (bag_counts, du_mb, MB, odometry_check, rel, replay_window,
                       run_sampled, series, window_stats)

SOAK = os.path.join(os.path.dirname(os.path.abspath(__file__)), 'soak.py')


# ------------------------------------------------------------------ part 1: replay
_LAP_BUG = 'a car climb needs a positive speed'
_ORIGINAL = {}


def _car_segments(seed=None, duration=600.0):
    """
    Plan `sim.scenarios.car_segments` (reference profile) with its laps repeated as intended.

    As its comment says, "without the initial standstill": there ``lap = lap[1:]`` inside
    the loop drops one more leading segment every lap, so that lap 6 starts with a climb at
    rest (ValueError from about 2500 s on) and a long enough duration never returns.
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
            cmd = [py, SOAK, '--role', 'simulate', '--', *args]
            print(f'simulate failed: {cli_error}\n$ {" ".join(cmd[1:])}', flush=True)
            rc, smp, err, ru, t0, t1, out = run_sampled(cmd, 1.0, pss=False, cwd=ROOT)
        if rc:
            raise SystemExit(f'simulate failed ({rc}): {out}' + '\n'.join(x for _, x in err))
        peak = max([s['rss_kb'] for s in smp] + [ru['maxrss_kb']]) / MB
        res['simulate'] = {'command': ' '.join(cmd[1:]), 'cli_error': cli_error,
                           'wall_s': t1 - t0, 'output': out.strip(),
                           'cpu_s': ru['user_s'] + ru['sys_s'], 'peak_rss_mb': peak,
                           'bag_mb': du_mb(bag), 'rss_series': series(
                               smp, t0, ('rss_kb',), every=max(1, len(smp) // 300))}
        print(f'simulate: {t1 - t0:.0f} s wall, peak RSS {peak:.0f} MB, bag '
              f'{res["simulate"]["bag_mb"]:.0f} MB', flush=True)
    counts_in = bag_counts(bag)
    res['bag'] = {'path': str(bag), 'counts': counts_in, 'mb': du_mb(bag)}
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
    mem = {k: rel(window_stats(smp, t_start, t_stream_end, k), t0)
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
        'messages_out': doc['messages_written'], 'output_bag_mb': du_mb(out_bag),
        'odometry': odo, 'counters': doc['counters'], 'rejected_inputs': doc['rejected_inputs'],
        'imu_samples_per_second': doc['imu_samples_per_second'],
        'progress': [[round(t - t0, 1), line.strip()] for t, line in lines if '%' in line],
        'rss_series': series(smp, t0, every=max(1, len(smp) // 600))}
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


VARIANTS = {
    'no_truth': 'the bag without its ground-truth topics (nothing collected for the metrics '
                'in the helper; the 10 Hz solution still kept in the main process)',
    'no_truth_no_output': 'no ground truth and no output bag (the filter and the 10 Hz '
                          'solution only)',
}


def variant_role(a):
    """One replay of the attribution (`VARIANTS`), through the API, as the CLI runs it."""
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
    """Replay again in the `VARIANTS`: growth of the main process and of its helper."""
    res = {}
    for name, what in VARIANTS.items():
        out = work / f'out_{name}'
        if out.exists():
            shutil.rmtree(out)
        cmd = [sys.executable, SOAK, '--role', 'variant', '--variant', name, '--bag',
               str(bag), '--out', str(out)]
        print(f'$ {" ".join(cmd[1:])}', flush=True)
        rc, smp, lines, _, t0, t1, stdout = run_sampled(cmd, 1.0, pss=True, cwd=ROOT)
        if rc:
            res[name] = {'what': what, 'error': '\n'.join(x for _, x in lines[-5:])}
            print(f'  {name} failed: {res[name]["error"]}', flush=True)
            continue
        ts, te, frac = replay_window(lines, t0, t1, settle)
        tree = rel(window_stats(smp, ts, te, 'rss_kb'), t0)
        main = rel(window_stats(smp, ts, te, 'rss_main_kb'), t0)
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
    cmd = [sys.executable, SOAK, '--role', 'trace', '--bag', str(bag), '--out', str(out),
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
    Replay in this process (no helper) under tracemalloc.

    Snapshots at 10 % and at the end of the first ``fraction`` of the bag; the growth
    between them by source line.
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
