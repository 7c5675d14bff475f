"""
Both nodes over DDS: run-time parameter changes, undecodable and repeated fixes.

Runs inside a private network namespace (see test_node_inputs.py); prints a JSON summary.
A client calls each node's set_parameters service (what ``ros2 param set`` calls) with a
value start-up would refuse and with a good one; a feeder publishes three serialized junk
messages on ``gnss/fix`` and one fix three times (the same stamp), and a NavSatFix
publisher on ``imu/data`` (the IMU's topic: a mistyped publisher, named by the node).
"""

import json

from gnss_ins_fusion.msgs import sim_fill
from gnss_ins_fusion.ros.fusion_node import make_node
from gnss_ins_fusion.ros.integrity_node import make_node as make_monitor
import numpy as np
import rclpy
from rclpy.parameter import Parameter
from rclpy.parameter_client import AsyncParameterClient
from spin_wait import connect, executor, spin_while

T0 = 1000.0          # [s] the fixes' stamp


def set_remotely(ex, client, node_name, params):
    """Call ``node_name``'s set_parameters service: [(successful, reason), ...]."""
    spin_while(ex, lambda: not client.services_are_ready(), 5.0, 0.05)
    future = client.set_parameters(params)
    spin_while(ex, lambda: not future.done(), 5.0, 0.05)
    if not future.done():
        return None
    return [(r.successful, r.reason) for r in future.result().results]


def main():
    from sensor_msgs.msg import NavSatFix
    rclpy.init(args=['--ros-args', '-p', 'imu.grade:=industrial'])
    node, monitor = make_node(), make_monitor()
    feeder = rclpy.create_node('feeder')
    pub_fix = feeder.create_publisher(NavSatFix, 'gnss/fix', 10)
    ex = executor(node, monitor, feeder)
    connect(ex, [pub_fix], feeder, [])
    spin_while(ex, lambda: pub_fix.get_subscription_count() < 2, 5.0, 0.05)
    out = {'set': {}}
    for name, target in (('fusion_node', node), ('integrity_monitor', monitor)):
        client = AsyncParameterClient(feeder, name)
        out['set'][name] = {
            'bogus': set_remotely(ex, client, name,
                                  [Parameter('output.diagnostics_rate', value=0.0)]),
            'good': set_remotely(ex, client, name,
                                 [Parameter('output.diagnostics_rate', value=2.0)]),
            'use_sim_time': set_remotely(ex, client, name,
                                         [Parameter('use_sim_time', value=True)]),
            'after': [target.get_parameter('output.diagnostics_rate').value,
                      target.get_parameter('use_sim_time').value]}
    client = AsyncParameterClient(feeder, 'fusion_node')
    out['set']['fusion_node']['grade'] = set_remotely(
        ex, client, 'fusion_node', [Parameter('imu.grade', value='bogus')])
    out['set']['fusion_node']['after'].append(node.get_parameter('imu.grade').value)
    for k in range(3):
        pub_fix.publish(bytes(range(k, 256)))         # serialized junk
    fix = sim_fill.fill_navsatfix(NavSatFix(), T0, np.radians(45.0), np.radians(7.0), 200.0,
                                  np.eye(3), 'gnss_link')
    for _ in range(3):
        pub_fix.publish(fix)

    def rejected():
        return sum(node.guard.rejected.values()), sum(monitor.guard.rejected.values())
    spin_while(ex, lambda: rejected() != (5, 5), 5.0, 0.02)
    out['rejected'] = {'fusion_node': dict(node.guard.rejected),
                       'integrity_monitor': dict(monitor.guard.rejected)}
    out['inputs'] = {'fusion_node': dict(node.inputs), 'integrity_monitor': dict(monitor.inputs)}
    # a publisher of NavSatFix on the IMU's topic, from a participant of its own (DDS refuses
    # a second type for a topic within one): found by the node's graph look (2 s)
    other = rclpy.Context()
    rclpy.init(context=other)
    stray = rclpy.create_node('stray_driver', context=other)
    stray.create_publisher(NavSatFix, 'imu/data', 10)
    spin_while(ex, lambda: not node.mistyped, 10.0, 0.05)
    out['mistyped'] = node.mistyped
    out['status'] = node.node_status(0, 'navigating')
    out['callback_errors'] = node.callback_errors.total + monitor.callback_errors.total
    print('RESULT ' + json.dumps(out), flush=True)
    for n in (node, monitor, feeder, stray):
        n.destroy_node()
    rclpy.shutdown(context=other)
    rclpy.shutdown()


if __name__ == '__main__':
    main()
