"""Message <-> core conversions, on rosbags message objects (the same field names as rclpy)."""

import math

from gnss_ins_fusion.core.nav import earth
from gnss_ins_fusion.core.nav.attitude import euler_to_quat, quat_to_euler
from gnss_ins_fusion.core.nav.state import NavState, StateIndex
from gnss_ins_fusion.msgs import gnss_in, imu_in, odometry, stamps, wheel_in
import numpy as np
import pytest
from rosbags.typesys import get_typestore, Stores

TS = get_typestore(Stores.ROS2_JAZZY)
T = TS.types


def _header(t, frame='imu_link'):
    sec, nsec = stamps.sec_to_stamp(t)
    return T['std_msgs/msg/Header'](stamp=T['builtin_interfaces/msg/Time'](sec=sec, nanosec=nsec),
                                    frame_id=frame)


def _v3(x, y, z):
    return T['geometry_msgs/msg/Vector3'](x=x, y=y, z=z)


def _imu(t, w, f, quat=(1.0, 0.0, 0.0, 0.0), ocov0=-1.0):
    q = T['geometry_msgs/msg/Quaternion'](w=quat[0], x=quat[1], y=quat[2], z=quat[3])
    ocov = np.zeros(9)
    ocov[0] = ocov0
    if ocov0 != -1.0:
        ocov[:] = np.diag([1e-4, 1e-4, 4e-4]).ravel()
    return T['sensor_msgs/msg/Imu'](header=_header(t), orientation=q, orientation_covariance=ocov,
                                    angular_velocity=_v3(*w),
                                    angular_velocity_covariance=np.zeros(9),
                                    linear_acceleration=_v3(*f),
                                    linear_acceleration_covariance=np.zeros(9))


def _fix(t, lat, lon, alt, cov=None, cov_type=2, status=0):
    st = T['sensor_msgs/msg/NavSatStatus'](status=status, service=1)
    c = np.zeros(9) if cov is None else np.asarray(cov, float).ravel()
    return T['sensor_msgs/msg/NavSatFix'](header=_header(t, 'gnss_link'), status=st,
                                          latitude=lat, longitude=lon, altitude=alt,
                                          position_covariance=c,
                                          position_covariance_type=cov_type)


def test_stamps_round_trip():
    for t in (0.0, 1.5, 1700000000.123456789, 2.9999999999):
        sec, nsec = stamps.sec_to_stamp(t)
        assert 0 <= nsec < 1_000_000_000
        assert sec + nsec * 1e-9 == pytest.approx(t, abs=1e-9)


def test_imu_flu_to_frd_and_mounting():
    # a level IMU at rest reads +g on z (REP-145); FRD has it on -z
    (t, w, f), why = imu_in.imu_sample(_imu(10.25, (0.1, 0.2, 0.3), (0.0, 0.0, 9.8)))
    assert why == '' and t == pytest.approx(10.25)
    np.testing.assert_allclose(f, [0.0, 0.0, -9.8])
    np.testing.assert_allclose(w, [0.1, -0.2, -0.3])
    # an IMU mounted with its y axis up (as on the Husky): gravity reaction on +y
    mount = np.array([[1.0, 0, 0], [0, 0, -1.0], [0, 1.0, 0]])   # FLU <- IMU
    (_, _, f2), _ = imu_in.imu_sample(_imu(0.0, (0, 0, 0), (0.0, 9.8, 0.0)), mount)
    np.testing.assert_allclose(f2, [0.0, 0.0, -9.8], atol=1e-12)
    assert imu_in.imu_sample(_imu(0.0, (math.nan, 0, 0), (0, 0, 9.8)))[0] is None


