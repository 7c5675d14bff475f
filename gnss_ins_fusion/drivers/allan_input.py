"""
IMU samples for the Allan analysis, streamed from a ROS 1 / ROS 2 bag or a CSV file.

`ImuSource(path, topic).chunks()` yields (t [s], x (n, 6)): gyro x, y, z [rad/s] and accel
x, y, z [m/s^2] in the message's own frame (sensor_msgs/Imu: REP-103 body axes), in stamp
order.  It can be iterated again (the second pass over the static stretches).

Bags: the header stamps of the sensor_msgs/Imu topic; bytes are decoded in batches of equal
length with numpy (little-endian CDR of ROS 2 [OMG DDS-XTypes 1.3, 7.4.3.5], or the ROS 1
serialization: header seq, stamp, frame_id, then the 37 float64 of the message packed),
anything else through rosbags.  CSV: a header row naming the columns (``t`` or ``time`` [s];
``gx gy gz`` or ``gyro_x ...`` [rad/s]; ``ax ay az`` or ``accel_x ...`` [m/s^2]; quotes and a
UTF-8 byte-order mark are fine), comma separated, other columns (text too) ignored.

Every sample not used is counted in ``dropped`` by reason: non-finite values, a zero stamp, a
lone stamp ahead of its neighbours (corrupt), a covariance[0] of -1 (the message has no
angular velocity or no acceleration), a stamp not after the last one (out of order or
repeated), a CSV row whose time or IMU columns do not parse.
"""

import collections
import pathlib
import warnings

import numpy as np

IMU_TYPE = 'sensor_msgs/msg/Imu'
BATCH = 1 << 16
CSV_BLOCK = 1 << 25          # bytes
_CSV_NAMES = {
    't': ('t', 'time', 'stamp', 'timestamp', 't_s', 'time_s'),
    'gx': ('gx', 'gyro_x', 'wx', 'angular_velocity_x', 'omega_x'),
    'gy': ('gy', 'gyro_y', 'wy', 'angular_velocity_y', 'omega_y'),
    'gz': ('gz', 'gyro_z', 'wz', 'angular_velocity_z', 'omega_z'),
    'ax': ('ax', 'accel_x', 'acc_x', 'linear_acceleration_x', 'fx'),
    'ay': ('ay', 'accel_y', 'acc_y', 'linear_acceleration_y', 'fy'),
    'az': ('az', 'accel_z', 'acc_z', 'linear_acceleration_z', 'fz'),
}


class InputError(ValueError):
    """The file cannot give IMU samples (with the reason, for the command line)."""


def _values_from_batch(raws, ros1):
    """(sec, nsec, values (n, 37)) of a batch of raw Imu messages of one length, or None."""
    n, size = len(raws), len(raws[0])
    buf = np.frombuffer(b''.join(raws), dtype=np.uint8).reshape(n, size)
    slen = buf[:, 12:16].copy().view('<u4')[:, 0]
    if slen.min() != slen.max():
        return None
    if ros1:
        off = 16 + int(slen[0])
    else:
        if not (np.all(buf[:, 0] == 0) and np.all(buf[:, 1] == 1)):
            return None          # not little-endian CDR
        off = 4 + (12 + int(slen[0]) + 7) // 8 * 8
    if size < off + 37 * 8:
        return None
    sec = buf[:, 4:8].copy().view('<u4' if ros1 else '<i4')[:, 0].astype(np.float64)
    nsec = buf[:, 8:12].copy().view('<u4')[:, 0].astype(np.float64)
    values = buf[:, off:off + 37 * 8].copy().view('<f8')
    return sec, nsec, values


def _values_from_messages(reader, conn, raws):
    rows, secs, nsecs = [], [], []
    for raw in raws:
        m = reader.deserialize(raw, conn.msgtype)
        secs.append(m.header.stamp.sec)
        nsecs.append(m.header.stamp.nanosec)
        w, a = m.angular_velocity, m.linear_acceleration
        row = np.zeros(37)
        row[13:16] = (w.x, w.y, w.z)
        row[16] = m.angular_velocity_covariance[0]
        row[25:28] = (a.x, a.y, a.z)
        row[28] = m.linear_acceleration_covariance[0]
        rows.append(row)
    return np.array(secs, float), np.array(nsecs, float), np.array(rows)


