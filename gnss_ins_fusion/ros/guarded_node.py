"""
A node whose callbacks never end it: every subscription's and timer's callback is guarded.

`GuardedNode` is an `rclpy.node.Node` whose ``create_subscription`` and ``create_timer``
wrap the callback in the node's `msgs.callback_errors.CallbackErrors`: an exception is
caught there, counted, logged (rate-limited, a fixed key), followed by the node's
``recover(reason)`` (the fusion node: its engine reset) and reported at once on
``/diagnostics`` as ERROR with the reason (at most once every `REPORT_INTERVAL` of wall
time; the node's next periodic report says ERROR too).  Only start-up errors (a bad
parameter, in the constructor) end a node (`ros_main.spin`).

Every `TWIN_CHECK` s it also looks for another node of its own name on the graph (a second
``fusion_node`` started by mistake): their topics, parameters and /diagnostics collide, so
it warns once (a fixed key) and /diagnostics is WARN (`node_status`) while the twin is
there.  In the same look it checks the publishers of each topic it subscribes to: one of
another type (a driver that publishes NavSatFix on the IMU topic: DDS never matches it, so
the node would only say "waiting for IMU") is warned about once per (topic, type) under a
fixed key (`MISTYPED`), and /diagnostics is WARN while it is there (red-team rt16 N14).
The /diagnostics status is named for the node (`diag_name`: renamed with
``-r __node:=NAME``, it says so).

``create_decoded_subscription`` subscribes to the serialized messages and decodes them
itself: a message that does not decode (a wrong type on the topic, corrupt bytes) is counted
as an input and rejected under the fixed reason ``undecodable`` by the node's ``guard``
(`msgs.input_guard`, a rate-limited warning), where rclpy would drop it without a count.
"""

import time

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from gnss_ins_fusion.msgs.callback_errors import CallbackErrors, ERROR_LEVEL
from gnss_ins_fusion.msgs.health import status_message
from gnss_ins_fusion.msgs.input_guard import UNDECODABLE
from rclpy.node import Node
from rclpy.serialization import deserialize_message

REPORT_INTERVAL = 1.0       # [s] wall time between two immediate error reports, at least
TWIN_CHECK = 2.0            # [s] between two looks for a node of the same name
TWIN = 'another node of this name is on the graph'     # its fixed WARN reason
MISTYPED = 'a publisher of another type on an input topic'


def type_name(msg_type):
    """Return the ROS name of a message class: 'sensor_msgs/msg/Imu'."""
    return f"{msg_type.__module__.split('.')[0]}/msg/{msg_type.__name__}"


def decoded(msg_type, callback, undecodable):
    """
    Return a callback of serialized ``msg_type`` bytes: ``callback(msg)`` once decoded.

    ``undecodable(exc)`` instead when the bytes do not decode (rclpy raises RMWError).
    """
    def on_serialized(raw):
        try:
            msg = deserialize_message(raw, msg_type)
        except Exception as exc:           # not a msg_type at all
            return undecodable(exc)
        return callback(msg)
    on_serialized.__name__ = callback.__name__     # the callback errors' key (`wrap`)
    return on_serialized


