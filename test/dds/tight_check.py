"""
Run the fusion node in gnss.mode tight over DDS, fed by `play`.

Runs inside a private network namespace (see test_fusion_node.py): satellite orbits from a
RINEX navigation file, a simulated bag of Imu and observation tables (/gnss/observations);
prints a JSON summary.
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
    bag, nav = sys.argv[1], sys.argv[2]
    rclpy.init(args=['--ros-args', '-p', 'use_sim_time:=true', '-p', 'gnss.mode:=tight',
                     '-p', f'input.nav_file:={nav}', '-p', 'output.publish_rate:=10.0',
                     '-p', 'output.diagnostics_rate:=2.0'])
    node = make_node()
    player = rclpy.create_node('player', use_global_arguments=False)
    watcher = rclpy.create_node('watcher', use_global_arguments=False)
    odom, diag = [], {}
    watcher.create_subscription(Odometry, '/gnss_ins/odometry', odom.append, 1000)

    def on_diag(m):
        for st in m.status:
            diag.update({kv.key: kv.value for kv in st.values})
    watcher.create_subscription(DiagnosticArray, '/diagnostics', on_diag, 100)
    ex = executor(node, player, watcher)
    sent = {'/imu/data': 0, '/gnss/observations': 0}

    # one message at a time: wait until the node took the last one of each topic
    pace = paced(ex, sent, lambda: (
        node.inputs.get('imu', 0) < sent['/imu/data']
        or node.inputs.get('observations', 0) < sent['/gnss/observations']))
    spin_while(ex, lambda: not player.count_publishers('/gnss_ins/odometry'), 5.0, 0.05)
    play(bag, rate=None, topics=('/imu/data', '/gnss/observations', '/clock'), node=player,
         before_publish=pace)
    spin_for(ex, 1.5, 0.01)
    last = odom[-1] if odom else None
    first = odom[0] if odom else None
    print('RESULT ' + json.dumps({
        'counters': dict(node.engine.counters), 'inputs': node.inputs, 'sent': sent,
        'odom': len(odom), 'rejected': node.rejected, 'diag': diag,
        'last_xy': [last.pose.pose.position.x, last.pose.pose.position.y] if last else None,
        'last_stamp': (last.header.stamp.sec + last.header.stamp.nanosec * 1e-9)
        if last else None,
        'first_xy': [first.pose.pose.position.x, first.pose.pose.position.y] if first else None,
        'first_stamp': (first.header.stamp.sec + first.header.stamp.nanosec * 1e-9)
        if first else None}))
    for n in (node, player, watcher):
        n.destroy_node()
    rclpy.shutdown()


if __name__ == '__main__':
    main()
