"""The direct CDR codecs equal rosbags' serializer byte for byte, and decode what it wrote."""

from gnss_ins_fusion.msgs import cdr
import numpy as np
import pytest
from rosbags.typesys import get_typestore, Stores

TS = get_typestore(Stores.ROS2_JAZZY)
T = TS.types


def _header(sec, nsec, frame):
    return T['std_msgs/msg/Header'](stamp=T['builtin_interfaces/msg/Time'](sec=sec, nanosec=nsec),
                                    frame_id=frame)


def _v3(v):
    return T['geometry_msgs/msg/Vector3'](x=v[0], y=v[1], z=v[2])


@pytest.mark.parametrize('frame,child', [('map', 'base_link'), ('', 'b'), ('odom_x', ''),
                                         ('a' * 13, 'c' * 6)])
def test_odometry_encoder_matches_rosbags(frame, child):
    rng = np.random.default_rng(len(frame) + 7 * len(child))
    pos, q, lin, ang = rng.normal(size=3), rng.normal(size=4), rng.normal(size=3), rng.normal(
        size=3)
    pc, tc = rng.normal(size=36), rng.normal(size=36)
    msg = T['nav_msgs/msg/Odometry'](
        header=_header(1234, 567890, frame), child_frame_id=child,
        pose=T['geometry_msgs/msg/PoseWithCovariance'](
            pose=T['geometry_msgs/msg/Pose'](
                position=T['geometry_msgs/msg/Point'](x=pos[0], y=pos[1], z=pos[2]),
                orientation=T['geometry_msgs/msg/Quaternion'](x=q[0], y=q[1], z=q[2], w=q[3])),
            covariance=pc),
        twist=T['geometry_msgs/msg/TwistWithCovariance'](
            twist=T['geometry_msgs/msg/Twist'](linear=_v3(lin), angular=_v3(ang)),
            covariance=tc))
    ref = bytes(TS.serialize_cdr(msg, 'nav_msgs/msg/Odometry'))
    enc = cdr.OdometryEncoder(frame, child)
    got = enc.encode(1234, 567890, pos, q, pc, lin, ang, tc)
    assert got == ref
    # reusable: a second message from the same encoder is right too
    assert enc.encode(1234, 567890, pos, q, pc, lin, ang, tc) == ref


@pytest.mark.parametrize('frame', ['gnss_link', '', 'abc'])
def test_navsatfix_encoder_matches_rosbags(frame):
    cov = np.arange(9.0) * 0.5
    st = T['sensor_msgs/msg/NavSatStatus']
    msg = T['sensor_msgs/msg/NavSatFix'](header=_header(5, 6, frame),
                                         status=st(status=-1, service=1), latitude=45.5,
                                         longitude=-7.25, altitude=123.0,
                                         position_covariance=cov, position_covariance_type=3)
    ref = bytes(TS.serialize_cdr(msg, 'sensor_msgs/msg/NavSatFix'))
    got = cdr.NavSatFixEncoder(frame, service=1).encode(5, 6, -1, 45.5, -7.25, 123.0, cov, 3)
    assert got == ref


@pytest.mark.parametrize('frame', ['imu_link', '', 'x' * 11])
def test_imu_decoder_reads_what_rosbags_writes(frame):
    rng = np.random.default_rng(3)
    vals = rng.normal(size=37)
    q = T['geometry_msgs/msg/Quaternion'](x=vals[0], y=vals[1], z=vals[2], w=vals[3])
    msg = T['sensor_msgs/msg/Imu'](header=_header(99, 123, frame), orientation=q,
                                   orientation_covariance=vals[4:13],
                                   angular_velocity=_v3(vals[13:16]),
                                   angular_velocity_covariance=vals[16:25],
                                   linear_acceleration=_v3(vals[25:28]),
                                   linear_acceleration_covariance=vals[28:37])
    raw = TS.serialize_cdr(msg, 'sensor_msgs/msg/Imu')
    sec, nsec, got = cdr.decode_imu(raw)
    assert (sec, nsec) == (99, 123)
    np.testing.assert_array_equal(got, vals)
    assert cdr.decode_imu(raw[:40]) is None                 # truncated
    assert cdr.decode_imu(b'\x01\x00' + bytes(raw[2:])) is None   # big-endian: not ours


@pytest.mark.parametrize('frame,child', [('map', 'base_link'), ('', ''), ('abcde', 'x')])
def test_truth_decoders_read_what_rosbags_writes(frame, child):
    enc = cdr.OdometryEncoder(frame, child)
    pc, tc = np.zeros(36), np.zeros(36)
    raw = enc.encode(7, 8, (1.0, 2.0, 3.0), (0.1, 0.2, 0.3, 0.9), pc, (4.0, 5.0, 6.0),
                     (7.0, 8.0, 9.0), tc)
    msg = TS.deserialize_cdr(raw, 'nav_msgs/msg/Odometry')
    assert msg.child_frame_id == child and msg.twist.twist.linear.y == 5.0
    assert cdr.decode_odometry_pose_twist(raw) == (7, 8, (0.1, 0.2, 0.3, 0.9), (4.0, 5.0, 6.0))
    fix = cdr.NavSatFixEncoder(frame).encode(3, 4, -1, 45.0, 7.0, 100.0, np.zeros(9), 0)
    assert cdr.decode_navsatfix(fix) == (3, 4, -1, 45.0, 7.0, 100.0)
    assert cdr.decode_navsatfix(fix[:20]) is None
