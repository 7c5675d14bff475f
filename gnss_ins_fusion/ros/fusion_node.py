"""
`fusion_node`: the engine on ROS 2 topics (thin: convert, call the engine, publish).

Subscribes (remappable): ``imu/data`` sensor_msgs/Imu (sensor-data QoS), ``gnss/fix``
sensor_msgs/NavSatFix (``gnss.mode`` loose) or ``gnss/observations`` sensor_msgs/PointCloud2,
the GNSS observation table (`gnss_ins_fusion.core.gnss.obs_table`; ``gnss.mode`` tight, with
satellite orbits from the table or from ``input.nav_file``), ``gnss/vel``
geometry_msgs/TwistWithCovarianceStamped (when ``input.use_gnss_velocity``), ``wheel/odom``
nav_msgs/Odometry (when ``input.use_wheel_odom``).
Publishes ``gnss_ins/odometry`` nav_msgs/Odometry (pose ENU about the datum in
``output.frame_id``, twist in the body frame ``output.child_frame_id``, full covariances),
``gnss_ins/fix`` NavSatFix (the fused position, at the same stamps), ``gnss_ins/datum``
NavSatFix (transient local: the ENU datum of the odometry) and ``/diagnostics``; the
same topics `replay` writes.  Uses header stamps, never arrival times.

Several publishers on the IMU topic, a renamed frame_id, stamps out of order, a clock that
restarts: `core.engine.imu_streams` picks the one stream to use by its stamps (not by which
frame_id came first) and re-orders it.  /diagnostics and the console follow the node's own
clock (wall or sim time, never the filter's): a timer checks the ages of the inputs every
`WATCH_PERIOD` and names the node's state (`msgs.node_state`: IMU stopped, GNSS stopped,
aligning and why, degraded, inconsistent, recovered, navigating), logged once per change and
published at once.

Its parameters are the registry's keys for ``fusion_node`` (`gnss_ins_fusion.core.params`:
engine, inputs, topics, outputs), declared with their unit, range and description and
checked at start (`node_common.declare_params`); integers are taken for float keys, an
unset key (IMU noise from the grade, no datum) is left out or NaN.  A bad value or parameter
file stops the node at start with one clear line, not a stack trace.
"""

import math
import sys
import time

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from geometry_msgs.msg import TwistWithCovarianceStamped
from gnss_ins_fusion.core import config
from gnss_ins_fusion.core.engine import imu_streams
from gnss_ins_fusion.core.engine.clock_watch import CLOCK_JUMP, ClockWatch
from gnss_ins_fusion.core.engine.imu_streams import ImuStreams
from gnss_ins_fusion.core.engine.ins_engine import InsEngine
from gnss_ins_fusion.core.param_spec import FUSION_NODE
from gnss_ins_fusion.msgs import (cdr, fix_out, gnss_in, imu_in, obs_cloud, odometry, stamps,
                                  wheel_in)
from gnss_ins_fusion.msgs.health import FusionReport, imu_clock_jump, status_message
from gnss_ins_fusion.msgs.input_guard import InputGuard, receiving_clock, UNDECODABLE
from gnss_ins_fusion.msgs.node_state import ERROR, node_state, StateLog
from gnss_ins_fusion.msgs.output_schedule import FIX, OutputSchedule
from gnss_ins_fusion.ros.guarded_node import GuardedNode
from gnss_ins_fusion.ros.node_common import (check_params_files, declare_params, help_exit,
                                             load_nav)
from nav_msgs.msg import Odometry
from rclpy.qos import DurabilityPolicy, qos_profile_sensor_data, QoSProfile
from rclpy.serialization import deserialize_message
from sensor_msgs.msg import Imu, NavSatFix, PointCloud2

