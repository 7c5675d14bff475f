"""
Soak: memory, CPU and message counts over a long replay and a long live run.

    python bench/soak.py [--part replay|live|both] [--duration S] [--keep DIR]
        [--replay-duration 3600] [--rate 1000] [--bag EXISTING_BAG] [--attribution]
        [--trace [FRACTION]]
        [--live-duration 600] [--live-rate 400]
    # the live part over DDS, in a private network namespace with only loopback:
    unshare -n bash -c 'ip link set lo up; python bench/soak.py --part live'

``--duration`` sets the duration of every selected part (quick checks; results of other
durations or rates than the defaults go to soak_replay_<D>s_<R>hz.json and
soak_live_<D>s_<R>hz.json).

1. Replay (``bench/results/soak_replay.json``): `gnss-ins-fusion simulate` writes a drive of
   ``--replay-duration`` s with a ``--rate`` Hz IMU (default 1 h at 1 kHz: 3.6 M samples;
   its wall time and peak memory are measured too; past about 2500 s the CLI's drive cannot
   be planned, and the same CLI runs with the drive's laps repeated as intended, see
   `_car_segments`), then `gnss-ins-fusion replay BAG --out
   OUT --json J` replays it (defaults: odometry at every IMU sample, the bag read and the
   output written by a forked helper process).  Sampled every second from /proc of the
   replay process and its children: VmRSS, VmHWM, Pss (/proc/PID/smaps_rollup: the forked
   helper shares pages with its parent) and user+sys CPU.  Start = ``--settle`` s (10) after
   the process started, and not before its 10 % progress line (the start-up); end = its
   100 % line (the last batch read; what follows is the final write, the accuracy metrics
   and the JSON); the growth is also scaled to one hour of drive.  Messages in: the input
   bag's counts (metadata.yaml); IMU lost: bag IMU - the engine's 'imu' counter - the IMU
   rejected; odometry out: rows of the output bag (sqlite), against the input IMU samples
   stamped from the first odometry on (the replay outputs at every sample once navigating).
   ``--attribution``: the replay again without the bag's ground truth, and without outputs
   too: which process grows with what.
   ``--trace``: the same replay again in one process under tracemalloc (the first FRACTION
   of the bag, default 0.2; slow: about 30 x), the growth between 10 % of it and its end by
   source line.
2. Live (``bench/results/soak_live.json``): `python -m gnss_ins_fusion.ros.fusion_node`
   (industrial preset, odometry at every IMU sample) for ``--live-duration`` s, fed by the
   publisher of `live_latency` (a simulated drive's Imu at ``--live-rate`` Hz in real time,
   NavSatFix at 5 Hz) and watched by a receiver here (odometry stamps, /diagnostics).  The
   node's VmRSS and CPU are sampled every ``--live-interval`` s (2); start = 30 s after the
   first Imu was published, end = the last one.  IMU lost: published - the node's
   /diagnostics 'input_imu' (and the engine's 'imu'); odometry lost: Imu published from the
   first odometry stamp on without an odometry at their stamp.

Target of both: memory growth under 10 MB between start and end.  CPU is user+sys seconds
of the process tree over wall seconds (1.0 = one core), on a 2-core machine that may be
shared: noisy.
"""

import argparse
import os
import pathlib
import subprocess
import sys
import tempfile
import time

from _common import ROOT, write
from soak_live import live_part, receiver_role
from soak_replay import (attribution_part, replay_part, simulate_role, trace_part, trace_role,
                         variant_role, VARIANTS)


