"""
Write a static IMU recording (`sim.static_imu.StaticImu`) as a ROS 2 bag or a CSV file.

It is streamed chunk by chunk (10 h at 400 Hz in bounded memory).

Bag: /imu/data sensor_msgs/Imu, frame ``imu_link``, body FLU (REP-103; the simulator's FRD
converted by `core.frames`), header stamp = log time = ``time_offset`` + t, no orientation
(orientation_covariance[0] = -1), rate and acceleration covariances the spec's white-noise
variances.  The CDR bytes are built with numpy from one template (the layout of
`cdr.decode_imu`; test_allan_tool.py checks them against rosbags' serializer).
CSV: ``t,gx,gy,gz,ax,ay,az`` [s, rad/s, m/s^2], body FLU, t = time_offset + t.
"""

from pathlib import Path
import struct

from gnss_ins_fusion.core.nav import frames
from gnss_ins_fusion.drivers.sim_bag import DEFAULT_TIME_OFFSET, TOPIC_IMU
from gnss_ins_fusion.sim.imu_errors import noise_sigmas
from gnss_ins_fusion.sim.static_imu import StaticImu
import numpy as np

FRAME = b'imu_link\x00'
# encapsulation, stamp (8), frame_id length (4) + bytes, padding to 8 after the header
_PREFIX = 4 + 8 + 4 + len(FRAME)
_DOUBLES_AT = 4 + (_PREFIX - 4 + 7) // 8 * 8
_SIZE = _DOUBLES_AT + 37 * 8


def _template(spec, dt):
    sg, sa = noise_sigmas(spec, dt)
    row = np.zeros(_SIZE, np.uint8)
    row[:4] = (0, 1, 0, 0)
    row[12:16] = np.frombuffer(struct.pack('<I', len(FRAME)), np.uint8)
    row[16:16 + len(FRAME)] = np.frombuffer(FRAME, np.uint8)
    values = np.zeros(37)
    values[3] = 1.0                                   # orientation w (unused)
    values[4] = -1.0                                  # no orientation
    values[16:25] = (np.eye(3) * sg ** 2).ravel()
    values[28:37] = (np.eye(3) * sa ** 2).ravel()
    row[_DOUBLES_AT:] = np.frombuffer(values.tobytes(), np.uint8)
    return row


def encode_chunk(template, stamp_ns, gyro_flu, accel_flu):
    """(n, _SIZE) uint8: one CDR sensor_msgs/Imu per row."""
    n = len(stamp_ns)
    buf = np.tile(template, (n, 1))
    buf[:, 4:8] = (stamp_ns // 1_000_000_000).astype('<i4').view(np.uint8).reshape(n, 4)
    buf[:, 8:12] = (stamp_ns % 1_000_000_000).astype('<u4').view(np.uint8).reshape(n, 4)
    at = _DOUBLES_AT
    buf[:, at + 13 * 8:at + 16 * 8] = np.ascontiguousarray(gyro_flu, '<f8').view(
        np.uint8).reshape(n, 24)
    buf[:, at + 25 * 8:at + 28 * 8] = np.ascontiguousarray(accel_flu, '<f8').view(
        np.uint8).reshape(n, 24)
    return buf


def write_static(path, spec, duration, rate, seed=0, bias_model='flicker', fmt=None,
                 time_offset=DEFAULT_TIME_OFFSET, storage='sqlite3', **static_kwargs):
    """
    Write ``duration`` [s] at ``rate`` [Hz] to ``path``; return the number of samples.

    ``path`` is a bag directory, or CSV when ``fmt='csv'`` or the name ends in .csv.
    """
    path = Path(path)
    fmt = fmt or ('csv' if path.suffix.lower() == '.csv' else 'bag')
    sim = StaticImu(spec, rate, seed=seed, bias_model=bias_model, **static_kwargs)
    if fmt == 'csv':
        if path.exists():
            raise FileExistsError(f'{path} exists')
        n = 0
        with open(path, 'w') as f:
            f.write('t,gx,gy,gz,ax,ay,az\n')
            for t, gyro, accel in sim.chunks(duration):
                rows = np.column_stack((time_offset + t, frames.frd_to_flu(gyro),
                                        frames.frd_to_flu(accel)))
                np.savetxt(f, rows, delimiter=',', fmt=['%.6f'] + ['%.9e'] * 6)
                n += len(t)
        return n
    from rosbags.rosbag2 import StoragePlugin, Writer
    from rosbags.typesys import Stores, get_typestore
    ts = get_typestore(Stores.ROS2_JAZZY)
    plugin = {'sqlite3': StoragePlugin.SQLITE3, 'mcap': StoragePlugin.MCAP}[storage]
    template = _template(spec, sim.dt)
    n = 0
    with Writer(path, version=9, storage_plugin=plugin) as writer:
        conn = writer.add_connection(TOPIC_IMU, 'sensor_msgs/msg/Imu', typestore=ts)
        for t, gyro, accel in sim.chunks(duration):
            ns = np.round((time_offset + t) * 1e9).astype(np.int64)
            buf = encode_chunk(template, ns, frames.frd_to_flu(gyro), frames.frd_to_flu(accel))
            for k in range(len(ns)):
                writer.write(conn, int(ns[k]), buf[k].tobytes())
            n += len(ns)
    return n
