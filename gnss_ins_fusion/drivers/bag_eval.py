"""
Accuracy of a recorded run against the ground truth in a bag (node and replay alike).

    gnss-ins-fusion evaluate OUT_BAG --truth IN_BAG [--json M.json] [--plot P.png]

OUT_BAG holds what the fusion node (or `replay`) published: the fused NavSatFix and the
nav_msgs/Odometry at the same stamps.  IN_BAG holds the ground truth (``/ground_truth/fix``
and ``/ground_truth/odometry``, as the simulator writes them) and the GNSS fixes, whose gaps
are the outage windows.  Header stamps are used throughout, never bag receive times.

The covariance used for the NEES is the one the node published: position and attitude from
the pose covariance, velocity from the body-frame twist covariance rotated to NED (the
published messages carry no position-velocity or velocity-attitude cross terms).
"""

import dataclasses
import math
import pathlib

from gnss_ins_fusion.analysis import evaluation
from gnss_ins_fusion.core.filter.bounded_record import BoundedRecord
from gnss_ins_fusion.core.nav import earth, frames
from gnss_ins_fusion.core.nav.attitude import quat_to_mat
from gnss_ins_fusion.drivers import bag_errors
from gnss_ins_fusion.msgs import stamps
import numpy as np

TRUTH_FIX = '/ground_truth/fix'
TRUTH_ODOM = '/ground_truth/odometry'
OUT_FIX = '/gnss_ins/fix'
OUT_ODOM = '/gnss_ins/odometry'
NAVSATFIX = 'sensor_msgs/msg/NavSatFix'
ODOMETRY = 'nav_msgs/msg/Odometry'
TRUTH_ROWS = 16384     # ground-truth pairs kept (BoundedRecord): 1.5 MB


def open_bag(path):
    """
    Open a rosbags AnyReader for a ROS 1 or ROS 2 (sqlite3 or mcap) bag.

    A path that is no bag of a known format is a ValueError in one line (`bag_errors`:
    rosbags' AnyReaderError is no ValueError, a traceback, red-team rt16 N4, N13).
    """
    from rosbags.highlevel import AnyReader
    from rosbags.typesys import Stores, get_typestore
    path = pathlib.Path(path)
    if not path.exists():
        raise FileNotFoundError(f'no such bag: {path}')
    bag_errors.check_bag_path(path)
    with bag_errors.reading(path):
        return AnyReader([path], default_typestore=get_typestore(Stores.ROS2_JAZZY))


def messages_of(reader, conns):
    """
    Iterate ``reader.messages`` of ``conns`` alone: nothing when there is none.

    rosbags reads EVERY connection for an empty list: an output bag given as the truth had
    its /diagnostics read as fixes (red-team rt16 N13).
    """
    return reader.messages(connections=conns) if conns else iter(())


