"""
Run the real fusion node over DDS through one fault scenario on a simulated drive.

Runs inside a private network namespace (see test_faults.py); prints a JSON summary.

    python fault_check.py SCENARIO [DURATION]

Scenarios (the fault starts at T_FAULT = 40 s; the car drives at 15-20 m/s from 15 to
105 s, then stands):
  gnss_reboot    the receiver reboots: no fix for 30 s, then fixes again from the car's true
                 position, 450 m and more from the last one; the IMU runs on
  sensor_reboot  the IMU and the receiver reboot together (one power rail): 30 s without
                 either, then fixes far from where the node last was
  clock_reset    the publisher's clock restarts: every stamp from then on is 60 s earlier
  nan_burst      2 s of Imu messages with NaN in every field
  zero_stamps    2 s of Imu and NavSatFix messages with a zero header stamp
  wrong_frame    2 s of Imu messages with another frame_id (the driver renames its frame,
                 then back)

The publisher is paced by the node (it waits until the node has taken every `BATCH` Imu
messages, and after each fix the sample that follows it, and until the feeder has all the
odometry), so the run is as fast as the node and loses nothing to the best-effort
queue.  Errors are taken from the odometry the node publishes over DDS, against the truth
at the drive time of its stamp.
"""

import json
import math
import sys

from gnss_ins_fusion.core.nav import earth
from gnss_ins_fusion.core.nav.imu_grades import preset
from gnss_ins_fusion.drivers.scenario_bag import diag_level
from gnss_ins_fusion.msgs import sim_fill
from gnss_ins_fusion.ros.fusion_node import make_node
from gnss_ins_fusion.sim import car_drive, GnssConfig, simulate_gnss, simulate_imu
import numpy as np
import rclpy
from rclpy.qos import qos_profile_sensor_data
from spin_wait import connect, executor, spin_for, spin_while

T0 = 1000.0          # [s] stamp of the drive's start
T_FAULT = 40.0       # [s] drive time the fault starts
RATE = 100.0         # [Hz] IMU
# Imu messages published before waiting for the node to take them: far below its queue
# (input.imu_queue_depth, 200), and one executor wake-up takes up to 16 (fusion_node); one a
# wait made the set-up of test_faults 18-24 s a scenario
BATCH = 10


def scenario_edit(name):
    """
    Return (imu_edit, fix_edit, offset) of the scenario ``name``.

    The edits map (drive time, message) to the message to publish (None: nothing); offset
    is the stamp offset [s] per drive time.
    """
    nan = math.nan

    def in_window(t, length):
        return T_FAULT <= t < T_FAULT + length

    def offset(t):
        return -60.0 if name == 'clock_reset' and t >= T_FAULT else 0.0

    def imu(t, m):
        if name == 'sensor_reboot' and in_window(t, 30.0):
            return None
        if name == 'nan_burst' and in_window(t, 2.0):
            m.angular_velocity.x = m.angular_velocity.y = m.angular_velocity.z = nan
            m.linear_acceleration.x = m.linear_acceleration.y = nan
            m.linear_acceleration.z = nan
        if name == 'zero_stamps' and in_window(t, 2.0):
            m.header.stamp.sec = m.header.stamp.nanosec = 0
        if name == 'wrong_frame' and in_window(t, 2.0):
            m.header.frame_id = 'other_imu_link'
        return m

    def fix(t, m):
        if name in ('gnss_reboot', 'sensor_reboot') and in_window(t, 30.0):
            return None
        if name == 'zero_stamps' and in_window(t, 2.0):
            m.header.stamp.sec = m.header.stamp.nanosec = 0
        return m
    return imu, fix, offset


def _key(stamp):
    """Return a header stamp as a key: [s] to 0.1 ms (the samples are 10 ms apart)."""
    return round(stamp.sec + stamp.nanosec * 1e-9, 4)


def _max(x):
    return float(np.max(x)) if len(x) else None


