"""rosbag2 export: round trip through rosbags' Reader, frames, units, stamps."""

import math

from gnss_ins_fusion.core.nav import earth, frames, units
from gnss_ins_fusion.core.nav.imu_grades import preset
from gnss_ins_fusion.drivers.sim_bag import write_bag
from gnss_ins_fusion.sim.gnss_sim import GnssConfig, simulate_gnss
from gnss_ins_fusion.sim.imu_sim import simulate_imu
from gnss_ins_fusion.sim.scenarios import car_drive
from gnss_ins_fusion.sim.trajectory import generate_truth, Segment
import numpy as np
import pytest
from rosbags.rosbag2 import Reader
from rosbags.typesys import get_typestore, Stores


OFFSET = 1000.0


@pytest.fixture(scope='module')
def sim():
    segs = [Segment('cruise', 2.0), Segment('accelerate', 3.0, speed=8.0),
            Segment('cruise', 1.0)]
    truth = generate_truth(segs, 'car', rate=100.0, heading0=0.0)     # drives north
    spec = preset('industrial')
    imu = simulate_imu(truth, spec, seed=1)
    gnss = simulate_gnss(truth, GnssConfig(rate=5.0, sigma_h=1.0, sigma_v=2.0, latency=0.05),
                         seed=1)
    return truth, imu, gnss, spec


def _read(path):
    ts = get_typestore(Stores.ROS2_JAZZY)
    out = {}
    with Reader(path) as reader:
        for conn, log_ns, raw in reader.messages():
            out.setdefault(conn.topic, []).append((log_ns, ts.deserialize_cdr(raw, conn.msgtype)))
    return out


def _stamp(msg):
    return msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9


@pytest.mark.parametrize('storage', ['sqlite3', 'mcap'])
def test_bag_round_trip(tmp_path, sim, storage):
    truth, imu, gnss, spec = sim
    path = tmp_path / f'bag_{storage}'
    counts = write_bag(path, truth, imu, gnss, storage=storage, time_offset=OFFSET,
                       odom_rate=20.0)
    msgs = _read(path)
    assert counts == {k: len(v) for k, v in msgs.items()}
    assert len(msgs['/imu/data']) == 601
    assert len(msgs['/gnss/fix']) == len(msgs['/gnss/vel']) == 31
    assert len(msgs['/ground_truth/odometry']) == 121

    # IMU: FLU, REP-145 gravity reaction, covariances from the spec.
    imu_msgs = [m for _, m in msgs['/imu/data']]
    m0 = imu_msgs[0]
    assert m0.header.frame_id == 'imu_link' and _stamp(m0) == pytest.approx(OFFSET)
    assert m0.orientation_covariance[0] == -1.0
    acc_z = np.array([m.linear_acceleration.z for m in imu_msgs[:150]])
    assert acc_z.mean() == pytest.approx(9.806, abs=0.03)
    gz = np.array([m.angular_velocity.z for m in imu_msgs])
    np.testing.assert_allclose(gz, -imu.gyro[:, 2], atol=1e-15)       # FRD z = -FLU z
    sg = units.arw_to_si(spec.arw) * 10.0                             # sqrt(100 Hz)
    assert m0.angular_velocity_covariance[0] == pytest.approx(sg ** 2)
    assert m0.angular_velocity_covariance[1] == 0.0
    assert m0.linear_acceleration_covariance[8] == pytest.approx(
        (units.vrw_to_si(spec.vrw) * 10.0) ** 2)
    # Driving north and accelerating: FLU x forward positive.
    assert imu_msgs[350].linear_acceleration.x > 1.0

    # NavSatFix: degrees, ENU covariance, stamp = measurement, log time = arrival.
    log_ns, fix = msgs['/gnss/fix'][10]
    assert fix.header.frame_id == 'gnss_link'
    assert fix.latitude == pytest.approx(math.degrees(gnss.lat[10]), abs=1e-12)
    assert fix.longitude == pytest.approx(math.degrees(gnss.lon[10]), abs=1e-12)
    assert 44.99 < fix.latitude < 45.01 and 6.99 < fix.longitude < 7.01
    assert fix.altitude == pytest.approx(gnss.h[10])
    assert fix.position_covariance_type == fix.COVARIANCE_TYPE_KNOWN
    np.testing.assert_allclose(fix.position_covariance, np.diag([1.0, 1.0, 4.0]).ravel())
    assert _stamp(fix) == pytest.approx(OFFSET + gnss.t[10], abs=1e-9)
    assert log_ns == round((OFFSET + gnss.arrival_t[10]) * 1e9)

    # Velocity: ENU.  Driving north -> y.
    _, vel = msgs['/gnss/vel'][28]
    assert vel.twist.twist.linear.y == pytest.approx(gnss.vel_ned[28, 0])
    assert vel.twist.twist.linear.x == pytest.approx(gnss.vel_ned[28, 1])
    assert vel.twist.twist.linear.z == pytest.approx(-gnss.vel_ned[28, 2])
    assert vel.twist.covariance.shape == (36,)
    assert vel.twist.covariance[0] == pytest.approx(0.1 ** 2)

    # Ground truth odometry: map ENU about the first truth point, body-FLU twist.
    odo = [m for _, m in msgs['/ground_truth/odometry']]
    assert odo[0].header.frame_id == 'map' and odo[0].child_frame_id == 'base_link'
    p0 = odo[0].pose.pose.position
    assert abs(p0.x) < 1e-9 and abs(p0.y) < 1e-9 and abs(p0.z) < 1e-9
    last = odo[-1]
    ned = earth.lla_to_ned(truth.lat[-1], truth.lon[-1], truth.h[-1],
                           truth.lat[0], truth.lon[0], truth.h[0])
    assert last.pose.pose.position.y == pytest.approx(ned[0], abs=1e-6)
    assert last.pose.pose.position.y > 10.0
    assert last.twist.twist.linear.x == pytest.approx(8.0, abs=1e-9)
    assert abs(last.twist.twist.linear.y) < 1e-9
    # Heading north in ENU/FLU is yaw = +90 deg about z: q = (cos 45, 0, 0, sin 45).
    q = last.pose.pose.orientation
    np.testing.assert_allclose([q.w, q.x, q.y, q.z], [math.sqrt(0.5), 0, 0, math.sqrt(0.5)],
                               atol=1e-12)
    # Log times are in order per topic and stamps follow the sim time.
    for topic in msgs:
        times = [t for t, _ in msgs[topic]]
        assert times == sorted(times)


