"""
The registry's input, topic and output keys of the nodes, replay and the monitor.

Declarations only (each with the programs that read it); `gnss_ins_fusion.core.params`
assembles the registry.
"""

from gnss_ins_fusion.core.param_spec import (FUSION_NODE, MONITOR, MONITOR_NODE, ParamSpec,
                                             REPLAY)

_F, _M, _R, _O = FUSION_NODE, MONITOR_NODE, REPLAY, MONITOR
IO_SPECS = [
    ParamSpec('input.use_gnss_velocity', True, 'bool', 'read GNSS velocity (topics.vel)',
              uses=(_F, _R)),
    ParamSpec('input.use_wheel_odom', False, 'bool',
              'read wheel odometry (topics.wheel_odom, its forward speed)', uses=(_F, _R)),
    ParamSpec('input.use_observations', True, 'bool',
              'monitor: subscribe to topics.observations (raw table)', uses=(_M,)),
    ParamSpec('input.use_fix', True, 'bool', 'monitor: subscribe to topics.fix (NavSatFix)',
              uses=(_M,)),
    ParamSpec('input.imu_queue_depth', 200, 'messages',
              'Imu subscription queue (sensor-data QoS, best effort): 200 holds 0.2 s at '
              '1 kHz through a pause of this process', 1, 100000, uses=(_F,)),
    ParamSpec('input.imu_mount_rpy_deg', [0.0, 0.0, 0.0], 'deg',
              'IMU orientation in the body frame (FLU): roll, pitch, yaw', -360, 360,
              length=3, uses=(_F, _R, _O)),
    ParamSpec('input.default_fix_sigma_m', [5.0, 10.0], 'm',
              'horizontal, vertical sigma for fixes with unknown covariance', 1e-3, 1e4,
              length=2),
    ParamSpec('input.nav_file', '', 'path',
              'RINEX navigation file: satellite orbits and clocks in gnss.mode tight when the '
              'observation table carries none'),
    ParamSpec('input.imu_frame_id', '', '-', 'frame_id the Imu messages must carry ("": the '
              'stream in use, see input.stream_switch_time); others are rejected, counted',
              uses=(_F,)),
    ParamSpec('input.gnss_frame_id', '', '-', 'frame_id of the NavSatFix or observation '
              'messages ("": the one in use)', uses=(_F,)),
    ParamSpec('input.vel_frame_id', '', '-', 'frame_id of the GNSS velocity messages ("": the '
              'one in use)', uses=(_F,)),
    ParamSpec('input.wheel_frame_id', '', '-', 'frame_id of the wheel odometry messages ("": '
              'the one in use)', uses=(_F,)),
    ParamSpec('input.max_stamp_ahead', 1.0, 's', 'messages stamped further ahead of the node '
              'clock (in replay: the log time of the bag) are rejected (a wrong clock; sensors '
              'stamping in GPS time against a UTC recorder need 18 or more)', 1e-3, 1e6,
              uses=(_F, _R)),
    # several publishers and clocks, inputs watched on the node clock (fusion_node, issue 15)
    ParamSpec('input.imu_reorder_window', 0.05, 's',
              'IMU samples out of order by up to this are re-ordered: from the first one out of '
              'order on, the IMU is held this long (0: never re-order)', 0, 1, uses=(_F,)),
    ParamSpec('input.stream_switch_time', 1.0, 's',
              'another IMU stream (stamps off the one in use, or another frame_id) takes over '
              'once the one in use is silent for this long of its stamps; another frame_id on '
              'the other inputs likewise', 0.01, 60, uses=(_F,)),
    ParamSpec('input.imu_timeout', 0.5, 's', '/diagnostics ERROR "IMU stopped" when no Imu '
              'message came for this long (node clock: wall or sim time)', 0.01, 60,
              uses=(_F,)),
    ParamSpec('input.gnss_timeout', 3.0, 's', '/diagnostics WARN "GNSS stopped" when no fix '
              'came for this long (node clock; replay: the bag clock)', 0.01, 3600,
              uses=(_F, _R)),
    ParamSpec('input.datum_lat_lon_h', None, 'deg, deg, m',
              "monitor: the odometry's ENU datum (unset: from gnss_ins/datum)",
              (-90, -180, -1e4), (90, 180, 1e6), length=3,
              uses=(_M,)),
    ParamSpec('input.max_prediction_age', 0.5, 's', 'an odometry older than this before the '
              'epoch is no prediction (snapshot RAIM instead)', 1e-3, 60, uses=(_M,)),
    ParamSpec('input.prediction_wait', 0.25, 's', 'how long an epoch waits (wall clock) for '
              'the odometry that passes its stamp', 0, 10, uses=(_M,)),
    ParamSpec('topics.imu', 'imu/data', '-', 'sensor_msgs/Imu input (a bag topic for replay: '
              'a relative name is taken from the root, /imu/data)', uses=(_F, _R, _O)),
    ParamSpec('topics.fix', 'gnss/fix', '-', 'sensor_msgs/NavSatFix input (gnss.mode loose)'),
    ParamSpec('topics.observations', 'gnss/observations', '-',
              'GNSS observation table input, sensor_msgs/PointCloud2 (gnss.mode tight)'),
    ParamSpec('topics.vel', 'gnss/vel', '-',
              'geometry_msgs/TwistWithCovarianceStamped GNSS velocity input', uses=(_F, _R)),
    ParamSpec('topics.wheel_odom', 'wheel/odom', '-',
              'nav_msgs/Odometry wheel odometry input', uses=(_F, _R)),
    ParamSpec('topics.truth_fix', '/ground_truth/fix', '-',
              'replay: ground-truth NavSatFix in the bag, for the accuracy report ("": none)',
              uses=(_R,)),
    ParamSpec('topics.truth_odometry', '/ground_truth/odometry', '-',
              'replay: ground-truth Odometry in the bag ("": none)', uses=(_R,)),
    ParamSpec('output.frame_id', 'map', '-',
              'frame of the published pose (local ENU about the datum)', uses=(_F, _R)),
    ParamSpec('output.child_frame_id', 'base_link', '-',
              "the vehicle's body frame: the published orientation and twist are the "
              "vehicle's (the mounting estimate removed, its sigma in the orientation "
              'covariance)', uses=(_F, _R)),
    ParamSpec('output.publish_rate', 0.0, 'Hz', 'odometry rate; 0 publishes at every IMU '
              'sample', 0, 1e4, uses=(_F, _R)),
    ParamSpec('output.fix_rate', 10.0, 'Hz', 'fused NavSatFix rate (at odometry stamps); 0: '
              'with every odometry message', 0, 1e4, uses=(_F, _R)),
    ParamSpec('output.datum_lat_lon_h', None, 'deg, deg, m',
              'ENU datum of the odometry (unset: the first navigation solution)',
              (-90, -180, -1e4), (90, 180, 1e6), length=3,
              uses=(_F, _R)),
    ParamSpec('output.diagnostics_rate', 1.0, 'Hz', '/diagnostics rate', 0.01, 1000,
              uses=(_F, _M, _R)),
    ParamSpec('output.excluded_action', 'remove', '-',
              "monitor: 'remove' the excluded signals / failed fixes from the screened "
              "topics, or 'flag' them (integrity_flags; NavSatFix status NO_FIX)",
              choices=('remove', 'flag'), uses=(_M,)),
    # replay: auto-detected ground truth (issue 15, topic auto-selection)
    ParamSpec('replay.truth_match', 'truth|reference', '-',
              'replay: a NavSatFix (position) or Odometry topic whose name matches this '
              'regular expression (case-insensitive) is the ground truth when '
              'topics.truth_fix or topics.truth_odometry is at its default and not in the '
              'bag ("": no auto-detection)', uses=(_R,)),
]