class GuardedNode(Node):
    """See the module docstring."""

    def __init__(self, node_name, **kwargs):
        # before Node's own set-up, which may subscribe already (/clock with use_sim_time)
        self.callback_errors = CallbackErrors(lambda line: self.get_logger().error(line),
                                              self._after_error)
        self._error_reported = -REPORT_INTERVAL
        self.twin = False               # another node of this name is on the graph
        self.mistyped = {}              # input topic -> the other types published on it
        self._mistyped_said = set()
        super().__init__(node_name, **kwargs)
        self.create_timer(TWIN_CHECK, self._check_twin)

    @property
    def diag_name(self):
        """Name the node's /diagnostics status: the package and the node (namespaced)."""
        ns = self.get_namespace()
        name = self.get_name() if ns == '/' else self.get_fully_qualified_name()
        return f'gnss_ins_fusion: {name}'

    def _check_twin(self):
        """Look for another node of this name, then mistyped publishers (module docstring)."""
        me = (self.get_name(), self.get_namespace())
        twin = sum(1 for n in self.get_node_names_and_namespaces() if n == me) > 1
        if twin and not self.twin:
            self.get_logger().warning(
                f'{TWIN}: {self.get_fully_qualified_name()} twice; their topics, parameters '
                'and /diagnostics collide (name each: --ros-args -r __node:=NAME)')
        self.twin = twin
        self._check_publisher_types()

    def _check_publisher_types(self):
        """Find publishers of another type on the topics subscribed to (module docstring)."""
        mistyped = {}
        for sub in self.subscriptions:
            want = type_name(sub.msg_type)
            other = sorted({info.topic_type for info in
                            self.get_publishers_info_by_topic(sub.topic_name)} - {want})
            if other:
                mistyped[sub.topic_name] = other
                for typ in other:
                    if (sub.topic_name, typ) not in self._mistyped_said:
                        self._mistyped_said.add((sub.topic_name, typ))
                        self.get_logger().warning(
                            f'{MISTYPED}: {sub.topic_name} has a publisher of {typ}, not '
                            f'{want}: its messages never reach this node')
        self.mistyped = mistyped

    def node_status(self, level, message):
        """Return the /diagnostics (level, message) with the callback errors and a twin."""
        level, message = self.callback_errors.status(level, message)
        if self.twin and level < 1:
            level, message = 1, f'{TWIN}: {self.get_fully_qualified_name()} twice'
        if self.mistyped and level < 1:
            topic, types = next(iter(self.mistyped.items()))
            level, message = 1, f'{MISTYPED}: {topic} ({", ".join(types)})'
        return level, message

    def create_subscription(self, msg_type, topic, callback, *args, **kwargs):
        """Create a subscription whose callback is guarded (module docstring)."""
        return super().create_subscription(msg_type, topic, self.callback_errors.wrap(callback),
                                           *args, **kwargs)

    def create_decoded_subscription(self, msg_type, topic, callback, qos, key):
        """
        Subscribe to ``topic``'s serialized messages, decoded here (module docstring).

        ``key``: the input's name in ``inputs`` and in the ``guard``'s rejections.
        """
        def undecodable(exc):
            self.inputs[key] = self.inputs.get(key, 0) + 1
            self.guard.reject(key, UNDECODABLE, type(exc).__name__)
        return self.create_subscription(msg_type, topic, decoded(msg_type, callback, undecodable),
                                        qos, raw=True)

    def create_timer(self, period, callback, *args, **kwargs):
        """Create a timer whose callback is guarded (module docstring)."""
        return super().create_timer(period, self.callback_errors.wrap(callback), *args,
                                    **kwargs)

    def recover(self, reason):
        """
        Recover after a callback error: a node's ``engine`` (the fusion node's) is reset.

        It aligns again from the next good data, ``degraded`` naming the reason meanwhile
        (ERROR on /diagnostics until it navigates again).  A node without one overrides this.
        """
        engine = getattr(self, 'engine', None)
        if engine is not None:
            engine.reset(reason)

    def _after_error(self, reason):
        """Recover, then report the error on /diagnostics at once (rate-limited)."""
        self.recover(reason)
        now = time.monotonic()
        pub = getattr(self, 'pub_diag', None)
        if pub is None or now - self._error_reported < REPORT_INTERVAL:
            return
        self._error_reported = now
        errors = self.callback_errors
        name, text = errors.last
        arr = DiagnosticArray(status=[status_message(
            DiagnosticStatus, KeyValue, ERROR_LEVEL, self.diag_name,
            f'{reason} ({text}); recovering', errors.values())])
        arr.header.stamp = self.get_clock().now().to_msg()
        pub.publish(arr)
