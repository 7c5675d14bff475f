"""
Write simulated data to a ROS 2 Jazzy rosbag2 (sqlite3 or mcap) with ``rosbags``.

Topics (REP-103/105/145 at the edge; conversions only through `core.frames`):

/imu/data              sensor_msgs/Imu, frame ``imu_link``, body FLU; at rest and level
                       linear_acceleration.z = +g (the reaction to gravity).  No orientation:
                       orientation_covariance[0] = -1.  Rate/acceleration covariances are the
                       spec's white-noise variances, diag(sigma^2), sigma = density / sqrt(dt).
/gnss/fix              sensor_msgs/NavSatFix, frame ``gnss_link``, degrees and ellipsoidal
                       height, ENU covariance, COVARIANCE_TYPE_KNOWN.
/gnss/vel              geometry_msgs/TwistWithCovarianceStamped, frame ``gnss_link``; linear
                       is the ENU antenna velocity [m/s]; 6x6 covariance with the ENU linear
                       block and 1e6 (unknown) on the angular diagonal.
/ground_truth/odometry nav_msgs/Odometry, frame ``map`` (ENU tangent plane at the datum) and
                       child ``base_link``: position ENU about the datum; orientation
                       quat_enu_flu relative to the *local* ENU frame at the vehicle; twist in
                       body FLU: linear C_n^b v, angular omega_eb_b (w.r.t. the Earth).
/gnss/observations     sensor_msgs/PointCloud2, frame ``gnss_link`` (only with ``raw``): one
                       raw observation table (`core.gnss.obs_table`) per epoch, encoded by
                       `obs_cloud.obs_table_pointcloud2_rosbags`.

Header stamps are ``time_offset + t`` (sim time t [s]); GNSS messages carry the measurement
stamp in the header and are written at their arrival time; the others at their stamp.
"""

from pathlib import Path

from gnss_ins_fusion.core.nav import earth, frames
from gnss_ins_fusion.msgs import cdr, obs_cloud, odometry
from gnss_ins_fusion.sim.gnss_sim import epoch_times
from gnss_ins_fusion.sim.imu_errors import noise_sigmas
import numpy as np
from rosbags.rosbag2 import StoragePlugin, Writer
from rosbags.typesys import get_typestore, Stores

TOPIC_IMU = '/imu/data'
TOPIC_FIX = '/gnss/fix'
TOPIC_VEL = '/gnss/vel'
TOPIC_ODOM = '/ground_truth/odometry'
TOPIC_TRUTH_FIX = '/ground_truth/fix'
TOPIC_RAW = '/gnss/observations'
DEFAULT_TIME_OFFSET = 1000.0       # [s] added to sim time for the ROS stamps
TOPIC_TYPES = {TOPIC_IMU: 'sensor_msgs/msg/Imu', TOPIC_FIX: 'sensor_msgs/msg/NavSatFix',
               TOPIC_VEL: 'geometry_msgs/msg/TwistWithCovarianceStamped',
               TOPIC_ODOM: 'nav_msgs/msg/Odometry',
               TOPIC_TRUTH_FIX: 'sensor_msgs/msg/NavSatFix'}
UNKNOWN_VAR = 1e6                  # variance marking unused twist components


def _ns(t_sec):
    """Float seconds to integer nanoseconds."""
    return int(round(t_sec * 1e9))


class _Msgs:
    """Message constructors for one typestore."""

    def __init__(self, typestore):
        self.ty = typestore.types
        self.ts = typestore

    def header(self, stamp_ns, frame_id):
        time = self.ty['builtin_interfaces/msg/Time'](sec=stamp_ns // 1_000_000_000,
                                                      nanosec=stamp_ns % 1_000_000_000)
        return self.ty['std_msgs/msg/Header'](stamp=time, frame_id=frame_id)

    def cdr(self, msg):
        """Serialize a message of this typestore to CDR bytes."""
        return self.ts.serialize_cdr(msg, msg.__msgtype__)

    def vec(self, v):
        return self.ty['geometry_msgs/msg/Vector3'](x=float(v[0]), y=float(v[1]), z=float(v[2]))

    def quat(self, q):
        """[w, x, y, z] to geometry_msgs/Quaternion."""
        return self.ty['geometry_msgs/msg/Quaternion'](x=float(q[1]), y=float(q[2]),
                                                       z=float(q[3]), w=float(q[0]))

    def twist_cov(self, linear, angular, cov6):
        twist = self.ty['geometry_msgs/msg/Twist'](linear=self.vec(linear),
                                                   angular=self.vec(angular))
        return self.ty['geometry_msgs/msg/TwistWithCovariance'](
            twist=twist, covariance=np.asarray(cov6, dtype=np.float64).ravel())


