"""
Run the real fusion node over DDS with an error injected into one of its callbacks.

Runs inside a private network namespace (see test_callback_errors.py); prints a JSON
summary.

    python crash_check.py WHERE

WHERE: ``fix`` (the engine's add_measurement raises `math domain error`, a ValueError, for
three fixes from `T_CRASH`), ``imu`` (its add_imu raises numpy's LinAlgError for one
sample), ``diag`` (the /diagnostics report raises once, a timer's callback).  The injected
methods replace the engine's own on the instance, past its `state_guard`: what a bug in
the node or the engine would raise.  The vehicle stands (the drive's first 15 s), the
heading given: the node aligns in a second, and again after the recovery's reset.  The
publisher is paced by the node (it waits until the node has taken each Imu message).
"""

import json
import sys

from gnss_ins_fusion.core.nav.imu_grades import preset
from gnss_ins_fusion.drivers.scenario_bag import diag_level
from gnss_ins_fusion.msgs import sim_fill
from gnss_ins_fusion.ros.fusion_node import make_node
from gnss_ins_fusion.sim import car_drive, GnssConfig, simulate_gnss, simulate_imu
import numpy as np
import rclpy
from rclpy.qos import qos_profile_sensor_data
from spin_wait import connect, executor, spin_for, spin_while

T0 = 1000.0          # [s] stamp of the drive's start
T_CRASH = 4.0        # [s] drive time of the injected error
DURATION = 10.0      # [s] standing still
RATE = 100.0         # [Hz] IMU


def inject(node, where, drive_t):
    """Make the node's engine (or its report) raise at `T_CRASH` (module docstring)."""
    eng = node.engine
    if where == 'fix':
        own, left = eng.add_measurement, [3]

        def add_measurement(meas):
            if drive_t[0] >= T_CRASH and left[0] and meas.kind == 'gnss_pos':
                left[0] -= 1
                raise ValueError('math domain error')
            return own(meas)
        eng.add_measurement = add_measurement
    elif where == 'imu':
        own_imu, left_imu = eng.add_imu, [1]

        def add_imu(t, w, f, _stationary=None):
            if drive_t[0] >= T_CRASH and left_imu[0]:
                left_imu[0] -= 1
                raise np.linalg.LinAlgError('injected: Singular matrix')
            return own_imu(t, w, f, _stationary)
        eng.add_imu = add_imu
    else:
        own_report, left_report = node._report, [1]

        def report(*args, **kwargs):
            if drive_t[0] >= T_CRASH and left_report[0]:
                left_report[0] -= 1
                raise RuntimeError('injected into the report')
            return own_report(*args, **kwargs)
        node._report = report


def main():
    from diagnostic_msgs.msg import DiagnosticArray
    from nav_msgs.msg import Odometry
    from sensor_msgs.msg import Imu, NavSatFix
    where = sys.argv[1]
    rclpy.init(args=['--ros-args', '-p', 'imu.grade:=industrial', '-p',
                     'output.diagnostics_rate:=20.0', '-p', 'output.publish_rate:=20.0',
                     '-p', 'init.heading_deg:=0.0', '-p', 'init.static_duration:=0.5'])
    truth = car_drive(duration=DURATION, rate=RATE)
    imu = simulate_imu(truth, preset('industrial'), seed=1)
    gnss = simulate_gnss(truth, GnssConfig(rate=5.0), seed=2)
    node = make_node()
    feeder = rclpy.create_node('feeder')
    pub_imu = feeder.create_publisher(Imu, 'imu/data', qos_profile_sensor_data)
    pub_fix = feeder.create_publisher(NavSatFix, 'gnss/fix', 10)
    odom, diags = [], []
    drive_t = [0.0]
    feeder.create_subscription(Odometry, 'gnss_ins/odometry',
                               lambda m: odom.append(drive_t[0]), 1000)

    def on_diag(m):
        s = m.status[0]
        values = {kv.key: kv.value for kv in s.values}
        diags.append((drive_t[0], diag_level(s.level),
                      s.message, values.get('callback_errors'),
                      values.get('last_callback_error')))
    feeder.create_subscription(DiagnosticArray, '/diagnostics', on_diag, 100)
    ex = executor(node, feeder)
    connect(ex, [pub_imu], feeder, ['gnss_ins/odometry'])
    inject(node, where, drive_t)
    j = sent = 0
    waited = False
    for k in range(len(imu.t)):
        t = float(imu.t[k])
        while j < len(gnss.t) and gnss.t[j] <= t:
            tj = float(gnss.t[j])
            pub_fix.publish(sim_fill.fill_navsatfix(
                NavSatFix(), T0 + tj, gnss.lat[j], gnss.lon[j], gnss.h[j],
                gnss.pos_cov_ned[j], 'gnss_link'))
            j += 1
        drive_t[0] = t
        pub_imu.publish(sim_fill.fill_imu(Imu(), T0 + t, imu.gyro[k], imu.accel[k]))
        sent += 1
        spin_while(ex, lambda: node.inputs.get('imu', 0) < sent, 0.2, 0.005)
        ex.spin_once(timeout_sec=0.0)
        if node.callback_errors.total and not waited:
            # faster than real time: hold on until a /diagnostics has reported the error
            waited = True
            n0 = len(diags)
            spin_while(ex, lambda: len(diags) == n0, 2.0, 0.01)
    spin_for(ex, 0.5, 0.02)
    errors = [d for d in diags if d[3] is not None]
    out = {
        'where': where, 'imu_sent': sent, 'imu_in': node.inputs.get('imu', 0),
        'counters': dict(node.engine.counters), 'status': node.engine.status.name,
        'callback_errors': dict(node.callback_errors.counts),
        'first_error_report': list(errors[0]) if errors else None,
        'levels_after_error': [d[1] for d in errors],
        'last_report': list(diags[-1]) if diags else None,
        'odom_after_crash': sum(1 for td in odom if td > T_CRASH + 2.0),
        'last_event': node.engine.last_event,
    }
    print('RESULT ' + json.dumps(out))
    node.destroy_node()
    feeder.destroy_node()
    rclpy.shutdown()


if __name__ == '__main__':
    main()
