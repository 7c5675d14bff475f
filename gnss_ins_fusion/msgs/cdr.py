"""
Direct CDR codecs for the replay's hot topics, from and to the bytes a ROS 2 bag stores.

They decode sensor_msgs/Imu and encode nav_msgs/Odometry and sensor_msgs/NavSatFix.

Why: at 200 Hz, building message objects and walking them field by field costs several
times what the filter costs.  These codecs read and write the fixed layouts directly with
`struct` and are checked byte for byte against rosbags' serializer (test_cdr.py).  Anything
else (big-endian data, other types) goes through rosbags as before.

Layout: XCDR1 as ROS 2 stores it [OMG DDS-XTypes 1.3, sec. 7.4.3.5 (CDR encoding)]: a 4-byte
encapsulation header (0x00 0x01 = little-endian CDR), then each primitive aligned to its own
size (8 at most) counted from the end of that header; a string is a uint32 length (NUL
included) then its bytes; fixed-size arrays carry no length.
"""

import struct

_CDR_LE = b'\x00\x01'
_STAMP = struct.Struct('<iI')
_U32 = struct.Struct('<I')
_ODOM_VALUES = struct.Struct('<85d')
_IMU_VALUES = struct.Struct('<37d')     # orientation 4, its cov 9, gyro 3, cov 9, accel 3, cov 9


def _align(offset, n):
    return (offset + n - 1) // n * n


def _string(buf, text):
    """Append a CDR string at the 4-aligned end of ``buf`` (offsets after the header)."""
    data = text.encode() + b'\x00'
    buf += b'\x00' * (_align(len(buf), 4) - len(buf))
    buf += _U32.pack(len(data)) + data


def decode_imu(raw):
    """
    Decode a little-endian CDR sensor_msgs/Imu into (sec, nanosec, values), or None.

    The values are the 37 doubles (orientation x, y, z, w; its covariance; angular velocity
    x, y, z; covariance; linear acceleration x, y, z; covariance); None when ``raw`` is not
    one.
    """
    if len(raw) < 16 or raw[:2] != _CDR_LE:
        return None
    sec, nsec = _STAMP.unpack_from(raw, 4)
    n = _U32.unpack_from(raw, 12)[0]
    start = 4 + _align(12 + n, 8)
    if len(raw) < start + _IMU_VALUES.size:
        return None
    return sec, nsec, _IMU_VALUES.unpack_from(raw, start)


def header_frame_id(raw):
    """
    Return the UTF-8 bytes of the header frame_id of a little-endian CDR message, or None.

    The message starts with a std_msgs/Header (Imu, NavSatFix, Odometry ...); None when
    ``raw`` is not one.
    """
    if len(raw) < 16 or raw[:2] != _CDR_LE:
        return None
    n = _U32.unpack_from(raw, 12)[0]
    if n == 0 or len(raw) < 16 + n:
        return None
    return bytes(raw[16:15 + n])


def _after_string(raw, offset):
    """Offset (from the buffer start) just past the CDR string at ``offset``."""
    n = _U32.unpack_from(raw, _align(offset - 4, 4) + 4)[0]
    return _align(offset - 4, 4) + 4 + 4 + n


def decode_navsatfix(raw):
    """
    Decode a little-endian CDR sensor_msgs/NavSatFix, or return None when ``raw`` is not one.

    The result is (sec, nanosec, status, latitude, longitude, altitude) [deg, deg, m].
    """
    if len(raw) < 16 or raw[:2] != _CDR_LE:
        return None
    sec, nsec = _STAMP.unpack_from(raw, 4)
    end = _after_string(raw, 12)                 # status int8, uint16 service, 3 doubles
    start = 4 + _align(_align(end - 4 + 1, 2) + 2, 8)
    if len(raw) < start + 24:
        return None
    status = struct.unpack_from('<b', raw, end)[0]
    return (sec, nsec, status, *struct.unpack_from('<3d', raw, start))


def decode_odometry(raw):
    """
    Decode a little-endian CDR nav_msgs/Odometry, or return None when ``raw`` is not one.

    The result is (sec, nanosec, frame_id, the 85 values after the frame ids: pose, its
    covariance, twist, its covariance, as `odometry.ODOM_VALUES`).
    """
    if len(raw) < 16 or raw[:2] != _CDR_LE:
        return None
    sec, nsec = _STAMP.unpack_from(raw, 4)
    try:
        after_frame = _after_string(raw, 12)
        end = _after_string(raw, after_frame)             # frame_id, then child_frame_id
    except struct.error:                                  # truncated
        return None
    start = 4 + _align(end - 4, 8)
    if len(raw) < start + 85 * 8:
        return None
    n = _U32.unpack_from(raw, 12)[0]
    frame_id = bytes(raw[16:16 + max(n - 1, 0)]).decode('utf-8', 'replace')
    return sec, nsec, frame_id, _ODOM_VALUES.unpack_from(raw, start)