def write_bag(path, truth, imu, gnss=None, storage='sqlite3', datum=None, *,
              time_offset=DEFAULT_TIME_OFFSET, odom_rate=50.0, version=9, raw=None,
              raw_topic=TOPIC_RAW):
    """
    Write a rosbag2 directory at ``path`` (must not exist yet).

    Parameters
    ----------
    path : str or Path
        The bag directory to create.
    truth : Truth
        Ground truth (source of /ground_truth/odometry).
    imu : ImuData
        Source of /imu/data (FRD -> FLU here).
    gnss : GnssData, optional
        Source of /gnss/fix and /gnss/vel.
    storage : {'sqlite3', 'mcap'}
        The rosbag2 storage plugin.
    datum : (lat [rad], lon [rad], h [m]), optional
        Origin of the ``map`` frame; default the first truth sample.
    time_offset : float
        [s] added to the sim time t for every stamp.
    odom_rate : float or None
        Ground-truth rate [Hz] (interpolated at multiples of 1/odom_rate); None: every sample.
    version : int
        rosbag2 metadata version (9 for Jazzy).
    raw : RawGnssData, optional
        Raw observation tables (`gnss_raw_sim.simulate_raw_gnss`): one sensor_msgs/PointCloud2
        per epoch on ``raw_topic``, stamped at the epoch, written at its arrival time.
    raw_topic : str
        The topic of the raw observation tables.

    Returns
    -------
    dict
        Messages written per topic.

    """
    types = {**TOPIC_TYPES, raw_topic: 'sensor_msgs/msg/PointCloud2'}
    return write_records(path, sim_records(imu, gnss, truth, time_offset, datum=datum,
                                           odom_rate=odom_rate, raw=raw, raw_topic=raw_topic),
                         types, storage, version)


def sim_records(imu, gnss, truth, time_offset=DEFAULT_TIME_OFFSET, *, datum=None,
                odom_rate=50.0, raw=None, raw_topic=TOPIC_RAW, truth_offset=None):
    """
    Return the bag records [(log time ns, topic, CDR bytes)] of `write_bag` (its arguments).

    ``imu`` needs only ``t, gyro, accel, spec, dt``; ``gnss`` (None: no GNSS) is logged at
    its ``arrival_t``; ``truth_offset`` [s], when given, is added to the truth's times
    instead of ``time_offset``.
    """
    mk = _Msgs(get_typestore(Stores.ROS2_JAZZY))
    if datum is None:
        datum = (float(truth.lat[0]), float(truth.lon[0]), float(truth.h[0]))
    truth_offset = time_offset if truth_offset is None else truth_offset
    records = []        # (log time ns, topic, CDR bytes)
    records += _imu_records(mk, imu, time_offset)
    if gnss is not None:
        records += _gnss_records(mk, gnss, time_offset)
    if raw is not None:
        records += _raw_records(mk, raw, time_offset, raw_topic)
    tr = truth if not odom_rate else truth.interpolate(epoch_times(truth, odom_rate))
    records += _odom_records(tr, datum, truth_offset)
    records += _truth_fix_records(mk, tr, truth_offset)
    return records


def write_records(path, records, types, storage='sqlite3', version=9):
    """
    Write ``records`` [(log time ns, topic, CDR bytes)] in log-time order to a new bag.

    ``types``: {topic: message type}.  Returns the messages written per topic.
    """
    plugin = {'sqlite3': StoragePlugin.SQLITE3, 'mcap': StoragePlugin.MCAP}[storage]
    ts = get_typestore(Stores.ROS2_JAZZY)
    records = sorted(records, key=lambda r: r[0])
    counts = {}
    with Writer(Path(path), version=version, storage_plugin=plugin) as writer:
        conns = {}
        for topic in dict.fromkeys(r[1] for r in records):
            conns[topic] = writer.add_connection(topic, types[topic], typestore=ts)
        for log_ns, topic, raw in records:
            writer.write(conns[topic], log_ns, raw)
            counts[topic] = counts.get(topic, 0) + 1
    return counts


def _imu_records(mk, imu, offset):
    gyro = frames.frd_to_flu(imu.gyro)
    accel = frames.frd_to_flu(imu.accel)
    sg, sa = noise_sigmas(imu.spec, imu.dt)
    cov_g = (np.eye(3) * sg ** 2).ravel()
    cov_a = (np.eye(3) * sa ** 2).ravel()
    cov_o = np.zeros(9)
    cov_o[0] = -1.0                       # no orientation estimate (sensor_msgs/Imu docs)
    ident = np.array([1.0, 0.0, 0.0, 0.0])
    imu_t = mk.ty['sensor_msgs/msg/Imu']
    out = []
    for k, t in enumerate(imu.t):
        ns = _ns(offset + t)
        msg = imu_t(header=mk.header(ns, 'imu_link'), orientation=mk.quat(ident),
                    orientation_covariance=cov_o, angular_velocity=mk.vec(gyro[k]),
                    angular_velocity_covariance=cov_g, linear_acceleration=mk.vec(accel[k]),
                    linear_acceleration_covariance=cov_a)
        out.append((ns, TOPIC_IMU, mk.cdr(msg)))
    return out


