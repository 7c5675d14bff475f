"""
Run the fusion node from one parameter file on the Husky bag, in a private namespace.

See test_one_yaml.py: `play` feeds the bag paced by the node (one message at a time, in the
bag's order, as replay reads it); prints the odometry it published as a JSON summary.

    husky_check.py BAG PARAMS_YAML
"""

import json
import sys

import rclpy
from spin_wait import executor, spin_while


def main():
    from nav_msgs.msg import Odometry

    from gnss_ins_fusion.ros.fusion_node import make_node
    from gnss_ins_fusion.ros.play import play
    bag, params = sys.argv[1:3]
    rclpy.init(args=['--ros-args', '--params-file', params])
    node = make_node()
    player = rclpy.create_node('player', use_global_arguments=False)
    watcher = rclpy.create_node('watcher', use_global_arguments=False)
    odom = []

    def on_odom(m):
        p = m.pose.pose.position
        odom.append((m.header.stamp.sec + m.header.stamp.nanosec * 1e-9, p.x, p.y, p.z))
    watcher.create_subscription(Odometry, '/gnss_ins/odometry', on_odom, 1000)
    odom_sent = [0]
    publish_odom = node.pub_odom.publish

    def counted_publish(msg):
        odom_sent[0] += 1
        publish_odom(msg)
    node.pub_odom.publish = counted_publish
    ex = executor(node, player, watcher)
    kinds = {'/imu/data': 'imu', '/fix': 'fix'}
    sent = dict.fromkeys(kinds.values(), 0)

    def pace(topic):
        # wait until the node took every message sent so far, and the watcher every odometry
        spin_while(ex, lambda: (any(node.inputs.get(k, 0) < n for k, n in sent.items())
                                or len(odom) < odom_sent[0]), 2.0, 0.001)
        if topic in kinds:
            sent[kinds[topic]] += 1

    spin_while(ex, lambda: not (player.count_subscribers('/fix')
                                and player.count_subscribers('/imu/data')), 5.0, 0.05)
    play(bag, rate=None, topics=tuple(kinds), node=player, clock=False, before_publish=pace)
    pace(None)
    print('RESULT ' + json.dumps({'counters': dict(node.engine.counters), 'sent': sent,
                                  'inputs': node.inputs, 'rejected': dict(node.rejected),
                                  'odom': odom, 'odom_sent': odom_sent[0]}))
    for n in (node, player, watcher):
        n.destroy_node()
    rclpy.shutdown()


if __name__ == '__main__':
    main()
