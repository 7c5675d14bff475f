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
    import importlib.util
    if importlib.util.find_spec('matplotlib') is None:      # tooling only: optional
        return None
    from gnss_ins_fusion.plots import plot_run
    g = result.gnss
    return plot_run(path, result.solution, truth=result.truth, fixes=(g.lat, g.lon, g.h),
                    metrics=result.metrics, P=result.solution.P, outages=g.config.outages,
                    title='demo')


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
