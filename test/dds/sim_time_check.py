"""
Run the fusion node with use_sim_time:=true, fed by `play` (with /clock) twice over a bag.

The second pass makes time jump back.  Runs inside a private network namespace (see
test_fusion_node.py); prints a JSON summary.
"""

import json
import sys

import rclpy
from spin_wait import executor, paced, spin_for, spin_while


def main():
    from diagnostic_msgs.msg import DiagnosticArray
    from nav_msgs.msg import Odometry
    from gnss_ins_fusion.ros.fusion_node import make_node
    from gnss_ins_fusion.ros.play import play
    bag, heading = sys.argv[1], sys.argv[2]
    rclpy.init(args=['--ros-args', '-p', 'use_sim_time:=true', '-p',
                     f'init.heading_deg:={heading}', '-p', 'output.diagnostics_rate:=2.0'])
    node = make_node()
    player = rclpy.create_node('player', use_global_arguments=False)
    watcher = rclpy.create_node('watcher', use_global_arguments=False)
    odom, diag = [], []
    watcher.create_subscription(Odometry, '/gnss_ins/odometry', lambda m: odom.append(
        m.header.stamp.sec + m.header.stamp.nanosec * 1e-9), 1000)
    watcher.create_subscription(DiagnosticArray, '/diagnostics', diag.append, 100)
    ex = executor(node, player, watcher)
    sent = {'/imu/data': 0}
    # one message at a time; the spin after each lets the diagnostics timer (sim clock) fire
    pace = paced(ex, sent, lambda: node.inputs.get('imu', 0) < sent['/imu/data'])
    spin_while(ex, lambda: not player.count_publishers('/gnss_ins/odometry'), 5.0, 0.05)
    passes = []
    for _ in range(2):
        play(bag, rate=None, topics=('/imu/data', '/gnss/fix', '/clock'), node=player,
             before_publish=pace)
        spin_for(ex, 1.0, 0.01)
        passes.append({'odom': len(odom), 'counters': dict(node.engine.counters)})
    stamps = [d.header.stamp.sec + d.header.stamp.nanosec * 1e-9 for d in diag]
    print('RESULT ' + json.dumps({'passes': passes, 'odom_first': odom[0] if odom else None,
                                  'odom_last': odom[-1] if odom else None,
                                  'diag_stamps': stamps, 'sim_time': node.get_clock().now()
                                  .nanoseconds * 1e-9, 'imu_sent': sent['/imu/data'],
                                  'imu_in': node.inputs.get('imu', 0)}))
    for n in (node, player, watcher):
        n.destroy_node()
    rclpy.shutdown()


if __name__ == '__main__':
    main()
