"""
The GNSS observation table as a sensor_msgs/PointCloud2.

The table is `gnss_ins_fusion.core.gnss.obs_table` (the schema); the cloud has height 1,
one point per satellite signal, little-endian, dense.
"""

import array

from gnss_ins_fusion.core.aiding.gnss_raw import GnssRaw
from gnss_ins_fusion.core.gnss import obs_table
from gnss_ins_fusion.msgs.stamps import stamp_pair, stamp_to_sec
import numpy as np


def obs_table_pointcloud2_values(table):
    """
    Return the PointCloud2 content of an observation table.

    Returns
    -------
    fields : list of (name, offset [bytes], PointField datatype, count)
    point_step : int   [bytes]
    data : bytes
    width : int   number of points (rows)

    """
    return obs_table.encode(table)


def obs_table_to_pointcloud2(msg, table, stamp_sec, frame_id='gnss_link', point_field=None):
    """
    Write an observation table into the sensor_msgs/PointCloud2 ``msg`` (rclpy or rosbags).

    Parameters
    ----------
    msg : sensor_msgs/PointCloud2
        An rclpy message (``sensor_msgs.msg.PointCloud2()``) or a rosbags one; its fields are
        replaced.
    table : numpy structured array of `obs_table.DTYPE`
        The observation table.
    stamp_sec : float or (int, int)
        Header stamp: the measurement time on the robot's clock [s], or an exact
        (sec, nanosec) pair.
    frame_id : str
        The antenna frame.
    point_field : callable, optional
        The PointField class (keyword arguments name, offset, datatype, count); default
        rclpy's ``sensor_msgs.msg.PointField``.  Pass the typestore's for a rosbags message
        (or use `obs_table_pointcloud2_rosbags`).

    """
    fields, step, data, width = obs_table_pointcloud2_values(table)
    if point_field is None:
        import sensor_msgs.msg
        point_field = sensor_msgs.msg.PointField
    msg.header.stamp.sec, msg.header.stamp.nanosec = stamp_pair(stamp_sec)
    msg.header.frame_id = frame_id
    msg.height, msg.width = 1, width
    msg.fields = [point_field(name=n, offset=o, datatype=d, count=c) for n, o, d, c in fields]
    msg.is_bigendian = False
    msg.point_step, msg.row_step = step, step * width
    if hasattr(msg, 'get_fields_and_field_types'):         # rclpy: uint8[] is array('B')
        msg.data = array.array('B', data)
    else:                                                  # rosbags: a numpy uint8 array
        msg.data = np.frombuffer(bytearray(data), dtype=np.uint8)
    msg.is_dense = True
    return msg


def obs_table_pointcloud2_rosbags(types, table, stamp_sec, frame_id='gnss_link'):
    """
    Make a new rosbags sensor_msgs/PointCloud2 holding the table (`obs_table_to_pointcloud2`).

    ``types`` is a rosbags typestore's ``types`` mapping (e.g. of ``Stores.ROS2_JAZZY``).
    """
    stamp = types['builtin_interfaces/msg/Time'](sec=0, nanosec=0)
    msg = types['sensor_msgs/msg/PointCloud2'](
        header=types['std_msgs/msg/Header'](stamp=stamp, frame_id=frame_id), height=1,
        width=0, fields=[], is_bigendian=False, point_step=0, row_step=0,
        data=np.zeros(0, dtype=np.uint8), is_dense=True)
    return obs_table_to_pointcloud2(msg, table, stamp_sec, frame_id,
                                    types['sensor_msgs/msg/PointField'])


def obs_table_from_pointcloud2(msg):
    """
    sensor_msgs/PointCloud2 (rclpy or rosbags) -> (observation table, '') or (None, why).

    Decoded by `obs_table.decode` (fields found by name; unknown fields ignored, missing
    optional ones NaN).  Refused with a reason: big-endian data, a missing required field, a
    field of the wrong type (a float64 field sent as float32 included: it would lose metres
    of pseudorange), a data size that does not match, a newer schema version.  Zero points
    is a valid empty table.  Rows are not checked (a NaN pseudorange stays for the consumer).
    """
    fields = [(f.name, f.offset, f.datatype, f.count) for f in msg.fields]
    try:
        return obs_table.decode(fields, msg.point_step, msg.data, msg.width, msg.height,
                                msg.is_bigendian), ''
    except ValueError as exc:
        return None, str(exc)


def raw_epoch(msg, nav, cfg):
    """
    Read an observation-table PointCloud2 as a `GnssRaw` epoch: (meas, table, '').

    ``nav``: (ephemerides, ionosphere) for tables without satellite states; ``cfg`` an
    `EngineConfig` (``raw`` settings, ``lever_arm``).  (None, None, why) for a table that
    cannot be read or holds no satellite.
    """
    table, why = obs_table_from_pointcloud2(msg)
    if table is None:
        return None, None, why
    if len(table) == 0:
        return None, None, 'empty table (no satellite)'
    meas = GnssRaw.from_table(stamp_to_sec(msg.header.stamp), table, *nav, settings=cfg.raw,
                              lever_arm=cfg.lever_arm)
    return meas, table, ''
