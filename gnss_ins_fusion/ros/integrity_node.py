"""
`integrity_monitor`: fault detection and exclusion for GNSS against the INS prediction.

Subscribes (remappable): ``gnss/observations`` sensor_msgs/PointCloud2, the observation
table (`core.gnss.obs_table`; ``input.use_observations``); ``gnss/fix`` sensor_msgs/NavSatFix
(``input.use_fix``); ``gnss_ins/odometry`` nav_msgs/Odometry, the fusion node's solution
with its covariance (the INS prediction); ``gnss_ins/datum`` sensor_msgs/NavSatFix (transient
local), the ENU datum of that odometry, unless ``input.datum_lat_lon_h`` gives it.
Publishes ``gnss/observations_screened`` (the table without the excluded satellites, or with
them flagged in ``integrity_flags``: ``output.excluded_action``), ``gnss/fix_screened`` (a
failed fix removed, or passed with status NO_FIX), ``integrity/events``
diagnostic_msgs/DiagnosticStatus (one message per change: an exclusion, an alert, back to
OK, the mode), and ``/diagnostics``.

Each epoch is tested by `MonitorSession` (`integrity_session`): against the odometry stamped
just before it, with the receiver clock eliminated; by snapshot RAIM when there is none
(start, a reset, the fusion node not running).  An epoch waits at most
``input.prediction_wait`` [s, wall clock] for the odometry that passes its stamp.  Its
parameters are the registry's keys for ``integrity_monitor`` (`gnss_ins_fusion.core.params`):
the engine keys it shares with `fusion_node` (``gnss.*``, ``tight.*``, ``integrity.*``) and
its own, with the same names in one YAML file for both (config/stack.yaml).
"""

import collections
import math
import sys
import time

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from gnss_ins_fusion.core import config
from gnss_ins_fusion.core.gnss import obs_table
from gnss_ins_fusion.core.param_spec import MONITOR_NODE
from gnss_ins_fusion.msgs import cdr, gnss_in, obs_cloud, prediction, stamps
from gnss_ins_fusion.msgs.health import status_message
from gnss_ins_fusion.msgs.input_guard import (InputGuard, MALFORMED, NSEC, receiving_clock,
                                              UNDECODABLE)
from gnss_ins_fusion.msgs.integrity_session import level_of, MonitorSession
from gnss_ins_fusion.msgs.monitor_report import monitor_report, verdict_message, verdict_values
from gnss_ins_fusion.ros.guarded_node import GuardedNode
from gnss_ins_fusion.ros.node_common import (check_params_files, declare_params, help_exit,
                                             load_nav)
from nav_msgs.msg import Odometry
from rclpy.qos import DurabilityPolicy, QoSProfile
from sensor_msgs.msg import NavSatFix, PointCloud2


