"""
The one way our console scripts run ROS 2 nodes: init, create, spin, and clean exits.

A bad parameter or parameter file is one line on stderr and exit code 2, never a stack
trace; only at start-up (the nodes' callbacks catch their own errors, `guarded_node`).
Ctrl-C and an external shutdown end with 0, also during the start-up's imports
(`hold_signals`, from the console entry points in `entry`).
"""

import gc
import signal
import sys

_HOLD = {'on': False, 'held': []}   # `hold_signals`: active, the signals received


def hold_signals():
    """Until `spin` starts rclpy, SIGINT and SIGTERM are kept as a flag (the imports)."""
    def held(signum, frame):
        _HOLD['held'].append(signum)
    _HOLD['on'] = True
    for s in (signal.SIGINT, signal.SIGTERM):
        signal.signal(s, held)


def _release_signals():
    """Return whether a signal was held; the default handlers from now on."""
    if _HOLD['on']:
        _HOLD['on'] = False
        signal.signal(signal.SIGINT, signal.default_int_handler)
        signal.signal(signal.SIGTERM, signal.SIG_DFL)
    return bool(_HOLD['held'])


def spin(name, make_nodes, args=None, tune_gc=False):
    """
    Initialise rclpy with ``args``, create the nodes and spin them; return the exit code.

    The nodes are the ones ``make_nodes()`` returns, in one executor.  ``tune_gc``: move
    what exists after start-up out of the cyclic collector's reach and collect the young
    generation less often, so that a collection does not stall the IMU callback for
    milliseconds (latency).
    """
    import rclpy
    import rclpy.exceptions
    from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor

    from gnss_ins_fusion.ros.node_common import ParameterError
    if _release_signals():                         # Ctrl-C while importing: do not start
        return 0
    try:
        rclpy.init(args=args)
    except KeyboardInterrupt:
        return 0
    except Exception as exc:                      # e.g. an unreadable --params-file
        print(f'{name}: error: {exc}', file=sys.stderr)
        return 2
    nodes = []
    try:
        # the executor first: a Ctrl-C during its construction (right after a node's "up"
        # line, as a test or an operator sends it) left a half-built executor whose __del__
        # printed a traceback at exit
        executor = SingleThreadedExecutor()
        try:
            nodes = list(make_nodes())
        except (ParameterError, ValueError, rclpy.exceptions.ParameterException) as exc:
            # only at start-up: an error inside a callback is the node's to catch, count and
            # recover from (`guarded_node`; a ValueError there, numpy's LinAlgError or a
            # `math domain error`, once ended the node as a 'parameter error')
            print(f'{name}: parameter error: {exc}', file=sys.stderr)
            return 2
        for node in nodes:
            executor.add_node(node)
        if tune_gc:
            gc.freeze()
            gc.set_threshold(20000, 20, 20)
        executor.spin()
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except Exception:
        # a Ctrl-C whose signal handler shut the context down while the executor was
        # building its wait set raises rclpy's RCLError 'the given context is not valid'
        # (seen in loaded full test runs, a traceback at exit): a shutdown, not a fault
        if rclpy.ok():
            raise
    finally:
        # a KeyboardInterrupt can still arrive here, after the executor stopped for the same
        # Ctrl-C (seen once on a loaded machine, as a traceback at exit): end cleanly
        try:
            for node in nodes:
                node.destroy_node()
            rclpy.try_shutdown()
        except KeyboardInterrupt:
            rclpy.try_shutdown()
    return 0
