"""The reports of the integrity Monte Carlo (`integrity`), item by item."""

import math

from _common import pmap, RESULTS
from integrity_runs import (JOBS, JUMP_S, JUMPS_M, MON, RAMP_OFF, RAMPS_M_S, run_clean,
                            run_fault_free, run_jumps, run_ramp, run_step, run_two, STEP_SIGMA,
                            STEPS_M, T0, T1, TWO_STEPS_M)
from integrity_stats import (echo, error_ratios, exceedance, fmt_rate, interval_row, rate_row,
                             ratio_stats, seed_interval, stanford_plot)
import numpy as np


def fault_free_report(a, t_start):
    out = {'seeds': a.seeds, 'duration_s': a.duration}
    runs = {}
    for name, params, p in (('p_fa_1e-2', dict(RAMP_OFF, **{'integrity.p_fa': 1e-2}), 1e-2),
                            ('p_fa_1e-3', dict(RAMP_OFF, **{'integrity.p_fa': 1e-3}), 1e-3),
                            ('defaults', {}, MON.p_fa)):
        runs[name] = pmap(run_fault_free, [(s, a.duration, params) for s in range(a.seeds)], JOBS)
        n = sum(r['epochs'] for r in runs[name])
        alarms = [r['alarms'] for r in runs[name]]
        out[name] = rate_row(sum(alarms), n, p)
        out[name]['alarms_by_seed'] = alarms
        lo, hi = out[name]['seed_interval_95'] = seed_interval(
            alarms, [r['epochs'] for r in runs[name]])
        label = f'p_fa {p:g}, ramp test off' if name != 'defaults' else f'defaults (p_fa {p:g})'
        out[name]['nis_per_dof_mean'] = float(np.mean([r['nis_per_dof'] for r in runs[name]]))
        echo(t_start, f'1. fault-free global test, {label}: alarms {fmt_rate(out[name])}; '
                      f'over seeds [{lo / p:.2f}, {hi / p:.2f}] x (alarms per seed '
                      f'{min(alarms)}-{max(alarms)}); mean NIS / dof '
                      f'{out[name]["nis_per_dof_mean"]:.3f}')
    snap = [x for r in runs['defaults'] for x in r['snapshot']]
    out['snapshot_defaults'] = {'epochs': len(snap), 'alarms': int(sum(snap))}
    d = runs['defaults']
    n = sum(r['epochs'] for r in d)
    # the windowed test: each window of each satellite in each epoch at ramp_p_fa; an
    # epoch's configured probability is their union bound
    tests = len(MON.ramp_windows) * sum(r['satellite_epochs'] for r in d)
    out['ramp_epochs'] = rate_row(sum(r['ramp_epochs'] for r in d), n, MON.ramp_p_fa * tests / n)
    out['ramp_tests'] = rate_row(sum(r['ramp_flags'] for r in d), tests, MON.ramp_p_fa)
    echo(t_start, f'1. fault-free ramp test (windows {MON.ramp_windows} s, ramp_p_fa '
                  f'{MON.ramp_p_fa:g}, correlation time {MON.ramp_correlation_time:g} s): '
                  f'epochs with a flag {fmt_rate(out["ramp_epochs"])} (union over '
                  f'{tests / n:.1f} tests per epoch); per satellite-window test '
                  f'{fmt_rate(out["ramp_tests"])}')
    echo(t_start, f'   snapshot-RAIM epochs (no prediction yet: the start), defaults: '
                  f'{out["snapshot_defaults"]["alarms"]} alarms in {len(snap)}')
    pl = np.concatenate([r['pl'] for r in d])
    n_pl = len(pl)
    allowed = MON.integrity_risk + MON.p_md
    out['protection'] = {'epochs': n_pl, 'upper_95_if_none': 3.0 / n_pl,
                         'allowed': allowed,
                         'hpl_median_m': float(np.median(pl[:, 2])),
                         'vpl_median_m': float(np.median(pl[:, 3])),
                         'h_err_median_m': float(np.median(pl[:, 0])),
                         'v_err_median_m': float(np.median(pl[:, 1])),
                         'h_err_max_m': float(pl[:, 0].max()),
                         'v_err_max_m': float(pl[:, 1].max()),
                         'h_err_over_hpl_max': float((pl[:, 0] / pl[:, 2]).max()),
                         'v_err_over_vpl_max': float((pl[:, 1] / pl[:, 3]).max())}
    for axis, e, lev in (('horizontal', 0, 2), ('vertical', 1, 3)):
        row = out['protection'][axis] = exceedance(pl, e, lev)
        k, (lo, hi) = row['exceedances'], row['interval_95']
        row['exceeds_allowed'] = lo > allowed
        echo(t_start, f'7. {axis}: error > {"HPL" if e == 0 else "VPL"} in {k} of {n_pl} '
                      f'epochs ({k / n_pl:.2e}, 95 % [{lo:.2e}, {hi:.2e}]); with none the '
                      f'one-sided 95 % bound is 3/N = {3.0 / n_pl:.1e}; configured risk '
                      f'{MON.integrity_risk:g} + p_md {MON.p_md:g} = {allowed:.4g}: '
                      f'{"EXCEEDED" if lo > allowed else "not exceeded"}')
    p = out['protection']
    echo(t_start, f'7. median HPL {p["hpl_median_m"]:.2f} m, VPL {p["vpl_median_m"]:.2f} m; '
                  f'median error h {p["h_err_median_m"]:.2f} m, v {p["v_err_median_m"]:.2f} m; '
                  f'largest error / PL: h {p["h_err_over_hpl_max"]:.2f}, '
                  f'v {p["v_err_over_vpl_max"]:.2f}')
    path = RESULTS / 'integrity_stanford.png'
    stanford_plot(pl, path)
    echo(t_start, f'7. Stanford plot: {path}')
    return out