def test_imu_orientation_enu_to_ned():
    # ROS: facing east has yaw 0 in ENU; the core's heading (from north, clockwise) is 90 deg
    assert imu_in.imu_orientation(_imu(0, (0, 0, 0), (0, 0, 9.8)))[0] is None
    (q_nb, cov), why = imu_in.imu_orientation(_imu(0, (0, 0, 0), (0, 0, 9.8), ocov0=0.0))
    assert why == ''
    np.testing.assert_allclose(np.degrees(quat_to_euler(q_nb)), [0.0, 0.0, 90.0], atol=1e-9)
    # facing north in ENU = yaw +90 deg about Up -> heading 0
    q = euler_to_quat(0.0, 0.0, math.radians(90.0))     # used here as ENU yaw +90
    (q_nb, _), _ = imu_in.imu_orientation(_imu(0, (0, 0, 0), (0, 0, 9.8), tuple(q), ocov0=0.0))
    assert abs(np.degrees(quat_to_euler(q_nb))[2]) < 1e-9
    np.testing.assert_allclose(np.diag(cov), [1e-4, 1e-4, 4e-4])


def test_navsatfix_rules():
    cov = np.diag([1.0, 4.0, 9.0])                                   # E, N, U
    m, why = gnss_in.navsatfix_measurement(_fix(5.0, 45.0, 7.0, 300.0, cov))
    assert why == '' and m.lat == pytest.approx(math.radians(45.0))
    np.testing.assert_allclose(np.diag(m.cov_ned), [4.0, 1.0, 9.0])  # N, E, D
    assert gnss_in.navsatfix_measurement(_fix(5.0, 45.0, 7.0, 300.0, cov, status=-1)) == (
        None, 'status NO_FIX')
    assert gnss_in.navsatfix_measurement(_fix(5.0, math.nan, 7.0, 300.0, cov))[0] is None
    assert (gnss_in.navsatfix_measurement(_fix(5.0, 95.0, 7.0, 300.0, cov))[1]
            == 'fix off the Earth')
    bad = np.diag([1.0, -4.0, 9.0])
    assert gnss_in.navsatfix_measurement(_fix(5.0, 45.0, 7.0, 300.0, bad))[0] is None
    m, why = gnss_in.navsatfix_measurement(_fix(5.0, 45.0, 7.0, 300.0, None, cov_type=0),
                                           default_sigma=(3.0, 6.0))
    assert why.startswith('unknown covariance')
    np.testing.assert_allclose(np.diag(m.cov_ned), [9.0, 9.0, 36.0])


def _odometry_msg(t, frame, child, lin=(0, 0, 0), ang=(0, 0, 0), twist_cov=np.zeros(36)):
    return T['nav_msgs/msg/Odometry'](
        header=_header(t, frame), child_frame_id=child,
        pose=T['geometry_msgs/msg/PoseWithCovariance'](
            pose=T['geometry_msgs/msg/Pose'](
                position=T['geometry_msgs/msg/Point'](x=0.0, y=0.0, z=0.0),
                orientation=T['geometry_msgs/msg/Quaternion'](w=1.0, x=0.0, y=0.0, z=0.0)),
            covariance=np.zeros(36)),
        twist=T['geometry_msgs/msg/TwistWithCovariance'](
            twist=T['geometry_msgs/msg/Twist'](linear=_v3(*lin), angular=_v3(*ang)),
            covariance=np.asarray(twist_cov, dtype=float)))


def _odometry(nav, P, idx, datum):
    """Return the node's per-sample odometry values as named arrays (odometry.ODOM_VALUES)."""
    v = np.array(odometry.OdometryValues(idx, datum).values(
        (nav.lat, nav.lon, nav.h, *nav.vel_ned, *nav.quat_nb), nav.omega_ib_b, P))
    o = {k: v[sl] for k, sl in odometry.ODOM_VALUES.items()}
    o['pose_cov'], o['twist_cov'] = o['pose_cov'].reshape(6, 6), o['twist_cov'].reshape(6, 6)
    x, y, z, w = o['quat_enu_flu_xyzw']
    o['quat_enu_flu'] = np.array([w, x, y, z])
    return v, o


