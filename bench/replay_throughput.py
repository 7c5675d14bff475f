"""
Issue 3, Done 2: end-to-end replay throughput against rosbags reading the same bag.

    python bench/replay_throughput.py [--duration 600] [--repeat 3]

The bag: the simulated 10-minute drive at 200 Hz IMU (`gnss-ins-fusion simulate`, 1 Hz GNSS
position and velocity, ground truth at 50 Hz), a ROS 2 sqlite3 bag.  Timed in the same run,
``--repeat`` pairs per configuration, each replay right after its own rosbags run:

- baseline: rosbags alone reads every message of the bag and deserializes it;
- replay, from the bag to the output bag, GNSS aiding (15 states), with the bag read in a
  helper process (the default on two cores): (a) odometry at every IMU sample (the default),
  (b) odometry at 10 Hz; and (c) (b) in a single process, for reference.

Reported: the times of each pair, the rosbags/replay time ratio of each pair (= the replay's
message rate over rosbags'), their median and the lowest.
"""

import argparse
import pathlib
import shutil
import tempfile
import time

from _common import write
from gnss_ins_fusion.drivers.bag_eval import open_bag
from gnss_ins_fusion.drivers.replay import replay
import numpy as np


def rosbags_rate(bag):
    t0 = time.perf_counter()
    n = 0
    with open_bag(bag) as reader:
        for conn, _, raw in reader.messages():
            reader.deserialize(raw, conn.msgtype)
            n += 1
    return n, time.perf_counter() - t0


def replay_rate(bag, out, interval, helper=None):
    if out.exists():
        shutil.rmtree(out)
    t0 = time.perf_counter()
    res = replay(bag, out, {'imu.grade': 'industrial',
                            'output.publish_rate': 1.0 / interval if interval else 0.0},
                 helper=helper)
    return res.messages_read, time.perf_counter() - t0, res.messages_written


_VARIANTS = (('every_imu_sample', 0.0, None), ('10_hz', 0.1, None),
             ('10_hz_single_process', 0.1, False))


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument('--duration', type=float, default=600.0)
    ap.add_argument('--repeat', type=int, default=3)
    a = ap.parse_args()
    from gnss_ins_fusion.apps import cli
    with tempfile.TemporaryDirectory() as tmp:
        bag = pathlib.Path(tmp) / 'drive'
        cli.main(['simulate', '--out', str(bag), '--duration', str(a.duration), '--rate', '200'])
        # interleaved: this machine's speed drifts by tens of percent within minutes, so each
        # replay is paired with a rosbags run just before it
        runs = {name: [] for name, _, _ in _VARIANTS}
        for _ in range(a.repeat):
            for name, interval, helper in _VARIANTS:
                n, base_s = rosbags_rate(bag)
                m, el, written = replay_rate(bag, pathlib.Path(tmp) / 'out', interval, helper)
                runs[name].append((base_s, el, written))
        out = {'bag': f'{a.duration:.0f} s simulated drive, 200 Hz IMU, sqlite3',
               'messages': n, 'repeat': a.repeat}
        print(f'{n} messages; each replay paired with a rosbags read + deserialize just '
              f'before it; {a.repeat} pairs per configuration')
        for name, _, _ in _VARIANTS:
            pairs = runs[name]
            ratios = sorted(b / r for b, r, _ in pairs)
            out[name] = {'rosbags_s': [p[0] for p in pairs], 'replay_s': [p[1] for p in pairs],
                         'ratio_each': [p[0] / p[1] for p in pairs],
                         'ratio_median': float(np.median(ratios)), 'ratio_min': ratios[0],
                         'written': pairs[0][2]}
            print(f'replay, odometry {name.replace("_", " ")}: replay '
                  f'{", ".join(f"{p[1]:.2f}" for p in pairs)} s against rosbags '
                  f'{", ".join(f"{p[0]:.2f}" for p in pairs)} s: ratio median '
                  f'{np.median(ratios):.3f} x (lowest {ratios[0]:.3f}); wrote {pairs[0][2]}')
    print(f'wrote {write("replay_throughput", out)}')


if __name__ == '__main__':
    main()