def step_report(a, t_start):
    clean = pmap(run_clean, range(a.seeds), JOBS)
    sats = clean[0]['sats']
    if any(c['sats'] != sats for c in clean):
        raise ValueError('the table at T0 differs between seeds')
    sat = sats[2]
    unit = np.array([c['unit'][sat] for c in clean])
    echo(t_start, f'2. faulty satellite {sat}: sigma of its w-test at {T0:.0f} s median '
                  f'{np.median(1 / unit):.2f} m (range {(1 / unit).min():.2f}-'
                  f'{(1 / unit).max():.2f} m over {a.seeds} seeds)')
    steps = [(f'{s:g} m', [s] * a.seeds) for s in STEPS_M]
    steps.append((f'{STEP_SIGMA:g} sigma', (STEP_SIGMA / unit).tolist()))
    jobs = [(seed, sat, b[seed]) for _, b in steps for seed in range(a.seeds)]
    res = pmap(run_step, jobs, JOBS)
    out = {'satellite': sat, 'sigma_m': (1 / unit).tolist(), 'steps': {}}
    trials = []
    for i, (label, b) in enumerate(steps):
        rows = res[i * a.seeds:(i + 1) * a.seeds]
        size = np.asarray(b) * unit
        trials += [(s, r) for s, r in zip(size, rows)]
        row = {'step_m': b, 'sigma_size': size.tolist(),
               'detected_rate': float(np.mean([r['detected'] for r in rows])),
               'right_rate': float(np.mean([r['right'] for r in rows])),
               **error_ratios(rows, [c['err'] for c in clean]),
               'left_out_ratio': ratio_stats([r['err_drop'] for r in rows],
                                             [c['err'] for c in clean]),
               'err_max_median_m': float(np.median([r['err'] for r in rows])),
               'err_max_no_monitor_median_m': float(np.median([r['err_none'] for r in rows]))}
        out['steps'][label] = row
        echo(t_start, f'2. step {label:>8s} ({np.median(size):5.1f} sigma, {size.min():.1f}-'
                      f'{size.max():.1f}): detected in the first epoch {row["detected_rate"]:.2f}'
                      f', {sat} the one excluded {row["right_rate"]:.2f}')
        e, n = row['error_ratio'], row['error_ratio_no_monitor']
        echo(t_start, f'4. step {label:>8s}: largest horizontal error in [{T0:.0f}, '
                      f'{T1 + 5:.0f}) s / fault-free: with exclusion median {e["median"]:.2f}, '
                      f'worst {e["worst"]:.2f}; without the monitor median {n["median"]:.2f}, '
                      f'worst {n["worst"]:.2f} (median {row["err_max_median_m"]:.2f} m against '
                      f'{row["err_max_no_monitor_median_m"]:.2f} m)')
        d, x = row['left_out_ratio'], row['error_ratio_vs_left_out']
        echo(t_start, f'4. step {label:>8s}: the satellite simply left out (no fault, no '
                      f'monitor) / fault-free: median {d["median"]:.2f}, worst '
                      f'{d["worst"]:.2f}; with exclusion / left out: median {x["median"]:.2f}, '
                      f'worst {x["worst"]:.2f}')
    out['_pl'] = np.concatenate([r['pl'] for r in res])
    big = [r for s, r in trials if s >= STEP_SIGMA * (1 - 1e-9)]
    out['at_least_8_sigma'] = {'trials': len(big),
                               'detected': interval_row([r['detected'] for r in big]),
                               'right': interval_row([r['right'] for r in big])}
    b8 = out['at_least_8_sigma']
    echo(t_start, f'2. all steps >= {STEP_SIGMA:g} sigma ({len(big)} trials): detected in the '
                  f'first epoch {b8["detected"]["rate"]:.3f} (95 % lower '
                  f'{b8["detected"]["interval_95"][0]:.3f}; target 0.99), the right one '
                  f'excluded {b8["right"]["rate"]:.3f} (95 % lower '
                  f'{b8["right"]["interval_95"][0]:.3f}; target 0.95)')
    return out, clean


