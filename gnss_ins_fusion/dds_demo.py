"""The demo through the real `fusion_node` over DDS (issue 3 groundwork).

    python -m gnss_ins_fusion.dds_demo [--duration 300] [--rate 100]

A simulated drive with one GNSS outage and one GNSS step fault is published as Imu and
NavSatFix messages; the fusion node (in the same process, talking over DDS) processes them;
its NavSatFix and Odometry outputs are recorded and evaluated against the truth, for all
epochs and for the epochs outside the outage.
"""

import argparse
import sys
import time

import numpy as np


def run(duration=300.0, rate=100.0, seed=0):
    """Run the demo; returns (metrics_all, metrics_outside_outage, counters, elapsed)."""
    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.qos import qos_profile_sensor_data
    from nav_msgs.msg import Odometry
    from sensor_msgs.msg import Imu, NavSatFix
    from gnss_ins_fusion import conversions as cv
    from gnss_ins_fusion.core import evaluation
    from gnss_ins_fusion.core.imu_grades import preset
    from gnss_ins_fusion.fusion_node import make_node
    from gnss_ins_fusion.sim import GnssConfig, car_drive, simulate_gnss, simulate_imu

    truth = car_drive(duration=duration, rate=rate)
    imu = simulate_imu(truth, preset('industrial'), seed=seed)
    outage = (0.5 * duration, 0.5 * duration + 60.0)
    fault = (0.3 * duration, 0.3 * duration + 5.0, (40.0, 0.0, 0.0))
    gnss = simulate_gnss(truth, GnssConfig(rate=1.0, sigma_h=1.5, sigma_v=3.0,
                                           outages=(outage,), steps=(fault,)),
                         seed=seed + 1000)
    rclpy.init(args=['--ros-args', '-p', 'states.scale_factors:=true',
                     '-p', 'nhc.enable:=true', '-p', 'output.publish_rate:=10.0'])
    node = make_node()
    feeder = rclpy.create_node('demo_feeder')
    pub_imu = feeder.create_publisher(Imu, 'imu/data', qos_profile_sensor_data)
    pub_fix = feeder.create_publisher(NavSatFix, 'gnss/fix', 10)
    fixes, odoms = [], []
    feeder.create_subscription(NavSatFix, 'fix', fixes.append, 1000)
    feeder.create_subscription(Odometry, 'odometry', odoms.append, 1000)
    ex = SingleThreadedExecutor()
    ex.add_node(node)
    ex.add_node(feeder)
    t0 = time.perf_counter()
    deadline = time.monotonic() + 10.0
    while time.monotonic() < deadline and (pub_imu.get_subscription_count() == 0
                                           or feeder.count_publishers('fix') == 0):
        ex.spin_once(timeout_sec=0.05)
    j = 0
    for k in range(len(imu.t)):
        while j < len(gnss.t) and gnss.arrival_t[j] <= imu.t[k]:
            f = cv.fill_navsatfix(NavSatFix(), gnss.t[j], gnss.lat[j], gnss.lon[j],
                                  gnss.h[j], gnss.pos_cov_ned[j], 'gnss_link')
            pub_fix.publish(f)
            j += 1
        m = cv.fill_imu(Imu(), imu.t[k], imu.gyro[k], imu.accel[k])
        pub_imu.publish(m)
        # pace the publisher by the node: best-effort QoS drops what overflows its queue
        wait_until = time.monotonic() + 0.2
        while node.inputs.get('imu', 0) < k + 1 and time.monotonic() < wait_until:
            ex.spin_once(timeout_sec=0.002)
    end = time.monotonic() + 1.0
    while time.monotonic() < end:
        ex.spin_once(timeout_sec=0.01)
    counters = dict(node.engine.counters)
    node.destroy_node()
    feeder.destroy_node()
    rclpy.try_shutdown()
    elapsed = time.perf_counter() - t0
    n = min(len(fixes), len(odoms))
    est = evaluation.Trajectory(
        t=np.array([cv.stamp_to_sec(f.header.stamp) for f in fixes[:n]]),
        lat=np.radians([f.latitude for f in fixes[:n]]),
        lon=np.radians([f.longitude for f in fixes[:n]]),
        h=np.array([f.altitude for f in fixes[:n]]),
        vel_ned=np.array([_vel_ned(o) for o in odoms[:n]]),
        quat_nb=np.array([_quat_nb(o) for o in odoms[:n]]))
    tr = evaluation.Trajectory.of(truth)
    t_start = float(est.t[0]) + 60.0 if n else None
    m_all = evaluation.evaluate(est, tr, outages=(outage,), t_start=t_start)
    keep = (est.t < outage[0]) | (est.t > outage[1] + 30.0)
    m_out = evaluation.evaluate(est.select(keep), tr, t_start=t_start)
    return m_all, m_out, counters, elapsed, len(imu.t)


def _quat_nb(odom):
    from gnss_ins_fusion.core import frames
    q = odom.pose.pose.orientation
    return frames.quat_enu_flu_to_nb([q.w, q.x, q.y, q.z])


def _vel_ned(odom):
    from gnss_ins_fusion.core import frames
    from gnss_ins_fusion.core.attitude import quat_to_mat
    v = odom.twist.twist.linear
    return quat_to_mat(_quat_nb(odom)) @ frames.flu_to_frd(np.array([v.x, v.y, v.z]))


def main(argv=None):
    from gnss_ins_fusion.core import evaluation
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument('--duration', type=float, default=300.0)
    ap.add_argument('--rate', type=float, default=100.0)
    a = ap.parse_args(argv)
    m_all, m_out, counters, elapsed, n_imu = run(a.duration, a.rate)
    print(f'{n_imu} IMU messages through fusion_node over DDS in {elapsed:.1f} s')
    print(f'engine counters: {counters}')
    print('--- all epochs (GNSS outage included)')
    print(evaluation.format_table(m_all))
    print('--- outside the outage')
    print(evaluation.format_table(m_out))
    return 0


if __name__ == '__main__':
    sys.exit(main())
