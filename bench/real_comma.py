"""
Issue 15, Done 4 and 6: comma2k19/seg40 (60 s of highway) through the product's replay.

    python bench/real_comma.py [--velocity] [--no-wheel] [--ground] [--fix-sigma M]
                               [--wheel-scale K] [--keep DIR]

The recording, its frames and time alignment, the fixes' error, the sigmas and the
configuration are `comma_data`'s (the converter); here the run, its score and the report.

Result (fused against fixes, 0.439 m; `--fix-sigma`, `--wheel-scale`, `--no-wheel`)
    0.527 m (fix sigma 0.5), 0.467 (0.2), 0.457 (0.1), 0.450 (0.05), 0.444 (0.02); with the
    wheels scaled by 1/0.9919 (the pose's scale, `--wheel-scale 1.00817`, which no user
    knows) 0.460, 0.453, 0.453, 0.449, 0.443; without wheels 0.504 (0.5), 0.450 (0.05);
    with the scale learnt causally from the fixes (``--wheel-scale causal``: what an
    odometry scale estimate in the engine would do) 0.469 (0.5).
Why the fused track trails its fixes (`comma_budget.fused_vs_fixes`, fix sigma 0.5)
    The fused minus the fixes is along the track: -0.199 m mean (std 0.097), across +0.015
    (0.065); against the pose the fused is -0.307 m along (the fixes -0.108), -0.371 across
    (-0.387).  Two causes, both measured.  (1) The wheel speeds read 0.81 % low against the
    pose (0.87 % against the fixes' own position differences); the engine has no odometry
    scale state and takes the radius error as white (``odom.sigma_speed_rel`` 2 %), so the
    fused velocity is 0.079 m/s slow along the track and the position lags: with the scale
    removed the lag is -0.068 m and the RMSE 0.460 m.  (2) R = 0.5 m is white to the filter
    but the fixes' error drifts (0.65 m along the track over the 60 s): the filter averages
    many fixes and lags the drift (position NIS/dof 0.09, horizontal NEES/2 10.9 against
    the pose; no update rejected: 569 fixes, 561 NHC, 544 odometry); the smaller the fix
    sigma the closer it tracks them (0.444 m at 0.02).  Speed, acceleration and course
    rate hardly explain the difference (r -0.29, 0.18, 0.06); the time alignment, the
    fixes' latency (late fixes replayed: 0.523 m with no latency) and the converter's
    frames are not the cause (checked in `comma_data`, by `time_alignment`).
Why fused below the fixes cannot be reached (`comma_budget.tracking_bound`)
    A perfect INS (the motion known exactly) sees only the fixes' own errors; a Kalman
    filter of them with any R in 0.01-1 m and random-walk process noise in 0-1 m/sqrt(s)
    leaves 0.4383 m at best (the fixes' own 0.4383, reached as its gain goes to 1); the
    running mean (no process noise) 0.482 m.  An oracle causal FIR fitted to this very
    error in hindsight gains 3.4 mm (10 taps) to 3.9 mm (50 taps).  The bias (-0.09 m
    north, -0.39 m east) is not observable: the course stays within 1.85-3.04 deg of north,
    so an unstated antenna offset from the camera (the pose's point) and a receiver bias
    look the same.  Any error of the filter's own larger than a few cm (a consumer IMU and
    wheels of unknown scale) takes the fused above the fixes: done-means 6b is out of reach
    on this segment with what the README states.
"""

import argparse
import json
import math
import pathlib
import sys
import tempfile

from _common import write
import comma_budget
from comma_data import (axes_check, comma_params, fix_error_budget, FIX_SIGMA_H,
                        read_segment, time_alignment, write_comma_bag)
import numpy as np
import real_common as rc


def score(sol, seg, lag=0.0):
    """
    Fused and fixes' horizontal RMSE against the pose (the pose taken ``lag`` s later).

    Both over the same span: from the first output to the end of the pose.
    """
    ref, fix = seg['ref'], seg['fix']
    t = np.asarray(sol['t'])
    err = rc.horizontal_errors(t + lag, sol['lat'], sol['lon'], ref['t'], ref['lat'],
                               ref['lon'])
    first = float(t[0]) if t.size else math.inf
    m = fix['t'] >= first
    fix_err = rc.horizontal_errors(fix['t'][m] + lag, np.radians(fix['lat'][m]),
                                   np.radians(fix['lon'][m]), ref['t'], ref['lat'],
                                   ref['lon'])
    out = {'first_output_s': first - seg['imu']['t'][0], 'fused_rmse_m': rc.rms(err),
           'fixes_rmse_m': rc.rms(fix_err), 'fused_max_m': float(np.nanmax(err))
           if t.size else math.nan}
    out['ratio'] = out['fused_rmse_m'] / out['fixes_rmse_m']
    return out


