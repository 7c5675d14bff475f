"""
Issue 5: Monte Carlo of the integrity monitor, as the `integrity_monitor` node runs it.

    .venv/bin/python bench/integrity.py [--seeds 20] [--duration 600]

Every run goes through `sim.experiment_integrity.run_monitored`: each simulated epoch is
tested by `integrity_session.MonitorSession` (the node's logic without DDS) against the
prediction from the engine's own odometry (clock eliminated), and the engine fuses the
screened epochs.  Tight runs: industrial IMU, 1 Hz raw tables over the GPS constellation of
``brdc1190.21n``, the filter's atmosphere errors matched to the simulator's; the faulty
satellite is the third of the table at 120 s.  Default monitor settings unless stated
(``integrity.p_fa`` 1e-5, ramp windows 30 and 60 s).

1. Fault-free false alarms over ``--seeds`` x ``--duration`` s: the share of tight epochs
   whose global test fails at ``p_fa`` 1e-2 and 1e-3 with the ramp test off, and at the
   defaults; the share flagged by the windowed ramp test with its defaults; each against its
   configured probability, with Clopper-Pearson 95 % intervals.
2. Steps of 5-100 m, and of 8 sigma, on one satellite for 30 s from 120 s: detected in the
   first faulty epoch, and that satellite the one excluded; each step in sigma of that
   satellite's test at that epoch, and both rates over the trials of 8 sigma or more.
3. Ramps of 0.1-2 m/s from 120 s for 180 s: time to detect and horizontal error at
   detection, with and without the windowed test; the largest horizontal error during the
   ramp with the monitor and without it.
4. The largest horizontal error during the steps of 2 (120-155 s), against the same seed's
   fault-free run, with exclusion and without the monitor; and against a run with the
   faulty satellite simply left out (the geometry any exclusion leaves).
5. Two simultaneous steps (+30 m, -40 m) with ``integrity.max_exclusions`` 2.
6. NavSatFix jumps of 10-1000 m for 10 s (loose coupling, 5 Hz fixes): the jump's fixes
   failed (excluded, or passed on with an alert after ``max_rejection_time``) and
   held back, good fixes excluded after the jump, and how far the fused position moves from
   the same seed's jump-free run (with the monitor and without it).
7. Protection levels on the fault-free runs at the defaults: the share of epochs whose fused
   error exceeds the HPL (VPL), the median levels, and the Stanford plot
   bench/results/integrity_stanford.png; the same over the epochs of items 2, 3 and 5 whose
   solution still held a faulty satellite (integrity_stanford_faults.png).

Items 2, 4 and 5 use ``--seeds`` trials per fault, 3 and 6 half as many; about 16 min on
2 cores with the defaults.
"""

import argparse
import dataclasses
import math
import time

from _common import pmap, RESULTS, ROOT, write
from gnss_ins_fusion.core.config import engine_config
from gnss_ins_fusion.core.gnss import obs_table
from gnss_ins_fusion.core.integrity.monitor import IntegrityMonitor
from gnss_ins_fusion.core.nav import earth
from gnss_ins_fusion.msgs.integrity_session import NodeScreen
from gnss_ins_fusion.sim.experiment_integrity import errors_at, run_monitored
from gnss_ins_fusion.sim.experiment_tight import horizontal_error_in
from gnss_ins_fusion.sim.gnss_raw_sim import RawGnssConfig
import numpy as np
from scipy import stats

NAV = str(ROOT.parent / 'shared' / 'data' / 'gsdc2022' / 'brdc1190.21n')
MATCHED = {'tight.iono_model_error': 0.2, 'tight.tropo_model_error': 0.12}
RAMP_OFF = {'integrity.ramp_window_short': 0.0, 'integrity.ramp_window_long': 0.0}
TWO = {'integrity.max_exclusions': 2}
MON = engine_config(MATCHED).monitor       # the default monitor settings
JOBS = 2
T0, T1 = 120.0, 150.0                    # every fault starts at T0; steps end at T1
FAULT_RUN_S = 170.0
STEPS_M = (5.0, 10.0, 20.0, 50.0, 100.0)
STEP_SIGMA = 8.0                         # plus one step of this many sigma per seed
TWO_STEPS_M = (30.0, -40.0)              # on the third and fifth satellite
RAMPS_M_S = (0.1, 0.5, 1.0, 2.0)
RAMP_S = 180.0
JUMPS_M = (10.0, 30.0, 100.0, 300.0, 707.1, 1000.0)    # along the north-east diagonal
JUMP_S = 10.0


