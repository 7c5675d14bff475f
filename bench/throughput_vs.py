"""
Engine throughput of this checkout against another checkout's, on the same samples.

    python bench/throughput_vs.py --other /work/baseline [--duration 300] [--repeat 3]
                                  [--together]

Each checkout is timed in its own subprocess (the package name is the same).  By default the
two alternate, other then this, ``repeat`` times, so both see the same machine load in turn;
``--together`` runs the two at the same time instead (one per core), each going ``repeat``
times round the configurations: on a machine shared with other jobs both then see the same
load at the same time.  Each worker simulates the same drive with the same seeds from its own
simulator and prints a digest of the IMU samples and fixes, so a mismatch of the inputs is
seen.  Engine samples/s are compared directly (the bare mechanization loop changed between
versions), by wall clock and by process CPU time (less sensitive to other jobs), as the
ratio of the medians and as the median of the ratios of the runs made at the same time (or
in turn).  The other
checkout's configuration for a row is the closest it has: before vehicle.kind the defaults
were GNSS only, so its 'default' row is the land-vehicle configuration (NHC, ZUPT) on 15
states.
"""

import argparse
import hashlib
import json
import os
import pathlib
import subprocess
import sys
import time

THIS_ROOT = pathlib.Path(__file__).resolve().parent.parent

# row -> (params for a checkout with vehicle.kind, params for one without)
CAR = {'states.scale_factors': True, 'nhc.enable': True, 'zupt.enable': True}
ROWS = {'gnss_15_states': ({'vehicle.kind': 'free'}, {}),
        'gnss_21_states': ({'vehicle.kind': 'free', 'states.scale_factors': True},
                           {'states.scale_factors': True}),
        'car_21_states_nhc_zupt': (CAR, CAR),
        'default_ground': ({}, {'nhc.enable': True, 'zupt.enable': True})}


def worker(duration, rows, repeat):
    """Time this process's package on the drive; print one JSON line."""
    import numpy as np
    from gnss_ins_fusion.core import config
    from gnss_ins_fusion.sim import scenarios
    from gnss_ins_fusion.sim.experiment import gnss_measurements
    from gnss_ins_fusion.sim.gnss_sim import GnssConfig, simulate_gnss
    from gnss_ins_fusion.sim.imu_sim import simulate_imu
    try:
        from gnss_ins_fusion.core.engine import runner
        from gnss_ins_fusion.core.engine.ins_engine import InsEngine
        from gnss_ins_fusion.core.nav.imu_grades import preset
    except ImportError:
        from gnss_ins_fusion.core import runner
        from gnss_ins_fusion.core.engine import InsEngine
        from gnss_ins_fusion.core.imu_grades import preset
    params_py = pathlib.Path(config.__file__).with_name('params.py')
    has_kind = params_py.exists() and "'vehicle.kind'" in params_py.read_text()
    truth = scenarios.car_drive(duration=duration, rate=200.0)
    imu = simulate_imu(truth, preset('industrial'), seed=1)
    gnss = simulate_gnss(truth, GnssConfig(rate=10.0), seed=2)
    meas = gnss_measurements(gnss)
    digest = hashlib.sha1(np.ascontiguousarray(imu.gyro).tobytes()
                          + np.ascontiguousarray(imu.accel).tobytes()
                          + np.ascontiguousarray(gnss.lat).tobytes()
                          + np.ascontiguousarray(gnss.vel_ned).tobytes()).hexdigest()[:12]
    out = {'digest': digest, 'samples': len(imu.t), 'rates': {name: [] for name in rows},
           'cpu_rates': {name: [] for name in rows}, 'final': {}}
    for _ in range(repeat):
        for name in rows:
            params = ROWS[name][0 if has_kind else 1]
            eng = InsEngine(config.engine_config(dict(params, **{'imu.grade': 'industrial'})))
            t0, c0 = time.perf_counter(), time.process_time()
            sol = runner.run(eng, imu.t, imu.gyro, imu.accel, meas, interval=0.1)
            out['rates'][name].append(len(imu.t) / (time.perf_counter() - t0))
            out['cpu_rates'][name].append(len(imu.t) / (time.process_time() - c0))
            final = [float(sol.lat[-1]), float(sol.lon[-1]), float(sol.h[-1])]
            if out['final'].setdefault(name, final) != final:
                out['final'][name] = None       # not the same solution every time
    print('RESULT ' + json.dumps(out))


def start_worker(root, duration, rows, repeat):
    """Start `worker` with ``root`` first on the path; return the process."""
    env = dict(os.environ, PYTHONPATH=str(root))
    cmd = [sys.executable, __file__, '--worker', '--duration', str(duration),
           '--rows', ','.join(rows), '--repeat', str(repeat)]
    return subprocess.Popen(cmd, env=env, cwd=str(root), stdout=subprocess.PIPE, text=True)


def result(proc):
    """Wait for a worker; return its result."""
    out, _ = proc.communicate()
    if proc.returncode:
        raise RuntimeError(f'worker failed ({proc.returncode})')
    line = [ln for ln in out.splitlines() if ln.startswith('RESULT ')][-1]
    return json.loads(line[len('RESULT '):])


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[1])
    ap.add_argument('--other', default='/work/baseline')
    ap.add_argument('--duration', type=float, default=300.0)
    ap.add_argument('--repeat', type=int, default=3)
    ap.add_argument('--rows', default=','.join(ROWS))
    ap.add_argument('--together', action='store_true',
                    help='run the two checkouts at the same time')
    ap.add_argument('--worker', action='store_true')
    a = ap.parse_args()
    rows = a.rows.split(',')
    if a.worker:
        worker(a.duration, rows, a.repeat)
        return
    roots = (('other', a.other), ('this', THIS_ROOT))
    runs = {'other': [], 'this': []}
    if a.together:
        procs = [(who, start_worker(root, a.duration, rows, a.repeat)) for who, root in roots]
        for who, proc in procs:
            runs[who].append(result(proc))
    else:
        for _ in range(a.repeat):
            for who, root in roots:
                runs[who].append(result(start_worker(root, a.duration, rows, 1)))
    print(f'inputs: other {runs["other"][0]["digest"]}, this {runs["this"][0]["digest"]}, '
          f'{runs["this"][0]["samples"]} samples; '
          + ('together' if a.together else 'alternating'))
    for key, label in (('rates', 'wall clock'), ('cpu_rates', 'process CPU time')):
        print(f'engine samples/s by {label}, medians of {a.repeat} (runs):')
        for name in rows:
            med, txt = {}, {}
            for who in runs:
                rates = [v for r in runs[who] for v in r[key][name]]
                med[who] = sorted(rates)[len(rates) // 2]
                txt[who] = ' '.join(f'{v:.0f}' for v in rates)
            pairs = sorted(x / y for x, y in zip(
                [v for r in runs['this'] for v in r[key][name]],
                [v for r in runs['other'] for v in r[key][name]]))
            print(f'  {name:24s}: this {med["this"]:6.0f} ({txt["this"]})  other '
                  f'{med["other"]:6.0f} ({txt["other"]})  this/other '
                  f'{med["this"] / med["other"]:.3f}, median of the runs\' ratios '
                  f'{pairs[len(pairs) // 2]:.3f}')
    same = all(r['final'] == runs['this'][0]['final'] and None not in r['final'].values()
               for r in runs['this'])
    print('final positions of this checkout identical across repeats:', same)


if __name__ == '__main__':
    main()