def run(seg, tmp, wheel=True, velocity=False, nis=True, t_end=None, ground=False,
        fix_sigma=FIX_SIGMA_H):
    """Write the bag, replay it and score it (with ``nis`` the engine pass for NIS)."""
    bag = pathlib.Path(tmp) / f'comma_w{int(wheel)}_v{int(velocity)}'
    params = comma_params(wheel, velocity, ground)
    counts = write_comma_bag(bag, seg, t_end=t_end, wheel=wheel, velocity=velocity,
                             fix_sigma=fix_sigma)
    res = rc.run_replay(bag, params)
    sol = {k: res.solution[k] for k in ('t', 'lat', 'lon')}
    out = {'params': params, 'messages': counts, 'counters': rc.counter_summary(res.counters),
           'rejected_inputs': res.rejected_inputs, 'replay_elapsed_s': res.elapsed_s}
    out['odom_scale'] = res.calibration['odom_scale']   # the ODOSF state (`odo_scale`)
    out.update(score(sol, seg))
    out['vs_fixes'] = comma_budget.fused_vs_fixes(res.solution, seg)
    if nis:
        _, records, _ = rc.engine_pass(bag, params)
        out['nis'] = {k: rc.windowed_nis(records, k, 10.0)
                      for k in ('gnss_pos', 'gnss_vel', 'odom')}
    return out


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split('\n')[1])
    ap.add_argument('--velocity', action='store_true', help='add the u-blox velocity')
    ap.add_argument('--no-wheel', action='store_true', help='no wheel odometry')
    ap.add_argument('--keep', help='write the bag into this directory (kept)')
    ap.add_argument('--ground', action='store_true', help='NHC, ZUPT, mounting states on')
    ap.add_argument('--fix-sigma', type=float, default=FIX_SIGMA_H,
                    help=f'fixes horizontal sigma [m] (default {FIX_SIGMA_H})')
    ap.add_argument('--wheel-scale', default='1',
                    help='diagnostic only: multiply the wheel speeds by this (1.00817: the '
                         'pose\'s scale, which no user knows) or "causal" (learnt from the '
                         'fixes as an engine scale estimate would, `comma_budget`)')
    a = ap.parse_args(argv)
    rc.nice()
    rc.data_dir()
    seg = read_segment()
    bound = comma_budget.tracking_bound(seg)            # of the recording as it is
    seg['wheel']['speed'] = seg['wheel']['speed'] * (
        comma_budget.causal_wheel_scale(seg) if a.wheel_scale == 'causal'
        else float(a.wheel_scale))
    with tempfile.TemporaryDirectory() as tmp:
        base = a.keep or tmp
        pathlib.Path(base).mkdir(parents=True, exist_ok=True)
        out = run(seg, base, wheel=not a.no_wheel, velocity=a.velocity, ground=a.ground,
                  fix_sigma=a.fix_sigma)
    out['fix_sigma_m'] = a.fix_sigma
    out['axes'] = axes_check(seg)
    out['time_alignment'] = time_alignment(seg)
    out['fix_error'] = fix_error_budget(seg)
    out['tracking_bound'] = bound
    out['wheel_scale_applied'] = a.wheel_scale
    print(json.dumps(out['params']))
    print(f"comma: fused {out['fused_rmse_m']:.3f} m vs fixes {out['fixes_rmse_m']:.3f} m "
          f"(ratio {out['ratio']:.2f}, target < 1), first output {out['first_output_s']:.1f} s")
    print('time alignment (lag [s], r)', json.dumps(out['time_alignment']))
    print('fixes error budget [m]', json.dumps(out['fix_error']))
    print('fused vs fixes [m, m/s]', json.dumps(out['vs_fixes']))
    print(f"perfect-INS bound: best Kalman (R sigma, q) {bound['kalman_best']}, running "
          f"mean {bound['running_mean']}, oracle FIR {bound['oracle_fir']}, course "
          f"{bound['course_span_deg']} deg, wheel scale {bound['wheel_scale']}")
    print('counters', out['counters'])
    print('windowed NIS/dof', json.dumps(out.get('nis')))
    print('wheel-odometry scale factor (speed read = (1 + k) true)', json.dumps(out['odom_scale']))
    name = (f"real_comma{'_vel' if a.velocity else ''}{'_nowheel' if a.no_wheel else ''}"
            f"{'_ground' if a.ground else ''}"
            f"{'' if a.fix_sigma == FIX_SIGMA_H else f'_sigma{a.fix_sigma:g}'}"
            f"{'' if a.wheel_scale == '1' else f'_wscale{a.wheel_scale}'}")
    print(write(name, out))
    return out


if __name__ == '__main__':
    sys.exit(0 if main() else 1)
