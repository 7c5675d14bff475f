"""
The replay's last stage: the outputs encoded and written to a ROS 2 bag (rosbags writer).

Written: ``topics.out_odom`` nav_msgs/Odometry, ``topics.out_fix`` sensor_msgs/NavSatFix and
``topics.out_diag`` diagnostic_msgs/DiagnosticArray.  Odometry comes in at the IMU rate as
raw solution rows ``(t, PVA, compensated rate, covariance)``; it is converted, encoded and
written in batches (`odometry.odometry_rows`, `cdr.OdometryEncoder.encode_many`), since
one message at a time would cost more than the filter.  The fused fix and the diagnostics
come in as CDR bytes.

`BagOutput` gathers the rows in the filter's process and hands each batch to a sink: a
`BatchWriter` (conversion, encoding, the bag) in the same process, or, with a reader process
(`bag_input.HelperReader`), the same `BatchWriter` there.  A third process for writing was
tried and was slower on 2 cores (0.21 x against 0.33 x the rosbags read rate at the IMU rate:
the pickling of tuples, one more process).
"""

import array
import collections
import contextlib
import itertools
import pathlib
import sqlite3

from gnss_ins_fusion.msgs import cdr
from gnss_ins_fusion.msgs import fix_out, odometry, stamps
import numpy as np

_BATCH = 2000       # odometry rows per batch


class _BagWriter:
    """The output bag and its three connections."""

    def __init__(self, path, topics):
        from rosbags.rosbag2 import Writer
        from rosbags.typesys import Stores, get_typestore
        ts = get_typestore(Stores.ROS2_JAZZY)
        self.w = Writer(pathlib.Path(path), version=9)
        self.w.open()
        types = {topics.out_odom: 'nav_msgs/msg/Odometry',
                 topics.out_fix: 'sensor_msgs/msg/NavSatFix',
                 topics.out_diag: 'diagnostic_msgs/msg/DiagnosticArray'}
        self.conns = {k: self.w.add_connection(k, v, typestore=ts) for k, v in types.items()}
        self.counts = collections.Counter()

    def write(self, topic, t, data):
        self.w.write(self.conns[topic], int(round(t * 1e9)), data)
        self.counts[topic] += 1

    def write_many(self, topic, stamps_ns, datas):
        """
        Write many messages of one topic, in time order.

        One sqlite ``executemany`` where the writer is rosbags' sqlite3 storage without
        per-message compression (the insert `rosbags.rosbag2.storage_sqlite3` makes per
        message, with the writer's counts and time range kept), else one `Writer.write` each.
        """
        conn = self.conns[topic]
        w = self.w
        cursor = getattr(getattr(w, 'storage', None), 'cursor', None)
        if (cursor is None or not hasattr(w, 'counts') or not hasattr(w, 'min_timestamp')
                or getattr(w.compression_mode, 'name', '') == 'MESSAGE'):
            for ns, data in zip(stamps_ns, datas):
                w.write(conn, ns, data)
        elif stamps_ns:
            cursor.executemany(
                'INSERT INTO messages (topic_id, timestamp, data) VALUES(?, ?, ?)',
                zip(itertools.repeat(conn.id), stamps_ns, datas))
            w.counts[conn.id] += len(stamps_ns)
            w.min_timestamp = min(w.min_timestamp, min(stamps_ns))
            w.max_timestamp = max(w.max_timestamp, max(stamps_ns))
        self.counts[topic] += len(stamps_ns)

    def commit(self):
        """End the sqlite transaction: what was written survives a kill -9 (`replay_output`)."""
        conn = getattr(getattr(self.w, 'storage', None), 'conn', None)
        if conn is not None:
            conn.commit()

    def close(self, custom_data=None):
        for key, value in (custom_data or {}).items():
            self.w.set_custom_data(key, value)
        self.w.close()
        return dict(self.counts)

    def abort(self):
        self.w.abort()


