"""
Run the fusion node on sim time through one input scenario: publishers, clocks, stops.

Runs inside a private network namespace (see test_streams_node.py); prints a JSON summary.

    python streams_check.py SCENARIO [SCENARIO ...]

One process runs the scenarios one after the other (a new node each time), each printing
its RESULT line, and its console lines after a line 'SCENARIO <name>' on stderr.

The feeder publishes /clock (the true time, in steps of `CLOCK_STEP`), then the Imu (100 Hz)
and NavSatFix (5 Hz) messages of a static vehicle (heading given) up to the next step; each
step waits until the node has taken every Imu message sent and its clock has reached the
step: the run depends on no machine speed.

Scenarios (the event at T_EVENT = 5 s; 10 s in all, then 2 s of clock alone):
  imu_stop      the IMU stops; /clock and the fixes go on for 5 s
  gnss_stop     the fixes stop; the IMU goes on
  behind        from 3 s, a second publisher on the same topic and frame_id sends the same
                samples stamped 1.5 s behind
  stray_first   five Imu messages with another frame_id, 2 s older, before the real driver
  frame_change  the driver's frame_id changes for good
  ten_back      ten samples stamped 0.1 s back, then the stream as before
  flood         3000 bad Imu messages (stamps ahead by a different amount each, zero stamps,
                NaN, random stamps on another frame_id), interleaved with the real stream
"""

import json
import math
import random
import sys

from gnss_ins_fusion.core.nav.imu_grades import preset
from gnss_ins_fusion.drivers.scenario_bag import diag_level
from gnss_ins_fusion.msgs import sim_fill, stamps
from gnss_ins_fusion.ros.fusion_node import make_node
from gnss_ins_fusion.sim import GnssConfig, simulate_gnss, simulate_imu, static
import rclpy
from rclpy.qos import qos_profile_sensor_data
from spin_wait import connect, executor, spin_for, spin_while

T0 = 1000.0
T_EVENT = 5.0
DURATION = 10.0
RATE = 100.0
CLOCK_STEP = 5         # IMU samples (50 ms) a /clock step


def main():
    rclpy.init(args=['--ros-args', '-p', 'use_sim_time:=true', '-p', 'init.heading_deg:=30.0',
                     '-p', 'output.publish_rate:=50.0'])
    for name in sys.argv[1:]:
        print(f'SCENARIO {name}', file=sys.stderr, flush=True)
        run(name)
        sys.stderr.flush()
    rclpy.shutdown()