class IntegrityMonitorNode(GuardedNode):
    """See the module docstring; its callbacks are guarded (`guarded_node`, `recover`)."""

    def __init__(self, node_name='integrity_monitor', **kwargs):
        super().__init__(node_name, **kwargs)
        node = declare_params(self, MONITOR_NODE)         # checked: ParameterError
        self.cfg = config.engine_config(node)
        self.flag = node['output.excluded_action'] == 'flag'
        datum = node['input.datum_lat_lon_h']
        self._session_args = (self.cfg, node['input.max_prediction_age'], None if datum is None
                              else (math.radians(datum[0]), math.radians(datum[1]),
                                    float(datum[2])))
        self.session = MonitorSession(*self._session_args)
        self.fixed_datum = self.session.datum is not None
        self.wait = float(node['input.prediction_wait'])
        self.fix_sigma = tuple(node['input.default_fix_sigma_m'])
        self.nav = load_nav(node['input.nav_file'])
        self.pending = collections.deque()      # (wall deadline, kind, meas, msg)
        self.inputs = collections.Counter()
        self.published = collections.Counter()
        # header checks and rejection counting as in the fusion node (`input_guard`)
        self.guard = InputGuard({}, 1.0, self.get_logger().warning)
        self.rejected = self.guard.rejected
        self._now = receiving_clock(self)
        self._last_event = None
        self.pub_obs = self.create_publisher(PointCloud2, 'gnss/observations_screened', 10)
        self.pub_fix = self.create_publisher(NavSatFix, 'gnss/fix_screened', 10)
        self.pub_event = self.create_publisher(DiagnosticStatus, 'integrity/events', 10)
        self.pub_diag = self.create_publisher(DiagnosticArray, '/diagnostics', 10)
        self.create_subscription(Odometry, 'gnss_ins/odometry', self.on_odom, 50, raw=True)
        latched = QoSProfile(depth=1, durability=DurabilityPolicy.TRANSIENT_LOCAL)
        self.create_subscription(NavSatFix, 'gnss_ins/datum', self.on_datum, latched)
        if node['input.use_observations']:
            self.create_decoded_subscription(PointCloud2, node['topics.observations'],
                                             self.on_obs, 10, 'observations')
        if node['input.use_fix']:
            self.create_decoded_subscription(NavSatFix, node['topics.fix'], self.on_fix, 10,
                                             'fix')
        self.create_timer(0.05, self.flush)
        self.create_timer(1.0 / node['output.diagnostics_rate'], self.on_diag)
        self.get_logger().info(
            f'integrity_monitor up: p_fa {self.cfg.monitor.p_fa:g}, HAL '
            f'{self.cfg.monitor.hal:g} m, VAL {self.cfg.monitor.val:g} m, excluded '
            f"signals {'flagged' if self.flag else 'removed'}")

    def recover(self, reason):
        """After a callback error: a new session (the datum kept), the waiting epochs dropped."""
        datum = self.session.datum
        self.pending.clear()
        self.session = MonitorSession(*self._session_args)
        if datum is not None and not self.fixed_datum:
            self.session.set_datum(*datum)

    # ---------------------------------------------------------- inputs
    def _reject(self, topic, why):
        self.guard.reject(topic, why)

    def _bad_header(self, topic, msg):
        return self.guard.message(topic, msg, self._now())

    def on_datum(self, msg):
        if self.fixed_datum:
            return
        if not all(map(math.isfinite, (msg.latitude, msg.longitude, msg.altitude))):
            return self._reject('datum', 'non-finite')
        self.session.set_datum(math.radians(msg.latitude), math.radians(msg.longitude),
                               msg.altitude)

    def on_odom(self, raw):
        self.inputs['odometry'] += 1
        got = cdr.decode_odometry(raw)
        if got is None:
            return self._reject('odometry', UNDECODABLE)
        if not 0 <= got[1] < NSEC:
            return self._reject('odometry', MALFORMED)
        t = got[0] + got[1] * 1e-9
        why = prediction.odometry_problem(got[3])
        if why:
            return self._reject('odometry', why)
        self.session.add_odometry(t, got[3])
        self.flush()

    def on_obs(self, msg):
        self.inputs['observations'] += 1
        if self._bad_header('observations', msg):
            return
        meas, table, why = obs_cloud.raw_epoch(msg, self.nav, self.cfg)
        why = why or meas.check()
        if why:
            return self._reject('observations', why)
        self._queue('obs', meas, (msg, table))

    def on_fix(self, msg):
        self.inputs['fix'] += 1
        if self._bad_header('fix', msg):
            return
        meas, why = gnss_in.navsatfix_measurement(msg, self.cfg.lever_arm, self.fix_sigma)
        if meas is None:
            return self._reject('fix', why)
        self._queue('fix', meas, msg)

    def _queue(self, kind, meas, original):
        self.pending.append((time.monotonic() + self.wait, kind, meas, original))
        self.flush()

    def flush(self):
        """Test the waiting epochs whose prediction has arrived or whose wait is over."""
        now = time.monotonic()
        while self.pending:
            deadline, kind, meas, original = self.pending[0]
            if self.session.waiting_for(meas.time) and now < deadline:
                return
            self.pending.popleft()
            if kind == 'obs':
                res = self.session.check_observations(meas)
                self._publish_obs(res, *original)
            else:
                res = self.session.check_fix(meas)
                self._publish_fix(res, original)
            self._event(meas.time, res)

    # ---------------------------------------------------------- outputs
    def _publish_obs(self, res, msg, table):
        ids = obs_table.sat_ids(table)
        bad = set(res.excluded) if res.screened is not None else set(ids)
        if not bad:
            self.published['observations'] += 1
            return self.pub_obs.publish(msg)
        out = table.copy()
        hit = [s in bad for s in ids]
        if self.flag:
            out['integrity_flags'][hit] |= obs_table.FLAG_EXCLUDED
        else:
            out = out[[not h for h in hit]]
            if len(out) == 0:
                return
        screened = PointCloud2()
        obs_cloud.obs_table_to_pointcloud2(screened, out,
                                           stamps.stamp_to_sec(msg.header.stamp),
                                           msg.header.frame_id)
        self.published['observations'] += 1
        self.pub_obs.publish(screened)

    def _publish_fix(self, res, msg):
        if res.screened is None:
            if not self.flag:
                return
            msg.status.status = -1                  # STATUS_NO_FIX
        self.published['fix'] += 1
        self.pub_fix.publish(msg)

    def _event(self, t, res):
        """One integrity/events message when the verdict changes."""
        key = (res.mode, res.status, tuple(res.excluded), bool(res.alert))
        if key == self._last_event:
            return
        self._last_event = key
        self.pub_event.publish(status_message(
            DiagnosticStatus, KeyValue, level_of(res), 'gnss_ins_fusion: integrity event',
            verdict_message(res), verdict_values(t, res)))

    def on_diag(self):
        level, message, values = monitor_report(self.session, self.inputs, self.published,
                                                self.guard, len(self.pending))
        values.update(self.callback_errors.values())
        level, message = self.node_status(level, message)
        arr = DiagnosticArray(status=[status_message(
            DiagnosticStatus, KeyValue, level, self.diag_name, message, values)])
        arr.header.stamp = self.get_clock().now().to_msg()
        self.pub_diag.publish(arr)


def make_node(node_name='integrity_monitor', **kwargs):
    """Create the node (`IntegrityMonitorNode`; ``kwargs`` as `rclpy.node.Node` takes them)."""
    return IntegrityMonitorNode(node_name, **kwargs)


def main(args=None):
    """Run the console entry point (`integrity_monitor`; `ros2 run gnss_ins_fusion ...`)."""
    from gnss_ins_fusion.ros.ros_main import spin
    helped = help_exit('integrity_monitor', MONITOR_NODE, __doc__, args)
    if helped is not None:
        return helped
    bad = check_params_files('integrity_monitor', args, ('integrity_monitor',))
    if bad is not None:
        return bad
    return spin('integrity_monitor', lambda: [make_node()], args)


if __name__ == '__main__':
    sys.exit(main())
