"""
Issue 15, Done 4 and 6: the real car (gnss_imu_car/drive_0708) through the product's replay.

    python bench/real_car.py [--mount nominal|full] [--vehicle] [--seed 1] [--keep DIR]

The recording, its time alignment and frames, the degraded GNSS and the configuration are
`car_data`'s (the converter); here the runs, their scores and the report.
Scores
    Fused horizontal RMSE with GNSS (outside the outages) against the degraded fixes' own
    (target <= 0.5x); each of the three 30 s outages (``OUTAGES``, speed > 3 m/s throughout)
    its maximum horizontal error against holding the last fix (target <= 0.5x); a 20 s
    logging gap (``GAP``: every topic dropped) in a separate run: does navigation resume;
    and a run with GNSS throughout (``no_outage``).
    The engine's output is the IMU point, the truth the antenna: 5 cm apart, ignored.
What the fixes allow (``bounds``, `real_common.noise_bounds`, at the fixes outside the outages)
    The 60 s Gauss-Markov part is common to consecutive fixes: no causal filter averages it
    away in less than minutes.  Printed: the RMSE of the white and of the correlated part
    alone, of an ideal causal filter that knows the motion exactly (a perfect INS; left: the
    mean of the fixes' errors so far) or only as the integral of the degraded GNSS velocity
    (what velocity aiding alone allows), and of the constant-velocity GNSS-only baseline
    (`analysis.cv_baseline`), each also as a ratio to the fixes, and their mean ratios over
    seeds 1-10.  Seed 1 is the hardest of those ten: its correlated part alone is 0.50x the
    fixes (mean 0.43x), the GNSS-velocity filter 0.53x (0.44x), the baseline 0.56x (0.50x),
    the perfect INS 0.37x (0.31x): the 0.5x target asks the INS to beat velocity aiding.
"""

import argparse
import json
import math
import pathlib
import sys
import tempfile

from _common import CAR_PARAMS, write
from car_data import (axes_check, car_params, degrade, moving_throughout, read_imu, read_pos,
                      time_alignment, write_car_bag)
import numpy as np
import real_common as rc

# [s] after the first RTK epoch; speed > 3 m/s throughout each (see `moving_throughout`)
OUTAGES = ((75.0, 105.0), (150.0, 180.0), (400.0, 430.0))
GAP = (330.0, 350.0)                         # [s] the 20 s logging gap, driving


def score(sol, truth, fixes, outages=(), gaps=()):
    """
    Score a solution {t, lat [rad], lon [rad]} against the truth (module docstring).

    Returns the fused and the fixes' RMSE with GNSS (the fixes over the output's span), per
    outage the fused maximum and the hold-last-fix maximum, the first output time.
    """
    t_ref = truth['t'][0]
    tr_t, tr_lat, tr_lon = truth['t'], np.radians(truth['lat']), np.radians(truth['lon'])
    t = np.asarray(sol['t'])
    err = rc.horizontal_errors(t, sol['lat'], sol['lon'], tr_t, tr_lat, tr_lon)
    abs_out = [(t_ref + a, t_ref + b) for a, b in outages]
    abs_gap = [(t_ref + a, t_ref + b) for a, b in gaps]
    with_gnss = ~rc.inside_windows(t, abs_out) & ~rc.inside_windows(t, abs_gap)
    fix_err = rc.horizontal_errors(fixes['t'], np.radians(fixes['lat']),
                                   np.radians(fixes['lon']), tr_t, tr_lat, tr_lon)
    used = ~rc.inside_windows(fixes['t'], abs_out + abs_gap)
    first = float(t[0]) if t.size else math.nan
    last = float(t[-1]) if t.size else math.nan
    fixes_after = used & (fixes['t'] >= first) & (fixes['t'] <= last)
    out = {'first_output_s': first - t_ref, 'output_span_s': float(t[-1] - t[0]) if t.size
           else 0.0,
           'fused_rmse_m': rc.rms(err[with_gnss]),
           'fixes_rmse_m': rc.rms(fix_err[fixes_after]),
           'fixes_rmse_all_m': rc.rms(fix_err[used]), 'outages': []}
    out['ratio'] = out['fused_rmse_m'] / out['fixes_rmse_m']
    for (a, b), (ta, tb) in zip(outages, abs_out):
        inside = (t >= ta) & (t <= tb)
        before = np.flatnonzero(fixes['t'] < ta)
        k = before[-1]
        tt = tr_t[(tr_t >= ta) & (tr_t <= tb)]
        hold = rc.horizontal_errors(tt, np.full(tt.size, math.radians(fixes['lat'][k])),
                                    np.full(tt.size, math.radians(fixes['lon'][k])),
                                    tr_t, tr_lat, tr_lon)
        fused = float(np.nanmax(err[inside])) if inside.any() else math.nan
        out['outages'].append({'window_s': [a, b], 'fused_max_m': fused,
                               'hold_last_fix_max_m': float(np.nanmax(hold)),
                               'ratio': fused / float(np.nanmax(hold))})
    return out


