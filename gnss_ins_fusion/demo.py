"""The demo: a simulated 10-minute car drive through the engine, with ground truth.

    python -m gnss_ins_fusion.demo [--out out/demo] [--grade industrial] [--seed 0]

It simulates the reference drive (industrial MEMS IMU at 200 Hz, GNSS position and velocity at
1 Hz with 1.5 m horizontal noise, one 60 s GNSS outage), writes it as a ROS 2 bag with the
ground truth, runs the engine over it with the land-vehicle configuration, and prints the
accuracy table.  Outputs in --out: sim_bag/ (rosbag2), metrics.json, and trajectory.png when
matplotlib is installed.
"""

import argparse
import pathlib
import shutil
import sys
import time

from gnss_ins_fusion.core import evaluation
from gnss_ins_fusion.sim.experiment import run_drive
from gnss_ins_fusion.sim.gnss_sim import GnssConfig

CAR_PARAMS = {'states.scale_factors': True, 'nhc.enable': True, 'zupt.enable': True}


def _plot(result, path):
    try:
        import matplotlib
        matplotlib.use('Agg')
        import matplotlib.pyplot as plt
    except ImportError:
        return None
    import numpy as np
    from gnss_ins_fusion.core import earth
    sol, truth, gnss = result.solution, result.truth, result.gnss
    lat0, lon0, h0 = truth.lat[0], truth.lon[0], truth.h[0]
    est = earth.lla_to_enu(sol.lat, sol.lon, sol.h, lat0, lon0, h0)
    tru = earth.lla_to_enu(truth.lat[::20], truth.lon[::20], truth.h[::20], lat0, lon0, h0)
    fix = earth.lla_to_enu(gnss.lat, gnss.lon, gnss.h, lat0, lon0, h0)
    err = result.metrics.series['horiz_err_m']
    fig, ax = plt.subplots(1, 2, figsize=(13, 5.5))
    ax[0].plot(tru[:, 0], tru[:, 1], 'k-', lw=2, label='truth')
    ax[0].plot(fix[:, 0], fix[:, 1], '.', ms=3, color='tab:orange', label='GNSS fixes')
    ax[0].plot(est[:, 0], est[:, 1], '-', color='tab:blue', lw=1, label='gnss_ins_fusion')
    ax[0].set_xlabel('East [m]')
    ax[0].set_ylabel('North [m]')
    ax[0].axis('equal')
    ax[0].legend()
    ax[0].set_title('Trajectory (ENU about the start)')
    t = result.metrics.series['t']
    ax[1].plot(t, err, color='tab:blue', label='horizontal error')
    k = np.searchsorted(sol.t, t)
    sig = np.sqrt(sol.P[k, 0, 0] + sol.P[k, 1, 1])
    ax[1].plot(t, 3 * sig, 'k--', lw=1, label='3-sigma (filter)')
    for a, b in gnss.config.outages:
        ax[1].axvspan(a, b, color='tab:red', alpha=0.15, label='GNSS outage')
    ax[1].set_xlabel('time [s]')
    ax[1].set_ylabel('[m]')
    ax[1].legend()
    ax[1].set_title('Horizontal position error')
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    return path


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument('--out', default='out/demo', help='output folder')
    ap.add_argument('--grade', default='industrial', help='IMU grade preset')
    ap.add_argument('--seed', type=int, default=0)
    ap.add_argument('--duration', type=float, default=600.0, help='drive length [s]')
    ap.add_argument('--no-bag', action='store_true', help='do not write the rosbag2')
    a = ap.parse_args(argv)
    out = pathlib.Path(a.out)
    out.mkdir(parents=True, exist_ok=True)
    outage = (0.5 * a.duration, 0.5 * a.duration + 60.0)
    cfg = GnssConfig(rate=1.0, sigma_h=1.5, sigma_v=3.0, sigma_vel=0.1,
                     outages=(outage,) if outage[1] < a.duration - 30.0 else ())
    t0 = time.perf_counter()
    r = run_drive(a.grade, seed=a.seed, gnss_config=cfg, params=CAR_PARAMS,
                  duration=a.duration, eval_start=min(60.0, 0.2 * a.duration))
    elapsed = time.perf_counter() - t0
    print(f'gnss_ins_fusion demo: simulated {a.duration:.0f} s car drive, {a.grade} IMU, '
          f'1 Hz GNSS (1.5 m), GNSS outages {list(cfg.outages)}; seed {a.seed}')
    print(evaluation.format_table(r.metrics))
    print(f'raw GNSS horizontal RMSE on the same run: {r.raw_gnss_horiz_rmse_m:.3f} m')
    print(f'engine counters: {dict(r.engine.counters)}')
    print(f'{len(r.imu.t)} IMU samples in {elapsed:.1f} s (simulation and evaluation included)')
    evaluation.to_json(r.metrics, out / 'metrics.json')
    bag = out / 'sim_bag'
    if not a.no_bag:
        if bag.exists():
            shutil.rmtree(bag)
        try:
            from gnss_ins_fusion.sim import write_bag
            counts = write_bag(str(bag), r.truth, r.imu, r.gnss)
            print(f'wrote {bag} {counts}')
        except ImportError as exc:
            print(f'no bag written ({exc})', file=sys.stderr)
    png = _plot(r, out / 'trajectory.png')
    print(f'wrote {out / "metrics.json"}' + (f' and {png}' if png else ''))
    return 0


if __name__ == '__main__':
    sys.exit(main())