def main():
    from diagnostic_msgs.msg import DiagnosticArray
    from nav_msgs.msg import Odometry
    from sensor_msgs.msg import Imu, NavSatFix
    name = sys.argv[1]
    duration = float(sys.argv[2]) if len(sys.argv) > 2 else 150.0
    rclpy.init(args=['--ros-args', '-p', 'imu.grade:=industrial', '-p',
                     'output.diagnostics_rate:=20.0', '-p', 'output.publish_rate:=20.0'])
    truth = car_drive(duration=duration, rate=RATE)
    imu = simulate_imu(truth, preset('industrial'), seed=1)
    gnss = simulate_gnss(truth, GnssConfig(rate=5.0), seed=2)
    node = make_node()
    feeder = rclpy.create_node('feeder')
    pub_imu = feeder.create_publisher(Imu, 'imu/data', qos_profile_sensor_data)
    pub_fix = feeder.create_publisher(NavSatFix, 'gnss/fix', 10)
    odom, levels = [], []
    drive_t = [0.0]                 # drive time of the last Imu published
    # the drive time of each Imu stamp published (the odometry's stamps are the samples'):
    # a stamp repeated after the clock_reset is taken for the later one, as it is
    # published after every odometry of the earlier one arrived (`caught_up`)
    drive_of = {}
    feeder.create_subscription(Odometry, 'gnss_ins/odometry', lambda m: odom.append(
        (drive_of.get(_key(m.header.stamp), drive_t[0]), m.pose.pose.position.x,
         m.pose.pose.position.y)), 1000)

    def on_diag(m):
        s = m.status[0]
        levels.append((drive_t[0], diag_level(s.level),
                       s.message))
    feeder.create_subscription(DiagnosticArray, '/diagnostics', on_diag, 100)
    ex = executor(node, feeder)
    connect(ex, [pub_imu], feeder, ['gnss_ins/odometry'])
    edit_imu, edit_fix, offset = scenario_edit(name)
    j = 0
    sent = 0
    paused = False

    # every odometry message the node publishes, counted: the feeder takes them all before
    # more input (its queue would overflow otherwise)
    published, own_publish = [0], node.pub_odom.publish

    def publish_odometry(msg):
        published[0] += 1
        own_publish(msg)
    node.pub_odom.publish = publish_odometry
    fixes = [0]
    fixes_taken = 0

    def caught_up():
        """Spin until the node took every message sent, the feeder every odometry (1 s)."""
        spin_while(ex, lambda: (node.inputs.get('imu', 0) < sent
                                or node.inputs.get('fix', 0) < fixes[0]
                                or len(odom) < published[0]), 1.0, 0.005)
        ex.spin_once(timeout_sec=0.0)
    for k in range(len(imu.t)):
        t = float(imu.t[k])
        if j < len(gnss.t) and gnss.t[j] <= t:
            caught_up()                 # a fix after the samples before it, as a receiver
        while j < len(gnss.t) and gnss.t[j] <= t:
            tj = float(gnss.t[j])
            f = edit_fix(tj, sim_fill.fill_navsatfix(
                NavSatFix(), T0 + tj + offset(tj), gnss.lat[j], gnss.lon[j], gnss.h[j],
                gnss.pos_cov_ned[j], 'gnss_link'))
            if f is not None:
                pub_fix.publish(f)
                fixes[0] += 1
            j += 1
        m = edit_imu(t, sim_fill.fill_imu(Imu(), T0 + t + offset(t), imu.gyro[k], imu.accel[k]))
        drive_t[0] = t
        if m is None:
            continue
        drive_of[_key(m.header.stamp)] = t
        pub_imu.publish(m)
        sent += 1
        if sent % BATCH and fixes[0] == fixes_taken:
            continue
        # a fix, then the sample after it (taken first, as one at a time did), then a wait:
        # the fix first was a clock jump judged differently (clock_reset's samples rejected)
        fixes_taken = fixes[0]
        caught_up()
        if node.engine.degraded is not None and not paused:
            # the paced run is faster than real time: hold on while the node is degraded
            # until its next /diagnostics (wall-clock timer) has reported it
            paused = True
            n0 = len(levels)
            spin_while(ex, lambda: len(levels) == n0, 1.0, 0.01)
    spin_for(ex, 1.0, 0.02)
    # horizontal error of each odometry message against the truth at its drive time
    lat0, lon0, h0 = node.datum
    e_t, e_h = [], []
    for td, x, y in odom:
        i = min(int(round(td * RATE)), len(truth.t) - 1)
        east, north, _ = earth.lla_to_enu(truth.lat[i], truth.lon[i], truth.h[i], lat0, lon0, h0)
        e_t.append(td)
        e_h.append(math.hypot(x - float(east), y - float(north)))
    e_t, e_h = np.array(e_t), np.array(e_h)
    fault_end = T_FAULT + {'gnss_reboot': 30.0, 'sensor_reboot': 30.0}.get(name, 2.0)
    if name == 'clock_reset':
        fault_end = T_FAULT
    after = e_t >= fault_end
    # navigating again: the first odometry after the fault's end that follows a gap in the
    # output (a reset) or, without one, the first at all
    gaps = np.flatnonzero(np.diff(e_t) > 0.5)
    resumed = [e_t[g + 1] for g in gaps if e_t[g + 1] >= T_FAULT]
    out = {
        'scenario': name, 'imu_sent': sent, 'imu_in': node.inputs.get('imu', 0),
        'counters': dict(node.engine.counters), 'rejected': dict(node.guard.rejected),
        'imu_stream_switches': node.streams.switches,
        'recoveries': [list(r) for r in node.engine.recoveries],
        'odom': len(odom), 'status': node.engine.status.name,
        'error_before_m': float(np.max(e_h[(e_t > 20.0) & (e_t < T_FAULT)])),
        'error_at_fault_end_m': float(e_h[after][0]) if after.any() else None,
        'output_resumed_s': (float(resumed[0] - fault_end) if resumed else None),
        'output_gap_s': (float(max(np.diff(e_t)[np.diff(e_t) > 0.5], default=0.0))),
        'error_10s_after_m': _max(e_h[(e_t > fault_end + 10.0) & (e_t < fault_end + 20.0)]),
        'error_end_m': _max(e_h[e_t > duration - 10.0]),
        'alignment': node.engine.initializer.reason if node.engine.kf is None else '',
        'diag_levels': sorted({(lv, msg.split(' (')[0].split(':')[0]) for _, lv, msg in levels
                               if lv > 0}),
    }
    print('RESULT ' + json.dumps(out))
    node.destroy_node()
    feeder.destroy_node()
    rclpy.shutdown()


if __name__ == '__main__':
    main()