def decode_odometry_pose_twist(raw):
    """
    Decode the pose and twist of a little-endian CDR nav_msgs/Odometry, or return None.

    The result is (sec, nanosec, orientation (x, y, z, w), twist linear (x, y, z)); None
    when ``raw`` is not one.
    """
    got = decode_odometry(raw)
    if got is None:
        return None
    v = got[3]
    return got[0], got[1], v[3:7], v[43:46]


class OdometryEncoder:
    """
    nav_msgs/Odometry CDR bytes for fixed frame ids.

    Header stamp, then 85 doubles (pose position 3, orientation x, y, z, w, covariance 36,
    twist linear 3, angular 3, covariance 36).
    """

    def __init__(self, frame_id, child_frame_id):
        buf = bytearray()
        buf += b'\x00' * 8                       # stamp
        _string(buf, frame_id)
        _string(buf, child_frame_id)
        buf += b'\x00' * (_align(len(buf), 8) - len(buf))
        self._offset = 4 + len(buf)
        self._buf = bytearray(_CDR_LE + b'\x00\x00') + buf + bytearray(85 * 8)
        self._values = struct.Struct('<85d')

    def encode_many(self, sec, nanosec, values):
        """
        Many messages at once.

        ``sec``, ``nanosec`` (N,) and ``values`` (N, 85) in the order above; returns a list of N
        bytes objects.
        """
        import numpy as np
        n = len(sec)
        rows = np.empty((n, len(self._buf)), dtype=np.uint8)
        rows[:] = np.frombuffer(bytes(self._buf), dtype=np.uint8)
        stamp = np.empty(n, dtype=[('sec', '<i4'), ('nanosec', '<u4')])
        stamp['sec'], stamp['nanosec'] = sec, nanosec
        rows[:, 4:12] = stamp.view(np.uint8).reshape(n, 8)
        rows[:, self._offset:self._offset + 680] = np.ascontiguousarray(
            values, dtype='<f8').view(np.uint8).reshape(n, 680)
        return [r.tobytes() for r in rows]

    def encode_values(self, sec, nanosec, values):
        """One message from its 85 values in the order above."""
        buf = self._buf
        _STAMP.pack_into(buf, 4, sec, nanosec)
        self._values.pack_into(buf, self._offset, *values)
        return bytes(buf)

    def encode(self, sec, nanosec, position, quat_xyzw, pose_cov, lin, ang, twist_cov):
        """``pose_cov``/``twist_cov``: 36 values each, row-major."""
        buf = self._buf
        _STAMP.pack_into(buf, 4, sec, nanosec)
        self._values.pack_into(buf, self._offset, *position, *quat_xyzw, *pose_cov, *lin, *ang,
                               *twist_cov)
        return bytes(buf)


class NavSatFixEncoder:
    """sensor_msgs/NavSatFix CDR bytes for a fixed frame id and service."""

    def __init__(self, frame_id, service=1):
        buf = bytearray()
        buf += b'\x00' * 8
        _string(buf, frame_id)
        self._status = 4 + len(buf)              # int8 status, then uint16 service
        buf += b'\x00'
        buf += b'\x00' * (_align(len(buf), 2) - len(buf)) + struct.pack('<H', service)
        buf += b'\x00' * (_align(len(buf), 8) - len(buf))
        self._offset = 4 + len(buf)              # lat, lon, alt, covariance 9; then uint8
        self._buf = bytearray(_CDR_LE + b'\x00\x00') + buf + bytearray(12 * 8 + 1)
        self._values = struct.Struct('<12dB')

    def encode(self, sec, nanosec, status, lat_deg, lon_deg, alt, cov_enu, cov_type):
        """``cov_enu``: 9 values [m^2], row-major."""
        buf = self._buf
        _STAMP.pack_into(buf, 4, sec, nanosec)
        struct.pack_into('<b', buf, self._status, status)
        self._values.pack_into(buf, self._offset, lat_deg, lon_deg, alt, *cov_enu, cov_type)
        return bytes(buf)
