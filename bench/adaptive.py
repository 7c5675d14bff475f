"""
Adaptive process noise and robust weighting on a car drive with vibration-inflated IMU noise.

    python bench/adaptive.py [--duration 300] [--seeds 3] [--vibration 4]

The IMU is simulated with its white noise (ARW, VRW) ``--vibration`` times the grade's
(in sigma; vibration in motion), the filter is configured with the grade's own (static)
figure, as a user with a datasheet or an Allan plot would.  For each configuration the table
gives, after a 60 s convergence: the mean GNSS-velocity NIS/dof (every tested one, clipped at
the gate as the adaptation's window does), its 30 s windowed value (median over the run),
the share of GNSS velocities rejected, the position NEES/3, the horizontal RMSE and the final
adaptive scale.  A second table compares hard rejection with Huber and IGG-III weighting of
the GNSS position and velocity on the same drive with outliers (bursts of 10 m position noise
and 2 m/s velocity spikes on 5 % of the epochs, from 60 s on: the start is another matter).
"""

import argparse

from _common import GNSS_ONLY, write
from gnss_ins_fusion.analysis import evaluation
from gnss_ins_fusion.core.config import engine_config
from gnss_ins_fusion.core.engine import runner
from gnss_ins_fusion.core.engine.ins_engine import InsEngine
from gnss_ins_fusion.core.nav.imu_grades import preset
from gnss_ins_fusion.sim import scenarios
from gnss_ins_fusion.sim.experiment import gnss_measurements
from gnss_ins_fusion.sim.gnss_sim import GnssConfig, simulate_gnss
from gnss_ins_fusion.sim.imu_sim import simulate_imu
import numpy as np

GRADE = ['consumer']               # the grade of the run (set by main)
CAR = {'states.scale_factors': True, 'nhc.enable': True}


def _vel_outliers(meas, seed, share=0.05, size=2.0):
    """Add a ``size`` m/s spike to ``share`` of the GNSS velocities after 60 s (in place)."""
    rng = np.random.default_rng(seed)
    for _, m in meas:
        if m.kind == 'gnss_vel' and m.time > 60.0 and rng.random() < share:
            m.vel_ned = m.vel_ned + rng.normal(0.0, size, 3)
    return meas


def run(truth, imu, gnss, params, outliers=False, seed=0):
    """One engine run; returns the figures of the module docstring."""
    meas = gnss_measurements(gnss)
    if outliers:
        meas = _vel_outliers(meas, seed)
    eng = InsEngine(engine_config(dict({'imu.grade': GRADE[0], **GNSS_ONLY}, **params)))
    sol = runner.run(eng, imu.t, imu.gyro, imu.accel, meas, interval=0.1)
    t0 = sol.t[0] + 60.0
    m = evaluation.evaluate(sol, truth, P=sol.P, t_start=t0)
    recs = [r for r in sol.records if r.kind == 'gnss_vel' and r.time >= t0]
    nis = np.array([min(r.nis, r.threshold) / r.dof for r in recs])
    t = np.array([r.time for r in recs])
    win = [nis[(t > s - 30.0) & (t <= s)].mean() for s in np.arange(t0 + 30.0, t[-1], 5.0)]
    return {'vel_nis_dof': float(nis.mean()), 'vel_nis_dof_30s_median': float(np.median(win)),
            'vel_rejected': float(np.mean([not r.accepted for r in recs])),
            'nees_pos_3': float(m.nees_pos_mean / 3.0), 'horiz_rmse_m': float(m.horiz_rmse_m),
            'q_scale': float(eng.health.q_scale), 'resets': int(eng.counters['resets']),
            'lockouts': int(sum(v for k, v in eng.counters.items() if 'lockout' in k))}


def table(title, rows):
    print(f'\n{title}')
    print(f"{'configuration':34s} {'velNIS/d':>8s} {'win30':>6s} {'rej%':>5s} {'NEES/3':>7s} "
          f"{'RMSE m':>7s} {'lambda':>6s} {'resets':>6s}")
    for name, r in rows.items():
        print(f"{name:34s} {r['vel_nis_dof']:8.2f} {r['vel_nis_dof_30s_median']:6.2f} "
              f"{100 * r['vel_rejected']:5.1f} {r['nees_pos_3']:7.2f} {r['horiz_rmse_m']:7.3f} "
              f"{r['q_scale']:6.1f} {r['resets']:6.1f}")


def mean_rows(per_seed):
    keys = per_seed[0].keys()
    return {k: float(np.mean([r[k] for r in per_seed])) for k in keys}


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[1])
    ap.add_argument('--duration', type=float, default=300.0)
    ap.add_argument('--seeds', type=int, default=3)
    ap.add_argument('--vibration', type=float, default=4.0)
    ap.add_argument('--grade', default='consumer')
    ap.add_argument('--rate', type=float, default=1.0, help='GNSS rate [Hz]')
    ap.add_argument('--sigma-vel', type=float, default=0.03, help='GNSS velocity sigma [m/s]')
    ap.add_argument('--only', default='', help='run only configurations containing this')
    a = ap.parse_args()
    GRADE[0] = a.grade
    truth = scenarios.car_drive(duration=a.duration, rate=100.0)
    spec = preset(a.grade)
    shaken = spec.replace(arw=spec.arw * a.vibration, vrw=spec.vrw * a.vibration)
    gcfg = GnssConfig(rate=a.rate, sigma_h=1.0, sigma_v=2.0, sigma_vel=a.sigma_vel)
    configs = {
        'honest IMU, adapt off': (spec, {'adapt.enable': False}, False),
        'honest IMU, adapt on': (spec, {}, False),
        f'{a.vibration:g}x noise, adapt off': (shaken, {'adapt.enable': False}, False),
        f'{a.vibration:g}x noise, adapt on': (shaken, {}, False),
        f'{a.vibration:g}x noise, NHC, adapt off': (
            shaken, dict(CAR, **{'adapt.enable': False}), False),
        f'{a.vibration:g}x noise, NHC, adapt on': (shaken, CAR, False),
        f'{a.vibration:g}x noise, told {a.vibration:g}x': (
            shaken, {'adapt.enable': False, 'imu.arw': shaken.arw, 'imu.vrw': shaken.vrw},
            False)}
    for scheme in ('none', 'huber', 'igg3'):
        configs[f'outliers, robust {scheme}'] = (
            shaken, {'gate.gnss_pos.robust': scheme, 'gate.gnss_vel.robust': scheme}, True)
    out = {}
    configs = {k: v for k, v in configs.items() if a.only in k}
    for name, (sim_spec, params, outliers) in configs.items():
        per_seed = []
        for seed in range(a.seeds):
            imu = simulate_imu(truth, sim_spec, seed=seed)
            cfg = gcfg.replace(bursts=((60.0, a.duration, 0.05, 10.0),)) if outliers else gcfg
            gnss = simulate_gnss(truth, cfg, seed=seed + 1000)
            per_seed.append(run(truth, imu, gnss, params, outliers, seed))
        out[name] = mean_rows(per_seed)
    table(f'car drive {a.duration:g} s, {a.grade} grade, {a.rate:g} Hz GNSS (velocity sigma '
          f'{a.sigma_vel:g} m/s), mean of {a.seeds} seeds',
          {k: v for k, v in out.items() if not k.startswith('outliers')})
    table('outliers (5 % bursts of 10 m, 5 % 2 m/s velocity spikes), '
          f'{a.vibration:g}x noise, adapt on',
          {k: v for k, v in out.items() if k.startswith('outliers')})
    print('wrote', write('adaptive', {'args': vars(a), 'runs': out}))


if __name__ == '__main__':
    main()
