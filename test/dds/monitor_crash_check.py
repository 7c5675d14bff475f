"""
Run the real integrity monitor over DDS with an error injected into its fix test.

Runs inside a private network namespace (see test_callback_errors.py); prints a JSON
summary.  The session's ``check_fix`` raises `math domain error` (a ValueError) for the
first fix; the monitor must stay up, report ERROR with the reason, recover (a new session)
and screen the fixes after it.  The fixes are stamped on the node's clock, no odometry
(each waits ``input.prediction_wait``, then is tested alone).
"""

import json
import time

from gnss_ins_fusion.drivers.scenario_bag import diag_level
from gnss_ins_fusion.msgs import sim_fill
from gnss_ins_fusion.ros.integrity_node import make_node
import numpy as np
import rclpy
from spin_wait import connect, executor, spin_for, spin_while

N_FIXES = 10


def main():
    from diagnostic_msgs.msg import DiagnosticArray
    from sensor_msgs.msg import NavSatFix
    rclpy.init(args=['--ros-args', '-p', 'input.use_observations:=false',
                     '-p', 'input.prediction_wait:=0.05', '-p', 'output.diagnostics_rate:=20.0'])
    node = make_node()
    feeder = rclpy.create_node('feeder')
    pub_fix = feeder.create_publisher(NavSatFix, 'gnss/fix', 10)
    screened, diags = [], []
    feeder.create_subscription(NavSatFix, 'gnss/fix_screened', screened.append, 100)

    def on_diag(m):
        s = m.status[0]
        values = {kv.key: kv.value for kv in s.values}
        diags.append((diag_level(s.level), s.message,
                      values.get('callback_errors')))
    feeder.create_subscription(DiagnosticArray, '/diagnostics', on_diag, 100)
    ex = executor(node, feeder)
    connect(ex, [pub_fix], feeder, ['gnss/fix_screened'])
    own, left = node.session.check_fix, [1]

    def check_fix(meas):
        if left[0]:
            left[0] -= 1
            raise ValueError('math domain error')
        return own(meas)
    node.session.check_fix = check_fix
    first_session = node.session
    for k in range(N_FIXES):
        pub_fix.publish(sim_fill.fill_navsatfix(
            NavSatFix(), time.time(), np.radians(45.0), np.radians(7.0), 300.0,
            np.eye(3), 'gnss_link'))
        n = len(screened)
        spin_while(ex, lambda: len(screened) == n and node.callback_errors.total <= k, 2.0,
                   0.01)
    spin_for(ex, 0.3, 0.02)
    errors = [d for d in diags if d[2] is not None]
    print('RESULT ' + json.dumps({
        'callback_errors': dict(node.callback_errors.counts),
        'first_error_report': list(errors[0]) if errors else None,
        'last_report': list(diags[-1]) if diags else None,
        'screened': len(screened), 'new_session': node.session is not first_session,
        'fix_in': node.inputs['fix']}))
    node.destroy_node()
    feeder.destroy_node()
    rclpy.shutdown()


if __name__ == '__main__':
    main()
