"""
Issue 7: IMU noise identification by Allan variance, measured.

    python bench/allan.py [--part presets,seeds,nees,long] [--seeds 20] [--long-hours 10]

presets: a 2 h static recording of each of the consumer, industrial and tactical presets
    (flicker bias, the datasheet meaning of bias instability; `sim.static_imu`) written as a
    ROS 2 bag at 200 Hz and run through the whole tool (`allan_tool.analyse`): ARW, VRW and
    bias instability of every axis against the preset.  Done when ARW / VRW are within 10 %
    and bias instability within 30 %.
seeds: the same check in memory over ``--static-seeds`` further seeds (2, 3, ...): the worst
    error per seed.
nees: for each preset, the 10-minute car drive of the same IMU (1 Hz GNSS with three 60 s
    outages, then without them) over ``--seeds`` seeds, the filter run with the preset's
    (true) parameters and with the parameters the tool recovered from that IMU's 2 h
    recording: Monte Carlo NEES (position, full 9) and the share of epochs inside the 95 %
    band, side by side.  Twice: the flicker-bias IMU of `presets`, and the same grades with
    the filter's own Gauss-Markov bias model (static recording and drive).
long: ``--long-hours`` at 400 Hz (10 h = 14.4 million samples per axis) of the industrial
    preset written as a ROS 2 bag (not timed), then `gnss-ins-fusion allan` on it in a child
    process: its wall time and peak resident memory (GNU time), against the same for a
    bag of a tenth of the length, measured in the same run (the ratio shows whether memory
    is bounded).
"""

import argparse
import json
from pathlib import Path
import shutil
import subprocess
import sys
import tempfile
import time

from _common import GNSS_ONLY, pmap, ROOT, write
from gnss_ins_fusion.analysis import evaluation
from gnss_ins_fusion.apps import allan_report, allan_tool
from gnss_ins_fusion.core.nav.imu_grades import preset
from gnss_ins_fusion.drivers.static_bag import write_static
from gnss_ins_fusion.sim.experiment import run_drive
from gnss_ins_fusion.sim.gnss_sim import GnssConfig
import numpy as np

GRADES = ('consumer', 'industrial', 'tactical')
GNSS = GnssConfig(rate=1.0, sigma_h=1.5, sigma_v=3.0, sigma_vel=0.1,
                  outages=((150.0, 210.0), (300.0, 360.0), (440.0, 500.0)))
FILTER = {**GNSS_ONLY, 'states.scale_factors': True}


def _truth(spec):
    return {'arw': spec.arw, 'vrw': spec.vrw, 'gyro_bi': spec.gyro_bias_instability,
            'accel_bi': spec.accel_bias_instability}


def part_presets(tmp, hours=2.0, rate=200.0, bias_model='flicker'):
    out = {}
    for grade in GRADES:
        spec = preset(grade)
        bag = Path(tmp) / f'static_{grade}_{bias_model}'
        write_static(bag, spec, hours * 3600.0, rate, seed=1, bias_model=bias_model)
        t0 = time.perf_counter()
        rep = allan_tool.analyse(bag)
        elapsed = time.perf_counter() - t0
        summ = allan_report.summary(rep)
        truth = _truth(spec)
        rows = {}
        for sensor, rw_key, bi_key in (('gyro', 'arw', 'gyro_bi'), ('accel', 'vrw', 'accel_bi')):
            for axis, f in zip('xyz', summ[sensor]):
                rows[f'{sensor}_{axis}'] = {
                    'random_walk': f['random_walk'], 'random_walk_true': truth[rw_key],
                    'random_walk_error': f['random_walk'] / truth[rw_key] - 1.0,
                    'random_walk_tau': f['random_walk_tau'],
                    'bias_instability': f['bias_instability'],
                    'bias_instability_true': truth[bi_key],
                    'bias_instability_error': f['bias_instability'] / truth[bi_key] - 1.0,
                    'bias_instability_rel': f['bias_instability_rel'],
                    'rate_random_walk': f['rate_random_walk'], 'warnings': f['warnings']}
        worst_rw = max(abs(r['random_walk_error']) for r in rows.values())
        worst_bi = max(abs(r['bias_instability_error']) for r in rows.values())
        out[grade] = {'axes': rows, 'config': summ['config'], 'warnings': rep.warnings,
                      'analyse_s': elapsed, 'samples': summ['samples'],
                      'worst_random_walk_error': worst_rw, 'worst_bias_instability_error':
                      worst_bi, 'pass': (worst_rw <= 0.10 and worst_bi <= 0.30)
                      if bias_model == 'flicker' else None}
        print(f'[presets {bias_model}] {grade}: {summ["samples"]} samples analysed in '
              f'{elapsed:.1f} s')
        for name, r in rows.items():
            u_rw = 'deg/sqrt(h)' if name.startswith('gyro') else 'm/s/sqrt(h)'
            u_bi = 'deg/h' if name.startswith('gyro') else 'mg'
            print(f'    {name}: random walk {r["random_walk"]:.4g} {u_rw} (true '
                  f'{r["random_walk_true"]:g}, {100 * r["random_walk_error"]:+.1f} %); bias '
                  f'instability {r["bias_instability"]:.4g} {u_bi} (true '
                  f'{r["bias_instability_true"]:g}, {100 * r["bias_instability_error"]:+.1f} %, '
                  f'+-{100 * r["bias_instability_rel"]:.0f} % 1-sigma)')
        verdict = {True: 'PASS', False: 'FAIL',
                   None: '(no datasheet floor to meet)'}[out[grade]['pass']]
        print(f'    worst: random walk {100 * worst_rw:.1f} %, bias instability '
              f'{100 * worst_bi:.1f} % -> {verdict}; config {summ["config"]}')
    return out