class TruthCollector:
    """
    Collect /ground_truth/fix and /ground_truth/odometry messages into a Trajectory.

    The memory is bounded (`BoundedRecord`: beyond `TRUTH_ROWS` pairs the rate halves).
    """

    def __init__(self, capacity=None):
        cap = TRUTH_ROWS if capacity is None else capacity
        self.fix = BoundedRecord({'lat': (), 'lon': (), 'h': ()}, capacity=cap)
        self.att = BoundedRecord({'quat_nb': (4,), 'vel_ned': (3,)}, capacity=cap)

    def add_fix(self, msg):
        self.add_fix_values(stamps.stamp_to_sec(msg.header.stamp), msg.latitude, msg.longitude,
                            msg.altitude)

    def add_fix_values(self, t, lat_deg, lon_deg, h):
        if self.fix.due(t):
            self.fix.add(t, lat=math.radians(lat_deg), lon=math.radians(lon_deg), h=h)

    def add_odometry(self, msg):
        o, v = msg.pose.pose.orientation, msg.twist.twist.linear
        self.add_odometry_values(stamps.stamp_to_sec(msg.header.stamp), (o.x, o.y, o.z, o.w),
                                 (v.x, v.y, v.z))

    def add_odometry_values(self, t, quat_xyzw, vel_flu):
        """Orientation (ENU <- FLU) and body FLU velocity as stored in nav_msgs/Odometry."""
        if self.att.due(t):
            # ENU/FLU, w first, and the FLU velocity, until trajectory()
            self.att.add(t, quat_nb=(quat_xyzw[3], *quat_xyzw[:3]), vel_ned=vel_flu)

    def positions(self):
        """Return the truth positions alone, {'t', 'lat', 'lon', 'h'} in time order, or None."""
        fix = self.fix.arrays()
        if len(fix['t']) < 2:
            return None
        order = np.argsort(fix['t'], kind='stable')
        return {k: fix[k][order] for k in ('t', 'lat', 'lon', 'h')}

    def trajectory(self):
        """Return the truth as an `evaluation.Trajectory`, or None when the bag has none."""
        fix, att = self.fix.arrays(), self.att.arrays()
        n = len(fix['t'])
        if n < 2 or len(att['t']) != n:
            return None
        order = np.argsort(fix['t'], kind='stable')
        q_nb = frames.quat_flip_ros(att['quat_nb'])
        # v_n = C_nb(FRD) C_FRD<-FLU v_FLU, for all epochs at once
        v_frd = att['vel_ned'] * np.array([1.0, -1.0, -1.0])
        vel_ned = np.einsum('nij,nj->ni', evaluation.quat_to_mat_batch(q_nb), v_frd)
        return evaluation.Trajectory(
            t=fix['t'][order], lat=fix['lat'][order], lon=fix['lon'][order],
            h=fix['h'][order], vel_ned=vel_ned[order], quat_nb=q_nb[order])


def odometry_attitude_velocity(msg):
    """
    Return (quat_nb [w,x,y,z], vel_ned (3,) [m/s], mat_ned_flu) of a nav_msgs/Odometry.

    Its pose is ENU and its twist is in the body FLU frame (REP-103/105).
    """
    o = msg.pose.pose.orientation
    q_nb = frames.quat_enu_flu_to_nb([o.w, o.x, o.y, o.z])
    lin = msg.twist.twist.linear
    # v_n = C_nb(FRD) C_FRD<-FLU v_FLU
    mat_ned_flu = quat_to_mat(q_nb) @ frames.MAT_FRD_FLU
    return q_nb, mat_ned_flu @ np.array([lin.x, lin.y, lin.z]), mat_ned_flu


def odometry_covariance(msg, mat_ned_flu):
    """Return the 9x9 POS, VEL, ATT (NED, phi-angle) covariance a published Odometry carries."""
    m = frames.MAT_NED_ENU                                   # v_ned = m @ v_enu
    pose = np.asarray(msg.pose.covariance, dtype=float).reshape(6, 6)
    twist = np.asarray(msg.twist.covariance, dtype=float).reshape(6, 6)
    P = np.zeros((9, 9))
    P[0:3, 0:3] = m @ pose[:3, :3] @ m.T
    P[6:9, 6:9] = m @ pose[3:, 3:] @ m.T
    P[0:3, 6:9] = m @ pose[:3, 3:] @ m.T
    P[6:9, 0:3] = P[0:3, 6:9].T
    P[3:6, 3:6] = mat_ned_flu @ twist[:3, :3] @ mat_ned_flu.T
    return P


@dataclasses.dataclass
class Estimate:
    """The fused solution read back from an output bag."""

    trajectory: evaluation.Trajectory
    P: np.ndarray                # (N, 9, 9) published covariance, see the module docstring
    n_fix: int
    n_odom: int
    unpaired: int                # odometry or fix messages without a partner at their stamp