def run_case(imu, truth, fixes, params, tmp, name, outages=(), gaps=(), nis=True):
    """Write the bag, replay it, score it; with ``nis`` the engine pass for NIS too."""
    bag = pathlib.Path(tmp) / name
    counts = write_car_bag(bag, imu, truth, fixes, outages=outages, gaps=gaps)
    res = rc.run_replay(bag, params)
    sol = {k: res.solution[k] for k in ('t', 'lat', 'lon')}
    out = {'messages': counts, 'counters': rc.counter_summary(res.counters),
           'replay_elapsed_s': res.elapsed_s, 'rejected_inputs': res.rejected_inputs}
    out.update(score(sol, truth, fixes, outages, gaps))
    if gaps:
        out['gap'] = rc.score_gap(sol, truth, gaps[0])
    if nis:
        counters, records, sol2 = rc.engine_pass(bag, params)
        out['nis'] = {k: rc.windowed_nis(records, k) for k in ('gnss_pos', 'gnss_vel')}
        out['engine_pass_rmse_m'] = score(sol2, truth, fixes, outages, gaps)['fused_rmse_m']
    return out


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split('\n')[1])
    ap.add_argument('--mount', choices=('nominal', 'full'), default='nominal')
    ap.add_argument('--seed', type=int, default=1)
    ap.add_argument('--keep', help='write the bags into this directory (kept)')
    ap.add_argument('--no-nis', action='store_true', help='skip the engine pass (NIS)')
    ap.add_argument('--vehicle', action='store_true',
                    help="add the drive benches' land-vehicle keys (NHC, ZUPT, scale factors): "
                    'not stated by the README, for the NHC counters')
    a = ap.parse_args(argv)
    rc.nice()
    rc.data_dir()
    imu, truth = read_imu(), read_pos()
    fixes = degrade(truth, a.seed)
    params = car_params(a.mount)
    if a.vehicle:
        params.update(CAR_PARAMS)
    report = {'params': params, 'seed': a.seed, 'imu_rows_dropped': imu['dropped'],
              'outages_moving': moving_throughout(truth, OUTAGES + (GAP,)),
              'axes': axes_check(imu, truth), 'time_alignment': time_alignment(imu, truth)}
    print(json.dumps({k: report[k] for k in report}, indent=1))
    with tempfile.TemporaryDirectory() as tmp:
        base = a.keep or tmp
        pathlib.Path(base).mkdir(parents=True, exist_ok=True)
        report['drive'] = run_case(imu, truth, fixes, params, base, 'car_outages',
                                   outages=OUTAGES, nis=not a.no_nis)
        report['gap_run'] = run_case(imu, truth, fixes, params, base, 'car_gap', gaps=(GAP,),
                                     nis=False)
        report['no_outage'] = run_case(imu, truth, fixes, params, base, 'car_gnss', nis=False)
    used = ~rc.inside_windows(fixes['t'] - truth['t'][0], OUTAGES)
    report['bounds'] = b = rc.noise_bounds(truth, fixes, used)
    d = report['drive']
    print(f'mount {a.mount}: {json.dumps(params)}')
    print('what the fixes allow (horizontal RMSE with GNSS, at the fixes, outages excluded):')
    for key, what in (('fixes_m', 'degraded fixes'), ('white_part_m', 'their 2 m white part'),
                      ('gm_part_m', 'their 1 m 60 s Gauss-Markov part alone'),
                      ('perfect_motion_m', 'ideal causal filter, motion known exactly'),
                      ('gnss_velocity_m', 'ideal causal filter, motion from the GNSS velocity'),
                      ('cv_baseline_m', 'constant-velocity baseline (no IMU)')):
        print(f'  {what:52s} {b[key]:5.2f} m  ({b[key] / b["fixes_m"]:.2f}x)')
    # the same over other noise draws: seed 1 is the hardest of 1..10 (its GM part 0.50x)
    seeds = [rc.noise_bounds(truth, f, ~rc.inside_windows(f['t'] - truth['t'][0], OUTAGES))
             for f in (degrade(truth, s) for s in range(1, 11))]
    report['bounds_seeds_1_10_mean_x'] = m = {
        k: float(np.mean([x[k] / x['fixes_m'] for x in seeds])) for k in b}
    print('  seeds 1-10, mean ratio to the fixes: ' + ', '.join(
        f'{k[:-2]} {v:.2f}' for k, v in m.items() if k != 'fixes_m'))
    print(f"drive: fused {d['fused_rmse_m']:.2f} m vs fixes {d['fixes_rmse_m']:.2f} m "
          f"(ratio {d['ratio']:.2f}, target <= 0.5), first output {d['first_output_s']:.1f} s")
    for o in d['outages']:
        print(f"  outage {o['window_s']}: max {o['fused_max_m']:.1f} m vs hold "
              f"{o['hold_last_fix_max_m']:.1f} m (ratio {o['ratio']:.2f}, target <= 0.5)")
    n = report['no_outage']
    print(f"no outage: fused {n['fused_rmse_m']:.2f} m vs fixes {n['fixes_rmse_m']:.2f} m "
          f"(ratio {n['ratio']:.2f}); counters {n['counters']}")
    g = report['gap_run']['gap']
    print(f"gap {g['gap_s']}: output after gap {g['output_after_gap']}, resumed after "
          f"{g['resumed_after_s']:.1f} s, output until {g['output_until_s']:.1f} s of "
          f"{g['truth_until_s']:.1f} s, RMSE after {g['rmse_after_gap_m']:.2f} m")
    print('counters', d['counters'])
    if 'nis' in d:
        print('windowed NIS/dof', json.dumps(d['nis']))
    print(write(f"real_car_{a.mount}{'_vehicle' if a.vehicle else ''}", report))
    return report


if __name__ == '__main__':
    sys.exit(0 if main() else 1)
