"""
Live replay: publish a bag's topics onto DDS, with /clock, as if they were live.

    gnss-ins-fusion play IN_BAG [--rate 1.0] [--topics /imu/data /gnss/fix ...]

Each message is published at its recorded time (scaled by ``--rate``) with its original
header; /clock (rosgraph_msgs/Clock) carries the bag time, so nodes run with
``use_sim_time:=true`` see the recording's clock.  ROS 1 bags are converted on the fly
(rosbags reads them; the message is re-serialized as ROS 2 CDR with the same type name).
"""

import importlib
import time

from gnss_ins_fusion.drivers.bag_stream import BagMessages
import rclpy
from rosgraph_msgs.msg import Clock


def _msg_class(typename):
    pkg, _, name = typename.split('/')
    return getattr(importlib.import_module(f'{pkg}.msg'), name)


def play(in_bag, rate=1.0, topics=None, node=None, clock=True, max_messages=None,
         before_publish=None):
    """
    Publish ``in_bag`` (blocking); returns the number of messages published per topic.

    ``node``: an rclpy node to publish from (one is created, and destroyed, when None).
    ``rate``: playback speed factor; None publishes as fast as ``before_publish`` allows.
    ``before_publish(topic)``: called before each message (the demo paces by the consumer).
    ROS 2 bags are published as recorded (CDR bytes, no decoding); ROS 1 messages are
    converted (`bag_stream.BagMessages`).
    """
    own = node is None
    if own:
        node = rclpy.create_node('gnss_ins_fusion_play')
    counts = {}
    clock_pub = node.create_publisher(Clock, '/clock', 10) if clock else None
    try:
        with BagMessages(in_bag, topics) as messages:
            pubs = {topic: node.create_publisher(_msg_class(typename), topic, 100)
                    for topic, typename in messages.types.items()}
            t0_bag = t0_wall = None
            n = 0
            for topic, stamp_ns, raw in messages:
                t_bag = stamp_ns * 1e-9
                if t0_bag is None:
                    t0_bag, t0_wall = t_bag, time.monotonic()
                if rate is not None:
                    delay = t0_wall + (t_bag - t0_bag) / rate - time.monotonic()
                    if delay > 0.0:
                        time.sleep(delay)
                if before_publish is not None:
                    before_publish(topic)
                pubs[topic].publish(raw)
                if clock_pub is not None:
                    c = Clock()
                    c.clock.sec, c.clock.nanosec = divmod(int(stamp_ns), 1_000_000_000)
                    clock_pub.publish(c)
                counts[topic] = counts.get(topic, 0) + 1
                n += 1
                if max_messages is not None and n >= max_messages:
                    break
    finally:
        if own:
            node.destroy_node()
    return counts


def play_command(in_bag, rate=1.0, topics=None):
    """`gnss-ins-fusion play`: rclpy started, the bag played, rclpy shut down; the counts."""
    rclpy.init(args=None)
    try:
        return play(in_bag, rate=rate, topics=topics)
    finally:
        rclpy.try_shutdown()