def read_estimate(bag, fix_topic=OUT_FIX, odom_topic=OUT_ODOM):
    """
    Pair the fused NavSatFix and Odometry by header stamp into a Trajectory.

    The node publishes both at the same stamp; the Trajectory has the published covariance.
    """
    fixes, odoms = {}, {}
    with open_bag(bag) as reader:
        conns = [c for c in reader.connections if c.topic in (fix_topic, odom_topic)]
        if not conns:
            raise ValueError(f'{bag}: neither {fix_topic} nor {odom_topic} in the bag')
        for conn, _, raw in messages_of(reader, conns):
            msg = reader.deserialize(raw, conn.msgtype)
            key = (msg.header.stamp.sec, msg.header.stamp.nanosec)
            (fixes if conn.topic == fix_topic else odoms)[key] = msg
    keys = sorted(set(fixes) & set(odoms))
    rows = {k: [] for k in ('t', 'lat', 'lon', 'h', 'vel_ned', 'quat_nb')}
    P = np.zeros((len(keys), 9, 9))
    for i, key in enumerate(keys):
        f, o = fixes[key], odoms[key]
        q_nb, vel_ned, mat_ned_flu = odometry_attitude_velocity(o)
        for name, v in (('t', stamps.stamp_to_sec(f.header.stamp)),
                        ('lat', math.radians(f.latitude)),
                        ('lon', math.radians(f.longitude)), ('h', f.altitude),
                        ('vel_ned', vel_ned), ('quat_nb', q_nb)):
            rows[name].append(v)
        P[i] = odometry_covariance(o, mat_ned_flu)
    n = len(keys)
    traj = evaluation.Trajectory(
        t=np.asarray(rows['t'], dtype=float), lat=np.asarray(rows['lat'], dtype=float),
        lon=np.asarray(rows['lon'], dtype=float), h=np.asarray(rows['h'], dtype=float),
        vel_ned=np.asarray(rows['vel_ned'], dtype=float).reshape(n, 3),
        quat_nb=np.asarray(rows['quat_nb'], dtype=float).reshape(n, 4))
    return Estimate(traj, P, len(fixes), len(odoms),
                    len(fixes) + len(odoms) - 2 * len(keys))


def read_truth_and_fixes(bag, fix_topic='/gnss/fix'):
    """
    Read the truth and the GNSS fixes of an input bag.

    Returns (truth Trajectory or None, (lat, lon, h) arrays of the GNSS fixes
    [rad, rad, m], fix stamps [s]).
    """
    truth = TruthCollector()
    fix = {k: [] for k in ('t', 'lat', 'lon', 'h')}
    with open_bag(bag) as reader:
        # each topic of the type it is read as (another type there is not what it names)
        types = {TRUTH_FIX: NAVSATFIX, TRUTH_ODOM: ODOMETRY, fix_topic: NAVSATFIX}
        conns = [c for c in reader.connections if types.get(c.topic) == c.msgtype]
        for conn, _, raw in messages_of(reader, conns):
            msg = reader.deserialize(raw, conn.msgtype)
            if conn.topic == TRUTH_FIX:
                truth.add_fix(msg)
            elif conn.topic == TRUTH_ODOM:
                truth.add_odometry(msg)
            elif math.isfinite(msg.latitude) and msg.status.status >= 0:
                fix['t'].append(stamps.stamp_to_sec(msg.header.stamp))
                fix['lat'].append(math.radians(msg.latitude))
                fix['lon'].append(math.radians(msg.longitude))
                fix['h'].append(msg.altitude)
    return (truth.trajectory(), tuple(np.asarray(fix[k]) for k in ('lat', 'lon', 'h')),
            np.asarray(fix['t']))