def part_seeds(seeds, hours=2.0, rate=200.0):
    """
    Measure the presets' spread over seeds.

    The same 2 h flicker recordings, analysed in memory (core only, no bag), worst
    random-walk and bias-instability error over the six axes.
    """
    from gnss_ins_fusion.analysis import allan_fit
    from gnss_ins_fusion.core.nav import units
    from gnss_ins_fusion.analysis.allan import AllanAccumulator
    from gnss_ins_fusion.sim.static_imu import StaticImu
    out = {}
    for grade in GRADES:
        spec = preset(grade)
        truth_rw = [units.arw_to_si(spec.arw)] * 3 + [units.vrw_to_si(spec.vrw)] * 3
        truth_bi = ([units.deg_per_h_to_si(spec.gyro_bias_instability)] * 3
                    + [units.mg_to_si(spec.accel_bias_instability)] * 3)
        rows = []
        for seed in seeds:
            acc = AllanAccumulator(1.0 / rate)
            for _, gyro, accel in StaticImu(spec, rate, seed=seed).chunks(hours * 3600.0):
                acc.add(np.hstack((gyro, accel)))
            r = acc.result()
            fits = [allan_fit.fit_axis(r.tau, r.adev[:, c], r.rel_error, r.duration)
                    for c in range(6)]
            rows.append({'seed': seed,
                         'worst_random_walk_error': max(abs(f.white.value / v - 1.0)
                                                        for f, v in zip(fits, truth_rw)),
                         'worst_bias_instability_error': max(
                             abs(f.bias_instability.value / v - 1.0)
                             for f, v in zip(fits, truth_bi))})
        out[grade] = rows
        print(f'[seeds] {grade}: worst random-walk error per seed '
              + ' '.join(f'{100 * r["worst_random_walk_error"]:.1f}' for r in rows)
              + ' %; worst bias-instability error '
              + ' '.join(f'{100 * r["worst_bias_instability_error"]:.1f}' for r in rows) + ' %')
    return out


def _drive(job):
    grade, seed, params, outages, bias_model = job
    cfg = GNSS if outages else GNSS.replace(outages=())
    r = run_drive(grade, seed=seed, gnss_config=cfg, params=params, bias_model=bias_model)
    return r.metrics


def part_nees(presets, seeds, jobs, outages=True, bias_model='flicker'):
    out = {}
    for grade in GRADES:
        recovered = dict(FILTER)
        recovered.update(presets[grade]['config'])
        res = {}
        for label, params in (('true', dict(FILTER)), ('recovered', recovered)):
            runs = pmap(_drive, [(grade, s, params, outages, bias_model) for s in seeds], jobs)
            agg = evaluation.aggregate(runs)
            res[label] = {'params': params, 'mc_nees': agg['mc_nees'],
                          'horiz_rmse_m': float(np.mean([m.horiz_rmse_m for m in runs])),
                          'outage_drift_median_m': float(np.median(np.concatenate(
                              [m.outage_drift_m for m in runs]))) if outages else None}
            for k, v in agg['mc_nees'].items():
                drift = res[label]['outage_drift_median_m']
                print(f'[nees {bias_model}{"" if outages else " no outages"}] {grade} '
                      f'{label:9s} {k:4s}: MC '
                      f'NEES mean {v["mean"]:.3f}, band [{v["lo"]:.3f}, {v["hi"]:.3f}], epochs in '
                      f'band {v["in_band"]:.3f}; horiz RMSE {res[label]["horiz_rmse_m"]:.3f} m'
                      + (f', median outage drift {drift:.2f} m' if outages else ''))
        out[grade] = res
    return out