class BatchWriter:
    """
    Convert, encode and write `BagOutput` batches into the bag at ``path``.

    It runs in the replay's own process, or in its reader process
    (`bag_input.HelperReader`).
    """

    def __init__(self, path, topics, frame_id, child_frame_id):
        self.topics = topics
        self._path = path
        with self._storage_errors():
            self._bag = _BagWriter(path, topics)
        self._encoder = cdr.OdometryEncoder(frame_id, child_frame_id)

    @contextlib.contextmanager
    def _storage_errors(self):
        """Raise the storage's errors (sqlite's 'database or disk is full') as OSError."""
        try:
            yield
        except sqlite3.Error as exc:
            raise OSError(f'writing the output bag {self._path}: {exc}') from None

    def put(self, batch):
        t, pva, w_comp, Ps, p_index, idx, datum, others = batch
        with self._storage_errors():
            if len(t):
                values = odometry.odometry_rows(pva, w_comp, Ps, p_index, idx, datum)
                sec, nsec = stamps.sec_to_stamp_many(t)
                self._bag.write_many(self.topics.out_odom,
                                     np.rint(t * 1e9).astype(np.int64).tolist(),
                                     self._encoder.encode_many(sec, nsec, values))
            for topic, tm, data in others:
                self._bag.write(topic, tm, data)
            self._bag.commit()

    def close(self, custom_data=None):
        """Close the bag, ``custom_data`` in its metadata; return the messages per topic."""
        with self._storage_errors():
            return self._bag.close(custom_data)

    def abort(self):
        """Close the bag without its metadata (a failed replay removes it)."""
        self._bag.abort()


class BagOutput:
    """
    The outputs of a replay into a new bag at ``path``.

    Set ``idx`` and ``datum`` (the error-state layout and the ENU origin) before the first
    odometry.

    ``sink``: where the batches go (``put(batch)``, ``close(custom_data) -> counts``); None:
    a `BatchWriter` here.
    """

    def __init__(self, path, topics, frame_id, child_frame_id, sink=None):
        # with a sink, the bag is its owner's (a helper may have created it already)
        if sink is None and pathlib.Path(path).exists():
            raise FileExistsError(f'output bag exists: {path}')
        self.topics = topics
        self.fix_encoder = cdr.NavSatFixEncoder(child_frame_id)
        self.idx = self.datum = None
        self._clear()
        self._sink = (sink if sink is not None
                      else BatchWriter(path, topics, frame_id, child_frame_id))

    def _clear(self):
        # flat float buffers: appending a row costs a fraction of building a numpy row
        self._t, self._pva, self._w = array.array('d'), array.array('d'), array.array('d')
        self._p_index, self._Ps = array.array('q'), []
        self._last_P = None
        self._others = []

    def odometry(self, t, pva, w_comp, P):
        """
        Add one odometry output: the engine's `output_row` and its covariance.

        The covariance is the same array object while it does not change.
        """
        if P is not self._last_P:
            self._Ps.append(P)
            self._last_P = P
        self._t.append(t)
        self._pva.extend(pva)
        self._w.extend(w_comp)
        self._p_index.append(len(self._Ps) - 1)
        if len(self._t) >= _BATCH:
            self.flush()

    def navsatfix(self, t, lat, lon, h, cov_ned):
        """Add the fused position [rad, rad, m] with its NED covariance [m^2]."""
        self._others.append((self.topics.out_fix, t,
                             fix_out.navsatfix_cdr(self.fix_encoder, t, lat, lon, h, cov_ned)))

    def diagnostics(self, t, data):
        """Add a DiagnosticArray's CDR bytes."""
        self._others.append((self.topics.out_diag, t, data))

    def flush(self):
        """Hand the odometry gathered so far, then the other messages, to the sink."""
        if self._t or self._others:
            self._sink.put((np.frombuffer(self._t, dtype=float),
                            np.frombuffer(self._pva, dtype=float).reshape(-1, 10),
                            np.frombuffer(self._w, dtype=float).reshape(-1, 3), self._Ps,
                            np.frombuffer(self._p_index, dtype=np.int64), self.idx,
                            self.datum, self._others))
        self._clear()

    def close(self, custom_data=None):
        """
        Write what is left and close the bag; return the messages written per topic.

        ``custom_data``: {key: text} for the metadata's custom_data (`replay_output.marks`).
        """
        self.flush()
        return self._sink.close(custom_data)

    def abort(self):
        """Close a bag written here without finishing it (a helper's: `HelperReader.stop`)."""
        if isinstance(self._sink, BatchWriter):
            self._sink.abort()
