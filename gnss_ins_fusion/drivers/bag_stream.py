"""
Bags as streams of ROS 2 CDR messages, for the DDS player and recorder (rosbags here only).

`BagMessages` reads a ROS 1 or ROS 2 bag as (topic, bag time [ns], CDR bytes) in recording
order: ROS 2 messages as stored, ROS 1 messages re-serialized as ROS 2 CDR with the same type
name.  `RawBagWriter` writes CDR bytes into a new ROS 2 bag, as they are.
"""

import collections
import pathlib

from gnss_ins_fusion.drivers.bag_eval import messages_of, open_bag
from rosbags.rosbag2 import Writer
from rosbags.typesys import get_typestore, Stores


class BagMessages:
    """The messages of ``path`` on ``topics`` (None: all); use as a context manager."""

    def __init__(self, path, topics=None):
        self._reader = open_bag(path)
        self._wanted = topics
        self._ts2 = get_typestore(Stores.ROS2_JAZZY)

    def __enter__(self):
        self._reader.__enter__()
        self._conns = [c for c in self._reader.connections
                       if self._wanted is None or c.topic in self._wanted]
        return self

    def __exit__(self, *exc):
        return self._reader.__exit__(*exc)

    @property
    def types(self):
        """Return {topic: 'pkg/msg/Type'} of the selected connections."""
        return {c.topic: c.msgtype for c in self._conns}

    def __iter__(self):
        """Yield (topic, bag time [ns], ROS 2 CDR bytes)."""
        reader, ts2 = self._reader, self._ts2
        for conn, stamp_ns, raw in messages_of(reader, self._conns):
            if reader.is2:
                yield conn.topic, stamp_ns, bytes(raw)
            else:
                msg = reader.deserialize(raw, conn.msgtype)
                yield conn.topic, stamp_ns, bytes(ts2.serialize_cdr(msg, conn.msgtype))


class RawBagWriter:
    """A new ROS 2 bag at ``path`` for ``topics`` ({name: 'pkg/msg/Type'}), CDR bytes in."""

    def __init__(self, path, topics):
        path = pathlib.Path(path)
        if path.exists():
            raise FileExistsError(f'output bag exists: {path}')
        ts = get_typestore(Stores.ROS2_JAZZY)
        self._writer = Writer(path, version=9)
        self._writer.open()
        self._conns = {topic: self._writer.add_connection(topic, typename, typestore=ts)
                       for topic, typename in topics.items()}
        self.counts = collections.Counter()

    def write(self, topic, stamp_ns, raw):
        """Write one message at bag time ``stamp_ns`` [ns]."""
        self._writer.write(self._conns[topic], stamp_ns, raw)
        self.counts[topic] += 1

    def close(self):
        """Close the bag."""
        self._writer.close()
