"""
The scenario bench (issue 15, done-means 1 and 2): every named scenario, N seeds, one table.

    python bench/scenarios.py [--seeds 20] [--scenario NAME ...] [--jobs 2] [--json PATH]
                              [--tell-mounting] [--param KEY=VALUE ...]

The engine is configured with ONLY the scenario's IMU grade (``imu.grade``) and the antenna
lever arm (``gnss.lever_arm``): no tuning per scenario.  The IMU's mounting is given only
where a user would know it (`Scenario.mount_known`); in car_tilted_imu and car_yawed_imu
nobody measured it, so it is not given (``--tell-mounting`` gives it, as
``input.imu_mount_rpy_deg`` would: the samples are rotated into the vehicle frame).  The
engine runs through `core.engine.runner` over the recorded IMU stamps (IMU clock) with the
GNSS arriving on that clock; its outputs (IMU clock) are compared with the truth at
t - clock_offset.

Per scenario (means over the seeds unless the column says otherwise):
  out      runs with any output / runs
  t1st     worst time from the first fix to the first output [s] (inf: never)
  avail    worst fraction of the time from 5 s after the first fix to the end (logging gaps
           left out) with an output within 0.15 s (the done-means: output from at most 5 s
           after the first fix to the end)
  eng/raw/cv  horizontal RMSE [m] from 5 s after the first fix: the engine (IMU point, its
           epochs with output), the raw fixes (antenna; glitch epochs left out), the
           constant-velocity GNSS-only filter (`analysis.cv_baseline`, antenna, 10 Hz)
  ant      the engine's antenna estimate against the true antenna, the same epochs: the
           IMU point plus C_nb l once the heading is known, the output itself while
           heading-free (it estimates the antenna then: without a heading no estimator knows
           where the IMU is within the lever arm's length).  The comparisons with the raw
           fixes (R) and the CV baseline (C) are made here, at the point all three estimate;
           eng (IMU point) is the output itself, N judges its covariance
  a/raw    mean of the per-run ratio engine antenna / raw (what R judges)
  nees/3   position NEES / 3, averaged over the epochs of a run, then over the runs (median
           over runs in the JSON)
  nisv     GNSS-velocity NIS / dof over windows of 10 innovations (all, accepted or not):
           median over the windows, then over runs
  max      largest horizontal engine error [m] (mean over runs of the per-run max)
  gl.max   glitch scenarios: largest engine error in a glitch window or the 5 s after it
           (worst run); gl.cv the same for the baseline
  warn     glitch scenarios: share of the /diagnostics levels sampled at each fix arrival
           inside the glitch windows that are WARN or ERROR (`msgs.health.engine_status`:
           the only health the engine exposes; it looks at alignment, covariance, fix age
           and IMU saturation, not at the GNSS disagreeing); the JSON adds the share outside
           the windows (false alarms) and the watchdog steps taken in them
  fails    the issue's done-means this scenario misses (letters: `_fails`)
"""

import argparse
import json
import math
import time
import traceback

from _common import pmap, write
from gnss_ins_fusion.analysis import evaluation
from gnss_ins_fusion.analysis.cv_baseline import run_cv, to_local
from gnss_ins_fusion.core.aiding.gnss import GnssPosition
from gnss_ins_fusion.core.config import engine_config
from gnss_ins_fusion.core.engine import runner
from gnss_ins_fusion.core.engine.ins_engine import InsEngine
from gnss_ins_fusion.core.nav import earth
from gnss_ins_fusion.core.nav.attitude import quat_to_mat
from gnss_ins_fusion.msgs.health import engine_status
from gnss_ins_fusion.sim import scenario_set
from gnss_ins_fusion.sim.gnss_sim import antenna_truth
import numpy as np
import yaml

EVAL_DELAY = 5.0        # [s] after the first fix before errors count
NIS_WINDOW = 10         # innovations per NIS window
GLITCH_TAIL = 5.0       # [s] after a glitch window still counted as its aftermath


def engine_params(sc):
    """Return the only configuration the bench gives: the IMU grade and the lever arm."""
    return {'imu.grade': sc.grade, 'gnss.lever_arm': [float(x) for x in sc.lever_arm]}