def two_report(a, t_start, clean):
    two_sats = [clean[0]['sats'][2], clean[0]['sats'][4]]
    res = pmap(run_two, [(seed, two_sats) for seed in range(a.seeds)], JOBS)
    unit2 = [[c['unit'][s] for c in clean] for s in two_sats]
    out = {
        'satellites': two_sats, 'steps_m': TWO_STEPS_M,
        'sigma_size_median': [float(np.median(abs(b) * np.array(u)))
                              for b, u in zip(TWO_STEPS_M, unit2)],
        'detected_rate': float(np.mean([r['detected'] for r in res])),
        'both_first_rate': float(np.mean([r['both_first'] for r in res])),
        'both_share_of_epochs': float(np.mean([r['both_share'] for r in res])),
        **error_ratios(res, [c['err_two'] for c in clean]),
        '_pl': np.concatenate([r['pl'] for r in res])}
    e, n = out['error_ratio'], out['error_ratio_no_monitor']
    echo(t_start, f'5. two steps {TWO_STEPS_M[0]:+g} m on {two_sats[0]}, {TWO_STEPS_M[1]:+g} m '
                  f'on {two_sats[1]} (median {out["sigma_size_median"][0]:.1f} and '
                  f'{out["sigma_size_median"][1]:.1f} sigma), max_exclusions 2: detected in '
                  f'the first epoch {out["detected_rate"]:.2f}, both excluded in it '
                  f'{out["both_first_rate"]:.2f}, in the fault epochs '
                  f'{out["both_share_of_epochs"]:.2f}; error / fault-free median '
                  f'{e["median"]:.2f}, worst {e["worst"]:.2f}; without the monitor median '
                  f'{n["median"]:.2f}, worst {n["worst"]:.2f}; against both simply left out: '
                  f'median {out["error_ratio_vs_left_out"]["median"]:.2f}, worst '
                  f'{out["error_ratio_vs_left_out"]["worst"]:.2f}')
    return out


