"""
Issue 3, Done 3: the live node at 1 kHz Imu: dropped samples and latency over DDS.

    python bench/live_latency.py [--duration 60] [--rate 1000] [--stack [1|2]]

Three processes, as on a robot:
- ``fusion_node`` (the console entry point, `python -m gnss_ins_fusion.ros.fusion_node`) with
  the industrial preset and odometry at every IMU sample (the default publish rate);
- a publisher: a simulated drive's Imu at ``--rate`` Hz in real time and NavSatFix at 5 Hz,
  recording the monotonic time of every publish;
- a receiver: subscribes to the same /imu/data (the raw DDS latency of those messages) and
  to /gnss_ins/odometry, recording the monotonic receipt time by header stamp.

Latency = receipt - publish (CLOCK_MONOTONIC is one clock for all processes here).  The
odometry for an Imu message is the one with its header stamp.  Dropped samples: Imu
published minus Imu the node counted (its /diagnostics 'input_imu' and engine 'imu').
Discovery is local (ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST) on a random ROS_DOMAIN_ID.
"""

import argparse
import json
import math
import os
import random
import struct
import subprocess
import sys
import tempfile
import time

from _common import ROOT, write
import numpy as np

T0 = 1000.0          # [s] stamp of the first sample


def publisher(rate, duration, out_path):
    import rclpy
    from rclpy.qos import qos_profile_sensor_data
    from sensor_msgs.msg import Imu, NavSatFix
    from gnss_ins_fusion.msgs import sim_fill
    from gnss_ins_fusion.core.nav.imu_grades import preset
    from gnss_ins_fusion.sim import GnssConfig, car_drive, simulate_gnss, simulate_imu
    truth = car_drive(duration=duration + 5.0, rate=rate)
    imu = simulate_imu(truth, preset('industrial'), seed=1)
    gnss = simulate_gnss(truth, GnssConfig(rate=5.0), seed=2)
    msgs = [sim_fill.fill_imu(Imu(), T0 + imu.t[k], imu.gyro[k], imu.accel[k])
            for k in range(len(imu.t))]
    fixes = [sim_fill.fill_navsatfix(NavSatFix(), T0 + gnss.t[j], gnss.lat[j], gnss.lon[j],
                                     gnss.h[j], gnss.pos_cov_ned[j], 'gnss_link')
             for j in range(len(gnss.t))]
    rclpy.init()
    node = rclpy.create_node('bench_publisher')
    pub = node.create_publisher(Imu, '/imu/data', qos_profile_sensor_data)
    pub_fix = node.create_publisher(NavSatFix, '/gnss/fix', 10)
    end = time.monotonic() + 20.0
    while time.monotonic() < end and (pub.get_subscription_count() < 2
                                      or node.count_subscribers('/gnss/fix') < 1):
        time.sleep(0.05)
    time.sleep(1.0)
    sent = np.zeros(len(msgs))
    start = time.monotonic() + 0.1
    j = 0
    for k, m in enumerate(msgs):
        target = start + imu.t[k]
        d = target - time.monotonic()     # sleep, no busy wait: the cores are shared
        if d > 0.0:
            time.sleep(d)
        while j < len(fixes) and gnss.t[j] <= imu.t[k]:
            pub_fix.publish(fixes[j])
            j += 1
        sent[k] = time.monotonic()
        pub.publish(m)
    with open(out_path, 'w') as fh:
        json.dump({'keys': [m.header.stamp.sec * 1_000_000_000 + m.header.stamp.nanosec
                            for m in msgs], 'sent': sent.tolist(),
                   'heading_deg': math.degrees(truth.euler[0, 2])}, fh)
    node.destroy_node()
    rclpy.shutdown()


