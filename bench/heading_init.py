"""
Done-4: unknown initial heading, industrial IMU: heading error within 60 s of driving.

    python bench/heading_init.py [--seeds 20] [--jobs 2]

No initial heading is given (init.heading_deg unset, no gyrocompassing with an industrial
gyro): the engine levels while the car stands, starts from the GNSS course once the car moves
faster than init.min_speed, and the filter refines the heading from then on.  For each seed:
the time from the start of driving (truth speed > 0.5 m/s) after which the heading error stays
below 0.5 deg, and the largest heading error from 60 s of driving to the end.
"""

import argparse
import math

from _common import CAR_PARAMS, pmap, write
from gnss_ins_fusion.analysis.evaluation import interpolate_truth, nav_errors, Trajectory
from gnss_ins_fusion.sim.experiment import run_drive
from gnss_ins_fusion.sim.gnss_sim import GnssConfig
import numpy as np


def _one(job):
    seed, velocity = job
    r = run_drive('industrial', seed=seed, params=CAR_PARAMS, velocity=velocity,
                  gnss_config=GnssConfig(rate=1.0, sigma_h=1.5, sigma_v=3.0, sigma_vel=0.1),
                  duration=200.0)
    sol, truth = r.solution, r.truth
    t_drive = float(truth.t[np.argmax(np.linalg.norm(truth.vel_ned, axis=1) > 0.5)])
    tru = interpolate_truth(Trajectory.of(truth), sol.t, 'slerp')
    yaw_err = np.degrees(np.abs(nav_errors(Trajectory.of(sol), tru)[:, 8]))
    bad = np.nonzero(yaw_err >= 0.5)[0]
    t_conv = float(sol.t[bad[-1] + 1] - t_drive) if bad.size and bad[-1] + 1 < len(sol.t) \
        else (0.0 if not bad.size else math.inf)
    after = sol.t >= t_drive + 60.0
    return {'seed': seed, 't_nav_start_after_drive_s': float(sol.t[0] - t_drive),
            'time_to_below_0p5deg_s': t_conv,
            'max_heading_err_after_60s_deg': float(yaw_err[after].max())}


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument('--seeds', type=int, default=20)
    ap.add_argument('--jobs', type=int, default=None)
    a = ap.parse_args()
    out = {}
    for velocity in (True, False):
        runs = pmap(_one, [(s, velocity) for s in range(a.seeds)], a.jobs)
        name = 'pos_vel' if velocity else 'pos_only'
        tc = np.array([r['time_to_below_0p5deg_s'] for r in runs])
        mx = np.array([r['max_heading_err_after_60s_deg'] for r in runs])
        out[name] = {'runs': runs, 'time_to_below_0p5deg_s_median': float(np.median(tc)),
                     'time_to_below_0p5deg_s_max': float(tc.max()),
                     'max_heading_err_after_60s_deg_max': float(mx.max()),
                     'fraction_below_0p5deg_after_60s': float(np.mean(mx < 0.5))}
        o = out[name]
        print(f'[{name}] heading < 0.5 deg after driving for: median '
              f'{o["time_to_below_0p5deg_s_median"]:.1f} s, '
              f'worst {o["time_to_below_0p5deg_s_max"]:.1f} s; largest error after 60 s of '
              f'driving {o["max_heading_err_after_60s_deg_max"]:.3f} deg; '
              f'runs meeting the target {o["fraction_below_0p5deg_after_60s"]:.2f}')
    print('wrote', write('heading_init', out))


if __name__ == '__main__':
    main()