_DRAIN_MAX = 16         # Imu messages taken per executor wake-up, at most
WATCH_PERIOD = 0.1      # [s] node clock: input ages checked, state changes published
_FLUSH_AFTER = 0.2      # [s] node clock: IMU samples held for sorting are passed on
_ENGINE_REJECT = 'rejected by the engine (stamp not increasing, out of range, or saturated)'
_OBS_REFUSED = 'observation table refused'
_ALWAYS = (imu_streams.SWITCHED, imu_streams.FRAME_CHANGED)


class FusionNode(GuardedNode):
    """See the module docstring; its callbacks are guarded (`guarded_node`)."""

    def __init__(self, node_name='fusion_node', **kwargs):
        super().__init__(node_name, **kwargs)
        node = declare_params(self, FUSION_NODE)          # checked: ParameterError
        self.engine = InsEngine(config.engine_config(node))
        self.lever = tuple(self.engine.cfg.lever_arm)
        rpy = node['input.imu_mount_rpy_deg']
        self.mount = imu_in.imu_mount(rpy)
        self.fix_sigma = tuple(node['input.default_fix_sigma_m'])
        datum = node['output.datum_lat_lon_h']
        self.datum = None if datum is None else (
            math.radians(datum[0]), math.radians(datum[1]), datum[2])
        self.frame_id = node['output.frame_id']
        self.child_frame_id = node['output.child_frame_id']
        rate = node['output.publish_rate']
        self.out_interval = 1.0 / rate if rate > 0.0 else 0.0
        self.last_fix = None
        self.inputs = {}
        self._report = FusionReport()
        self._cb_stats = [0, 0.0, 0.0]   # IMU samples, summed and longest handling [s]
        self._odom_values = None              # odometry.OdometryValues, at the datum
        log = self.get_logger()
        switch = node['input.stream_switch_time']
        self.guard = InputGuard(
            {'fix': node['input.gnss_frame_id'], 'observations': node['input.gnss_frame_id'],
             'vel': node['input.vel_frame_id'], 'wheel_odom': node['input.wheel_frame_id']},
            node['input.max_stamp_ahead'], log.warning, switch_time=switch)
        self.rejected = self.guard.rejected
        self._now = receiving_clock(self)
        # the Imu frame_id is the streams' to judge (with the stamps), not the guard's
        imu_frame = node['input.imu_frame_id']
        c = self.engine.cfg
        self.streams = ImuStreams(self._use_imu, self._imu_rejected, self._imu_report,
                                  node['input.imu_reorder_window'], switch, c.max_imu_gap,
                                  c.time_jump_reset, imu_frame.encode() if imu_frame else None)
        # before the streams: a jump of the IMU clock alone (not the node's) is re-aligned
        self.imu_clock = ClockWatch(self._imu_on_clock,
                                    lambda jump: imu_clock_jump(self.engine, jump),
                                    min(c.time_jump_reset, CLOCK_JUMP))
        self.imu_timeout, self.gnss_timeout = node['input.imu_timeout'], node['input.gnss_timeout']
        self.unusable_after = self.imu_timeout + switch
        # node clock [s] of the last message, by input; of the last IMU sample used
        self.received = {'imu': None, 'fix': None}
        self._imu_used = self._imu_first = None
        self._imu_rx = 0.0
        self.state_log = StateLog(log.info, log.warning)
        self.state = None
        self.pub_odom = self.create_publisher(Odometry, 'gnss_ins/odometry', 10)
        self.pub_fix = self.create_publisher(NavSatFix, 'gnss_ins/fix', 10)
        self.pub_diag = self.create_publisher(DiagnosticArray, '/diagnostics', 10)
        # the ENU datum of the odometry, latched: what the integrity monitor needs to
        # read the pose as a position on the Earth
        latched = QoSProfile(depth=1, durability=DurabilityPolicy.TRANSIENT_LOCAL)
        self.pub_datum = self.create_publisher(NavSatFix, 'gnss_ins/datum', latched)
        self._datum_sent = False
        # Imu bytes are read directly (cdr.decode_imu), Odometry and NavSatFix written
        # directly (the node's time per sample at 1 kHz is mostly message handling)
        imu_qos = QoSProfile(**{k: getattr(qos_profile_sensor_data, k) for k in (
            'reliability', 'durability', 'history')}, depth=node['input.imu_queue_depth'])
        self._imu_sub = self.create_subscription(Imu, node['topics.imu'], self.on_imu,
                                                 imu_qos, raw=True)
        self._imu_type = Imu
        self.enc_odom = cdr.OdometryEncoder(self.frame_id, self.child_frame_id)
        self.enc_fix = cdr.NavSatFixEncoder(self.child_frame_id)
        fix_rate = node['output.fix_rate']
        self.fix_interval = 1.0 / fix_rate if fix_rate > 0.0 else 0.0
        self.schedule = OutputSchedule(self.out_interval, self.fix_interval)
        self.tight = self.engine.cfg.gnss_mode == 'tight'
        if self.tight:
            # raw observations instead of fixes (both would count the same signals twice)
            self.nav = load_nav(node['input.nav_file'])
            self.create_decoded_subscription(PointCloud2, node['topics.observations'],
                                             self.on_obs, 10, 'observations')
        else:
            self.create_decoded_subscription(NavSatFix, node['topics.fix'], self.on_fix, 10,
                                             'fix')
        if node['input.use_gnss_velocity']:
            self.received['vel'] = None
            self.create_decoded_subscription(TwistWithCovarianceStamped, node['topics.vel'],
                                             self.on_vel, 10, 'vel')
        if node['input.use_wheel_odom']:
            self.received['wheel_odom'] = None
            self.create_decoded_subscription(Odometry, node['topics.wheel_odom'],
                                             self.on_wheel, 10, 'wheel_odom')
        # both on the node's clock (sim time with use_sim_time)
        self.create_timer(1.0 / node['output.diagnostics_rate'], self.on_diag)
        self.create_timer(WATCH_PERIOD, self.on_watch)
        self.get_logger().info(f'fusion_node up: {self.engine.cfg.imu_spec.name} IMU, '
                               f'{self.engine.idx.dim} error states')

    # ---------------------------------------------------------- inputs
    def _reject(self, topic, why):
        self.guard.reject(topic, why)

    def _bad_header(self, topic, msg):
        return self.guard.message(topic, msg, self._now())

    def _count(self, topic):
        self.inputs[topic] = self.inputs.get(topic, 0) + 1

    def _received(self, topic):
        self.received[topic] = self._now()

    def _imu_rejected(self, why, detail):
        self.guard.reject('imu', why, detail)

    def _imu_report(self, key, line):
        # a switch or a frame_id change (at most one a switch time) always; others limited
        self.guard.note(key, line, force=key in _ALWAYS)

    def on_imu(self, raw):
        self._timed_imu(raw)
        # take what else is queued now, in order: one executor wake-up costs more than
        # a sample, and the best-effort queue (5 deep) must not overflow under load.
        # (the same rclpy call the executor makes; without it, one sample per wake-up)
        sub = self._imu_sub
        for _ in range(_DRAIN_MAX):
            try:
                with sub.handle:
                    got = sub.handle.take_message(sub.msg_type, True)
            except Exception:                  # an rclpy without this API: no draining
                return
            if got is None:
                return
            self._timed_imu(got[0])

    def _timed_imu(self, raw):
        # the node's own time per IMU sample (decode, filter, publish), for /diagnostics
        t0 = time.perf_counter()
        self._on_imu(raw)
        dt = time.perf_counter() - t0
        st = self._cb_stats
        st[0] += 1
        st[1] += dt
        if dt > st[2]:
            st[2] = dt

    def _on_imu(self, raw):
        self._count('imu')
        now = self._imu_rx = self.received['imu'] = self._now()
        if self._imu_first is None:
            self._imu_first = now
        fast = cdr.decode_imu(raw)
        msg = None
        if not fast:                         # big-endian CDR: the general decoder
            try:
                msg = deserialize_message(raw, self._imu_type)
            except Exception as exc:         # not an Imu at all
                return self.guard.reject('imu', UNDECODABLE, type(exc).__name__)
            st = msg.header.stamp
            why = self.guard.header('imu', st.sec, st.nanosec, None, clock=now)
            frame = msg.header.frame_id.encode()
        else:
            why = self.guard.header('imu', fast[0], fast[1], None, clock=now)
            frame = cdr.header_frame_id(raw)
        if why:
            return self._reject('imu', why)
        s, why, o = imu_in.imu_inputs(fast, msg, self.mount)
        if s is None:
            return self._reject('imu', why)
        # in stamp order, the one stream in use: `_use_imu`
        self.imu_clock.add(s[0], s[1], s[2], now,
                           (frame, now, o if self.engine.cfg.ahrs_enable else None))

    def _imu_on_clock(self, t, w, f, x):
        """Take a sample past the IMU clock watch: its lead on the node clock, then the streams."""
        why = self.guard.ahead(t, x[1])         # (after a jump of the IMU clock re-aligned)
        if why:
            return self._reject('imu', why)
        self.streams.add(t, w, f, x[0], x[1], x[2])

    def _use_imu(self, t, w, f, o):
        if o is not None:
            # the driver's own orientation (AHRS), when its covariance says it is valid
            meas, why = imu_in.ahrs_measurement(t, o[0:4], o[4:13], self.mount,
                                                self.engine.cfg)
            if meas is None:
                self._reject('imu orientation', why)
            else:
                self.engine.add_measurement(meas)
        if not self.engine.add_imu(t, w, f):
            return self._reject('imu', _ENGINE_REJECT)
        self._imu_used = self._imu_rx
        due = self.schedule.after_sample(self.engine, t)
        if due:
            self._publish(t, due)

    def on_fix(self, msg):
        self._count('fix')
        if self._bad_header('fix', msg):
            return
        m, why = gnss_in.navsatfix_measurement(msg, self.lever, self.fix_sigma)
        if m is None:
            return self._reject('fix', why)
        if why:
            self.guard.repair('fix', why)
        self.last_fix = m.time
        self._received('fix')
        self.imu_clock.gnss(m.time)         # the judge of an IMU clock jump
        self.engine.add_measurement(m)

    def on_obs(self, msg):
        self._count('observations')
        if self._bad_header('observations', msg):
            return
        meas, _, why = obs_cloud.raw_epoch(msg, self.nav, self.engine.cfg)
        if meas is None:
            # the table's own errors carry values (sizes, offsets): one key, the text apart
            return self.guard.reject('observations', why if why.startswith('empty')
                                     else _OBS_REFUSED, None if why.startswith('empty')
                                     else why)
        self.last_fix = meas.time
        self.received['fix'] = self._now()
        self.engine.add_measurement(meas)

    def on_vel(self, msg):
        self._count('vel')
        if self._bad_header('vel', msg):
            return
        m, why = gnss_in.twist_velocity(msg, self.lever)
        if m is None:
            return self._reject('vel', why)
        self._received('vel')
        self.engine.add_measurement(m)

    def on_wheel(self, msg):
        self._count('wheel_odom')
        if self._bad_header('wheel_odom', msg):
            return
        m, why = wheel_in.odometry_speed(msg, self.engine.cfg)
        if m is None:
            return self._reject('wheel_odom', why)
        self._received('wheel_odom')
        self.engine.add_measurement(m)

    # ---------------------------------------------------------- outputs
    def _publish(self, t, due):
        _, pva, w_comp = self.engine.output_row()
        if self.datum is None:
            self.datum = (pva[0], pva[1], pva[2])
        if self._odom_values is None:
            self._odom_values = odometry.OdometryValues(self.engine.idx, self.datum)
        if not self._datum_sent:
            self._datum_sent = True
            self.pub_datum.publish(fix_out.navsatfix_cdr(
                self.enc_fix, t, self.datum[0], self.datum[1], self.datum[2],
                [[0.0] * 3] * 3))
        P = self.engine.covariance(self.engine.cfg.cov_interval, copy=False)
        sec, nsec = stamps.sec_to_stamp(t)
        self.pub_odom.publish(self.enc_odom.encode_values(
            sec, nsec, self._odom_values.values(pva, w_comp, P)))
        if due & FIX:
            pos = self.engine.idx.POS
            self.pub_fix.publish(fix_out.navsatfix_cdr(self.enc_fix, t, pva[0], pva[1],
                                                       pva[2], P[pos, pos]))

    def _ages(self, now):
        """Return {input: age [s] on the node clock, None before the first message}."""
        ages = {}
        for key, t in self.received.items():
            if t is not None and t > now + 1.0:
                # the node's clock went back (sim time restarted): from now on
                t = self.received[key] = now
            ages[key] = None if t is None else max(0.0, now - t)
        return ages

    def _state(self, now, ages):
        """Return the node's (level, key, text) (`node_state`)."""
        used = self._imu_used if self._imu_used is not None else self._imu_first
        if (ages['imu'] is not None and ages['imu'] <= self.imu_timeout and used is not None
                and now - used > self.unusable_after):
            # messages that are all rejected: no output either
            return ERROR, 'IMU unusable', (f'Imu messages arrive, none used for '
                                           f'{now - used:.1f} s (see the rejected counts)')
        return node_state(self.engine, ages['imu'], ages['fix'], self.imu_timeout,
                          self.gnss_timeout, self.engine.since_recovery())

    def on_watch(self):
        """Check the inputs' ages on the node clock; log and publish a change of state."""
        now = self.get_clock().now().nanoseconds * 1e-9
        ages = self._ages(now)
        if ((self.streams.buf or self.imu_clock.held) and ages['imu'] is not None
                and ages['imu'] > _FLUSH_AFTER):
            self.imu_clock.flush()         # the IMU paused: what is held for a clock jump
            self.streams.flush()           # and for sorting
        state = self._state(now, ages)
        self.state_log.update(self.engine, state, now)
        changed = self.state is not None and state[1] != self.state[1]
        self.state = state
        if changed:
            self.on_diag()

    def on_diag(self):
        # input rates and ages on the node's clock (the sim clock with use_sim_time)
        now = self.get_clock().now()
        t_now = now.nanoseconds * 1e-9
        ages = self._ages(t_now)
        if self.state is None:
            self.state = self._state(t_now, ages)
        st = self.streams
        level, message, values = self._report(
            self.engine, self.last_fix, self.inputs, t_now, self.guard, self._cb_stats,
            self.state, ages, {'imu_stream_switches': str(st.switches),
                               'imu_reordering': 'on' if st.sorting else 'off',
                               'imu_held': str(st.n_held()), **self.callback_errors.values()})
        self._cb_stats = [0, 0.0, 0.0]
        level, message = self.node_status(level, message)
        arr = DiagnosticArray(status=[status_message(
            DiagnosticStatus, KeyValue, level, self.diag_name, message, values)])
        arr.header.stamp = now.to_msg()
        self.pub_diag.publish(arr)


def make_node(node_name='fusion_node', **kwargs):
    """Create the node (`FusionNode`; ``kwargs`` as `rclpy.node.Node` takes them)."""
    return FusionNode(node_name, **kwargs)


def main(args=None):
    """Console entry point (`fusion_node`; `ros2 run gnss_ins_fusion fusion_node`)."""
    from gnss_ins_fusion.ros.ros_main import spin
    helped = help_exit('fusion_node', FUSION_NODE, __doc__, args)
    if helped is not None:
        return helped
    bad = check_params_files('fusion_node', args, ('fusion_node',))
    if bad is not None:
        return bad
    return spin('fusion_node', lambda: [make_node()], args, tune_gc=True)


if __name__ == '__main__':
    sys.exit(main())
