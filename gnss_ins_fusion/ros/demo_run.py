"""
The demo's DDS run: a simulated bag played into the real fusion node, its outputs recorded.

The node runs in this process but is reached over DDS; the player is paced by the node (the
IMU topic is best-effort, so the player waits for the node instead of outrunning its queue).
"""

import json
import signal
import sys
import time

from gnss_ins_fusion.ros.fusion_node import FusionNode
from gnss_ins_fusion.ros.play import play
from gnss_ins_fusion.ros.record import BagRecorder
import rclpy
from rclpy.executors import SingleThreadedExecutor
from rclpy.signals import SignalHandlerOptions

INPUTS = ('/imu/data', '/gnss/fix', '/gnss/vel')
OUTPUTS = {'/gnss_ins/odometry': 'nav_msgs/msg/Odometry',
           '/gnss_ins/fix': 'sensor_msgs/msg/NavSatFix',
           '/diagnostics': 'diagnostic_msgs/msg/DiagnosticArray'}


def run_node(sim_bag, fusion_bag, params, window=3, progress=True):
    """
    Play ``sim_bag`` into the fusion node over DDS and record its outputs.

    Returns a dict: published, received and rejected inputs, engine counters, recorded
    messages and the wall time.  Interrupted (Ctrl-C, SIGTERM), the recorded bag is closed
    first, readable with what came so far (red-team rt16 N18: no metadata.yaml).
    """
    args = ['--ros-args']
    for key, value in params.items():
        args += ['-p', f'{key}:={json.dumps(value)}']
    # SIGINT and SIGTERM as KeyboardInterrupt here, not rclpy's context shutdown, which left
    # the player publishing on a dead context (a traceback); SIGINT set too: a process
    # started in the background inherits it ignored, and Python then leaves it so
    rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)
    old = {s: signal.signal(s, _interrupt) for s in (signal.SIGINT, signal.SIGTERM)}
    recorder = None
    try:
        node = FusionNode()
        player = rclpy.create_node('gnss_ins_demo_player', use_global_arguments=False)
        rec_node = rclpy.create_node('gnss_ins_demo_recorder', use_global_arguments=False)
        recorder = BagRecorder(rec_node, fusion_bag, OUTPUTS)
        ex = SingleThreadedExecutor()
        for n in (node, player, rec_node):
            ex.add_node(n)
        sent = {'imu': 0}
        t_wall = time.perf_counter()

        def pace(topic):
            if sent['imu'] == 0:                   # discovery: wait for the node's readers
                _spin_until(ex, lambda: all(player.count_subscribers(t) for t in INPUTS[:2])
                            and all(rec_node.count_publishers(t) for t in OUTPUTS), 10.0)
            if topic != INPUTS[0]:
                return
            # at most `window` IMU messages in flight (the sensor-data QoS keeps 5)
            _spin_until(ex, lambda: node.inputs.get('imu', 0) >= sent['imu'] - window, 1.0)
            sent['imu'] += 1
            if progress and sent['imu'] % 10000 == 0:
                print(f'  demo: {sent["imu"]} IMU messages through the node', file=sys.stderr,
                      flush=True)

        published = play(sim_bag, rate=None, topics=INPUTS, node=player, clock=False,
                         before_publish=pace)
        _spin_until(ex, lambda: node.inputs.get('imu', 0) >= sent['imu'], 2.0)
        _spin_until(ex, lambda: False, 0.5)        # the last outputs reach the recorder
        elapsed = time.perf_counter() - t_wall
        recorder.close()
        out = {'published': published, 'received_by_node': dict(node.inputs),
               'rejected_inputs': dict(node.guard.rejected),
               'counters': dict(node.engine.counters),
               'recorded': dict(recorder.counts), 'elapsed_s': elapsed}
        for n in (node, player, rec_node):
            n.destroy_node()
        return out
    finally:
        for signum, handler in old.items():
            signal.signal(signum, handler)
        if recorder is not None:
            recorder.close()
        rclpy.try_shutdown()


def _interrupt(signum, frame):
    raise KeyboardInterrupt


def _spin_until(ex, done, timeout):
    end = time.monotonic() + timeout
    while not done() and time.monotonic() < end:
        ex.spin_once(timeout_sec=0.001)
