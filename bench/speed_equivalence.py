"""
Check what a speed-up changed: the same outputs, bit for bit, or how far apart, on two checkouts.

    python bench/speed_equivalence.py --other /work/main [--duration 120]
                                      [--scenarios car_vibration,rover_hills,...|all] [--seed 0]
    python bench/speed_equivalence.py --ref 55b0bf9 ...

``--ref COMMIT`` compares against that commit of this repository, exported by ``git archive``
into a temporary directory (a checkout's uncommitted edits are not what it names: a working
tree edited by someone else made a bit-identical change look like a 0.4 m difference).
``--scenarios all``: every scenario of the set (`gnss_ins_fusion.sim.scenario_set.names`).

Each checkout runs in its own subprocess (the package name is the same) by this file in
worker mode: the four configurations of `throughput_vs` on its car drive, and the named
scenarios of the scenario set (`bench/scenarios.py`'s engine parameters, grade and lever arm
only).  A worker prints, per case, a SHA-1 of every output array of `runner.run` (time,
position, velocity, attitude, biases, covariance, status), of every innovation record
(time, kind, innovation, NIS, verdict) and of the counters.  The report lists the cases
whose digests differ; for those it gives the largest position [m], velocity [m/s] and
attitude [deg] differences (from the arrays the workers also save), so that a difference at
the last bit
(a numerically equivalent rewrite: 1e-9 m) is told from a real one.  Exit status 0 when
every case is identical or within ``--tol-m`` / ``--tol-deg``.
"""

import argparse
import hashlib
import json
import os
import pathlib
import subprocess
import sys
import tempfile

import numpy as np

THIS_ROOT = pathlib.Path(__file__).resolve().parent.parent
SCENARIOS = ('car_vibration', 'car_time_offset', 'car_tilted_imu', 'car_logging_gap',
             'stand_then_drive', 'rover_hills', 'parked_glitches', 'drive_glitches',
             'car_correlated_fixes')
CAR = {'states.scale_factors': True, 'nhc.enable': True, 'zupt.enable': True}
ROWS = {'gnss_15_states': {'vehicle.kind': 'free'},
        'gnss_21_states': {'vehicle.kind': 'free', 'states.scale_factors': True},
        'car_21_states_nhc_zupt': CAR,
        'default_ground': {}}


def _digest(sol):
    """Return the SHA-1 of a `Solution`'s arrays, records and counters."""
    h = hashlib.sha1()
    for name in ('t', 'lat', 'lon', 'h', 'vel_ned', 'quat_nb', 'gyro_bias', 'accel_bias',
                 'P'):
        h.update(np.ascontiguousarray(getattr(sol, name), dtype=float).tobytes())
    h.update(' '.join(map(str, sol.status)).encode())
    for rec in sol.records:
        h.update(f'{rec.kind} {rec.time!r} {rec.nis!r} {rec.accepted} {rec.reason}'.encode())
        h.update(np.ascontiguousarray(rec.y, dtype=float).tobytes())
    h.update(json.dumps(sorted(sol.counters.items())).encode())
    return h.hexdigest()[:16]


def worker(duration, scenarios, seed, out_dir):
    """Run every case on this process's package; print one JSON line of digests."""
    sys.path.insert(0, str(pathlib.Path(__file__).resolve().parent))
    from gnss_ins_fusion.core import config
    from gnss_ins_fusion.core.engine import runner
    from gnss_ins_fusion.core.engine.ins_engine import InsEngine
    from gnss_ins_fusion.core.nav.imu_grades import preset
    from gnss_ins_fusion.sim import scenario_set, scenarios as sim_scenarios
    from gnss_ins_fusion.sim.experiment import gnss_measurements
    from gnss_ins_fusion.sim.gnss_sim import GnssConfig, simulate_gnss
    from gnss_ins_fusion.sim.imu_sim import simulate_imu
    import scenarios as bench_scenarios
    out = {}

    def keep(name, sol):
        out[name] = _digest(sol)
        np.savez(os.path.join(out_dir, name + '.npz'), t=sol.t, lat=sol.lat, lon=sol.lon,
                 h=sol.h, vel_ned=sol.vel_ned, quat_nb=sol.quat_nb)

    truth = sim_scenarios.car_drive(duration=duration, rate=200.0)
    imu = simulate_imu(truth, preset('industrial'), seed=1)
    gnss = simulate_gnss(truth, GnssConfig(rate=10.0), seed=2)
    meas = gnss_measurements(gnss)
    for name, params in ROWS.items():
        eng = InsEngine(config.engine_config(dict(params, **{'imu.grade': 'industrial'})))
        keep(name, runner.run(eng, imu.t, imu.gyro, imu.accel, meas, interval=0.1))
    for name in scenarios:
        sc = scenario_set.build(name, seed)
        gyro, accel = sc.imu.gyro, sc.imu.accel
        if bool(np.any(sc.mount_rpy_deg)) and sc.mount_known:
            gyro, accel = gyro @ sc.imu.mat_bi.T, accel @ sc.imu.mat_bi.T
        eng = InsEngine(config.engine_config(bench_scenarios.engine_params(sc)))
        keep(name, runner.run(eng, sc.imu.t, gyro, accel, sc.measurements, interval=0.1))
    print('RESULT ' + json.dumps(out))


