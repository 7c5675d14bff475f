"""
The nodes' console entry points: a Ctrl-C or SIGTERM during the imports is not lost.

``fusion_node`` and ``integrity_monitor`` (setup.py) start here, in a module that imports
almost nothing: `ros_main.hold_signals` turns SIGINT and SIGTERM into a flag before the
seconds of imports (numpy, scipy, rclpy), which is read before rclpy starts
(`ros_main.spin`); a start-up so interrupted ends with 0, as a Ctrl-C later does.  Without
it, a Ctrl-C in the first seconds was lost: the node came up and ran on.
"""

import sys

from gnss_ins_fusion.ros import ros_main


def fusion_node():
    """Run `fusion_node.main` (the console script ``fusion_node``)."""
    ros_main.hold_signals()
    from gnss_ins_fusion.ros import fusion_node as node
    return node.main()


def integrity_monitor():
    """Run `integrity_node.main` (the console script ``integrity_monitor``)."""
    ros_main.hold_signals()
    from gnss_ins_fusion.ros import integrity_node as node
    return node.main()


if __name__ == '__main__':
    sys.exit({'fusion_node': fusion_node,
              'integrity_monitor': integrity_monitor}[sys.argv.pop(1)]())
