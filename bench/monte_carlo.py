"""
Done-2/3: Monte Carlo over seeds on the 10-minute simulated car drive.

    python bench/monte_carlo.py [--seeds 20] [--jobs 2] [--quick]

Part A (accuracy and honesty): industrial MEMS, 1 Hz GNSS (1.5 m horizontal, 3 m vertical
sigma, 0.1 m/s velocity sigma).  Reports the filtered horizontal RMSE against the raw GNSS
horizontal RMSE on the same runs, and the Monte Carlo average NEES with its N-run 95% band.
Run for GNSS position + velocity and position only.

Part B (outages): the same drive with three 60 s GNSS outages after convergence, for the
consumer, industrial and tactical presets: median and max of the per-outage max drift.

Part A runs GNSS aiding only (21 states with scale factors), with GNSS position + velocity
and with position only, and the land-vehicle configuration (scale factors, NHC, ZUPT) for
comparison; part B runs the land-vehicle configuration and, to show their effect, the same
without NHC/ZUPT.  Errors count from 60 s after navigation starts.
"""

import argparse
import time

from _common import CAR_PARAMS, GNSS_ONLY as _FREE, pmap, write
from gnss_ins_fusion.analysis import evaluation
from gnss_ins_fusion.sim.experiment import run_drive
from gnss_ins_fusion.sim.gnss_sim import GnssConfig
import numpy as np

GNSS = GnssConfig(rate=1.0, sigma_h=1.5, sigma_v=3.0, sigma_vel=0.1)
OUTAGES = ((150.0, 210.0), (300.0, 360.0), (440.0, 500.0))


def _one(job):
    grade, seed, velocity, outages, params = job
    cfg = GNSS.replace(outages=outages)
    r = run_drive(grade, seed=seed, gnss_config=cfg, params=params, velocity=velocity)
    return {'grade': grade, 'seed': seed, 'metrics': r.metrics,
            'raw_gnss_horiz_rmse_m': r.raw_gnss_horiz_rmse_m,
            'counters': dict(r.engine.counters)}


GNSS_ONLY = {**_FREE, 'states.scale_factors': True}


def part_a(seeds, jobs):
    out = {}
    for label, params, velocity in (('gnss_only/pos_vel', GNSS_ONLY, True),
                                    ('gnss_only/pos_only', GNSS_ONLY, False),
                                    ('car/pos_vel', CAR_PARAMS, True)):
        runs = pmap(_one, [('industrial', s, velocity, (), params) for s in seeds], jobs)
        agg = evaluation.aggregate([r['metrics'] for r in runs])
        filt = np.array([r['metrics'].horiz_rmse_m for r in runs])
        raw = np.array([r['raw_gnss_horiz_rmse_m'] for r in runs])
        name = label
        out[name] = {
            'filter_params': params,
            'n_runs': len(runs),
            'filtered_horiz_rmse_m_mean': float(filt.mean()),
            'raw_gnss_horiz_rmse_m_mean': float(raw.mean()),
            'ratio_filtered_over_raw': float(filt.mean() / raw.mean()),
            'ratio_per_run_max': float(np.max(filt / raw)),
            'vert_rmse_m_mean': float(np.mean([r['metrics'].vert_rmse_m for r in runs])),
            'heading_rmse_deg_mean': float(np.mean([r['metrics'].heading_rmse_deg
                                                    for r in runs])),
            'mc_nees': {k: {kk: vv for kk, vv in v.items() if kk != 'per_epoch_values'}
                        for k, v in agg['mc_nees'].items()},
        }
        o = out[name]
        print(f'[A:{name}] horiz RMSE filtered {o["filtered_horiz_rmse_m_mean"]:.3f} m vs raw '
              f'{o["raw_gnss_horiz_rmse_m_mean"]:.3f} m -> ratio '
              f'{o["ratio_filtered_over_raw"]:.3f} (worst run {o["ratio_per_run_max"]:.3f})')
        for k, v in o['mc_nees'].items():
            print(f'    MC NEES {k}: mean {v["mean"]:.3f}, band [{v["lo"]:.3f}, {v["hi"]:.3f}], '
                  f'epochs in band {v["in_band"]:.3f}')
    return out


def part_b(seeds, jobs):
    out = {}
    for label, params in (('car', CAR_PARAMS), ('no_nhc_zupt', GNSS_ONLY)):
        for grade in ('consumer', 'industrial', 'tactical'):
            runs = pmap(_one, [(grade, s, True, OUTAGES, params) for s in seeds], jobs)
            drift = np.concatenate([r['metrics'].outage_drift_m for r in runs])
            out[f'{label}/{grade}'] = {
                'n_outages': int(drift.size), 'median_m': float(np.median(drift)),
                'p90_m': float(np.percentile(drift, 90)), 'max_m': float(drift.max())}
            o = out[f'{label}/{grade}']
            print(f'[B:{label}] {grade:10s} per-outage max drift: median {o["median_m"]:.2f} m, '
                  f'p90 {o["p90_m"]:.2f} m, max {o["max_m"]:.2f} m over {o["n_outages"]} '
                  f'outages')
    return out


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument('--seeds', type=int, default=20)
    ap.add_argument('--jobs', type=int, default=None)
    ap.add_argument('--part', choices=('a', 'b', 'ab'), default='ab')
    a = ap.parse_args()
    seeds = list(range(a.seeds))
    t0 = time.perf_counter()
    res = {'gnss': {'rate_hz': GNSS.rate, 'sigma_h_m': GNSS.sigma_h, 'sigma_v_m': GNSS.sigma_v,
                    'sigma_vel_m_s': GNSS.sigma_vel}, 'outages_s': OUTAGES,
           'car_params': CAR_PARAMS}
    if 'a' in a.part:
        res['accuracy'] = part_a(seeds, a.jobs)
    if 'b' in a.part:
        res['outages'] = part_b(seeds, a.jobs)
    res['elapsed_s'] = time.perf_counter() - t0
    print(f'elapsed {res["elapsed_s"]:.0f} s; wrote', write('monte_carlo', res))


if __name__ == '__main__':
    main()