# ------------------------------------------------------------------ main
def main():
    ap = argparse.ArgumentParser()
    ap.add_argument('--part', choices=('replay', 'live', 'both'), default='both')
    ap.add_argument('--duration', type=float, help='duration of every selected part [s]')
    ap.add_argument('--replay-duration', type=float, default=3600.0)
    ap.add_argument('--rate', type=float, default=1000.0, help='replay IMU rate [Hz]')
    ap.add_argument('--bag', help='replay this simulated bag (no simulate step)')
    ap.add_argument('--output-interval', type=float, default=0.0)
    ap.add_argument('--settle', type=float, default=10.0)
    ap.add_argument('--trace', type=float, nargs='?', const=0.2, default=None,
                    metavar='FRACTION')
    ap.add_argument('--live-duration', type=float, default=600.0)
    ap.add_argument('--live-rate', type=float, default=400.0)
    ap.add_argument('--live-interval', type=float, default=2.0)
    ap.add_argument('--warmup', type=float, default=30.0)
    ap.add_argument('--keep', help='work directory to keep (bags, logs); default a temporary one')
    ap.add_argument('--attribution', action='store_true',
                    help='replay again without the ground truth, and without outputs too: '
                    'whose memory grows')
    ap.add_argument('--role', choices=('receiver', 'trace', 'simulate', 'variant'))
    ap.add_argument('--variant', choices=tuple(VARIANTS))
    ap.add_argument('--out')
    ap.add_argument('--stop')
    ap.add_argument('--fraction', type=float)
    ap.add_argument('--json-out')
    ap.add_argument('rest', nargs='*', help=argparse.SUPPRESS)
    a = ap.parse_args()
    if a.role == 'receiver':
        return receiver_role(a)
    if a.role == 'trace':
        return trace_role(a)
    if a.role == 'simulate':
        return simulate_role(a.rest)
    if a.role == 'variant':
        return variant_role(a)
    if a.duration:
        a.replay_duration = a.live_duration = a.duration
    if a.keep:
        work = pathlib.Path(a.keep)
        work.mkdir(parents=True, exist_ok=True)
        tmp = None
    else:
        tmp = tempfile.TemporaryDirectory(prefix='soak_')
        work = pathlib.Path(tmp.name)
    when = time.strftime('%Y-%m-%dT%H:%M:%S')
    git = subprocess.run(['git', 'status', '--porcelain', '--untracked-files=no'], cwd=ROOT,
                         capture_output=True, text=True).stdout.split('\n')
    head = subprocess.run(['git', 'rev-parse', 'HEAD'], cwd=ROOT, capture_output=True,
                          text=True).stdout.strip()
    common = {'date': when, 'git_head': head,
              'git_modified': [x[3:] for x in git if x.strip()], 'host_cpus': os.cpu_count(),
              'load_average_at_start': os.getloadavg(),
              'note': 'CPU = user+sys s of the process tree / wall s; 2 shared cores: noisy'}
    # quick checks (other durations) do not overwrite the results of the full soak
    name_replay = 'soak_replay' + ('' if a.replay_duration == 3600.0 and a.rate == 1000.0
                                   else f'_{a.replay_duration:.0f}s_{a.rate:.0f}hz')
    name_live = 'soak_live' + ('' if a.live_duration == 600.0 and a.live_rate == 400.0
                               else f'_{a.live_duration:.0f}s_{a.live_rate:.0f}hz')
    try:
        if a.part in ('replay', 'both'):
            res = replay_part(a, work)
            print(f'wrote {write(name_replay, {**common, **res})}', flush=True)
            bag = pathlib.Path(res['bag']['path'])
            if a.attribution:
                res['attribution'] = attribution_part(bag, work, a.settle)
                print(f'wrote {write(name_replay, {**common, **res})}', flush=True)
            if a.trace:
                res['tracemalloc'] = trace_part(bag, work, a.trace)
                print(f'wrote {write(name_replay, {**common, **res})}', flush=True)
        if a.part in ('live', 'both'):
            res = live_part(a, work)
            print(f'wrote {write(name_live, {**common, **res})}', flush=True)
    finally:
        if tmp is not None:
            tmp.cleanup()
    return 0


if __name__ == '__main__':
    sys.exit(main())
