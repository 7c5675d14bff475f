"""
`gnss-ins-fusion stack`: the fusion node and the integrity monitor wired together.

From one parameter file, in one process or two.

    gnss-ins-fusion stack --params-file config/stack.yaml [--processes 2] [--unscreened]
                          [--ros-args -p fusion_node:imu.grade:=tactical ...]

Wiring (``screened``, the default): the drivers publish ``gnss/observations`` and
``gnss/fix``; the monitor tests them against the fusion node's ``gnss_ins/odometry`` and
publishes ``gnss/observations_screened`` and ``gnss/fix_screened``, which the fusion node
subscribes to (remapped), so that an excluded satellite or a failed fix never reaches the
filter.  The fusion node applies the screened epoch at its own stamp, late by the monitor's
wait (within ``filter.max_delay``).  ``--unscreened``: both read the drivers' topics; the
monitor only reports.  The parameter file has a section per node (``fusion_node``,
``integrity_monitor``) and a ``/**`` section for what both read (``gnss.*``, ``tight.*``,
``integrity.*``).
"""

import functools
import os
import signal
import subprocess
import sys
import time

from gnss_ins_fusion.drivers.interrupts import die_with_parent
from gnss_ins_fusion.ros.node_common import check_params_files

SCREENED_REMAPS = ('gnss/observations:=gnss/observations_screened',
                   'gnss/fix:=gnss/fix_screened')


def fusion_remaps(screened=True):
    """Return the fusion node's remapping arguments for the wiring."""
    out = []
    for rule in (SCREENED_REMAPS if screened else ()):
        out += ['-r', rule]
    return out


def make_nodes(screened=True):
    """
    Create (fusion node, integrity monitor node) in this process.

    rclpy is initialised with the parameter file by the caller.
    """
    from gnss_ins_fusion.ros import fusion_node, integrity_node
    remaps = fusion_remaps(screened)
    fusion = fusion_node.make_node(cli_args=['--ros-args', *remaps] if remaps else None)
    monitor = integrity_node.make_node()
    return fusion, monitor


NODE_NAMES = ('fusion_node', 'integrity_monitor')


def run_one_process(params_file, screened=True, ros_args=()):
    """Both nodes in this process, one executor."""
    from gnss_ins_fusion.ros.ros_main import spin
    bad = check_params_files('stack', ['--params-file', params_file], NODE_NAMES)
    if bad is not None:
        return bad
    return spin('stack', lambda: make_nodes(screened),
                ['--ros-args', '--params-file', params_file, *ros_args], tune_gc=True)


def run_two_processes(params_file, screened=True, ros_args=()):
    """
    Run each node in its own Python process.

    Stops both when either ends, or on SIGINT or SIGTERM (handled here explicitly: a process
    started in the background inherits SIGINT ignored, and would never stop).  A stack
    process killed outright (kill -9) takes its nodes with it: each is sent SIGTERM when it
    ends (`die_with_parent`), and shuts down as on a Ctrl-C.
    """
    bad = check_params_files('stack', ['--params-file', params_file], NODE_NAMES)
    if bad is not None:
        return bad
    base = ['--ros-args', '--params-file', params_file, *ros_args]
    entry = [sys.executable, '-m', 'gnss_ins_fusion.ros.entry']   # SIGINT never lost
    orphan_guard = functools.partial(die_with_parent, signal.SIGTERM, os.getpid())
    procs = [subprocess.Popen([*entry, 'fusion_node', *base, *fusion_remaps(screened)],
                              preexec_fn=orphan_guard),
             subprocess.Popen([*entry, 'integrity_monitor', *base], preexec_fn=orphan_guard)]

    def stop(*_):
        for p in procs:
            if p.poll() is None:
                p.send_signal(signal.SIGINT)
    signal.signal(signal.SIGINT, stop)
    signal.signal(signal.SIGTERM, stop)
    while all(p.poll() is None for p in procs):
        time.sleep(0.2)
    stop()                                   # one ended: the other goes too
    rc = 0
    for p in procs:
        try:
            rc = max(rc, p.wait(timeout=10) or 0)
        except subprocess.TimeoutExpired:
            p.kill()
            rc = max(rc, 1)
    return rc