def ramp_report(a, t_start, sat):
    n = max(2, a.seeds // 2)
    res = pmap(run_ramp, [(seed, sat, r) for r in RAMPS_M_S for seed in range(n)], JOBS)
    out = {}
    for i, rate in enumerate(RAMPS_M_S):
        rows = res[i * n:(i + 1) * n]
        row = {}
        for name in ('windows', 'no_windows'):
            delay = np.array([r[name]['delay'] for r in rows])
            err = np.array([r[name]['err_at_detection'] for r in rows])
            row[name] = {'detected_rate': float(np.mean(np.isfinite(delay))),
                         'delay_median_s': float(np.median(delay)),
                         'by_window_test_rate': float(np.mean(
                             [r[name]['by_window_test'] for r in rows])),
                         'err_at_detection_median_m': float(np.nanmedian(err))
                         if np.isfinite(err).any() else math.nan,
                         'err_max_median_m': float(np.median([r[name]['err_max']
                                                              for r in rows])),
                         'err_max_worst_m': float(max(r[name]['err_max'] for r in rows))}
        none = [r['err_max_none'] for r in rows]
        row['err_max_no_monitor_median_m'] = float(np.median(none))
        row['err_max_no_monitor_worst_m'] = float(max(none))
        out[rate] = row
        out.setdefault('_pl', []).extend(r['pl'] for r in rows)
        w, o = row['windows'], row['no_windows']
        echo(t_start, f'3. ramp {rate:g} m/s on {sat} ({n} seeds): median time to detect '
                      f'{w["delay_median_s"]:.0f} s with the windowed test (detected '
                      f'{w["detected_rate"]:.2f}, first by it {w["by_window_test_rate"]:.2f}, '
                      f'error then {w["err_at_detection_median_m"]:.2f} m), '
                      f'{o["delay_median_s"]:.0f} s without (detected {o["detected_rate"]:.2f}'
                      f', error then {o["err_at_detection_median_m"]:.2f} m); largest '
                      f'horizontal error during the ramp, median (worst): windows '
                      f'{w["err_max_median_m"]:.2f} ({w["err_max_worst_m"]:.2f}) m, no windows '
                      f'{o["err_max_median_m"]:.2f} ({o["err_max_worst_m"]:.2f}) m, no monitor '
                      f'{row["err_max_no_monitor_median_m"]:.2f} '
                      f'({row["err_max_no_monitor_worst_m"]:.2f}) m')
    return out


def jump_report(a, t_start):
    n = max(2, a.seeds // 2)
    res = pmap(run_jumps, range(n), JOBS)
    out = {}
    for size in JUMPS_M:
        rows = [r[size] for r in res]
        row = {'all_flagged_rate': float(np.mean([r['all_flagged'] for r in rows])),
               'share_flagged': float(np.mean([r['share_flagged'] for r in rows])),
               'share_held_back': float(np.mean([r['share_held_back'] for r in rows])),
               'extra_exclusions_after': int(sum(r['exclusions_after'] for r in rows)),
               'moved_h_max_m': float(max(r['moved'][0] for r in rows)),
               'moved_3d_max_m': float(max(r['moved'][1] for r in rows)),
               'moved_3d_median_m': float(np.median([r['moved'][1] for r in rows])),
               'moved_3d_no_monitor_median_m': float(np.median([r['moved_none'][1]
                                                                for r in rows])),
               'moved_3d_no_monitor_max_m': float(max(r['moved_none'][1] for r in rows)),
               'filter_resets': int(sum(r['resets'] for r in rows)),
               'filter_resets_no_monitor': int(sum(r['resets_none'] for r in rows))}
        out[size] = row
        echo(t_start, f'6. fix jump {size:g} m for {JUMP_S:g} s ({n} seeds): every jump fix '
                      f'failed in {row["all_flagged_rate"]:.2f} of runs '
                      f'({row["share_flagged"]:.2f} of the fixes failed, '
                      f'{row["share_held_back"]:.2f} held back), good fixes excluded after it '
                      f'{row["extra_exclusions_after"]}; fused position moved (3-D) median '
                      f'{row["moved_3d_median_m"]:.3f} m, worst {row["moved_3d_max_m"]:.3f} m '
                      f'(horizontal {row["moved_h_max_m"]:.3f} m); without the monitor median '
                      f'{row["moved_3d_no_monitor_median_m"]:.2f} m, worst '
                      f'{row["moved_3d_no_monitor_max_m"]:.2f} m; filter resets '
                      f'{row["filter_resets"]} with, {row["filter_resets_no_monitor"]} without')
    return out


def fault_pl_report(parts, t_start):
    """
    Report item 7 under faults.

    The epochs of the step, two-fault and ramp runs whose solution still held a faulty
    satellite (a fault not yet, or never, excluded).
    """
    pl = np.concatenate([p for p in parts if len(p)])
    n = len(pl)
    out = {'epochs': n}
    for axis, e, lev in (('horizontal', 0, 2), ('vertical', 1, 3)):
        out[axis] = exceedance(pl, e, lev)
        k = out[axis]['exceedances']
        echo(t_start, f'7. under faults ({n} epochs holding a faulty satellite): error > '
                      f'{"HPL" if e == 0 else "VPL"} in {k} ({k / n:.2e}, 95 % '
                      f'[{out[axis]["interval_95"][0]:.2e}, {out[axis]["interval_95"][1]:.2e}]);'
                      f' largest error / PL {out[axis]["err_over_pl_max"]:.2f}')
    path = RESULTS / 'integrity_stanford_faults.png'
    stanford_plot(pl, path, 'Integrity monitor, epochs holding a faulty satellite (steps, '
                            'two faults, ramps)')
    echo(t_start, f'7. Stanford plot under faults: {path}')
    return out
