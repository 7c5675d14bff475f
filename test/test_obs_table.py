"""
The GNSS observation table as sensor_msgs/PointCloud2.

Round trips through the rclpy message and rosbags CDR, decoding of foreign layouts, and the
reasons a table is refused.
"""

import array

from gnss_ins_fusion.core.gnss import obs_table
from gnss_ins_fusion.msgs import obs_cloud
import numpy as np
import pytest
from rosbags.typesys import get_typestore, Stores

msg_mod = pytest.importorskip('sensor_msgs.msg')
serialization = pytest.importorskip('rclpy.serialization')
TS = get_typestore(Stores.ROS2_JAZZY)
PC2 = 'sensor_msgs/msg/PointCloud2'


def _table():
    """Four rows: GPS, Galileo, GLONASS, BeiDou; NaN in optional and required floats."""
    t = obs_table.empty(4)
    t['constellation'] = [ord(c) for c in 'GERC']
    t['svid'] = [5, 11, 7, 23]
    t['band'] = [1, 1, 1, 2]
    t['attribute'] = [ord(c) for c in 'CXCI']
    t['gps_week'] = 2106
    t['gps_tow'] = 425000.4435980
    t['pseudorange'] = [20832141.280, 23824988.575, np.nan, 24123456.789]
    t['pseudorange_rate'] = [61.39, -300.1, 713.2, np.nan]
    t['carrier_phase'] = [38129.73, np.nan, -655438.749, 1.5]
    t['cn0'] = [28.6, 21.8, 35.0, np.nan]
    t['lock_time'][0] = 0.0
    t['sat_x'][0], t['sat_clock_bias'][0], t['iono_delay'][1] = -2600140.39, -179889.356, 4.03
    return t


def _same(a, b):
    assert a.dtype == obs_table.DTYPE and len(a) == len(b)
    for name in obs_table.DTYPE.names:
        np.testing.assert_array_equal(a[name], b[name], err_msg=name)   # NaN == NaN here
    assert a.tobytes() == b.tobytes()


def _rclpy_msg(fields, point_step, data, width, is_bigendian=False):
    m = msg_mod.PointCloud2()
    m.height, m.width, m.point_step, m.row_step = 1, width, point_step, point_step * width
    m.fields = [msg_mod.PointField(name=n, offset=o, datatype=d, count=c)
                for n, o, d, c in fields]
    m.data = array.array('B', data)
    m.is_bigendian, m.is_dense = is_bigendian, True
    return m


def test_round_trip_through_the_rclpy_message():
    t = _table()
    m = obs_cloud.obs_table_to_pointcloud2(msg_mod.PointCloud2(), t, 1590096122.443598, 'antenna')
    assert (m.header.stamp.sec, m.header.frame_id) == (1590096122, 'antenna')
    assert abs(m.header.stamp.nanosec - 443598000) < 1000
    assert (m.height, m.width, m.is_bigendian, m.is_dense) == (1, 4, False, True)
    assert m.point_step == obs_table.DTYPE.itemsize and m.row_step == 4 * m.point_step
    assert [f.name for f in m.fields] == list(obs_table.DTYPE.names)
    back, why = obs_cloud.obs_table_from_pointcloud2(m)
    assert why == ''
    _same(back, t)
    # an exact (sec, nanosec) stamp is kept as given
    m = obs_cloud.obs_table_to_pointcloud2(msg_mod.PointCloud2(), t, (1590096122, 443598000))
    assert (m.header.stamp.sec, m.header.stamp.nanosec) == (1590096122, 443598000)
    assert m.header.frame_id == 'gnss_link'