def test_bag_without_gnss_every_sample(tmp_path, sim):
    truth, imu, _, _ = sim
    counts = write_bag(tmp_path / 'b', truth, imu, None, odom_rate=None,
                       datum=(truth.lat[0], truth.lon[0], truth.h[0] - 10.0))
    assert counts == {'/imu/data': 601, '/ground_truth/odometry': 601, '/ground_truth/fix': 601}
    odo = _read(tmp_path / 'b')['/ground_truth/odometry']
    assert odo[0][1].pose.pose.position.z == pytest.approx(10.0, abs=1e-6)


def test_ground_truth_odometry_matches_the_frame_conversions(tmp_path):
    # The bag's Odometry comes from msgs.odometry (the node's conversion); checked here
    # against the array conversions of core.nav (ECEF difference, matrix quaternion) on a
    # drive with turns, stops and a climb.
    truth = car_drive(duration=120.0, rate=50.0, heading=2.5)
    imu = simulate_imu(truth, preset('industrial'), seed=1)
    datum = (truth.lat[0], truth.lon[0], truth.h[0] - 3.0)
    write_bag(tmp_path / 'b', truth, imu, None, odom_rate=None, datum=datum)
    odo = [m for _, m in _read(tmp_path / 'b')['/ground_truth/odometry']]
    assert len(odo) == len(truth.t)
    pos = np.array([[m.pose.pose.position.x, m.pose.pose.position.y, m.pose.pose.position.z]
                    for m in odo])
    np.testing.assert_allclose(pos, earth.lla_to_enu(truth.lat, truth.lon, truth.h, *datum),
                               rtol=0, atol=1e-8)
    for k in range(0, len(odo), 97):
        o = odo[k].pose.pose.orientation
        q_ref = frames.quat_nb_to_enu_flu(truth.quat_nb[k])
        assert abs(np.dot([o.w, o.x, o.y, o.z], q_ref)) == pytest.approx(1.0, abs=1e-12)
        assert o.w >= 0.0
        mat_nb = truth.mat_nb[k]
        v_flu = frames.frd_to_flu(mat_nb.T @ truth.vel_ned[k])
        w_flu = frames.frd_to_flu(truth.omega_ib_b[k]
                                  - mat_nb.T @ earth.earth_rate_ned(truth.lat[k]))
        lin, ang = odo[k].twist.twist.linear, odo[k].twist.twist.angular
        np.testing.assert_allclose([lin.x, lin.y, lin.z], v_flu, atol=1e-12)
        np.testing.assert_allclose([ang.x, ang.y, ang.z], w_flu, atol=1e-15)
        assert not odo[k].pose.covariance.any() and not odo[k].twist.covariance.any()
    assert np.ptp(pos[:, 2]) > 1.0 and np.ptp(pos[:, 0]) > 50.0