def _gnss_records(mk, gnss, offset):
    fix_t = mk.ty['sensor_msgs/msg/NavSatFix']
    status_t = mk.ty['sensor_msgs/msg/NavSatStatus']
    status = status_t(status=status_t.STATUS_FIX, service=status_t.SERVICE_GPS)
    vel_enu = frames.ned_to_enu(gnss.vel_ned)
    out = []
    for k, t in enumerate(gnss.t):
        ns, log_ns = _ns(offset + t), _ns(offset + gnss.arrival_t[k])
        # NavSatFix covariance: ENU, row-major, in the tangent plane at the fix [m^2].
        cov = frames.cov_ned_to_enu(gnss.pos_cov_ned[k]).ravel()
        fix = fix_t(header=mk.header(ns, 'gnss_link'), status=status,
                    latitude=float(np.degrees(gnss.lat[k])),
                    longitude=float(np.degrees(gnss.lon[k])), altitude=float(gnss.h[k]),
                    position_covariance=cov,
                    position_covariance_type=fix_t.COVARIANCE_TYPE_KNOWN)
        out.append((log_ns, TOPIC_FIX, mk.cdr(fix)))
        if not np.isfinite(gnss.vel_ned[k]).all():
            continue                      # an epoch without a velocity (fix differences)
        cov6 = np.zeros((6, 6))
        cov6[:3, :3] = frames.cov_ned_to_enu(gnss.vel_cov_ned[k])
        cov6[3:, 3:] = np.eye(3) * UNKNOWN_VAR
        vel = mk.ty['geometry_msgs/msg/TwistWithCovarianceStamped'](
            header=mk.header(ns, 'gnss_link'), twist=mk.twist_cov(vel_enu[k], np.zeros(3), cov6))
        out.append((log_ns, TOPIC_VEL, mk.cdr(vel)))
    return out


def _raw_records(mk, raw, offset, topic):
    """
    Encode one PointCloud2 per raw epoch.

    Header stamp the epoch (robot clock), log time its arrival, as `_gnss_records` for the
    fixes.
    """
    out = []
    for k, table in enumerate(raw.tables):
        ns, log_ns = _ns(offset + raw.t[k]), _ns(offset + raw.arrival_t[k])
        msg = obs_cloud.obs_table_pointcloud2_rosbags(
            mk.ty, table, (ns // 1_000_000_000, ns % 1_000_000_000), frame_id='gnss_link')
        out.append((log_ns, topic, mk.cdr(msg)))
    return out


def _truth_fix_records(mk, tr, offset):
    """
    Encode the exact truth position as NavSatFix (degrees, zero covariance).

    At the odometry epochs: it makes a bag's ground truth self-describing (no datum needed
    to evaluate).
    """
    fix_t = mk.ty['sensor_msgs/msg/NavSatFix']
    status_t = mk.ty['sensor_msgs/msg/NavSatStatus']
    status = status_t(status=status_t.STATUS_GBAS_FIX, service=status_t.SERVICE_GPS)
    out = []
    for k, t in enumerate(tr.t):
        ns = _ns(offset + t)
        out.append((ns, TOPIC_TRUTH_FIX, mk.cdr(fix_t(
            header=mk.header(ns, 'base_link'), status=status,
            latitude=float(np.degrees(tr.lat[k])), longitude=float(np.degrees(tr.lon[k])),
            altitude=float(tr.h[k]), position_covariance=np.zeros(9),
            position_covariance_type=fix_t.COVARIANCE_TYPE_KNOWN))))
    return out


def _odom_records(tr, datum, offset):
    """
    Ground truth as nav_msgs/Odometry CDR (`msgs.odometry`, the fusion node's conversion).

    The twist's angular part is omega_eb_b = omega_ib_b - C_b<-n omega_ie_n (w.r.t. the
    Earth, FRD here, FLU in the message); covariances zero (exact).
    """
    w_ie = np.array([earth.earth_rate_ned(la) for la in tr.lat])
    omega_eb_b = tr.omega_ib_b - np.einsum('mji,mj->mi', tr.mat_nb, w_ie)
    pva = np.column_stack([tr.lat, tr.lon, tr.h, tr.vel_ned, tr.quat_nb])
    values = odometry.rows_from_blocks(pva, omega_eb_b, datum)
    stamps = np.array([_ns(offset + t) for t in tr.t], dtype=np.int64)
    raw = cdr.OdometryEncoder('map', 'base_link').encode_many(
        stamps // 1_000_000_000, stamps % 1_000_000_000, values)
    return [(int(ns), TOPIC_ODOM, msg) for ns, msg in zip(stamps, raw)]
