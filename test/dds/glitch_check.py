"""
Play a scenario bag into a plain fusion node on sim time and record what it publishes.

    glitch_check.py BAG OUT_JSON [ROS ARGS: -p imu.grade:=consumer ...]

`play` publishes the bag's IMU, GNSS fix and velocity with /clock (the bag's log times: the
arrival times), one message at a time: before each, it waits until the node took every
message sent so far and the watcher got every odometry, fix and /diagnostics the node
published (event-driven, 2 s at most), except that IMU samples may run `IMU_LAG` messages
ahead between GNSS messages.  The node runs with ``use_sim_time:=true``, so its
/diagnostics timer follows the bag's clock.  Writes {'odom': [[stamp, x, y, z]], 'fix':
[[stamp, lat, lon, h]] (rad), 'diag': [[stamp, level, message]]} to OUT_JSON and prints a
RESULT line (counts, counters).  Runs inside a private network namespace (test_fusion_node).
"""

import json
import math
import sys
import time

import rclpy
from spin_wait import executor, spin_while

INPUTS = {'/imu/data': 'imu', '/gnss/fix': 'fix', '/gnss/vel': 'vel'}
IMU_LAG = 20        # IMU messages sent and not yet taken, at most


def _counted(pub, published, kind):
    """Wrap ``pub.publish`` to count what the node published, per kind."""
    publish = pub.publish

    def counted(msg):
        published[kind] += 1
        publish(msg)
    pub.publish = counted


def main():
    from diagnostic_msgs.msg import DiagnosticArray
    from nav_msgs.msg import Odometry
    from sensor_msgs.msg import NavSatFix

    from gnss_ins_fusion.drivers.scenario_bag import diag_level
    from gnss_ins_fusion.msgs import cdr
    from gnss_ins_fusion.ros.fusion_node import make_node
    from gnss_ins_fusion.ros.play import play
    bag, out_json = sys.argv[1:3]
    rclpy.init(args=['--ros-args', '-p', 'use_sim_time:=true', *sys.argv[3:]])
    node = make_node()
    # the executor waits on every entity of its nodes at each spin: the player (publishers
    # only) stays out of it, and neither helper node has parameter services
    player = rclpy.create_node('player', use_global_arguments=False,
                               start_parameter_services=False)
    watcher = rclpy.create_node('watcher', use_global_arguments=False,
                                start_parameter_services=False)
    got = {'odom': [], 'fix': [], 'diag': []}

    def on_odom(raw):                       # the node's own CDR: decoded directly
        sec, nsec, _, v = cdr.decode_odometry(raw)
        got['odom'].append((sec + nsec * 1e-9, *v[:3]))

    def on_fix(raw):
        sec, nsec, _, lat, lon, h = cdr.decode_navsatfix(raw)
        got['fix'].append((sec + nsec * 1e-9, math.radians(lat), math.radians(lon), h))

    def on_diag(m):
        for st in m.status[:1]:
            got['diag'].append((m.header.stamp.sec + m.header.stamp.nanosec * 1e-9,
                                diag_level(st.level), st.message))
    watcher.create_subscription(Odometry, '/gnss_ins/odometry', on_odom, 1000, raw=True)
    watcher.create_subscription(NavSatFix, '/gnss_ins/fix', on_fix, 1000, raw=True)
    watcher.create_subscription(DiagnosticArray, '/diagnostics', on_diag, 100)
    published = {'odom': 0, 'fix': 0, 'diag': 0}
    for pub, kind in ((node.pub_odom, 'odom'), (node.pub_fix, 'fix'), (node.pub_diag, 'diag')):
        _counted(pub, published, kind)
    ex = executor(node, watcher)
    sent = dict.fromkeys(INPUTS.values(), 0)

    def backlog():
        return (sum(n - node.inputs.get(k, 0) for k, n in sent.items())
                + sum(n - len(got[k]) for k, n in published.items()))

    last = [None]

    def pace(topic):
        # IMU samples may run IMU_LAG messages ahead (the node's queue holds 200); a GNSS
        # message, and the message after it, go out when all before them were taken, so
        # the node sees the bag's order
        lag = IMU_LAG if topic == last[0] == '/imu/data' else 0
        spin_while(ex, lambda: backlog() > lag, 2.0, 0.001)
        last[0] = topic
        if topic in INPUTS:
            sent[INPUTS[topic]] += 1

    spin_while(ex, lambda: not all(player.count_subscribers(t) for t in INPUTS), 10.0, 0.05)
    t_wall = time.monotonic()
    counts = play(bag, rate=None, topics=tuple(INPUTS), node=player, before_publish=pace)
    pace(None)
    wall = time.monotonic() - t_wall
    with open(out_json, 'w') as f:
        json.dump(got, f)
    print('RESULT ' + json.dumps({
        'counts': counts, 'sent': sent, 'inputs': node.inputs, 'published': published,
        'received': {k: len(v) for k, v in got.items()}, 'rejected': dict(node.rejected),
        'counters': dict(node.engine.counters), 'wall_s': wall}))
    for n in (node, player, watcher):
        n.destroy_node()
    rclpy.shutdown()


if __name__ == '__main__':
    main()
