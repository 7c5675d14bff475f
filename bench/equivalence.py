"""
Compare the engine before and after a refactoring on the same inputs.

    python bench/equivalence.py [--old /work/baseline] [--new .] [--cases a,b] [--keep DIR]

Each case is run twice, in a subprocess per code tree (``PYTHONPATH`` set to it), by this
same file in worker mode: the simulated car drive loosely coupled with 15 and 21 states, the
land vehicle (NHC, ZUPT and wheel odometry), AHRS attitude aiding, the tightly coupled
simulation (`sim.experiment_tight`, with a 3-satellite window), GNSS outages with a
position step and ramp (the gate and the watchdog at work), the same glitches with robust
weighting, a lever-arm drive (the antenna velocity model), and the real Husky bag replay.
The report gives, per case, the largest difference of position [m], velocity [m/s],
attitude [rad], covariance (relative to its diagonal) and the counters that differ.
Worker mode understands the old layout (``gnss_ins_fusion.core.engine`` a module) and the
new one (a package), so one script serves both trees.
"""

import argparse
import importlib
import json
import math
import os
import pathlib
import subprocess
import sys
import tempfile

import numpy as np

HERE = pathlib.Path(__file__).resolve()
ROOT = HERE.parent.parent
DATA = ROOT.parent / 'shared' / 'data'
CASES = ('loose15', 'loose21', 'land', 'ahrs', 'tight', 'outage_fault', 'robust_glitch',
         'lever_arm', 'husky')


def _module(*names):
    """Import the first of the dotted module names that imports (old or new layout)."""
    for name in names:
        try:
            return importlib.import_module(name)
        except ImportError:
            continue
    raise ImportError(f'none of {names}')


def _attr(obj_names, attr):
    """Attribute ``attr`` of the first module of ``obj_names`` that has it."""
    for name in obj_names:
        try:
            mod = importlib.import_module(name)
        except ImportError:
            continue
        if hasattr(mod, attr):
            return getattr(mod, attr)
    raise ImportError(f'{attr} not in {obj_names}')


def _engine_parts():
    engine_cls = _attr(('gnss_ins_fusion.core.engine.ins_engine',
                        'gnss_ins_fusion.core.engine'), 'InsEngine')
    runner = _module('gnss_ins_fusion.core.engine.runner', 'gnss_ins_fusion.core.runner')
    config = _module('gnss_ins_fusion.core.config')
    return engine_cls, runner, config


def _solution(sol, counters):
    return {'t': np.asarray(sol.t), 'lat': np.asarray(sol.lat), 'lon': np.asarray(sol.lon),
            'h': np.asarray(sol.h), 'vel_ned': np.asarray(sol.vel_ned),
            'quat_nb': np.asarray(sol.quat_nb), 'P': np.asarray(sol.P),
            'counters': json.dumps({k: int(v) for k, v in counters.items()})}


def _drive(params=None, gnss_config=None, extra=None, duration=300.0, seed=3, grade='industrial'):
    """Simulate a car drive with GNSS fixes (and ``extra`` measurements from the truth)."""
    from gnss_ins_fusion.sim import scenarios
    from gnss_ins_fusion.sim.experiment import gnss_measurements
    from gnss_ins_fusion.sim.gnss_sim import GnssConfig, simulate_gnss
    from gnss_ins_fusion.sim.imu_sim import simulate_imu
    engine_cls, runner, config = _engine_parts()
    imu_grades = _module('gnss_ins_fusion.core.nav.imu_grades', 'gnss_ins_fusion.core.imu_grades')
    truth = scenarios.car_drive(duration=duration, rate=100.0)
    imu = simulate_imu(truth, imu_grades.preset(grade), seed=seed)
    cfg = gnss_config or GnssConfig(rate=1.0, sigma_h=1.5, sigma_v=3.0, sigma_vel=0.1)
    gnss = simulate_gnss(truth, cfg, seed=seed + 1000)
    # vehicle.kind free: no NHC/ZUPT unless the case asks (a tree before the key ignores it)
    p = {'imu.grade': grade, 'gnss.lever_arm': list(cfg.lever_arm), 'vehicle.kind': 'free'}
    p.update(params or {})
    engine = engine_cls(config.engine_config(p))
    meas = gnss_measurements(gnss)
    if extra is not None:
        meas += extra(truth)
    sol = runner.run(engine, imu.t, imu.gyro, imu.accel, meas, interval=0.1)
    return _solution(sol, engine.counters)