def run(name):
    """Run the scenario ``name``; print its RESULT line."""
    from diagnostic_msgs.msg import DiagnosticArray
    from nav_msgs.msg import Odometry
    from rosgraph_msgs.msg import Clock
    from sensor_msgs.msg import Imu, NavSatFix
    truth = static(duration=DURATION, rate=RATE, heading=math.radians(30.0))
    imu = simulate_imu(truth, preset('industrial'), seed=1)
    gnss = simulate_gnss(truth, GnssConfig(rate=5.0, sigma_h=0.5, sigma_v=1.0), seed=2)
    node = make_node()
    feeder = rclpy.create_node('feeder', use_global_arguments=False)
    second = rclpy.create_node('second_driver', use_global_arguments=False)
    pub_imu = feeder.create_publisher(Imu, 'imu/data', qos_profile_sensor_data)
    pub_imu2 = second.create_publisher(Imu, 'imu/data', qos_profile_sensor_data)
    pub_fix = feeder.create_publisher(NavSatFix, 'gnss/fix', 10)
    pub_clock = feeder.create_publisher(Clock, '/clock', 10)
    odom, diag = [], []
    feeder.create_subscription(Odometry, 'gnss_ins/odometry', lambda m: odom.append(
        stamps.stamp_to_sec(m.header.stamp)), 1000)

    def on_diag(m):
        s = m.status[0]
        diag.append({'stamp': stamps.stamp_to_sec(m.header.stamp),
                     'level': diag_level(s.level),
                     'message': s.message, 'values': {kv.key: kv.value for kv in s.values},
                     'size': sum(len(kv.key) + len(kv.value) for kv in s.values)})
    feeder.create_subscription(DiagnosticArray, '/diagnostics', on_diag, 1000)
    # the odometry stamps as published (on a loaded machine the DDS reader may lose the
    # last ones of a burst: the writer keeps 10)
    published = []
    publish = node._publish
    node._publish = lambda t, due: (published.append(t), publish(t, due))
    ex = executor(node, feeder, second)
    connect(ex, [pub_imu, pub_clock], feeder, ['gnss_ins/odometry'])
    sent = [0]
    rng = random.Random(7)

    def clock_to(t):
        # everything sent so far is taken first (best effort: the queue holds 200)
        spin_while(ex, lambda: node.inputs.get('imu', 0) < sent[0], 2.0, 0.001)
        c = Clock()
        c.clock.sec, c.clock.nanosec = stamps.sec_to_stamp(t)
        pub_clock.publish(c)
        # the node's clock (and its timers) reach t before anything else is sent
        spin_while(ex, lambda: node.get_clock().now().nanoseconds * 1e-9 < t - 1e-9, 1.0,
                   0.001)
        ex.spin_once(timeout_sec=0.0)

    def send(pub, m):
        pub.publish(m)
        sent[0] += 1
        if sent[0] - node.inputs.get('imu', 0) >= 40:
            spin_while(ex, lambda: node.inputs.get('imu', 0) < sent[0] - 10, 2.0, 0.001)

    def imu_msg(k, t_stamp, frame='imu_link'):
        return sim_fill.fill_imu(Imu(), t_stamp, imu.gyro[k], imu.accel[k], frame)

    clock_to(T0 - 2.1)
    if name == 'stray_first':
        for k in range(5):
            send(pub_imu, imu_msg(k, T0 - 2.0 + k / RATE, 'stray_link'))
    j = 0
    last_imu = None
    n_bad = 0
    for k in range(len(imu.t)):
        t = float(imu.t[k])
        if k % CLOCK_STEP == 0:
            clock_to(T0 + t)
        while j < len(gnss.t) and gnss.t[j] <= t:
            if not (name == 'gnss_stop' and gnss.t[j] >= T_EVENT):
                pub_fix.publish(sim_fill.fill_navsatfix(
                    NavSatFix(), T0 + gnss.t[j], gnss.lat[j], gnss.lon[j], gnss.h[j],
                    gnss.pos_cov_ned[j], 'gnss_link'))
            j += 1
        if name == 'imu_stop' and t >= T_EVENT:
            continue
        stamp = T0 + t
        frame = 'imu_link'
        if name == 'ten_back' and T_EVENT <= t < T_EVENT + 10 / RATE - 1e-9:
            stamp -= 0.1
        if name == 'frame_change' and t >= T_EVENT:
            frame = 'imu_link_2'
        send(pub_imu, imu_msg(k, stamp, frame))
        last_imu = stamp
        if name == 'behind' and t >= 3.0:
            send(pub_imu2, imu_msg(k, stamp - 1.5))
        if name == 'flood' and 2.0 <= t < 2.0 + 3000 / 4 / RATE:
            for kind in (0, 1, 2, 2):
                m = imu_msg(k, stamp)
                if kind == 0:
                    # ahead of the (sim) clock by a different amount each time
                    m.header.stamp.sec, m.header.stamp.nanosec = stamps.sec_to_stamp(
                        stamp + 1.5 + rng.random() * 100.0)
                elif kind == 1:
                    m.angular_velocity.x = math.nan
                else:
                    m.header.frame_id = f'junk_{rng.randrange(10 ** 6)}'
                    m.header.stamp.sec, m.header.stamp.nanosec = stamps.sec_to_stamp(
                        T0 + rng.random() * 5.0)
                send(pub_imu, m)
                n_bad += 1
    # 2 s more of clock after the data: the IMU stopped for good
    for k in range(int(2.0 * RATE / CLOCK_STEP)):
        clock_to(T0 + DURATION + (k + 1) * CLOCK_STEP / RATE)
    spin_for(ex, 0.3, 0.02)
    out = {'scenario': name, 'imu_sent': sent[0], 'imu_in': node.inputs.get('imu', 0),
           'n_bad': n_bad, 'last_imu': last_imu, 'counters': dict(node.engine.counters),
           'rejected': dict(node.guard.rejected), 'switches': node.streams.switches,
           'active_frame': node.streams.active.frame.decode(), 'odom': published,
           'odom_received': len(odom),
           'diag': diag,
           'status_at_end': node.engine.status.name}
    print('RESULT ' + json.dumps(out), flush=True)
    for n in (node, feeder, second):
        ex.remove_node(n)
        n.destroy_node()


if __name__ == '__main__':
    main()
