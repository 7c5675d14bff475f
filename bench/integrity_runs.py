"""The simulated runs of the integrity Monte Carlo (`integrity`), one job per trial."""

import dataclasses
import math

from _common import ROOT
from gnss_ins_fusion.core.config import engine_config
from gnss_ins_fusion.core.gnss import obs_table
from gnss_ins_fusion.core.integrity.monitor import IntegrityMonitor
from gnss_ins_fusion.core.nav import earth
from gnss_ins_fusion.msgs.integrity_session import NodeScreen
from gnss_ins_fusion.sim.experiment_integrity import errors_at, run_monitored
from gnss_ins_fusion.sim.experiment_tight import horizontal_error_in
from gnss_ins_fusion.sim.gnss_raw_sim import RawGnssConfig
import numpy as np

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


# ---------------------------------------------------------------- 1, 7: fault-free


def run_fault_free(args):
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


def run_clean(seed):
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


def run_step(args):
    seed, sat, step = args
    first, _, err, err_none, err_drop, pl = _faulty(((sat, T0, T1, step, 0.0),), seed,
                                                    MATCHED)
    return {'detected': first.status != 'ok',
            'right': first.status == 'excluded' and first.excluded == [sat],
            'err': err, 'err_none': err_none, 'err_drop': err_drop, 'pl': pl}


def run_two(args):
    seed, sats = args
    faults = [(s, T0, T1, b, 0.0) for s, b in zip(sats, TWO_STEPS_M)]
    first, window, err, err_none, err_drop, pl = _faulty(faults, seed, dict(MATCHED, **TWO))
    both = [v.status == 'excluded' and sorted(v.excluded) == sorted(sats) for v in window]
    return {'detected': first.status != 'ok', 'both_first': both[0],
            'both_share': float(np.mean(both)), 'err': err, 'err_none': err_none,
            'err_drop': err_drop, 'pl': pl}


# ---------------------------------------------------------------- 3: ramps


def run_ramp(args):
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


def run_jumps(seed):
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