def _raw(faults=()):
    return RawGnssConfig(nav_file=NAV, faults=tuple(faults))


def _interval(k, n):
    """Clopper-Pearson 95 % interval of a binomial proportion k / n."""
    lo = stats.beta.ppf(0.025, k, n - k + 1) if k > 0 else 0.0
    hi = stats.beta.ppf(0.975, k + 1, n - k) if k < n else 1.0
    return float(lo), float(hi)


def _rate(k, n, p):
    """Return a counted rate, its interval and both against the configured probability ``p``."""
    lo, hi = _interval(k, n)
    return {'count': int(k), 'epochs': int(n), 'rate': k / n, 'interval_95': [lo, hi],
            'configured': p, 'ratio': k / n / p, 'ratio_interval_95': [lo / p, hi / p]}


def _seed_interval(counts, totals):
    """
    Return the 95 % interval of the mean per-seed rate (Student t over the seeds).

    Alarms cluster in time (slowly varying errors), so epochs are not independent trials,
    seeds are.
    """
    r = np.asarray(counts) / np.asarray(totals)
    half = stats.t.ppf(0.975, len(r) - 1) * r.std(ddof=1) / math.sqrt(len(r))
    return [max(float(r.mean() - half), 0.0), float(r.mean() + half)]


def _fmt_rate(r):
    lo, hi = r['interval_95']
    rlo, rhi = r['ratio_interval_95']
    return (f'{r["count"]} in {r["epochs"]}: {r["rate"]:.2e} [95 % {lo:.2e}, {hi:.2e}] = '
            f'{r["ratio"]:.2f} x [{rlo:.2f}, {rhi:.2f}] the configured {r["configured"]:g}')


# ---------------------------------------------------------------- 1, 7: fault-free
def _fault_free(args):
    seed, duration, params = args
    run = run_monitored(seed=seed, raw_config=_raw(), duration=duration,
                        params=dict(MATCHED, **params))
    tight = [(t, v) for t, v in run.verdicts if v.mode == 'ins_clock_free']
    n_sats = dict(zip(run.inputs.t.tolist(), run.inputs.n_visible.tolist()))
    pl = [(t, v.hpl, v.vpl) for t, v in tight if math.isfinite(v.hpl + v.vpl)]
    t_pl, hpl, vpl = (np.array(c) for c in zip(*pl))
    h_err, v_err = errors_at(run, t_pl)
    # an alarm of the global test: the epoch failed, or lost a satellite the windowed ramp
    # test did not flag (those are counted apart, below)
    return {'epochs': len(tight), 'alarms': sum(
                v.status == 'alert' or bool(set(v.excluded) - set(v.ramp)) for _, v in tight),
            'nis_per_dof': float(np.mean([v.nis / v.dof for _, v in tight])),
            'ramp_epochs': sum(bool(v.ramp) for _, v in tight),
            'ramp_flags': sum(len(v.ramp) for _, v in tight),
            'satellite_epochs': sum(n_sats[t] for t, _ in tight),
            'snapshot': [v.status != 'ok' for _, v in run.verdicts if v.mode == 'snapshot'],
            'pl': np.column_stack([h_err, v_err, hpl, vpl])}