def test_odometry_values_frames_and_covariance():
    idx = StateIndex.build()
    lat0, lon0, h0 = math.radians(45.0), math.radians(7.0), 300.0
    r_m, _ = earth.radii(lat0)
    # 10 m north of the datum, heading east, moving east at 5 m/s
    nav = NavState(t=1.0, lat=lat0 + 10.0 / (r_m + h0), lon=lon0, h=h0,
                   vel_ned=np.array([0.0, 5.0, 0.0]),
                   quat_nb=euler_to_quat(0.0, 0.0, math.radians(90.0)),
                   omega_ib_b=np.array([0.0, 0.0, 0.1]))       # turning right (FRD z down)
    P = np.diag(np.arange(1.0, idx.dim + 1.0))
    values, o = _odometry(nav, P, idx, (lat0, lon0, h0))
    # (the tangent plane drops below the ellipsoid by d^2 / 2R = 7.9e-6 m at 10 m)
    np.testing.assert_allclose(o['position_enu'], [0.0, 10.0, -100.0 / (2 * r_m)], atol=1e-7)
    # facing east is ROS yaw 0; the body moves forward at 5 m/s; a right turn is -z in FLU
    np.testing.assert_allclose(o['twist_linear'], [5.0, 0.0, 0.0], atol=1e-9)
    np.testing.assert_allclose(o['twist_angular'], [0.0, 0.0, -0.1], atol=1e-12)
    # position variance N=1, E=2, D=3 -> ENU diag (2, 1, 3)
    np.testing.assert_allclose(np.diag(o['pose_cov'])[:3], [2.0, 1.0, 3.0])
    # the encoded message, read back by rosbags
    from gnss_ins_fusion.msgs import cdr
    raw = cdr.OdometryEncoder('map', 'base_link').encode_values(
        *stamps.sec_to_stamp(12.5), values)
    msg = TS.deserialize_cdr(raw, 'nav_msgs/msg/Odometry')
    assert msg.header.frame_id == 'map' and msg.child_frame_id == 'base_link'
    assert msg.pose.pose.position.y == pytest.approx(10.0, abs=1e-6)
    assert msg.header.stamp.sec == 12 and msg.header.stamp.nanosec == 500_000_000
    q = msg.pose.pose.orientation
    assert abs(q.w) == pytest.approx(1.0, abs=1e-9)          # ENU yaw 0


def test_odometry_values_equal_the_matrix_formulas_for_any_attitude():
    """The scalar fast path against the frame conversions written as matrices."""
    from gnss_ins_fusion.core.nav import frames
    from gnss_ins_fusion.core.nav.attitude import quat_to_mat
    rng = np.random.default_rng(11)
    idx = StateIndex.build(scale_factors=True)
    datum = (math.radians(-33.0), math.radians(151.0), 40.0)
    m = frames.MAT_NED_ENU.T                                   # v_enu = m v_ned
    for _ in range(20):
        q = rng.normal(size=4)
        q /= np.linalg.norm(q)
        nav = NavState(t=0.0, lat=datum[0] + rng.normal() * 1e-4,
                       lon=datum[1] + rng.normal() * 1e-4, h=datum[2] + rng.normal() * 10,
                       vel_ned=rng.normal(size=3) * 5, quat_nb=q,
                       omega_ib_b=rng.normal(size=3))
        a = rng.normal(size=(idx.dim, idx.dim))
        P = a @ a.T
        _, o = _odometry(nav, P, idx, datum)
        np.testing.assert_allclose(o['position_enu'], earth.lla_to_enu(
            nav.lat, nav.lon, nav.h, *datum), atol=1e-6)
        q_ref = frames.quat_nb_to_enu_flu(nav.quat_nb)
        assert abs(np.dot(q_ref, o['quat_enu_flu'])) == pytest.approx(1.0, abs=1e-12)
        sl = np.r_[np.arange(9)[idx.POS], np.arange(idx.dim)[idx.ATT]]
        big = np.zeros((6, 6))
        big[:3, :3], big[3:, 3:] = m, m
        np.testing.assert_allclose(o['pose_cov'], big @ P[np.ix_(sl, sl)] @ big.T, atol=1e-12)
        c_fn = frames.MAT_FRD_FLU.T @ quat_to_mat(nav.quat_nb).T
        np.testing.assert_allclose(o['twist_linear'], c_fn @ nav.vel_ned, atol=1e-12)
        np.testing.assert_allclose(o['twist_cov'][:3, :3],
                                   c_fn @ P[idx.VEL, idx.VEL] @ c_fn.T, atol=1e-12)
        np.testing.assert_allclose(o['twist_cov'][3:, 3:], frames.MAT_FRD_FLU @
                                   P[idx.BG, idx.BG] @ frames.MAT_FRD_FLU.T, atol=1e-12)
        np.testing.assert_allclose(o['twist_angular'], frames.frd_to_flu(nav.omega_ib_b))