def run(root, args, out_dir):
    """Run the worker on checkout ``root``; return its digests."""
    env = dict(os.environ, PYTHONPATH=str(root))
    cmd = [sys.executable, __file__, '--worker', '--duration', str(args.duration),
           '--scenarios', args.scenarios, '--seed', str(args.seed), '--out', out_dir]
    res = subprocess.run(cmd, env=env, cwd=str(root), stdout=subprocess.PIPE, text=True,
                         check=True)
    line = [ln for ln in res.stdout.splitlines() if ln.startswith('RESULT ')][-1]
    return json.loads(line[len('RESULT '):])


def _max_diffs(a, b):
    """Return the largest position [m], attitude [deg] differences, their times [s], velocity."""
    if a['t'].shape != b['t'].shape or not np.array_equal(a['t'], b['t']):
        return (float('nan'),) * 5
    if not a['t'].size:
        return 0.0, 0.0, 0.0, 0.0, 0.0
    dn = (a['lat'] - b['lat']) * 6.37e6
    de = (a['lon'] - b['lon']) * 6.37e6 * np.cos(a['lat'])
    dpos = np.sqrt(dn * dn + de * de + (a['h'] - b['h']) ** 2)
    # rotation angle between the two attitudes from the chord d of the unit quaternions
    # (q and -q alike): 4 asin(d / 2), exact to the last bit near zero (2 acos(q_a . q_b)
    # is not: its floor is 2e-6 deg)
    qa, qb = a['quat_nb'], b['quat_nb']
    chord = np.minimum(np.linalg.norm(qa - qb, axis=1), np.linalg.norm(qa + qb, axis=1))
    angle = 4.0 * np.arcsin(np.clip(0.5 * chord, 0.0, 1.0))
    i, j = int(np.argmax(dpos)), int(np.argmax(angle))
    dvel = float(np.max(np.linalg.norm(a['vel_ned'] - b['vel_ned'], axis=1)))
    return (float(dpos[i]), float(np.degrees(angle[j])), float(a['t'][i] - a['t'][0]),
            float(a['t'][j] - a['t'][0]), dvel)


def _export(commit, tmp):
    """Export ``commit`` of this repository into ``tmp``/ref (git archive); return the path."""
    dest = os.path.join(tmp, 'ref')
    os.mkdir(dest)
    archive = subprocess.run(['git', '-C', str(THIS_ROOT), 'archive', commit],
                             stdout=subprocess.PIPE, check=True).stdout
    subprocess.run(['tar', '-x', '-C', dest], input=archive, check=True)
    return dest


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[1])
    ap.add_argument('--other', default='/work/main')
    ap.add_argument('--ref', default=None,
                    help='a commit of this repository to compare against (instead of --other)')
    ap.add_argument('--duration', type=float, default=120.0)
    ap.add_argument('--scenarios', default=','.join(SCENARIOS))
    ap.add_argument('--seed', type=int, default=0)
    ap.add_argument('--worker', action='store_true')
    ap.add_argument('--out', default=None)
    ap.add_argument('--tol-m', type=float, default=1e-6,
                    help='largest position difference counted as equivalent [m]')
    ap.add_argument('--tol-deg', type=float, default=1e-6,
                    help='largest attitude difference counted as equivalent [deg]')
    a = ap.parse_args()
    names = [s for s in a.scenarios.split(',') if s]
    if names == ['all']:
        from gnss_ins_fusion.sim import scenario_set
        names = scenario_set.names()
        a.scenarios = ','.join(names)
    if a.worker:
        worker(a.duration, names, a.seed, a.out)
        return
    with tempfile.TemporaryDirectory() as tmp:
        dirs = {who: os.path.join(tmp, who) for who in ('other', 'this')}
        for d in dirs.values():
            os.mkdir(d)
        other = run(_export(a.ref, tmp) if a.ref else a.other, a, dirs['other'])
        this = run(THIS_ROOT, a, dirs['this'])
        same = close = 0
        for name in other:
            if other[name] == this.get(name):
                same += 1
                print(f'  {name:24s} identical ({this[name]})')
                continue
            dpos, datt, t_pos, t_att, dvel = _max_diffs(
                *(np.load(os.path.join(dirs[w], name + '.npz')) for w in ('other', 'this')))
            ok = dpos <= a.tol_m and datt <= a.tol_deg
            close += ok
            print(f'  {name:24s} {"within tolerance" if ok else "DIFFERENT"}: largest '
                  f'position difference {dpos:.3g} m (at {t_pos:.1f} s), attitude {datt:.3g} deg '
                  f'(at {t_att:.1f} s of the output), velocity {dvel:.3g} m/s')
        print(f'{same} of {len(other)} cases identical, {close} more within {a.tol_m:g} m '
              f'and {a.tol_deg:g} deg')
    sys.exit(0 if same + close == len(other) else 1)


if __name__ == '__main__':
    main()