def _stanford(pl, path,
              title='Integrity monitor, fault-free tight runs (clock-free prediction)'):
    """
    Draw the Stanford plots of the horizontal and vertical rows of ``pl``.

    Error against protection level, 2-D histogram, log colour; ``pl`` rows (h_err, v_err,
    hpl, vpl).
    """
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt
    from matplotlib.colors import LogNorm

    fig, axes = plt.subplots(1, 2, figsize=(12, 5.5))
    edges = np.logspace(-2, 2.5, 91)
    for ax, err, lev, al, name in ((axes[0], pl[:, 0], pl[:, 2], MON.hal, 'horizontal'),
                                   (axes[1], pl[:, 1], pl[:, 3], MON.val, 'vertical')):
        *_, img = ax.hist2d(np.clip(err, edges[0], None), lev, bins=[edges, edges],
                            norm=LogNorm(), cmap='viridis')
        fig.colorbar(img, ax=ax, label='epochs')
        ax.set_xscale('log')
        ax.set_yscale('log')
        ax.set_xlim(edges[0], edges[-1])
        ax.set_ylim(edges[0], edges[-1])
        ax.plot(edges, edges, 'k-', lw=1)
        ax.axhline(al, color='r', lw=0.8)
        ax.axvline(al, color='r', lw=0.8)
        ax.text(0.015, 2.0 * al, 'unavailable (PL > AL)', fontsize=8)
        ax.text(0.015, 0.5 * al, 'normal operation', fontsize=8)
        ax.text(0.5, 0.02, 'misleading\n(error > PL)', fontsize=8)
        ax.text(1.2 * al, 0.02, 'hazardously\nmisleading\n(error > AL)', fontsize=8)
        n_over = int(np.sum(err > lev))
        ax.set_title(f'{name}: {len(err)} epochs, {n_over} with error > PL, AL {al:g} m')
        ax.set_xlabel(f'{name} error of the fused solution [m]')
        ax.set_ylabel(f'{"HPL" if name == "horizontal" else "VPL"} [m]')
    fig.suptitle(title)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)      # bench/results/ (not in git)
    fig.savefig(path, dpi=110)
    plt.close(fig)


# ---------------------------------------------------------------- 2, 4, 5: steps
def _biased(meas, row, bias):
    """Return a copy of the `GnssRaw` epoch ``meas`` with ``bias`` [m] on one pseudorange."""
    out = meas.without([])
    out.pr = out.pr.copy()
    out.pr[row] += bias
    return out


class _Probe(NodeScreen):
    """
    The node's screen that also measures each satellite's w-test sigma at T0.

    At the epoch stamped T0, each satellite's non-centrality per metre of code bias
    sqrt(E^T W E) (W the information with the clock eliminated; 1 / it is the sigma of the
    satellite's w-test): the global NIS is quadratic in a bias b on one row,
    NIS(b) + NIS(-b) - 2 NIS(0) = 2 b^2 E^T W E, each NIS from a monitor of the same
    settings that never excludes (p_fa 1e-300, no ramp test).
    """

    unit = None

    def __call__(self, engine, meas):
        out = super().__call__(engine, meas)
        if meas.kind == 'gnss_raw' and abs(meas.time - T0) < 1e-6:
            s = self.session
            pred = s.prediction(meas.time)
            mon = IntegrityMonitor(dataclasses.replace(s.cfg.monitor, p_fa=1e-300,
                                                       ramp_windows=()))

            def nis(m):
                res = mon.check_raw(m, pred.nav, pred.P, s.idx, clock_known=False)
                assert res.status == 'ok'
                return res.nis

            n0 = nis(meas)
            self.unit = {sat: math.sqrt(max(0.0, 0.5 * (nis(_biased(meas, j, 1.0)) + nis(
                _biased(meas, j, -1.0)) - 2.0 * n0))) for j, sat in enumerate(meas.sats)}
        return out


def _clean(seed):
    """
    Run a seed fault-free.

    Return the table's satellites and each one's non-centrality per metre at T0 (`_Probe`),
    the largest error in the step window (max_exclusions 1, 2).
    """
    run = run_monitored(seed=seed, raw_config=_raw(), duration=FAULT_RUN_S, params=MATCHED,
                        screen_class=_Probe)
    two = run_monitored(seed=seed, raw_config=_raw(), duration=FAULT_RUN_S,
                        params=dict(MATCHED, **TWO))
    k = int(np.searchsorted(run.inputs.t, T0))
    return {'sats': obs_table.sat_ids(run.inputs.tables[k]), 'unit': run.screen.unit,
            'err': horizontal_error_in(run, T0, T1 + 5.0),
            'err_two': horizontal_error_in(two, T0, T1 + 5.0)}


