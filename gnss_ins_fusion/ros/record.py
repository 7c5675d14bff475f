"""Record DDS topics into a ROS 2 bag (rosbags writer): the demo's recorder.

Subscriptions take the serialized CDR bytes (``raw=True``), which go into the bag as they
are: nothing is decoded or re-encoded on the way.  The bag time of a message is its receipt
time on the node's clock (as ``ros2 bag record`` does); evaluation uses header stamps.
"""

import collections
import pathlib


class BagRecorder:
    """Record ``topics`` ({name: 'pkg/msg/Type'}) from ``node`` into a new bag at ``path``."""

    def __init__(self, node, path, topics, depth=1000):
        import importlib
        from rosbags.rosbag2 import Writer
        from rosbags.typesys import Stores, get_typestore
        path = pathlib.Path(path)
        if path.exists():
            raise FileExistsError(f'output bag exists: {path}')
        ts = get_typestore(Stores.ROS2_JAZZY)
        self._node = node
        self._writer = Writer(path, version=9)
        self._writer.open()
        self.counts = collections.Counter()
        for topic, typename in topics.items():
            pkg, _, name = typename.split('/')
            cls = getattr(importlib.import_module(f'{pkg}.msg'), name)
            conn = self._writer.add_connection(topic, typename, typestore=ts)
            node.create_subscription(cls, topic, self._callback(topic, conn), depth, raw=True)

    def _callback(self, topic, conn):
        def on_message(raw):
            self._writer.write(conn, self._node.get_clock().now().nanoseconds, raw)
            self.counts[topic] += 1
        return on_message

    def close(self):
        self._writer.close()