def _health_sampler(samples):
    """
    Make a `runner.run` screen that records the engine's /diagnostics level fix by fix.

    At the arrival of each position fix the engine has processed the previous one: the level
    is recorded against the previous fix's stamp (the last one by `_final_health`).
    """
    prev = [None, None]                   # stamp of the previous fix, engine time then

    def screen(engine, meas):
        if isinstance(meas, GnssPosition):
            if prev[0] is not None:
                t = engine.time if engine.time is not None else prev[1]
                level, message, _ = engine_status(engine, t, prev[1])
                samples.append((prev[0], level, message))
            prev[0], prev[1] = meas.time, engine.time
        return meas
    return screen


def _engine_antenna_errors(sc, sol, t_true, keep):
    """Horizontal errors [m] of the engine's antenna estimate (module docstring: ant)."""
    lever = np.asarray(sc.lever_arm, dtype=float)
    lat, lon, h = sol.lat[keep], sol.lon[keep], sol.h[keep]
    dlat, dlon = np.zeros(len(lat)), np.zeros(len(lat))
    for k, j in enumerate(np.flatnonzero(keep)):
        if sol.status[j] != 'NAVIGATING':
            continue                              # heading-free: the output is the antenna
        d_ned = quat_to_mat(sol.quat_nb[j]) @ lever
        r_m, r_n = earth.radii(lat[k])
        dlat[k] = d_ned[0] / (r_m + h[k])
        dlon[k] = d_ned[1] / ((r_n + h[k]) * math.cos(lat[k]))
    g = sc.gnss
    origin = (float(g.lat[0]), float(g.lon[0]), float(g.h[0]))
    est = to_local(lat + dlat, lon + dlon, h, origin)
    t_lat, t_lon, t_h, _, _ = antenna_truth(sc.truth.interpolate(t_true[keep]), sc.lever_arm)
    ref = to_local(t_lat, t_lon, t_h, origin)
    return np.hypot(est[:, 0] - ref[:, 0], est[:, 1] - ref[:, 1])


def _windows_mask(t, windows, tail=0.0):
    on = np.zeros(len(t), dtype=bool)
    for w in windows:
        on |= (t >= w[0]) & (t < w[1] + tail)
    return on


def _cv_errors(sc, t_grid):
    """Baseline horizontal errors (M,) at the true times ``t_grid`` (antenna)."""
    g = sc.gnss
    origin = (float(g.lat[0]), float(g.lon[0]), float(g.h[0]))
    p = to_local(g.lat, g.lon, g.h, origin)
    fixes = [(g.t[k], p[k], g.pos_cov_ned[k]) for k in range(len(g.t))]
    vels = [(g.t[k], g.vel_ned[k], g.vel_cov_ned[k]) for k in range(len(g.t))
            if np.isfinite(g.vel_ned[k]).all()]
    pos, _, valid, kf = run_cv(fixes, vels, t_grid)
    lat, lon, h, _, _ = antenna_truth(sc.truth.interpolate(t_grid), sc.lever_arm)
    ref = to_local(lat, lon, h, origin)
    err = np.hypot(pos[:, 0] - ref[:, 0], pos[:, 1] - ref[:, 1])
    err[~valid] = np.nan
    return err, kf.counts


def _nis_windows(records, kind):
    vals = [(r.nis, r.dof) for r in records if r.kind == kind and math.isfinite(r.nis)]
    out = []
    for k in range(0, len(vals) - NIS_WINDOW + 1, NIS_WINDOW):
        w = vals[k:k + NIS_WINDOW]
        out.append(sum(v[0] for v in w) / sum(v[1] for v in w))
    return out


def _rms(x):
    x = np.asarray(x, dtype=float)
    x = x[np.isfinite(x)]
    return float(np.sqrt(np.mean(x * x))) if x.size else math.nan