class _Drop(NodeScreen):
    """
    No monitor: leave the satellites ``sats`` out of every epoch in [T0, T1).

    The best an exclusion can do (the geometry without them), for the reference of item 4.
    """

    sats = ()

    def __call__(self, engine, meas):
        if meas.kind == 'gnss_raw' and T0 - 1e-6 <= meas.time < T1:
            return meas.without(self.sats)
        return meas


def _drop_class(sats):
    return type('_DropThese', (_Drop,), {'sats': tuple(sats)})


def _fault_pl(run, sats, t0, t1):
    """
    Return the protection levels under a fault: (h_err, v_err, hpl, vpl) rows.

    Of the epochs in [t0, t1) whose solution still holds a faulty satellite (not excluded).
    """
    rows = [(t, v.hpl, v.vpl) for t, v in run.verdicts
            if t0 - 1e-6 <= t < t1 and v.mode == 'ins_clock_free'
            and any(s not in v.excluded for s in sats) and math.isfinite(v.hpl + v.vpl)]
    if not rows:
        return np.zeros((0, 4))
    t, hpl, vpl = (np.array(c) for c in zip(*rows))
    h, v = errors_at(run, t)
    return np.column_stack([h, v, hpl, vpl])


def _faulty(faults, seed, params):
    """
    Run ``faults`` with and without the monitor.

    Return (first verdict at or after T0,
    the fault window's verdicts, largest errors in [T0, T1 + 5) with the monitor, without
    it, and with the faulty satellites simply left out; the protection-level rows of the
    epochs that kept a faulty satellite).
    """
    cfg = _raw(faults)
    sats = [f[0] for f in faults]
    mon = run_monitored(seed=seed, raw_config=cfg, duration=FAULT_RUN_S, params=params)
    none = run_monitored(seed=seed, raw_config=cfg, duration=FAULT_RUN_S, params=params,
                         monitor=False)
    drop = run_monitored(seed=seed, raw_config=cfg, duration=FAULT_RUN_S, params=params,
                         screen_class=_drop_class(sats))
    window = [v for t, v in mon.verdicts if T0 - 1e-6 <= t < T1]
    return (window[0], window, horizontal_error_in(mon, T0, T1 + 5.0),
            horizontal_error_in(none, T0, T1 + 5.0), horizontal_error_in(drop, T0, T1 + 5.0),
            _fault_pl(mon, sats, T0, T1))


def _step(args):
    seed, sat, step = args
    first, _, err, err_none, err_drop, pl = _faulty(((sat, T0, T1, step, 0.0),), seed,
                                                    MATCHED)
    return {'detected': first.status != 'ok',
            'right': first.status == 'excluded' and first.excluded == [sat],
            'err': err, 'err_none': err_none, 'err_drop': err_drop, 'pl': pl}


def _two(args):
    seed, sats = args
    faults = [(s, T0, T1, b, 0.0) for s, b in zip(sats, TWO_STEPS_M)]
    first, window, err, err_none, err_drop, pl = _faulty(faults, seed, dict(MATCHED, **TWO))
    both = [v.status == 'excluded' and sorted(v.excluded) == sorted(sats) for v in window]
    return {'detected': first.status != 'ok', 'both_first': both[0],
            'both_share': float(np.mean(both)), 'err': err, 'err_none': err_none,
            'err_drop': err_drop, 'pl': pl}