def _child(args):
    """
    Run the CLI in a child process.

    (wall s, that child's peak RSS MB, stdout).  The peak comes from /usr/bin/time (GNU time's %M):
    the rusage of a child forked from this process would count this process's own pages, which the
    child shares until it execs.
    """
    timer = shutil.which('time') or '/usr/bin/time'
    cmd = [sys.executable, '-m', 'gnss_ins_fusion.apps.cli', *args]
    with tempfile.NamedTemporaryFile('r', suffix='.time') as stamp:
        t0 = time.perf_counter()
        proc = subprocess.run([timer, '-f', '%M', '-o', stamp.name, *cmd],
                              capture_output=True, text=True, cwd=ROOT)
        wall = time.perf_counter() - t0
        if proc.returncode:
            raise RuntimeError(proc.stderr)
        peak_kb = float(open(stamp.name).read().split()[-1])
    return wall, peak_kb / 1024.0, proc.stdout


def part_long(tmp, hours, rate=400.0):
    out = {}
    for label, h in (('tenth', hours / 10.0), ('full', hours)):
        bag = Path(tmp) / f'long_{label}'
        t0 = time.perf_counter()
        n = write_static(bag, preset('industrial'), h * 3600.0, rate, seed=2)
        written = time.perf_counter() - t0
        size = sum(f.stat().st_size for f in bag.iterdir())
        wall, rss, stdout = _child(['allan', str(bag), '--out', str(Path(tmp) / f'rep_{label}')])
        out[label] = {'hours': h, 'samples_per_axis': n, 'bag_bytes': size,
                      'write_s': written, 'analyse_wall_s': wall, 'peak_rss_mb': rss}
        print(f'[long] {label}: {n} samples per axis ({h:g} h at {rate:g} Hz, bag '
              f'{size / 1e9:.2f} GB written in {written:.0f} s): analysed in {wall:.1f} s, '
              f'peak RSS {rss:.0f} MB')
        print('    ' + '\n    '.join(stdout.splitlines()[:14]))
        shutil.rmtree(bag)
    out['time_ratio'] = out['full']['analyse_wall_s'] / out['tenth']['analyse_wall_s']
    out['rss_ratio'] = out['full']['peak_rss_mb'] / out['tenth']['peak_rss_mb']
    print(f'[long] 10x the data: {out["time_ratio"]:.2f}x the time, {out["rss_ratio"]:.2f}x the '
          f'peak memory')
    return out


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument('--part', default='presets,seeds,nees,long')
    ap.add_argument('--seeds', type=int, default=20)
    ap.add_argument('--jobs', type=int, default=None)
    ap.add_argument('--long-hours', type=float, default=10.0)
    ap.add_argument('--static-seeds', type=int, default=10,
                    help='seeds of the `seeds` part (2, 3, ...; seed 1 is `presets`)')
    a = ap.parse_args()
    parts = a.part.split(',')
    res = {}
    t0 = time.perf_counter()
    with tempfile.TemporaryDirectory(prefix='allan_bench_') as tmp:
        if 'presets' in parts or 'nees' in parts:
            res['presets'] = part_presets(tmp)
        if 'nees' in parts:
            seeds = list(range(a.seeds))
            res['presets_gauss_markov'] = part_presets(tmp, bias_model='gauss_markov')
            for bm, pres in (('flicker', res['presets']),
                             ('gauss_markov', res['presets_gauss_markov'])):
                for outages in (True, False):
                    key = f'nees/{bm}/' + ('outages' if outages else 'no_outages')
                    res[key] = part_nees(pres, seeds, a.jobs, outages, bm)
        if 'seeds' in parts:
            res['seeds'] = part_seeds(list(range(2, 2 + a.static_seeds)))
        if 'long' in parts:
            res['long'] = part_long(tmp, a.long_hours)
    res['elapsed_s'] = time.perf_counter() - t0
    print(f'elapsed {res["elapsed_s"]:.0f} s; wrote', write('allan', json.loads(json.dumps(
        res, default=float))))


if __name__ == '__main__':
    main()