def test_round_trip_through_rosbags_cdr_and_across_to_rclpy():
    t = _table()
    m = obs_cloud.obs_table_pointcloud2_rosbags(TS.types, t, (1590096122, 443598000))
    raw = TS.serialize_cdr(m, PC2)
    back_msg = TS.deserialize_cdr(raw, PC2)
    assert back_msg.header.stamp.nanosec == 443598000 and back_msg.width == 4
    back, why = obs_cloud.obs_table_from_pointcloud2(back_msg)
    assert why == ''
    _same(back, t)
    # the same CDR bytes read by rclpy, and rclpy's bytes read by rosbags
    r = serialization.deserialize_message(bytes(raw), msg_mod.PointCloud2)
    _same(obs_cloud.obs_table_from_pointcloud2(r)[0], t)
    r_raw = serialization.serialize_message(obs_cloud.obs_table_to_pointcloud2(
        msg_mod.PointCloud2(), t, (1590096122, 443598000)))
    _same(obs_cloud.obs_table_from_pointcloud2(TS.deserialize_cdr(r_raw, PC2))[0], t)


def test_extra_and_reordered_fields_decode():
    t = _table()
    names = list(reversed(obs_table.DTYPE.names))
    layout = np.dtype([('vendor_flags', '<u4')] + [(n, obs_table.DTYPE[n]) for n in names]
                      + [('multipath', '<f4'), ('pad', 'u1')])
    foreign = np.zeros(len(t), dtype=layout)
    for n in names:
        foreign[n] = t[n]
    foreign['vendor_flags'], foreign['multipath'] = 0xDEADBEEF, 1.5
    fields, step = obs_table.pointcloud_fields(layout)
    back, why = obs_cloud.obs_table_from_pointcloud2(
        _rclpy_msg(fields, step, foreign.tobytes(), len(t)))
    assert why == ''
    _same(back, t)


def test_missing_optional_fields_are_nan():
    t = _table()
    fields, step, data, width = obs_cloud.obs_table_pointcloud2_values(t)
    keep = [f for f in fields if not f[0].startswith('sat_') and f[0] != 'cn0']
    back, why = obs_cloud.obs_table_from_pointcloud2(_rclpy_msg(keep, step, data, width))
    assert why == ''
    assert np.isnan(back['sat_x']).all() and np.isnan(back['cn0']).all()
    np.testing.assert_array_equal(back['pseudorange'], t['pseudorange'])


def _refused(fields, step, data, width, **kw):
    back, why = obs_cloud.obs_table_from_pointcloud2(_rclpy_msg(fields, step, data, width, **kw))
    assert back is None and why.startswith('observation table: ')
    return why


def test_malformed_tables_are_refused_with_a_reason():
    t = _table()
    fields, step, data, width = obs_cloud.obs_table_pointcloud2_values(t)
    why = _refused([f for f in fields if f[0] != 'pseudorange'], step, data, width)
    assert 'missing' in why and 'pseudorange' in why
    f32 = [(n, o, 7 if n == 'gps_tow' else d, c) for n, o, d, c in fields]
    why = _refused(f32, step, data, width)
    assert 'gps_tow' in why and 'float32' in why
    assert 'data bytes' in _refused(fields, step, data[:-1], width)
    assert 'data bytes' in _refused(fields, step, data, width + 1)
    assert 'big-endian' in _refused(fields, step, data, width, is_bigendian=True)
    v2 = t.copy()
    v2['schema_version'][2] = 2
    assert 'schema version 2' in _refused(fields, step, v2.tobytes(), width)
    text = [(n, o, 8 if n == 'svid' else d, c) for n, o, d, c in fields]  # integer as float
    assert 'svid' in _refused(text, step, data, width)


def test_zero_points_is_an_empty_table():
    m = obs_cloud.obs_table_to_pointcloud2(msg_mod.PointCloud2(), obs_table.empty(0), 10.0)
    assert m.width == 0 and m.row_step == 0 and len(m.data) == 0
    back, why = obs_cloud.obs_table_from_pointcloud2(m)
    assert why == '' and len(back) == 0 and back.dtype == obs_table.DTYPE
    raw = TS.serialize_cdr(
        obs_cloud.obs_table_pointcloud2_rosbags(TS.types, obs_table.empty(0), 1.0), PC2)
    back, why = obs_cloud.obs_table_from_pointcloud2(TS.deserialize_cdr(raw, PC2))
    assert why == '' and len(back) == 0