def test_odometry_speed_sigmas_yaw_rate_and_lever_from_the_config():
    from gnss_ins_fusion.core.config import engine_config
    msg = _odometry_msg(3.0, 'odom', 'base_link', (2.0, 0, 0), (0, 0, 0.1),
                        np.diag([1e-4, 1, 1, 1, 1, 4e-2]).ravel())
    # defaults: message sigma 0.01 m/s with 2 % of 2 m/s in quadrature; FLU yaw rate 0.1 is
    # -0.1 about FRD z
    m, why = wheel_in.odometry_speed(msg, engine_config({}))
    assert why == '' and m.sigma_speed == pytest.approx(math.hypot(0.01, 0.04))
    assert m.yaw_rate == pytest.approx(-0.1) and m.sigma_yaw_rate == pytest.approx(0.2)
    cfg = engine_config({'odom.sigma_speed': 0.05, 'odom.sigma_speed_rel': 0.0,
                         'odom.use_yaw_rate': False, 'odom.lever_arm': [0.0, 0.0, 0.3]})
    m, _ = wheel_in.odometry_speed(msg, cfg)
    assert m.sigma_speed == pytest.approx(0.05) and m.yaw_rate is None
    np.testing.assert_allclose(m.lever_arm, [0.0, 0.0, 0.3])


def test_odometry_rows_and_encode_many_equal_the_per_message_path():
    """The replay's batched output gives the same bytes as the node's one-at-a-time path."""
    from gnss_ins_fusion.msgs import cdr
    rng = np.random.default_rng(4)
    idx = StateIndex.build()
    datum = (math.radians(48.0), math.radians(11.0), 500.0)
    Ps = []
    for _ in range(3):
        a = rng.normal(size=(idx.dim, idx.dim))
        Ps.append(a @ a.T)
    rows, navs, p_index = [], [], []
    for k in range(40):
        q = rng.normal(size=4)
        q /= np.linalg.norm(q)
        nav = NavState(t=100.0 + 0.005 * k, lat=datum[0] + rng.normal() * 1e-5,
                       lon=datum[1] + rng.normal() * 1e-5, h=datum[2] + rng.normal(),
                       vel_ned=rng.normal(size=3), quat_nb=q, omega_ib_b=rng.normal(size=3))
        navs.append(nav)
        p_index.append(k % 3)
        rows.append((nav.lat, nav.lon, nav.h, *nav.vel_ned, *nav.quat_nb))
    values = odometry.odometry_rows(rows, [n.omega_ib_b for n in navs], Ps, p_index, idx, datum)
    # the node's scalar path gives the same values
    one = odometry.OdometryValues(idx, datum)
    for row, nav, k, ref in zip(rows, navs, p_index, values):
        np.testing.assert_allclose(one.values(row, nav.omega_ib_b, Ps[k]), ref, rtol=1e-12,
                                   atol=1e-9)
    enc = cdr.OdometryEncoder('map', 'base_link')
    stamp_pairs = [stamps.sec_to_stamp(n.t) for n in navs]
    got = enc.encode_many([s for s, _ in stamp_pairs], [ns for _, ns in stamp_pairs], values)
    for nav, k, data in zip(navs, p_index, got):
        ref = enc.encode_values(*stamps.sec_to_stamp(nav.t), _odometry(nav, Ps[k], idx, datum)[0])
        a = np.frombuffer(data[-680:], dtype='<f8')
        b = np.frombuffer(ref[-680:], dtype='<f8')
        np.testing.assert_allclose(a, b, rtol=1e-12, atol=1e-9)   # ENU position: 1 nm
        assert data[:-680] == ref[:-680]                           # header and frame ids
