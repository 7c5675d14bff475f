"""
Two fusion nodes of one name on one graph: each warns and says so on /diagnostics.

Runs inside a private network namespace (see test_fusion_node.py); prints a JSON summary.
The second node is renamed after the check: the twin warning must end with it.
"""

import json

from gnss_ins_fusion.ros.fusion_node import make_node
from gnss_ins_fusion.ros.guarded_node import TWIN, TWIN_CHECK
import rclpy
from spin_wait import executor, spin_while


def main():
    rclpy.init(args=['--ros-args', '-p', 'output.diagnostics_rate:=5.0'])
    first, second = make_node(), make_node()
    other = make_node('fusion_node_b')
    ex = executor(first, second, other)
    spin_while(ex, lambda: not (first.twin and second.twin), 6 * TWIN_CHECK, 0.05)
    status = [n.node_status(0, 'navigating') for n in (first, second, other)]
    out = {'twins': [first.twin, second.twin, other.twin], 'status': status,
           'names': [first.diag_name, other.diag_name], 'reason': TWIN}
    ex.remove_node(second)
    second.destroy_node()
    spin_while(ex, lambda: first.twin, 6 * TWIN_CHECK, 0.05)
    out['after'] = first.twin
    print('RESULT ' + json.dumps(out), flush=True)
    for n in (first, other):
        ex.remove_node(n)
        n.destroy_node()
    rclpy.shutdown()


if __name__ == '__main__':
    main()
