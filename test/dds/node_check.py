"""
Run the real fusion node over DDS, fed by a publisher node with simulated Imu and NavSatFix.

Runs inside a private network namespace (see test_fusion_node.py); prints a JSON summary.
"""

import json
import math
import sys

from gnss_ins_fusion.core.nav import frames
from gnss_ins_fusion.core.nav.imu_grades import preset
from gnss_ins_fusion.msgs import sim_fill, stamps
from gnss_ins_fusion.ros.fusion_node import make_node
from gnss_ins_fusion.sim import GnssConfig, simulate_gnss, simulate_imu, static
import numpy as np
import rclpy
from rclpy.qos import qos_profile_sensor_data
from spin_wait import connect, executor, spin_for, spin_while


def main():
    from nav_msgs.msg import Odometry
    from sensor_msgs.msg import Imu, NavSatFix
    args = sys.argv[1:]
    orientation = '--orientation' in args        # Imu messages carry the true attitude
    args = [a for a in args if a != '--orientation']
    rclpy.init(args=['--ros-args', *args])
    truth = static(duration=8.0, rate=100.0, heading=math.radians(30.0))
    imu = simulate_imu(truth, preset('industrial'), seed=1)
    gnss = simulate_gnss(truth, GnssConfig(rate=5.0, sigma_h=0.5, sigma_v=1.0), seed=2)
    node = make_node()
    feeder = rclpy.create_node('feeder')
    imu_topic = 'remapped/imu' if any('imu/data:=' in a for a in args) else 'imu/data'
    pub_imu = feeder.create_publisher(Imu, imu_topic, qos_profile_sensor_data)
    pub_fix = feeder.create_publisher(NavSatFix, 'gnss/fix', 10)
    from diagnostic_msgs.msg import DiagnosticArray
    got, diag = [], {}
    feeder.create_subscription(Odometry, 'gnss_ins/odometry', got.append, 100)
    rates = []

    def on_diag(m):
        diag.update({kv.key: kv.value for kv in m.status[0].values})
        if 'rate_imu_hz' in diag:
            rates.append(float(diag['rate_imu_hz']))
    feeder.create_subscription(DiagnosticArray, '/diagnostics', on_diag, 10)
    ex = executor(node, feeder)
    connect(ex, [pub_imu], node, ['gnss_ins/odometry'])
    j = 0
    for k in range(len(imu.t)):
        while j < len(gnss.t) and gnss.t[j] <= imu.t[k]:
            f = sim_fill.fill_navsatfix(NavSatFix(), 1000.0 + gnss.t[j], gnss.lat[j],
                                        gnss.lon[j], gnss.h[j], gnss.pos_cov_ned[j],
                                        'gnss_link')
            pub_fix.publish(f)
            j += 1
        m = sim_fill.fill_imu(Imu(), 1000.0 + imu.t[k], imu.gyro[k], imu.accel[k])
        if orientation:
            w, x, y, z = frames.quat_nb_to_enu_flu(truth.quat_nb[k])
            o = m.orientation
            o.w, o.x, o.y, o.z = float(w), float(x), float(y), float(z)
            m.orientation_covariance = [1e-3, 0.0, 0.0, 0.0, 1e-3, 0.0, 0.0, 0.0, 1e-3]
        pub_imu.publish(m)
        # pace the publisher by the node (best-effort QoS drops what overflows its queue)
        spin_while(ex, lambda: node.inputs.get('imu', 0) < k + 1, 0.2, 0.005)
    spin_for(ex, 2.0, 0.02)
    last = got[-1] if got else None
    out = {'received': len(got), 'imu_sent': len(imu.t), 'counters': dict(node.engine.counters),
           'diag': diag, 'max_rate_imu_hz': max(rates, default=0.0)}
    if last is not None:
        p = last.pose.pose.position
        q = last.pose.pose.orientation
        out.update(frame_id=last.header.frame_id, child_frame_id=last.child_frame_id,
                   position=[p.x, p.y, p.z], quat=[q.w, q.x, q.y, q.z],
                   pose_cov_diag=list(np.diag(np.array(last.pose.covariance).reshape(6, 6))),
                   stamp=stamps.stamp_to_sec(last.header.stamp))
    print('RESULT ' + json.dumps(out))
    node.destroy_node()
    feeder.destroy_node()
    rclpy.shutdown()


if __name__ == '__main__':
    main()