def run_one(job):
    """Run one (scenario, seed): the figures of the table for that run."""
    name, seed, tell_mounting, extra = job
    sc = scenario_set.build(name, seed)
    gyro, accel = sc.imu.gyro, sc.imu.accel
    told = bool(np.any(sc.mount_rpy_deg)) and (sc.mount_known or tell_mounting)
    if told:                              # x_b = C_i^b x_i, as input.imu_mount_rpy_deg does
        gyro, accel = gyro @ sc.imu.mat_bi.T, accel @ sc.imu.mat_bi.T
    engine = InsEngine(engine_config({**engine_params(sc), **extra}))
    samples = []
    t_wall = time.perf_counter()
    try:
        sol = runner.run(engine, sc.imu.t, gyro, accel, sc.measurements, interval=0.1,
                         screen=_health_sampler(samples))
        crash = None
    except Exception:                     # report, keep benching the other runs
        sol, crash = None, traceback.format_exc(limit=3)
    wall = time.perf_counter() - t_wall
    t_first_fix = float(sc.gnss.t[0])
    t_end = float(sc.truth.t[-1])
    t_eval = t_first_fix + EVAL_DELAY
    grid = np.arange(t_first_fix, t_end, 0.1)
    grid = grid[~_windows_mask(grid, sc.gaps)]
    avail_grid = grid[grid >= t_eval]
    out_t = np.zeros(0) if sol is None else sol.t - sc.clock_offset
    r = {'scenario': name, 'seed': seed, 'tags': list(sc.tags), 'mount_told': told,
         'description': sc.description, 'engine_params': engine_params(sc),
         'wall_s': wall, 'crash': crash, 'n_out': int(len(out_t))}
    if len(out_t):
        k = np.clip(np.searchsorted(out_t, avail_grid), 1, len(out_t) - 1)
        near = np.minimum(np.abs(out_t[k] - avail_grid), np.abs(out_t[k - 1] - avail_grid))
        r['t_first_output_s'] = float(out_t[0] - t_first_fix)
        r['availability'] = float(np.mean(near <= 0.15))
        est = {'t': out_t, 'lat': sol.lat, 'lon': sol.lon, 'h': sol.h,
               'vel_ned': sol.vel_ned, 'quat_nb': sol.quat_nb}
        m = evaluation.evaluate(est, sc.truth, P=sol.P, t_start=t_eval)
        r.update(eng_rmse_m=m.horiz_rmse_m, eng_max_m=m.horiz_max_m,
                 nees_pos_per_dim=m.nees_pos_mean / 3.0,
                 nees_pos_per_dim_median=(float(np.median(m.series['nees_pos']) / 3.0)
                                          if 'nees_pos' in m.series else math.nan))
        et, eh = m.series.get('t', np.zeros(0)), m.series.get('horiz_err_m', np.zeros(0))
        r['ant_rmse_m'] = _rms(_engine_antenna_errors(sc, sol, out_t, out_t >= t_eval))
        nis = _nis_windows(sol.records, 'gnss_vel')
        r['nis_vel_windows'] = len(nis)
        r['nis_vel_median'] = float(np.median(nis)) if nis else math.nan
        r['nis_pos_median'] = (float(np.median(_nis_windows(sol.records, 'gnss_pos')))
                               if _nis_windows(sol.records, 'gnss_pos') else math.nan)
    else:
        r.update(t_first_output_s=math.inf, availability=0.0, eng_rmse_m=math.nan,
                 ant_rmse_m=math.nan,
                 eng_max_m=math.nan, nees_pos_per_dim=math.nan, nis_vel_median=math.nan)
        et, eh = np.zeros(0), np.zeros(0)
    r['counters'] = {k: int(v) for k, v in engine.counters.items()}
    r['final_status'] = engine.status.name
    r['final_reason'] = getattr(engine.initializer, 'reason', '') if engine.kf is None else ''
    g = sc.gnss
    keep = (g.t >= t_eval) & ~g.fault
    r['raw_rmse_m'] = _rms(np.hypot(g.pos_error_ned[keep, 0], g.pos_error_ned[keep, 1]))
    cv_grid = grid[grid >= t_eval]
    cv_err, r['cv_counts'] = _cv_errors(sc, cv_grid)
    r['cv_rmse_m'] = _rms(cv_err)
    r['ratio_eng_raw'] = r['ant_rmse_m'] / r['raw_rmse_m']
    if sc.glitches:
        inside = _windows_mask(et, sc.glitches, GLITCH_TAIL)
        r['glitch_eng_max_m'] = float(eh[inside].max()) if inside.any() else math.nan
        r['glitch_cv_max_m'] = float(np.nanmax(cv_err[_windows_mask(cv_grid, sc.glitches,
                                                                    GLITCH_TAIL)]))
        st = np.array([s[0] for s in samples])
        in_gl, near_gl = _windows_mask(st, sc.glitches), _windows_mask(st, sc.glitches,
                                                                       GLITCH_TAIL)
        hs = [s for s, on in zip(samples, in_gl) if on]
        r['glitch_health_samples'] = len(hs)
        r['glitch_warn_frac'] = (float(np.mean([s[1] >= 1 for s in hs])) if hs else math.nan)
        r['glitch_messages'] = sorted({s[2] for s in hs})
        out = [s for s, on in zip(samples, near_gl) if not on]
        r['warn_frac_outside_glitches'] = (float(np.mean([s[1] >= 1 for s in out]))
                                           if out else math.nan)
        r['per_glitch_eng_max_m'] = {
            w[2]: (float(eh[_windows_mask(et, [w], GLITCH_TAIL)].max())
                   if _windows_mask(et, [w], GLITCH_TAIL).any() else math.nan)
            for w in sc.glitches}
        steps = [(t - sc.clock_offset, step) for t, step, _ in engine.recoveries]
        r['glitch_recoveries'] = sorted({s for t, s in steps
                                         if _windows_mask(np.array([t]), sc.glitches,
                                                          GLITCH_TAIL)[0]})
    return r


