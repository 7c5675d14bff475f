"""Soak part 2: the fusion node live over DDS, its memory, CPU and message counts (`soak`)."""

import json
import math
import os
import pathlib
import random
import subprocess
import sys
import time

from _common import ROOT
from soak_proc import MB, rel, Sampler, series, window_stats

HERE = pathlib.Path(__file__).resolve().parent
SOAK = os.path.join(os.path.dirname(os.path.abspath(__file__)), 'soak.py')


# ------------------------------------------------------------------ part 2: live
def receiver_role(a):
    """
    Count odometry stamps and Imu on DDS until the file ``a.stop`` exists.

    Keeps the node's /diagnostics counts too.
    """
    import struct
    import rclpy
    from diagnostic_msgs.msg import DiagnosticArray
    from nav_msgs.msg import Odometry
    from rclpy.qos import qos_profile_sensor_data
    from sensor_msgs.msg import Imu
    rclpy.init()
    node = rclpy.create_node('soak_receiver')
    stamp = struct.Struct('<iI')
    got = {'odom': set(), 'odom_msgs': 0, 'imu': 0, 'diag': []}

    def key(raw):
        sec, nsec = stamp.unpack_from(raw, 4)
        return sec * 1_000_000_000 + nsec

    def on_odom(raw):
        got['odom'].add(key(raw))
        got['odom_msgs'] += 1

    def on_imu(raw):
        got['imu'] += 1

    def on_diag(m):
        for st in m.status:
            if st.name == 'gnss_ins_fusion: fusion_node':
                d = {kv.key: kv.value for kv in st.values}
                got['diag'].append([time.monotonic(), d])
    node.create_subscription(Imu, '/imu/data', on_imu, qos_profile_sensor_data, raw=True)
    node.create_subscription(Odometry, '/gnss_ins/odometry', on_odom, 1000, raw=True)
    node.create_subscription(DiagnosticArray, '/diagnostics', on_diag, 10)
    n = 0
    while True:
        rclpy.spin_once(node, timeout_sec=0.01)
        n += 1
        if n % 50 == 0 and os.path.exists(a.stop):
            break
    diag = got['diag']
    keep = {'input_imu', 'imu', 'input_fix', 'input_vel', 'gnss_pos_accepted',
            'gnss_pos_rejected', 'alignment', 'imu_processing_mean_us', 'imu_processing_max_ms'}
    with open(a.out, 'w') as fh:
        json.dump({'odom': sorted(got['odom']), 'odom_msgs': got['odom_msgs'],
                   'imu': got['imu'], 'diag_last': diag[-1][1] if diag else {},
                   'diag': [[t, {k: v for k, v in d.items() if k in keep}] for t, d in diag]},
                  fh)
    node.destroy_node()
    rclpy.shutdown()