def _odometry(truth):
    vehicle = _module('gnss_ins_fusion.core.aiding.vehicle', 'gnss_ins_fusion.core.aiding_vehicle')
    rng = np.random.default_rng(7)
    out = []
    step = 10                       # 10 Hz from the 100 Hz truth
    for k in range(0, len(truth.t), step):
        v_b = truth.mat_nb[k].T @ truth.vel_ned[k]
        out.append((float(truth.t[k]), vehicle.WheelOdometry(
            float(truth.t[k]), v_b[0] + 0.05 * rng.standard_normal(), 0.05)))
    return out


def _attitude(truth):
    ahrs = _module('gnss_ins_fusion.core.aiding.ahrs', 'gnss_ins_fusion.core.aiding_attitude')
    rng = np.random.default_rng(8)
    out = []
    sigma = np.radians([0.5, 0.5, 2.0])
    for k in range(0, len(truth.t), 10):
        q = truth.quat_nb[k] + 0.002 * rng.standard_normal(4)
        out.append((float(truth.t[k]), ahrs.AttitudeAiding(float(truth.t[k]), q,
                                                           np.diag(sigma ** 2))))
    return out


def _tight():
    from gnss_ins_fusion.sim.experiment_tight import run_tight_loose
    from gnss_ins_fusion.sim.gnss_raw_sim import RawGnssConfig
    nav = str(DATA / 'gsdc2022' / 'brdc1190.21n')
    cfg = RawGnssConfig(nav_file=nav, windows=((120.0, 180.0, 3),), lever_arm=(0.5, 0.2, -1.0))
    res = run_tight_loose(seed=1, raw_config=cfg, duration=240.0, modes=('tight',),
                          params={'tight.iono_model_error': 0.2,
                                  'tight.tropo_model_error': 0.12})['tight']
    return _solution(res.solution, res.engine.counters)


def _husky():
    replay = _module('gnss_ins_fusion.drivers.replay', 'gnss_ins_fusion.replay')
    cli = _module('gnss_ins_fusion.apps.cli', 'gnss_ins_fusion.cli')
    bag = DATA / 'rosbag1' / 'test1.bag'
    yaml_file = ROOT / 'config' / 'husky_test1.yaml'
    if hasattr(replay, 'replay_topics'):
        # the new tree: the one YAML carries the mount and the topics
        params = dict(cli.load_params(yaml_file), **{'vehicle.kind': 'free'})
        res = replay.replay(bag, None, params, helper=False)
    else:
        conv = _module('gnss_ins_fusion.conversions')
        params = {k: v for k, v in cli.load_params(yaml_file).items()
                  if not k.startswith(('input.', 'output.', 'topics.'))}
        res = replay.replay(bag, None, params,
                            topics=replay.ReplayTopics(fix='/fix', vel=None),
                            mat_flu_imu=conv.imu_mount((90.0, 0.0, 0.0)), helper=False)
    s = res.solution
    out = {k: np.asarray(s[k]) for k in ('t', 'lat', 'lon', 'h', 'vel_ned', 'quat_nb', 'P')}
    out['counters'] = json.dumps({k: int(v) for k, v in res.counters.items()})
    return out


def run_case(name):
    """Return the solution of case ``name`` with the code on ``sys.path``."""
    from gnss_ins_fusion.sim.gnss_sim import GnssConfig
    faults = GnssConfig(rate=1.0, outages=((100.0, 130.0),),
                        steps=((160.0, 175.0, (25.0, -10.0, 0.0)),),
                        ramps=((200.0, 240.0, 0.5, (1.0, 0.0, 0.0)),))
    if name == 'loose15':
        return _drive()
    if name == 'loose21':
        return _drive({'states.scale_factors': True}, seed=4)
    if name == 'land':
        return _drive({'states.scale_factors': True, 'nhc.enable': True, 'zupt.enable': True},
                      GnssConfig(rate=1.0, outages=((150.0, 200.0),)), _odometry, seed=5)
    if name == 'ahrs':
        return _drive({}, GnssConfig(rate=1.0), _attitude, seed=6, grade='consumer')
    if name == 'tight':
        return _tight()
    if name == 'outage_fault':
        return _drive({}, faults, seed=7)
    if name == 'robust_glitch':
        return _drive({'gate.gnss_pos.robust': 'igg3'}, faults, seed=7)
    if name == 'lever_arm':
        return _drive({}, GnssConfig(rate=5.0, lever_arm=(1.2, -0.4, -1.5)), seed=8)
    if name == 'husky':
        return _husky()
    raise ValueError(name)


def _pos_ned(a, b):
    """NED difference [m] of two geodetic tracks (small differences)."""
    r = 6.378137e6
    return np.column_stack([(a['lat'] - b['lat']) * r,
                            (a['lon'] - b['lon']) * r * np.cos(b['lat']), -(a['h'] - b['h'])])


