"""
Record DDS topics into a ROS 2 bag: the demo's recorder.

Subscriptions take the serialized CDR bytes (``raw=True``), which go into the bag as they
are (`bag_stream.RawBagWriter`): nothing is decoded or re-encoded on the way.  The bag time
of a message is its receipt time on the node's clock (as ``ros2 bag record`` does);
evaluation uses header stamps.
"""

import importlib

from gnss_ins_fusion.drivers.bag_stream import RawBagWriter


class BagRecorder:
    """Record ``topics`` ({name: 'pkg/msg/Type'}) from ``node`` into a new bag at ``path``."""

    def __init__(self, node, path, topics, depth=1000):
        self._node = node
        self._writer = RawBagWriter(path, topics)
        self.counts = self._writer.counts
        for topic, typename in topics.items():
            pkg, _, name = typename.split('/')
            cls = getattr(importlib.import_module(f'{pkg}.msg'), name)
            node.create_subscription(cls, topic, self._callback(topic), depth, raw=True)

    def _callback(self, topic):
        def on_message(raw):
            if self._writer is None:              # closed: the run is ending
                return
            self._writer.write(topic, self._node.get_clock().now().nanoseconds, raw)
        return on_message

    def close(self):
        """Close the bag (its metadata written); again, nothing."""
        if self._writer is not None:
            self._writer.close()
            self._writer = None