def _agg(runs):
    """One row of the table from the runs of a scenario."""
    def mean(key):
        v = np.array([x.get(key, math.nan) for x in runs], dtype=float)
        v = v[np.isfinite(v)]
        return float(v.mean()) if v.size else math.nan

    def worst(key, fn):
        v = [x.get(key, math.nan) for x in runs]
        v = [a for a in v if not (isinstance(a, float) and math.isnan(a))]
        return float(fn(v)) if v else math.nan
    row = {'runs': len(runs), 'with_output': sum(x['n_out'] > 0 for x in runs),
           'crashes': sum(x['crash'] is not None for x in runs),
           't_first_output_worst_s': worst('t_first_output_s', max),
           'availability_worst': worst('availability', min),
           'availability_mean': mean('availability'),
           'eng_rmse_m': mean('eng_rmse_m'), 'raw_rmse_m': mean('raw_rmse_m'),
           'cv_rmse_m': mean('cv_rmse_m'), 'ant_rmse_m': mean('ant_rmse_m'),
           'ratio_eng_raw': mean('ratio_eng_raw'),
           'nees_pos_per_dim': mean('nees_pos_per_dim'),
           'nees_pos_per_dim_median_over_runs': worst('nees_pos_per_dim', np.median),
           'nis_vel': mean('nis_vel_median'), 'eng_max_m': mean('eng_max_m'),
           'eng_max_worst_m': worst('eng_max_m', max),
           'wall_s_mean': mean('wall_s')}
    if 'glitch_eng_max_m' in runs[0]:
        row.update(glitch_eng_max_worst_m=worst('glitch_eng_max_m', max),
                   glitch_cv_max_worst_m=worst('glitch_cv_max_m', max),
                   glitch_warn_frac=mean('glitch_warn_frac'),
                   glitch_warn_frac_worst=worst('glitch_warn_frac', min),
                   warn_frac_outside_glitches=mean('warn_frac_outside_glitches'))
    for key in ('tags', 'description', 'engine_params', 'mount_told'):
        row[key] = runs[0][key]
    row['fails'] = _fails(row)
    return row


def _fails(row):
    """
    Return the letters of the issue's done-means this row misses ('' none).

    A output from 5 s after the first fix to the end in every run (availability >= 0.99);
    R engine antenna RMSE at most 0.5 x raw; C the same below the baseline's; N position
    NEES/3 in [0.5, 2]; V (vibration or slip, no glitch) GNSS-velocity NIS/dof in [0.5, 2];
    G (glitch) the engine never more than 5 m off in a glitch window or its aftermath;
    W (glitch) every /diagnostics sample inside the glitch windows WARN or ERROR.
    """
    def bad(x, ok):
        return not (isinstance(x, float) and math.isfinite(x) and ok(x))
    tags = row['tags']
    checks = [('A', row['with_output'] == row['runs']
               and not bad(row['t_first_output_worst_s'], lambda x: x <= 5.0)
               and not bad(row['availability_worst'], lambda x: x >= 0.99)),
              ('R', not bad(row['ant_rmse_m'], lambda x: x <= 0.5 * row['raw_rmse_m'])),
              ('C', not bad(row['ant_rmse_m'], lambda x: x < row['cv_rmse_m'])),
              ('N', not bad(row['nees_pos_per_dim'], lambda x: 0.5 <= x <= 2.0))]
    if 'glitch' in tags:
        checks += [('G', not bad(row['glitch_eng_max_worst_m'], lambda x: x <= 5.0)),
                   ('W', not bad(row['glitch_warn_frac_worst'], lambda x: x >= 1.0))]
    elif 'vibration' in tags or 'slip' in tags:
        checks.append(('V', not bad(row['nis_vel'], lambda x: 0.5 <= x <= 2.0)))
    return ''.join(letter for letter, ok in checks if not ok)