def receiver(n_expected, wait_s, out_path):
    import rclpy
    from diagnostic_msgs.msg import DiagnosticArray
    from nav_msgs.msg import Odometry
    from rclpy.qos import qos_profile_sensor_data
    from sensor_msgs.msg import Imu
    rclpy.init()
    node = rclpy.create_node('bench_receiver')
    got = {'imu': {}, 'odom': {}, 'diag': {}, 'proc': []}

    stamp = struct.Struct('<iI')

    def key(raw):       # the header stamp straight from the CDR bytes (cheap, both topics)
        sec, nsec = stamp.unpack_from(raw, 4)
        return sec * 1_000_000_000 + nsec

    node.create_subscription(Imu, '/imu/data', lambda m: got['imu'].__setitem__(
        key(m), time.monotonic()), qos_profile_sensor_data, raw=True)
    node.create_subscription(Odometry, '/gnss_ins/odometry', lambda m: got['odom'].__setitem__(
        key(m), time.monotonic()), 1000, raw=True)

    def on_diag(m):
        for st in m.status:
            if st.name == 'gnss_ins_fusion: fusion_node':
                got['diag'] = d = {kv.key: kv.value for kv in st.values}
                if 'imu_processing_mean_us' in d:
                    got['proc'].append((float(d['imu_processing_mean_us']),
                                        float(d['imu_processing_max_ms'])))
    node.create_subscription(DiagnosticArray, '/diagnostics', on_diag, 10)
    end = time.monotonic() + wait_s
    while time.monotonic() < end:
        rclpy.spin_once(node, timeout_sec=0.01)
        if len(got['imu']) >= n_expected and time.monotonic() > end - wait_s + 5.0:
            # all sent: wait two diagnostics periods for the node's final counts
            end = min(end, time.monotonic() + 2.5)
    with open(out_path, 'w') as fh:
        json.dump({'imu': {str(k): v for k, v in got['imu'].items()},
                   'odom': {str(k): v for k, v in got['odom'].items()}, 'diag': got['diag'],
                   'proc': got['proc']}, fh)
    node.destroy_node()
    rclpy.shutdown()


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument('--duration', type=float, default=60.0)
    ap.add_argument('--rate', type=float, default=1000.0)
    ap.add_argument('--role', choices=('publisher', 'receiver'))
    ap.add_argument('--out')
    ap.add_argument('--n', type=int)
    ap.add_argument('--stack', type=int, nargs='?', const=1, choices=(1, 2),
                    help='gnss-ins-fusion stack (with the integrity monitor) in 1 or 2 '
                    'processes instead of fusion_node alone')
    a = ap.parse_args()
    if a.role == 'publisher':
        return publisher(a.rate, a.duration, a.out)
    if a.role == 'receiver':
        return receiver(a.n, a.duration + 60.0, a.out)
    env = dict(os.environ, ROS_DOMAIN_ID=str(random.randint(1, 200)),
               ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST')
    n = int(round((a.duration + 5.0) * a.rate)) + 1
    with tempfile.TemporaryDirectory() as tmp:
        pub_out, rec_out = os.path.join(tmp, 'pub.json'), os.path.join(tmp, 'rec.json')
        # the truth heading of the simulated drive's start (car_drive starts at rest)
        from gnss_ins_fusion.sim import car_drive
        heading = math.degrees(car_drive(duration=1.0, rate=10.0).euler[0, 2])
        params = ['--ros-args', '-p', 'imu.grade:=industrial',
                  '-p', f'init.heading_deg:={heading}']
        if a.stack:
            # fusion_node and integrity_monitor, the fixes screened by the monitor
            cmd = ['-m', 'gnss_ins_fusion.apps.cli', 'stack', '--processes', str(a.stack), *params]
        else:
            cmd = ['-m', 'gnss_ins_fusion.ros.fusion_node', *params]
        node = subprocess.Popen([sys.executable, *cmd], env=env, cwd=ROOT)
        rec = subprocess.Popen([sys.executable, __file__, '--role', 'receiver', '--n', str(n),
                                '--duration', str(a.duration), '--out', rec_out], env=env)
        time.sleep(2.0)
        pub = subprocess.run([sys.executable, __file__, '--role', 'publisher', '--rate',
                              str(a.rate), '--duration', str(a.duration), '--out', pub_out],
                             env=env)
        rec.wait(timeout=a.duration + 120.0)
        node.send_signal(2)
        node.wait(timeout=20.0)
        if pub.returncode or rec.returncode:
            raise SystemExit('publisher or receiver failed')
        with open(pub_out) as fh:
            p = json.load(fh)
        with open(rec_out) as fh:
            r = json.load(fh)
    keys = p['keys']
    sent = dict(zip(keys, p['sent']))
    raw = np.array([r['imu'][str(k)] - sent[k] for k in keys if str(k) in r['imu']]) * 1e3
    odo = np.array([r['odom'][str(k)] - sent[k] for k in keys if str(k) in r['odom']]) * 1e3
    # where the odometry is missing (after the first one): gaps in the IMU stream
    have = [str(k) in r['odom'] for k in keys]
    first = have.index(True) if any(have) else len(keys)
    missing = [(keys[i] * 1e-9 - T0) for i in range(first, len(keys)) if not have[i]]
    diag = r['diag']
    node_in = int(diag.get('input_imu', -1))
    result = {
        'rate_hz': a.rate, 'duration_s': a.duration + 5.0, 'imu_published': len(keys),
        'imu_received_by_node': node_in, 'imu_used_by_engine': int(diag.get('imu', -1)),
        'imu_dropped': len(keys) - node_in, 'odometry_received': len(odo),
        'raw_dds_latency_ms': _stats(raw), 'odometry_latency_ms': _stats(odo),
        'p99_excess_ms': float(np.percentile(odo, 99) - np.percentile(raw, 99)),
        'first_odometry_s': keys[first] * 1e-9 - T0 if first < len(keys) else None,
        'missing_odometry_after_start_s': missing[:200],
        # the node's own time per IMU sample, from its /diagnostics (one entry per report)
        'node_processing_mean_us': [m for m, _ in r['proc']],
        'node_processing_max_ms': [x for _, x in r['proc']],
        'node_diagnostics': diag}
    print(f'{len(keys)} Imu published at {a.rate:.0f} Hz; the node received {node_in} '
          f'(dropped {len(keys) - node_in}); {len(odo)} odometry messages received')
    for name in ('raw_dds_latency_ms', 'odometry_latency_ms'):
        s = result[name]
        print(f'{name}: median {s["p50"]:.3f}  p99 {s["p99"]:.3f}  max {s["max"]:.3f}')
    print(f'first odometry at {result["first_odometry_s"]} s; {len(missing)} missing after it'
          f' (first: {[round(x, 3) for x in missing[:10]]})')
    if r['proc']:
        means = [m for m, _ in r['proc']]
        print(f'node processing per IMU sample (its /diagnostics, {len(means)} reports): mean '
              f'{np.median(means):.0f} us (median of the reports), longest '
              f'{max(x for _, x in r["proc"]):.2f} ms')
    print(f'p99 odometry - p99 raw DDS = {result["p99_excess_ms"]:.3f} ms (target <= 2 ms)')
    name = f'live_latency_stack{a.stack}' if a.stack else 'live_latency'
    print(f'wrote {write(name, result)}')


def _stats(x):
    if x.size == 0:
        return {'n': 0, 'p50': math.nan, 'p99': math.nan, 'max': math.nan}
    return {'n': int(x.size), 'p50': float(np.median(x)), 'p90': float(np.percentile(x, 90)),
            'p99': float(np.percentile(x, 99)), 'max': float(x.max())}


if __name__ == '__main__':
    main()