def position_accuracy(t, lat, lon, h, truth, t_start=None):
    """
    Horizontal and vertical position errors against truth positions: RMSE, max, p95 [m].

    ``t, lat, lon, h``: the estimate [s, rad, rad, m]; ``truth``: `TruthCollector.positions`
    (a position-only truth, or the position of a full one).  Epochs outside the truth's time
    span, and before ``t_start``, are left out; the truth is interpolated linearly.  The
    error is the local-level difference at the truth position [Groves eq. 2.119].
    Returns a dict (``n_epochs`` 0, no figures and the two time spans when none is left).
    """
    t = np.asarray(t, dtype=float)
    keep = (t >= truth['t'][0]) & (t <= truth['t'][-1])
    if t_start is not None:
        keep &= t >= t_start
    out = {'n_epochs': int(keep.sum())}
    if not out['n_epochs']:
        # why: the spans [s] of both (a truth on another clock than the output's)
        out['truth_span_s'] = (float(truth['t'][0]), float(truth['t'][-1]))
        if len(t):
            out['estimate_span_s'] = (float(t[0]), float(t[-1]))
        return out
    t = t[keep]
    lat_t = np.interp(t, truth['t'], truth['lat'])
    lon_t = np.interp(t, truth['t'], np.unwrap(truth['lon']))
    h_t = np.interp(t, truth['t'], truth['h'])
    s2 = np.sin(lat_t) ** 2
    r_n = earth.A / np.sqrt(1.0 - earth.E2 * s2)
    r_m = r_n * (1.0 - earth.E2) / (1.0 - earth.E2 * s2)
    d_lon = np.angle(np.exp(1j * (np.asarray(lon, dtype=float)[keep] - lon_t)))
    north = (np.asarray(lat, dtype=float)[keep] - lat_t) * (r_m + h_t)
    east = d_lon * (r_n + h_t) * np.cos(lat_t)
    for name, err in (('horizontal', np.hypot(north, east)),
                      ('vertical', np.abs(np.asarray(h, dtype=float)[keep] - h_t))):
        out[f'{name}_rmse_m'] = float(np.sqrt(np.mean(err ** 2)))
        out[f'{name}_max_m'] = float(err.max())
        out[f'{name}_p95_m'] = float(np.percentile(err, 95))
    return out


def detect_outages(fix_times, factor=5.0, min_gap=2.0):
    """GNSS outage windows: gaps between fixes longer than ``factor`` x the median interval."""
    t = np.unique(np.asarray(fix_times, dtype=float))
    if t.size < 3:
        return ()
    dt = np.diff(t)
    limit = max(factor * float(np.median(dt)), min_gap)
    return tuple((float(a), float(b)) for a, b, d in zip(t[:-1], t[1:], dt) if d > limit)


@dataclasses.dataclass
class Evaluation:
    """`evaluate_bags` output: metrics over all epochs and outside the outages."""

    metrics: evaluation.Metrics
    metrics_outside_outages: evaluation.Metrics
    outages: tuple
    estimate: Estimate
    truth: evaluation.Trajectory
    fixes: tuple


def evaluate_bags(out_bag, truth_bag, fix_topic='/gnss/fix', eval_start=60.0,
                  after_outage=30.0, out_fix_topic=OUT_FIX, out_odom_topic=OUT_ODOM):
    """
    Evaluate ``out_bag`` against the truth in ``truth_bag``.

    Errors count from ``eval_start`` s after the first output; the 'outside' metrics also leave out
    each outage and the ``after_outage`` s after it (the re-convergence).
    """
    truth, fixes, fix_t = read_truth_and_fixes(truth_bag, fix_topic)
    if truth is None:
        raise ValueError(f'{truth_bag}: no ground truth (both {TRUTH_FIX} and {TRUTH_ODOM}, '
                         'which evaluate needs; replay also reports the position accuracy '
                         f'against {TRUTH_FIX} alone)')
    est = read_estimate(out_bag, out_fix_topic, out_odom_topic)
    if len(est.trajectory.t) == 0:
        raise ValueError(f'{out_bag}: no fused solution (paired {out_fix_topic} and '
                         f'{out_odom_topic} messages)')
    outages = detect_outages(fix_t)
    tr = est.trajectory
    t_start = float(tr.t[0]) + eval_start
    m_all = evaluation.evaluate(tr, truth, P=est.P, outages=outages, t_start=t_start)
    keep = np.ones(len(tr.t), dtype=bool)
    for a, b in outages:
        keep &= (tr.t < a) | (tr.t > b + after_outage)
    m_out = evaluation.evaluate(tr.select(keep), truth, P=est.P[keep], t_start=t_start)
    return Evaluation(m_all, m_out, outages, est, truth, fixes)
