"""
Where the engine's time goes on the throughput drive: the share of each module, by cProfile.

    python bench/throughput_parts.py [--duration 120] [--rows gnss_15_states,...] [--top 25]

The drive and the four configurations of `throughput_vs` (the same simulator seeds); each row
runs once under cProfile and the report lists the modules of the package by their own
(exclusive) time, as a share of the run, with the number of calls; numpy, scipy and the
interpreter's built-ins called from a module are counted in the module that called them (the
whole time of each such call, numpy's own Python code in it included), so that each module's
figure is what it costs.
cProfile adds a fixed cost per Python call, so code made of many small calls (the per-sample
path) shows a larger share than it takes unprofiled: read the shares as a ranking, and time
a change with `throughput_vs` (CPU time, against another checkout).
"""

import argparse
import collections
import cProfile
import pathlib
import pstats
import sys

THIS_ROOT = pathlib.Path(__file__).resolve().parent.parent
sys.path.insert(0, str(THIS_ROOT / 'bench'))

from gnss_ins_fusion.core import config  # noqa: E402
from gnss_ins_fusion.core.engine import runner  # noqa: E402
from gnss_ins_fusion.core.engine.ins_engine import InsEngine  # noqa: E402
from gnss_ins_fusion.core.nav.imu_grades import preset  # noqa: E402
from gnss_ins_fusion.sim import scenarios  # noqa: E402
from gnss_ins_fusion.sim.experiment import gnss_measurements  # noqa: E402
from gnss_ins_fusion.sim.gnss_sim import GnssConfig, simulate_gnss  # noqa: E402
from gnss_ins_fusion.sim.imu_sim import simulate_imu  # noqa: E402
from throughput_vs import ROWS  # noqa: E402


def _module(path):
    """Return the package-relative module of a profiled file, or None outside the package."""
    parts = pathlib.Path(path).parts
    if 'gnss_ins_fusion' not in parts:
        return None
    return '/'.join(parts[parts.index('gnss_ins_fusion') + 1:])


def shares(stats):
    """Return {module: [own seconds, calls]}: the package's functions and what they call."""
    out = collections.defaultdict(lambda: [0.0, 0])
    for (path, _, _), (_, ncalls, tottime, _, callers) in stats.stats.items():
        mod = _module(path)
        if mod is not None:
            out[mod][0] += tottime
            out[mod][1] += ncalls
            continue
        # outside the package (numpy, scipy, built-ins): each direct call's whole time
        # (its cumulative time from that caller) to the calling module
        for (c_path, _, _), c_stats in callers.items():
            c_mod = _module(c_path)
            if c_mod is not None:
                out[c_mod][0] += c_stats[3]
    return out


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[1])
    ap.add_argument('--duration', type=float, default=120.0)
    ap.add_argument('--rows', default=','.join(ROWS))
    ap.add_argument('--top', type=int, default=25)
    a = ap.parse_args()
    truth = scenarios.car_drive(duration=a.duration, rate=200.0)
    imu = simulate_imu(truth, preset('industrial'), seed=1)
    meas = gnss_measurements(simulate_gnss(truth, GnssConfig(rate=10.0), seed=2))
    for name in a.rows.split(','):
        eng = InsEngine(config.engine_config(dict(ROWS[name][0], **{'imu.grade': 'industrial'})))
        prof = cProfile.Profile()
        prof.enable()
        runner.run(eng, imu.t, imu.gyro, imu.accel, meas, interval=0.1)
        prof.disable()
        stats = pstats.Stats(prof)
        total = stats.total_tt
        parts = shares(stats)
        print(f'{name} ({eng.idx.dim} states): {total:.2f} s profiled, '
              f'{1e6 * total / len(imu.t):.0f} us per IMU sample')
        for mod, (own, calls) in sorted(parts.items(), key=lambda kv: -kv[1][0])[:a.top]:
            print(f'  {100 * own / total:5.1f} %  {own:6.3f} s  {calls:8d} calls  {mod}')


if __name__ == '__main__':
    main()
