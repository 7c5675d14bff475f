"""Issue 3, Done 2: end-to-end replay throughput against rosbags reading the same bag.

    python bench/replay_throughput.py [--duration 600] [--repeat 2]

The bag: the simulated 10-minute drive at 200 Hz IMU (`gnss-ins-fusion simulate`, 1 Hz GNSS
position and velocity, ground truth at 50 Hz), a ROS 2 sqlite3 bag.  Timed in the same run,
best of ``--repeat``:

- baseline: rosbags alone reads every message of the bag and deserializes it;
- replay, from the bag to the output bag, GNSS aiding (15 states), with the bag read in a
  helper process (the default on two cores): (a) odometry at every IMU sample (the default),
  (b) odometry at 10 Hz; and (c) (b) in a single process, for reference.

Reported as messages per second of the input bag, and the replay/baseline ratio.
"""

import argparse
import pathlib
import shutil
import tempfile
import time

from _common import write
from gnss_ins_fusion.bag_eval import open_bag
from gnss_ins_fusion.replay import replay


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
    res = replay(bag, out, {'imu.grade': 'industrial'}, output_interval=interval,
                 helper=helper)
    return res.messages_read, time.perf_counter() - t0, res.messages_written


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument('--duration', type=float, default=600.0)
    ap.add_argument('--repeat', type=int, default=2)
    a = ap.parse_args()
    from gnss_ins_fusion import cli
    with tempfile.TemporaryDirectory() as tmp:
        bag = pathlib.Path(tmp) / 'drive'
        cli.main(['simulate', '--out', str(bag), '--duration', str(a.duration), '--rate', '200'])
        base = min((rosbags_rate(bag) for _ in range(a.repeat)), key=lambda r: r[1])
        out = {'bag': f'{a.duration:.0f} s simulated drive, 200 Hz IMU, sqlite3',
               'messages': base[0], 'rosbags_read_deserialize_s': base[1],
               'rosbags_messages_per_s': base[0] / base[1]}
        print(f'rosbags read + deserialize: {base[0]} messages in {base[1]:.2f} s '
              f'({base[0] / base[1]:.0f} msg/s)')
        for name, interval, helper in (('every_imu_sample', 0.0, None), ('10_hz', 0.1, None),
                                       ('10_hz_single_process', 0.1, False)):
            n, el, written = min((replay_rate(bag, pathlib.Path(tmp) / 'out', interval, helper)
                                  for _ in range(a.repeat)), key=lambda r: r[1])
            ratio = base[1] / el
            out[name] = {'seconds': el, 'messages_per_s': n / el, 'ratio_to_rosbags': ratio,
                         'written': written}
            print(f'replay, odometry {name.replace("_", " ")}: {el:.2f} s ({n / el:.0f} msg/s)'
                  f', {ratio:.3f} x the rosbags rate; wrote {written}')
    print(f'wrote {write("replay_throughput", out)}')


if __name__ == '__main__':
    main()