class ImuSource:
    """Chunks of (t, x) from ``path`` (bag directory or file, or ``.csv``); see the module."""

    def __init__(self, path, topic=None):
        self.path = pathlib.Path(path)
        if not self.path.exists():
            raise InputError(f'no such file or directory: {self.path}')
        self.is_csv = self.path.suffix.lower() == '.csv'
        self.topic = topic
        self.dropped = collections.Counter()
        if not self.is_csv:
            self.topic = self._pick_topic(topic)

    def _open(self):
        from rosbags.highlevel import AnyReader
        try:
            reader = AnyReader([self.path])
            reader.open()
        except Exception as e:     # rosbags raises its own types for unreadable bags
            raise InputError(f'{self.path}: not a readable ROS 1 or ROS 2 bag ({e})') from None
        return reader

    def _pick_topic(self, topic):
        reader = self._open()
        try:
            imu = sorted({c.topic for c in reader.connections if c.msgtype == IMU_TYPE})
        finally:
            reader.close()
        if topic is not None:
            if topic not in imu:
                raise InputError(f'{self.path}: no sensor_msgs/Imu topic {topic!r}; '
                                 f'Imu topics: {imu or "none"}')
            return topic
        if len(imu) != 1:
            raise InputError(f'{self.path}: choose the IMU topic with --topic; Imu topics: '
                             f'{imu or "none"}')
        return imu[0]

    @property
    def description(self):
        return f'{self.path} (CSV)' if self.is_csv else f'{self.path} topic {self.topic}'

    def chunks(self):
        self.dropped.clear()
        self.first_bad_line = None
        self._last_t = -np.inf
        gen = self._csv_chunks() if self.is_csv else self._bag_chunks()
        for t, x in gen:
            yield from self._screen(t, x)

    def _screen(self, t, x):
        finite = np.isfinite(t) & np.all(np.isfinite(x), axis=1)
        if not finite.all():
            self.dropped['non-finite value'] += int((~finite).sum())
            t, x = t[finite], x[finite]
        zero = t == 0.0 if not self.is_csv else np.zeros(len(t), bool)   # CSV: relative
        if zero.any():
            self.dropped['zero stamp'] += int(zero.sum())
            t, x = t[~zero], x[~zero]
        if len(t) >= 3:
            # a lone stamp ahead of both neighbours while the next one follows on from the
            # one before: a corrupt stamp, not a jump (which the running maximum below would
            # turn into dropping the rest of the recording)
            spike = np.zeros(len(t), bool)
            spike[1:-1] = (t[1:-1] > t[2:]) & (t[2:] > t[:-2])
            if spike.any():
                self.dropped['lone stamp ahead of the stream'] += int(spike.sum())
                t, x = t[~spike], x[~spike]
        if not len(t):
            return
        prev = np.maximum.accumulate(np.concatenate(([self._last_t], t)))[:-1]
        ahead = t > prev
        if not ahead.all():
            self.dropped['stamp not after the last one'] += int((~ahead).sum())
            t, x = t[ahead], x[ahead]
        if len(t):
            self._last_t = t[-1]
            yield t, x

    def _bag_chunks(self):
        reader = self._open()
        try:
            ros1 = not getattr(reader, 'is2', True)
            conns = [c for c in reader.connections if c.topic == self.topic]
            batch, conn = [], None
            for conn, _, raw in reader.messages(connections=conns):
                batch.append(raw)
                if len(batch) == BATCH:
                    yield self._decode(reader, conn, batch, ros1)
                    batch = []
            if batch:
                yield self._decode(reader, conn, batch, ros1)
        finally:
            reader.close()

    def _decode(self, reader, conn, raws, ros1):
        got = None
        if len({len(r) for r in raws}) == 1:
            got = _values_from_batch(raws, ros1)
        if got is None:
            got = _values_from_messages(reader, conn, raws)
        sec, nsec, v = got
        no_rate, no_acc = v[:, 16] == -1.0, v[:, 28] == -1.0
        self.dropped['no angular velocity (covariance[0] = -1)'] += int(no_rate.sum())
        self.dropped['no acceleration (covariance[0] = -1)'] += int((no_acc & ~no_rate).sum())
        keep = ~(no_rate | no_acc)
        x = np.concatenate((v[keep, 13:16], v[keep, 25:28]), axis=1)
        return sec[keep] + 1e-9 * nsec[keep], x

    def _csv_columns(self, header):
        names = [h.strip().strip('"\'').strip().lower() for h in header.split(',')]
        cols = []
        for key, options in _CSV_NAMES.items():
            hit = [i for i, n in enumerate(names) if n in options]
            if not hit:
                raise InputError(f'{self.path}: the header row has no {key!r} column (one of '
                                 f'{", ".join(options)}); it reads {header.strip()!r}')
            cols.append(hit[0])
        return cols, len(names)

    def _csv_chunks(self):
        with open(self.path, 'rb') as f:
            header = f.readline().decode('utf-8-sig', 'replace')   # a BOM is not a name
            cols, ncols = self._csv_columns(header)
            self._cols = cols
            line = 2
            rest = b''
            while True:
                block = f.read(CSV_BLOCK)
                data = rest + block
                if not block:
                    rest = b''
                else:
                    cut = data.rfind(b'\n') + 1
                    data, rest = data[:cut], data[cut:]
                if data.strip():
                    values, n_lines = self._parse_block(data, ncols, line)
                    line += n_lines
                    if len(values):
                        yield values[:, 0], values[:, 1:]
                if not block:
                    break

    def _parse_block(self, data, ncols, first_line):
        data = data.replace(b'\r', b'')
        n_lines = data.count(b'\n') + (0 if data.endswith(b'\n') else 1)
        try:
            with warnings.catch_warnings():
                warnings.simplefilter('error')
                flat = np.fromstring(data.replace(b'\n', b',').decode('ascii'),
                                     dtype=float, sep=',')
            if flat.size == n_lines * ncols:
                return flat.reshape(n_lines, ncols)[:, self._cols], n_lines
        except (ValueError, UnicodeDecodeError, DeprecationWarning):
            pass
        rows = []             # slow path: row by row, only the columns used
        need = max(self._cols) + 1
        for k, text in enumerate(data.split(b'\n')):
            if not text.strip():
                continue
            fields = text.split(b',')
            try:
                row = [float(fields[c]) for c in self._cols] if len(fields) >= need else None
            except ValueError:
                row = None
            if row is None:
                self.dropped['CSV row that does not parse'] += 1
                if self.first_bad_line is None:
                    self.first_bad_line = first_line + k
                continue
            rows.append(row)
        return np.array(rows).reshape(-1, len(self._cols)), n_lines