# ---------------------------------------------------------------- 3: ramps
def _ramp(args):
    seed, sat, rate = args
    cfg = _raw(((sat, T0, T0 + RAMP_S, 0.0, rate),))
    window = (T0, T0 + RAMP_S)
    out = {}
    for name, params in (('windows', MATCHED), ('no_windows', dict(MATCHED, **RAMP_OFF))):
        run = run_monitored(seed=seed, raw_config=cfg, duration=T0 + RAMP_S + 10.0,
                            params=params)
        # detected: excluded by the global test or flagged by the windowed one (in excluded)
        hit = next(((t, v) for t, v in run.verdicts
                    if window[0] - 1e-6 <= t < window[1] and sat in v.excluded), None)
        if name == 'windows':
            out['pl'] = _fault_pl(run, [sat], *window)
        out[name] = {'delay': math.inf if hit is None else hit[0] - T0,
                     'by_window_test': hit is not None and sat in hit[1].ramp,
                     'err_at_detection': (math.nan if hit is None
                                          else float(errors_at(run, hit[0])[0][0])),
                     'err_max': horizontal_error_in(run, *window)}
    none = run_monitored(seed=seed, raw_config=cfg, duration=T0 + RAMP_S + 10.0,
                         params=MATCHED, monitor=False)
    out['err_max_none'] = horizontal_error_in(none, *window)
    return out


# ---------------------------------------------------------------- 6: NavSatFix jumps
def _moved(run, ref, t0):
    """
    Return the largest horizontal and 3-D distance [m] between two runs' fused positions.

    At their common sample times from ``t0`` on (a filter reset leaves a gap in one of them).
    """
    a, b = run.solution, ref.solution
    _, ia, ib = np.intersect1d(np.round(a.t, 6), np.round(b.t, 6), return_indices=True)
    keep = a.t[ia] >= t0
    d = np.array([earth.lla_to_ned(a.lat[i], a.lon[i], a.h[i], b.lat[j], b.lon[j], b.h[j])
                  for i, j in zip(ia[keep], ib[keep])])
    return float(np.hypot(d[:, 0], d[:, 1]).max()), float(np.linalg.norm(d, axis=1).max())


def _resets(run):
    return run.engine.counters.get('resets', 0)


def _jumps(seed):
    clean = run_monitored(seed=seed, duration=FAULT_RUN_S)
    clean_none = run_monitored(seed=seed, duration=FAULT_RUN_S, monitor=False)
    out = {}
    for size in JUMPS_M:
        d = size / math.sqrt(2.0)
        jumps = ((T0, T0 + JUMP_S, d, d),)
        run = run_monitored(seed=seed, duration=FAULT_RUN_S, fix_jumps=jumps)
        none = run_monitored(seed=seed, duration=FAULT_RUN_S, fix_jumps=jumps, monitor=False)
        inside = [v for t, v in run.verdicts if T0 <= t < T0 + JUMP_S]
        after = [v.status != 'ok' for t, v in run.verdicts if t >= T0 + JUMP_S]
        after_clean = [v.status != 'ok' for t, v in clean.verdicts if t >= T0 + JUMP_S]
        # flagged: failed (excluded, or passed on with an alert after too many rejections)
        out[size] = {'all_flagged': all(v.status != 'ok' for v in inside),
                     'share_flagged': float(np.mean([v.status != 'ok' for v in inside])),
                     'share_held_back': float(np.mean([v.screened is None for v in inside])),
                     'exclusions_after': sum(after) - sum(after_clean),
                     'moved': _moved(run, clean, T0), 'moved_none': _moved(none, clean_none, T0),
                     'resets': _resets(run) - _resets(clean),
                     'resets_none': _resets(none) - _resets(clean_none)}
    return out


# ---------------------------------------------------------------- report
def _log(t_start, text):
    print(f'[{time.time() - t_start:5.0f} s] {text}', flush=True)


