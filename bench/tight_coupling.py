"""
Issue 4, Done 4 and 5: tightly against loosely coupled fusion on simulated raw GNSS.

    python bench/tight_coupling.py [--seeds 10] [--duration 600]

Both couplings get the same IMU (industrial MEMS, 100 Hz) and the same 1 Hz observation
tables from `sim.gnss_raw_sim` over the real GPS broadcast constellation of
``../shared/data/gsdc2022/brdc1190.21n`` (code noise 0.5 m and multipath 0.5 m at zenith,
20 % Klobuchar and 5 % troposphere model errors, a TCXO clock); the loosely coupled filter
gets the single-point fixes of those tables.  The filter's atmosphere-error parameters match
the simulator's (``tight.iono_model_error`` 0.2, ``tight.tropo_model_error`` 0.12 m).

- Urban canyon (Done 4): 120 s (200-320 s) with only the 3 highest satellites: the largest
  horizontal error in the window, tight against loose (which has no fix there: free
  inertial).  Also 1 and 2 satellites.
- Full sky (Done 5): horizontal and 3-D RMSE after 60 s, and the Monte Carlo NEES (the
  per-epoch average over seeds, against its chi-square 95 % band), for both.
"""

import argparse

from _common import pmap, ROOT, write
from gnss_ins_fusion.core.nav import earth
from gnss_ins_fusion.sim.experiment_tight import horizontal_error_in, run_tight_loose
from gnss_ins_fusion.sim.gnss_raw_sim import RawGnssConfig
import numpy as np
from scipy import stats

NAV = str(ROOT.parent / 'shared' / 'data' / 'gsdc2022' / 'brdc1190.21n')
MATCHED = {'tight.iono_model_error': 0.2, 'tight.tropo_model_error': 0.12}
WINDOW = (200.0, 320.0)


def _canyon(args):
    seed, n_sats, duration = args
    cfg = RawGnssConfig(nav_file=NAV, windows=((WINDOW[0], WINDOW[1], n_sats),))
    res = run_tight_loose(seed=seed, raw_config=cfg, duration=duration, params=MATCHED)
    return {m: {'window_max_horizontal_m': horizontal_error_in(r, *WINDOW),
                'resets': r.engine.counters.get('resets', 0),
                'rejected': r.engine.counters.get('gnss_raw_rejected', 0)}
            for m, r in res.items()}


def _full_sky(args):
    seed, duration = args
    res = run_tight_loose(seed=seed, raw_config=RawGnssConfig(nav_file=NAV),
                          duration=duration, params=MATCHED)
    out = {}
    for m, r in res.items():
        sol, tr = r.solution, r.truth
        k = sol.t >= sol.t[0] + 60.0
        ref = tr.interpolate(sol.t[k])
        d = np.array([earth.lla_to_ned(a, b, c, a0, b0, c0) for a, b, c, a0, b0, c0 in zip(
            sol.lat[k], sol.lon[k], sol.h[k], ref.lat, ref.lon, ref.h)])
        P = sol.P[k][:, 0:3, 0:3]
        nees = np.einsum('ni,nij,nj->n', d, np.linalg.inv(P), d)
        out[m] = {'horizontal_rmse_m': float(np.sqrt(np.mean(d[:, 0] ** 2 + d[:, 1] ** 2))),
                  'rmse_3d_m': float(np.sqrt(np.mean(np.sum(d ** 2, axis=1)))),
                  'nees_pos': nees, 'resets': r.engine.counters.get('resets', 0)}
    return out


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument('--seeds', type=int, default=10)
    ap.add_argument('--duration', type=float, default=600.0)
    a = ap.parse_args()
    report = {'seeds': a.seeds, 'duration_s': a.duration, 'window_s': WINDOW, 'canyon': {}}
    for n_sats in (3, 2, 1):
        runs = pmap(_canyon, [(s, n_sats, min(a.duration, 400.0)) for s in range(a.seeds)])
        row = {}
        for m in ('tight', 'loose'):
            e = np.array([r[m]['window_max_horizontal_m'] for r in runs])
            row[m] = {'median_m': float(np.median(e)), 'max_m': float(e.max()),
                      'each_m': e.tolist(),
                      'resets': int(sum(r[m]['resets'] for r in runs))}
        ratio = np.array(row['tight']['each_m']) / np.array(row['loose']['each_m'])
        row['ratio_median'], row['ratio_worst'] = float(np.median(ratio)), float(ratio.max())
        report['canyon'][n_sats] = row
        print(f'urban canyon, {n_sats} satellite(s) for {WINDOW[1] - WINDOW[0]:.0f} s: largest '
              f'horizontal error median tight {row["tight"]["median_m"]:.2f} m, loose '
              f'{row["loose"]["median_m"]:.2f} m; tight/loose median {row["ratio_median"]:.3f}'
              f', worst run {row["ratio_worst"]:.3f}; resets {row["tight"]["resets"]} / '
              f'{row["loose"]["resets"]}')
    runs = pmap(_full_sky, [(s, a.duration) for s in range(a.seeds)])
    report['full_sky'] = {}
    for m in ('tight', 'loose'):
        h = np.array([r[m]['horizontal_rmse_m'] for r in runs])
        d3 = np.array([r[m]['rmse_3d_m'] for r in runs])
        n = min(len(r[m]['nees_pos']) for r in runs)
        mc = np.mean([r[m]['nees_pos'][:n] for r in runs], axis=0)
        lo, hi = (stats.chi2.ppf(q, 3 * a.seeds) / a.seeds for q in (0.025, 0.975))
        row = {'horizontal_rmse_m_mean': float(h.mean()), 'rmse_3d_m_mean': float(d3.mean()),
               'horizontal_rmse_each_m': h.tolist(), 'mc_nees_pos_mean': float(mc.mean()),
               'mc_nees_band': [lo, hi],
               'mc_nees_epochs_in_band': float(np.mean((mc >= lo) & (mc <= hi))),
               'resets': int(sum(r[m]['resets'] for r in runs))}
        report['full_sky'][m] = row
        print(f'full sky, {m:5s}: horizontal RMSE {h.mean():.3f} m, 3-D {d3.mean():.3f} m '
              f'(mean of {a.seeds}); MC NEES position {mc.mean():.2f}, band [{lo:.2f}, '
              f'{hi:.2f}], epochs in band {row["mc_nees_epochs_in_band"]:.2f}')
    t, lo_ = report['full_sky']['tight'], report['full_sky']['loose']
    wins = sum(a_ <= b_ for a_, b_ in zip(t['horizontal_rmse_each_m'],
                                          lo_['horizontal_rmse_each_m']))
    print(f'tight horizontal RMSE <= loose in {wins} of {a.seeds} runs')
    report['full_sky']['tight_better_runs'] = wins
    print(f'wrote {write("tight_coupling", report)}')


if __name__ == '__main__':
    main()