def compare(a, b):
    """Largest differences between two solutions (same sampling)."""
    if a['t'].shape != b['t'].shape or not np.array_equal(a['t'], b['t']):
        n = min(len(a['t']), len(b['t']))
        note = f'output times differ ({len(a["t"])} vs {len(b["t"])} epochs)'
        a = {k: (v[:n] if isinstance(v, np.ndarray) and v.ndim else v) for k, v in a.items()}
        b = {k: (v[:n] if isinstance(v, np.ndarray) and v.ndim else v) for k, v in b.items()}
    else:
        note = ''
    if not len(a['t']):
        return {'note': 'no output'}
    # rotation angle between the attitudes: |q_a - q_b| = 2 sin(angle / 4)
    sign = np.where(np.sum(a['quat_nb'] * b['quat_nb'], axis=1) < 0.0, -1.0, 1.0)
    chord = np.linalg.norm(a['quat_nb'] - sign[:, None] * b['quat_nb'], axis=1)
    att = 4.0 * np.arcsin(np.minimum(0.5 * chord, 1.0))
    da, db = np.einsum('nii->ni', a['P']), np.einsum('nii->ni', b['P'])
    scale = np.sqrt(da[:, :, None] * db[:, None, :])
    ca, cb = json.loads(str(a['counters'])), json.loads(str(b['counters']))
    diff = {k: (ca.get(k, 0), cb.get(k, 0)) for k in sorted(set(ca) | set(cb))
            if ca.get(k, 0) != cb.get(k, 0)}
    return {'epochs': int(len(a['t'])),
            'pos_m': float(np.max(np.linalg.norm(_pos_ned(a, b), axis=1))),
            'vel_m_s': float(np.max(np.abs(a['vel_ned'] - b['vel_ned']))),
            'att_rad': float(np.max(att)),
            'cov_rel': float(np.max(np.abs(a['P'] - b['P']) / np.maximum(scale, 1e-300))),
            'counters_differ': diff, 'note': note}


def _worker(cases, out_dir):
    for name in cases:
        np.savez(pathlib.Path(out_dir) / f'{name}.npz', **run_case(name))


def _run_tree(tree, cases, out_dir):
    env = dict(os.environ, PYTHONPATH=str(tree))
    subprocess.run([sys.executable, str(HERE), '--worker', ','.join(cases), '--out', out_dir],
                   env=env, check=True, cwd=str(tree))


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[1])
    ap.add_argument('--old', default='/work/baseline')
    ap.add_argument('--new', default=str(ROOT))
    ap.add_argument('--cases', default=','.join(CASES))
    ap.add_argument('--keep', default=None, help='keep the solutions in this folder')
    ap.add_argument('--worker', default=None, help=argparse.SUPPRESS)
    ap.add_argument('--out', default=None, help=argparse.SUPPRESS)
    a = ap.parse_args()
    cases = a.cases.split(',')
    if a.worker:
        # the venv's editable install would fill in modules missing from the tree on
        # PYTHONPATH with the other tree's: only the tree on the path may answer
        sys.meta_path[:] = [f for f in sys.meta_path
                            if 'editable' not in str(getattr(f, '__module__', '')).lower()]
        _worker(a.worker.split(','), a.out)
        return 0
    base = a.keep or tempfile.mkdtemp(prefix='equivalence_')
    dirs = {}
    for label, tree in (('old', a.old), ('new', a.new)):
        dirs[label] = os.path.join(base, label)
        os.makedirs(dirs[label], exist_ok=True)
        _run_tree(tree, cases, dirs[label])
    report = {}
    for name in cases:
        old = dict(np.load(os.path.join(dirs['old'], f'{name}.npz')))
        new = dict(np.load(os.path.join(dirs['new'], f'{name}.npz')))
        report[name] = compare(old, new)
        r = report[name]
        if 'pos_m' in r:
            print(f'{name:14s} {r["epochs"]:6d} epochs  pos {r["pos_m"]:.3e} m  '
                  f'vel {r["vel_m_s"]:.3e} m/s  att {r["att_rad"]:.3e} rad  '
                  f'cov {r["cov_rel"]:.3e}  {r["note"]}')
        else:
            print(f'{name:14s} {r["note"]}')
        if r.get('counters_differ'):
            print(f'{"":14s} counters (old, new): {r["counters_differ"]}')
    return 0 if all(math.isfinite(r.get('pos_m', 0.0)) for r in report.values()) else 1


if __name__ == '__main__':
    sys.exit(main())