def _fault_free_report(a, t_start):
    out = {'seeds': a.seeds, 'duration_s': a.duration}
    runs = {}
    for name, params, p in (('p_fa_1e-2', dict(RAMP_OFF, **{'integrity.p_fa': 1e-2}), 1e-2),
                            ('p_fa_1e-3', dict(RAMP_OFF, **{'integrity.p_fa': 1e-3}), 1e-3),
                            ('defaults', {}, MON.p_fa)):
        runs[name] = pmap(_fault_free, [(s, a.duration, params) for s in range(a.seeds)], JOBS)
        n = sum(r['epochs'] for r in runs[name])
        alarms = [r['alarms'] for r in runs[name]]
        out[name] = _rate(sum(alarms), n, p)
        out[name]['alarms_by_seed'] = alarms
        lo, hi = out[name]['seed_interval_95'] = _seed_interval(
            alarms, [r['epochs'] for r in runs[name]])
        label = f'p_fa {p:g}, ramp test off' if name != 'defaults' else f'defaults (p_fa {p:g})'
        out[name]['nis_per_dof_mean'] = float(np.mean([r['nis_per_dof'] for r in runs[name]]))
        _log(t_start, f'1. fault-free global test, {label}: alarms {_fmt_rate(out[name])}; '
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
    out['ramp_epochs'] = _rate(sum(r['ramp_epochs'] for r in d), n, MON.ramp_p_fa * tests / n)
    out['ramp_tests'] = _rate(sum(r['ramp_flags'] for r in d), tests, MON.ramp_p_fa)
    _log(t_start, f'1. fault-free ramp test (windows {MON.ramp_windows} s, ramp_p_fa '
                  f'{MON.ramp_p_fa:g}, correlation time {MON.ramp_correlation_time:g} s): '
                  f'epochs with a flag {_fmt_rate(out["ramp_epochs"])} (union over '
                  f'{tests / n:.1f} tests per epoch); per satellite-window test '
                  f'{_fmt_rate(out["ramp_tests"])}')
    _log(t_start, f'   snapshot-RAIM epochs (no prediction yet: the start), defaults: '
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
        row = out['protection'][axis] = _exceedance(pl, e, lev)
        k, (lo, hi) = row['exceedances'], row['interval_95']
        row['exceeds_allowed'] = lo > allowed
        _log(t_start, f'7. {axis}: error > {"HPL" if e == 0 else "VPL"} in {k} of {n_pl} '
                      f'epochs ({k / n_pl:.2e}, 95 % [{lo:.2e}, {hi:.2e}]); with none the '
                      f'one-sided 95 % bound is 3/N = {3.0 / n_pl:.1e}; configured risk '
                      f'{MON.integrity_risk:g} + p_md {MON.p_md:g} = {allowed:.4g}: '
                      f'{"EXCEEDED" if lo > allowed else "not exceeded"}')
    p = out['protection']
    _log(t_start, f'7. median HPL {p["hpl_median_m"]:.2f} m, VPL {p["vpl_median_m"]:.2f} m; '
                  f'median error h {p["h_err_median_m"]:.2f} m, v {p["v_err_median_m"]:.2f} m; '
                  f'largest error / PL: h {p["h_err_over_hpl_max"]:.2f}, '
                  f'v {p["v_err_over_vpl_max"]:.2f}')
    path = RESULTS / 'integrity_stanford.png'
    _stanford(pl, path)
    _log(t_start, f'7. Stanford plot: {path}')
    return out


def _ratio(err, ref):
    """Return the median and the worst of the ratios ``err`` / ``ref``."""
    r = np.asarray(err) / np.asarray(ref)
    return {'median': float(np.median(r)), 'worst': float(r.max())}


def _error_ratios(rows, clean_err):
    """
    Return the largest errors of faulty runs against the fault-free ones and the left-out.

    ``rows`` the faulty runs (err with the monitor, err_none without it, err_drop with the
    satellites left out), ``clean_err`` the fault-free runs' errors, seed by seed.
    """
    err = [r['err'] for r in rows]
    return {'error_ratio': _ratio(err, clean_err),
            'error_ratio_no_monitor': _ratio([r['err_none'] for r in rows], clean_err),
            'error_ratio_vs_left_out': _ratio(err, [r['err_drop'] for r in rows])}


def _step_report(a, t_start):
    clean = pmap(_clean, range(a.seeds), JOBS)
    sats = clean[0]['sats']
    if any(c['sats'] != sats for c in clean):
        raise ValueError('the table at T0 differs between seeds')
    sat = sats[2]
    unit = np.array([c['unit'][sat] for c in clean])
    _log(t_start, f'2. faulty satellite {sat}: sigma of its w-test at {T0:.0f} s median '
                  f'{np.median(1 / unit):.2f} m (range {(1 / unit).min():.2f}-'
                  f'{(1 / unit).max():.2f} m over {a.seeds} seeds)')
    steps = [(f'{s:g} m', [s] * a.seeds) for s in STEPS_M]
    steps.append((f'{STEP_SIGMA:g} sigma', (STEP_SIGMA / unit).tolist()))
    jobs = [(seed, sat, b[seed]) for _, b in steps for seed in range(a.seeds)]
    res = pmap(_step, jobs, JOBS)
    out = {'satellite': sat, 'sigma_m': (1 / unit).tolist(), 'steps': {}}
    trials = []
    for i, (label, b) in enumerate(steps):
        rows = res[i * a.seeds:(i + 1) * a.seeds]
        size = np.asarray(b) * unit
        trials += [(s, r) for s, r in zip(size, rows)]
        row = {'step_m': b, 'sigma_size': size.tolist(),
               'detected_rate': float(np.mean([r['detected'] for r in rows])),
               'right_rate': float(np.mean([r['right'] for r in rows])),
               **_error_ratios(rows, [c['err'] for c in clean]),
               'left_out_ratio': _ratio([r['err_drop'] for r in rows],
                                        [c['err'] for c in clean]),
               'err_max_median_m': float(np.median([r['err'] for r in rows])),
               'err_max_no_monitor_median_m': float(np.median([r['err_none'] for r in rows]))}
        out['steps'][label] = row
        _log(t_start, f'2. step {label:>8s} ({np.median(size):5.1f} sigma, {size.min():.1f}-'
                      f'{size.max():.1f}): detected in the first epoch {row["detected_rate"]:.2f}'
                      f', {sat} the one excluded {row["right_rate"]:.2f}')
        e, n = row['error_ratio'], row['error_ratio_no_monitor']
        _log(t_start, f'4. step {label:>8s}: largest horizontal error in [{T0:.0f}, '
                      f'{T1 + 5:.0f}) s / fault-free: with exclusion median {e["median"]:.2f}, '
                      f'worst {e["worst"]:.2f}; without the monitor median {n["median"]:.2f}, '
                      f'worst {n["worst"]:.2f} (median {row["err_max_median_m"]:.2f} m against '
                      f'{row["err_max_no_monitor_median_m"]:.2f} m)')
        d, x = row['left_out_ratio'], row['error_ratio_vs_left_out']
        _log(t_start, f'4. step {label:>8s}: the satellite simply left out (no fault, no '
                      f'monitor) / fault-free: median {d["median"]:.2f}, worst '
                      f'{d["worst"]:.2f}; with exclusion / left out: median {x["median"]:.2f}, '
                      f'worst {x["worst"]:.2f}')
    out['_pl'] = np.concatenate([r['pl'] for r in res])
    big = [r for s, r in trials if s >= STEP_SIGMA * (1 - 1e-9)]
    out['at_least_8_sigma'] = {'trials': len(big),
                               'detected': _interval_row([r['detected'] for r in big]),
                               'right': _interval_row([r['right'] for r in big])}
    b8 = out['at_least_8_sigma']
    _log(t_start, f'2. all steps >= {STEP_SIGMA:g} sigma ({len(big)} trials): detected in the '
                  f'first epoch {b8["detected"]["rate"]:.3f} (95 % lower '
                  f'{b8["detected"]["interval_95"][0]:.3f}; target 0.99), the right one '
                  f'excluded {b8["right"]["rate"]:.3f} (95 % lower '
                  f'{b8["right"]["interval_95"][0]:.3f}; target 0.95)')
    return out, clean


def _two_report(a, t_start, clean):
    two_sats = [clean[0]['sats'][2], clean[0]['sats'][4]]
    res = pmap(_two, [(seed, two_sats) for seed in range(a.seeds)], JOBS)
    unit2 = [[c['unit'][s] for c in clean] for s in two_sats]
    out = {
        'satellites': two_sats, 'steps_m': TWO_STEPS_M,
        'sigma_size_median': [float(np.median(abs(b) * np.array(u)))
                              for b, u in zip(TWO_STEPS_M, unit2)],
        'detected_rate': float(np.mean([r['detected'] for r in res])),
        'both_first_rate': float(np.mean([r['both_first'] for r in res])),
        'both_share_of_epochs': float(np.mean([r['both_share'] for r in res])),
        **_error_ratios(res, [c['err_two'] for c in clean]),
        '_pl': np.concatenate([r['pl'] for r in res])}
    e, n = out['error_ratio'], out['error_ratio_no_monitor']
    _log(t_start, f'5. two steps {TWO_STEPS_M[0]:+g} m on {two_sats[0]}, {TWO_STEPS_M[1]:+g} m '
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


def _interval_row(flags):
    k, n = int(sum(flags)), len(flags)
    return {'count': k, 'trials': n, 'rate': k / n, 'interval_95': list(_interval(k, n))}


def _ramp_report(a, t_start, sat):
    n = max(2, a.seeds // 2)
    res = pmap(_ramp, [(seed, sat, r) for r in RAMPS_M_S for seed in range(n)], JOBS)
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
        _log(t_start, f'3. ramp {rate:g} m/s on {sat} ({n} seeds): median time to detect '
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


def _jump_report(a, t_start):
    n = max(2, a.seeds // 2)
    res = pmap(_jumps, range(n), JOBS)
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
        _log(t_start, f'6. fix jump {size:g} m for {JUMP_S:g} s ({n} seeds): every jump fix '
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


def _exceedance(pl, e, lev):
    """
    Count the epochs of ``pl`` whose error (column ``e``) exceeds its level (``lev``).

    ``pl`` rows (h_err, v_err, hpl, vpl); returns count, share, 95 % interval, largest ratio.
    """
    n = len(pl)
    k = int(np.sum(pl[:, e] > pl[:, lev]))
    return {'exceedances': k, 'fraction': k / n, 'interval_95': list(_interval(k, n)),
            'err_over_pl_max': float((pl[:, e] / pl[:, lev]).max())}


def _fault_pl_report(parts, t_start):
    """
    Report item 7 under faults.

    The epochs of the step, two-fault and ramp runs whose solution still held a faulty
    satellite (a fault not yet, or never, excluded).
    """
    pl = np.concatenate([p for p in parts if len(p)])
    n = len(pl)
    out = {'epochs': n}
    for axis, e, lev in (('horizontal', 0, 2), ('vertical', 1, 3)):
        out[axis] = _exceedance(pl, e, lev)
        k = out[axis]['exceedances']
        _log(t_start, f'7. under faults ({n} epochs holding a faulty satellite): error > '
                      f'{"HPL" if e == 0 else "VPL"} in {k} ({k / n:.2e}, 95 % '
                      f'[{out[axis]["interval_95"][0]:.2e}, {out[axis]["interval_95"][1]:.2e}]);'
                      f' largest error / PL {out[axis]["err_over_pl_max"]:.2f}')
    path = RESULTS / 'integrity_stanford_faults.png'
    _stanford(pl, path, 'Integrity monitor, epochs holding a faulty satellite (steps, two '
                        'faults, ramps)')
    _log(t_start, f'7. Stanford plot under faults: {path}')
    return out


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument('--seeds', type=int, default=20)
    ap.add_argument('--duration', type=float, default=600.0,
                    help='length of each fault-free run [s]')
    a = ap.parse_args()
    t_start = time.time()
    out = {'fault_free': _fault_free_report(a, t_start)}
    out['steps'], clean = _step_report(a, t_start)
    out['two_faults'] = _two_report(a, t_start, clean)
    out['ramps'] = _ramp_report(a, t_start, out['steps']['satellite'])
    out['fix_jumps'] = _jump_report(a, t_start)
    out['protection_under_faults'] = _fault_pl_report(
        [out['steps'].pop('_pl'), out['two_faults'].pop('_pl'), *out['ramps'].pop('_pl')],
        t_start)
    out['run_time_s'] = time.time() - t_start
    _log(t_start, f'wrote {write("integrity", out)}')


if __name__ == '__main__':
    main()
