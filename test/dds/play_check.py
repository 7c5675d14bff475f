"""Runs inside a private network namespace: `play` publishes a bag; a subscriber counts."""

import json
import sys
import threading
import time

import rclpy
from rclpy.executors import SingleThreadedExecutor


def main():
    from rosgraph_msgs.msg import Clock
    from sensor_msgs.msg import Imu, NavSatFix
    from gnss_ins_fusion.ros.play import play
    bag = sys.argv[1]
    rclpy.init()
    sub = rclpy.create_node('counter')
    got = {'imu': 0, 'fix': 0, 'clock': 0, 'last_imu_stamp': None}

    def on_imu(m):
        got['imu'] += 1
        got['last_imu_stamp'] = m.header.stamp.sec + m.header.stamp.nanosec * 1e-9
    sub.create_subscription(Imu, '/imu/data', on_imu, 1000)
    sub.create_subscription(NavSatFix, '/gnss/fix', lambda m: got.__setitem__(
        'fix', got['fix'] + 1), 100)
    sub.create_subscription(Clock, '/clock', lambda m: got.__setitem__(
        'clock', got['clock'] + 1), 1000)
    ex = SingleThreadedExecutor()
    ex.add_node(sub)
    th = threading.Thread(target=ex.spin, daemon=True)
    th.start()
    pub = rclpy.create_node('player')
    time.sleep(1.0)                       # discovery
    counts = play(bag, rate=2.0, node=pub)
    time.sleep(1.0)
    print('RESULT ' + json.dumps({'counts': counts, 'got': got}))
    ex.shutdown()
    rclpy.shutdown()


if __name__ == '__main__':
    main()