def _f(x, fmt):
    if x is None or (isinstance(x, float) and math.isnan(x)):
        return '-'.rjust(int(fmt.split('.')[0]))
    if abs(x) >= 1e4 and math.isfinite(x):           # keep the columns: 1.5e+06
        return format(x, fmt.split('.')[0] + '.2g')
    return format(x, fmt)


def table(rows):
    """Format the one table as text."""
    head = (f'{"scenario":17s} {"out":>5s} {"t1st":>6s} {"avail":>5s} {"eng":>7s} {"raw":>6s} '
            f'{"cv":>6s} {"ant":>6s} {"a/raw":>6s} {"nees/3":>7s} {"nisv":>6s} {"max":>8s} '
            f'{"gl.max":>8s} {"gl.cv":>7s} {"warn":>5s} {"fails":6s}')
    lines = [head, '-' * len(head)]
    for name, r in rows.items():
        lines.append(
            f'{name:17s} {r["with_output"]:>2d}/{r["runs"]:<2d} '
            f'{_f(r["t_first_output_worst_s"], "6.1f")} {_f(r["availability_worst"], "5.2f")} '
            f'{_f(r["eng_rmse_m"], "7.2f")} {_f(r["raw_rmse_m"], "6.2f")} '
            f'{_f(r["cv_rmse_m"], "6.2f")} {_f(r["ant_rmse_m"], "6.2f")} '
            f'{_f(r["ratio_eng_raw"], "6.2f")} '
            f'{_f(r["nees_pos_per_dim"], "7.1f")} {_f(r["nis_vel"], "6.1f")} '
            f'{_f(r["eng_max_m"], "8.1f")} {_f(r.get("glitch_eng_max_worst_m"), "8.1f")} '
            f'{_f(r.get("glitch_cv_max_worst_m"), "7.1f")} '
            f'{_f(r.get("glitch_warn_frac"), "5.2f")} {r["fails"] or "-":6s}')
    return '\n'.join(lines)


def _param(kv):
    key, _, value = kv.partition('=')
    return key.strip(), yaml.safe_load(value)


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[1])
    ap.add_argument('--seeds', type=int, default=20)
    ap.add_argument('--scenario', action='append', choices=scenario_set.names(),
                    help='only this scenario (repeatable)')
    ap.add_argument('--jobs', type=int, default=2)
    ap.add_argument('--json', default=None, help='also write the results here')
    ap.add_argument('--tell-mounting', action='store_true',
                    help='give the engine the mounting of every remounted IMU')
    ap.add_argument('--param', action='append', default=[], metavar='KEY=VALUE',
                    help='an extra engine parameter for experiments (YAML value; repeatable): '
                         'not the done-means configuration')
    a = ap.parse_args()
    names = a.scenario or scenario_set.names()
    t0 = time.perf_counter()
    extra = dict(_param(kv) for kv in a.param)
    jobs = [(n, s, a.tell_mounting, extra) for n in names for s in range(a.seeds)]
    runs = pmap(run_one, jobs, a.jobs)
    rows = {n: _agg([r for r in runs if r['scenario'] == n]) for n in names}
    if extra:
        print(f'EXTRA ENGINE PARAMETERS (not the done-means configuration): {extra}')
    print(table(rows))
    for r in runs:
        if r['crash']:
            print(f'CRASH {r["scenario"]} seed {r["seed"]}: {r["crash"].splitlines()[-1]}')
    res = {'seeds': a.seeds, 'tell_mounting': a.tell_mounting, 'extra_params': extra,
           'engine_params': 'imu.grade and gnss.lever_arm only' + (
               f', plus {extra} (not the done-means configuration)' if extra else ''),
           'rows': rows, 'runs': runs,
           'elapsed_s': time.perf_counter() - t0}
    path = write('scenarios', res)
    if a.json:
        with open(a.json, 'w') as f:
            json.dump(evaluation.json_ready(res), f, indent=2, default=float)
    also = f' and {a.json}' if a.json else ''
    print(f'elapsed {res["elapsed_s"]:.0f} s; wrote {path}{also}')


if __name__ == '__main__':
    main()