def live_part(a, work):
    py = sys.executable
    env = dict(os.environ, ROS_DOMAIN_ID=str(random.randint(1, 200)),
               ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST')
    pub_out, rec_out, stop = work / 'pub.json', work / 'rec.json', work / 'stop'
    from gnss_ins_fusion.sim import car_drive
    heading = math.degrees(car_drive(duration=1.0, rate=10.0).euler[0, 2])
    cmd = [py, '-m', 'gnss_ins_fusion.ros.fusion_node', '--ros-args',
           '-p', 'imu.grade:=industrial', '-p', f'init.heading_deg:={heading}']
    print(f'$ {" ".join(cmd[1:])}  (ROS_DOMAIN_ID={env["ROS_DOMAIN_ID"]})', flush=True)
    node_log = open(work / 'node.log', 'w')
    t0 = time.monotonic()
    node = subprocess.Popen(cmd, env=env, cwd=ROOT, stdout=node_log, stderr=subprocess.STDOUT)
    sampler = Sampler(node.pid, a.live_interval, pss=False)
    sampler.start()
    rec = subprocess.Popen([py, SOAK, '--role', 'receiver', '--out', str(rec_out),
                            '--stop', str(stop)], env=env)
    time.sleep(2.0)
    pcmd = [py, str(HERE / 'live_latency.py'), '--role', 'publisher', '--rate', str(a.live_rate),
            '--duration', str(a.live_duration), '--out', str(pub_out)]
    print(f'$ {" ".join(pcmd[1:])}', flush=True)
    pub = subprocess.run(pcmd, env=env)
    time.sleep(3.5)                       # the node's last /diagnostics (1 Hz) after the end
    stop.touch()
    rec.wait(timeout=60.0)
    sampler.stop()
    node.send_signal(2)
    try:
        node.wait(timeout=20.0)
    except subprocess.TimeoutExpired:
        node.kill()
        node.wait()
    node_log.close()
    if pub.returncode or rec.returncode:
        raise SystemExit('publisher or receiver failed')
    p = json.loads(pub_out.read_text())
    r = json.loads(rec_out.read_text())
    keys, sent = p['keys'], p['sent']
    t_first, t_last = sent[0], sent[-1]
    smp = sampler.samples
    t_start = t_first + a.warmup
    mem = rel(window_stats(smp, t_start, t_last + a.live_interval, 'rss_kb'), t0)
    win = [s for s in smp if t_start <= s['t'] <= t_last + a.live_interval]
    cpu = ((win[-1]['cpu_s'] - win[0]['cpu_s']) / (win[-1]['t'] - win[0]['t'])
           if len(win) > 1 else None)
    allw = [s for s in smp if t_first <= s['t'] <= t_last + a.live_interval]
    cpu_all = ((allw[-1]['cpu_s'] - allw[0]['cpu_s']) / (allw[-1]['t'] - allw[0]['t'])
               if len(allw) > 1 else None)
    diag = r['diag_last']
    node_in = int(diag.get('input_imu', -1))
    node_used = int(diag.get('imu', -1))
    odom = set(r['odom'])
    first_odom = min(odom) if odom else None
    after = [k for k in keys if first_odom is not None and k >= first_odom]
    missing = [k for k in after if k not in odom]
    key_set = set(keys)
    res = {
        'command': ' '.join(cmd[1:]), 'publisher': ' '.join(pcmd[1:]),
        'imu_rate_hz': a.live_rate, 'gnss_rate_hz': 5.0, 'duration_s': a.live_duration + 5.0,
        'publish_wall_s': t_last - t_first, 'warmup_s': a.warmup,
        'sample_interval_s': a.live_interval, 'memory_rss': mem,
        'peak_rss_mb': max((s['rss_kb'] for s in smp), default=0) / MB,
        'vmhwm_mb': smp[-1]['hwm_main_kb'] / MB if smp else None,
        'cpu_cores_after_warmup': cpu, 'cpu_cores_while_publishing': cpu_all,
        'imu_published': len(keys), 'imu_received_by_node': node_in,
        'imu_used_by_engine': node_used, 'imu_lost': len(keys) - node_in,
        'imu_received_by_receiver': r['imu'],
        'odometry_received': len(odom), 'odometry_messages': r['odom_msgs'],
        'odometry_not_for_a_published_imu': len(odom - key_set),
        'first_odometry_s': (first_odom * 1e-9 - 1000.0) if first_odom else None,
        'imu_from_first_odometry': len(after), 'odometry_lost': len(missing),
        'odometry_lost_at_s': [round(k * 1e-9 - 1000.0, 4) for k in missing[:200]],
        'node_diagnostics_last': diag,
        'diagnostics_series': [[round(t - t0, 1), d] for t, d in r['diag'][::10]],
        'rss_series': series(smp, t0, ('rss_kb', 'cpu_s'))}
    print(f'live: {len(keys)} Imu published at {a.live_rate:.0f} Hz over '
          f'{t_last - t_first:.0f} s; node counted {node_in} (lost {len(keys) - node_in}), '
          f'engine {node_used}; odometry received {len(odom)} of {len(after)} due '
          f'(lost {len(missing)})')
    if mem:
        print(f'  node RSS {mem["start_mb"]:.1f} MB at {mem["t_start_s"]} s -> '
              f'{mem["end_mb"]:.1f} MB at {mem["t_end_s"]} s: growth {mem["growth_mb"]:+.2f} '
              f'MB ({mem["slope_mb_per_min"]:+.3f} MB/min), peak {res["peak_rss_mb"]:.1f} MB; '
              f'CPU {cpu:.2f} of one core after warm-up', flush=True)
    return res
