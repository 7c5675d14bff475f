"""
What the real-recording benches share: bag writing, noise, scoring, windowed NIS, runs.

`bench/real_car.py` (gnss_imu_car/drive_0708) and `bench/real_comma.py` (comma2k19/seg40)
convert a recording into a ROS 2 bag with the topics the product reads (`BagBuilder`: the
conventions of `gnss_ins_fusion.drivers.sim_bag`: sensor_msgs/Imu in the IMU's own axes,
NavSatFix with an ENU covariance, TwistWithCovarianceStamped ENU GNSS velocity,
nav_msgs/Odometry wheel speed in the body FLU twist, the reference as /ground_truth/fix), then
run it through `gnss_ins_fusion.drivers.replay.replay` (the product path) and once more
through the replay's own reader (`bag_input.read_events`) into an `InsEngine` whose
innovations are recorded, for the windowed NIS (`engine_pass`: the same engine, the same
inputs, so its solution equals the replay's).
"""

import math
import os
import pathlib

from _common import ROOT
from gnss_ins_fusion.analysis.cv_baseline import run_cv, to_local
from gnss_ins_fusion.core.config import engine_config
from gnss_ins_fusion.core.engine.ins_engine import InsEngine
from gnss_ins_fusion.core.nav import earth
from gnss_ins_fusion.core.param_spec import REPLAY
from gnss_ins_fusion.core.params import validate
from gnss_ins_fusion.drivers import bag_input
from gnss_ins_fusion.drivers.replay import replay, replay_topics
from gnss_ins_fusion.msgs import imu_in
import numpy as np
from rosbags.rosbag2 import Writer
from rosbags.typesys import get_typestore, Stores

DATA = ROOT.parent / 'shared' / 'data'
TOPIC_IMU, TOPIC_FIX, TOPIC_VEL = '/imu/data', '/gnss/fix', '/gnss/vel'
TOPIC_WHEEL, TOPIC_TRUTH = '/wheel/odom', '/ground_truth/fix'
UNKNOWN_VAR = 1e6          # variance marking an unused twist component (as sim_bag)
NIS_WINDOW = 30.0          # [s] window of the windowed NIS/dof


def data_dir():
    """Return ../shared/data, or raise SystemExit with the reason when it is absent."""
    if not DATA.is_dir():
        raise SystemExit(f'shared data not found at {DATA}')
    return DATA


class BagBuilder:
    """Collect messages as (log time, topic, CDR bytes) and write them as one rosbag2."""

    _TYPES = {TOPIC_IMU: 'sensor_msgs/msg/Imu', TOPIC_FIX: 'sensor_msgs/msg/NavSatFix',
              TOPIC_VEL: 'geometry_msgs/msg/TwistWithCovarianceStamped',
              TOPIC_WHEEL: 'nav_msgs/msg/Odometry', TOPIC_TRUTH: 'sensor_msgs/msg/NavSatFix'}

    def __init__(self):
        self.ts = get_typestore(Stores.ROS2_JAZZY)
        self.ty = self.ts.types
        self.records = []
        st = self.ty['sensor_msgs/msg/NavSatStatus']
        self._fix_status = st(status=st.STATUS_FIX, service=st.SERVICE_GPS)
        self._truth_status = st(status=st.STATUS_GBAS_FIX, service=st.SERVICE_GPS)

    def _header(self, t, frame_id):
        ns = int(round(t * 1e9))
        stamp = self.ty['builtin_interfaces/msg/Time'](sec=ns // 1_000_000_000,
                                                       nanosec=ns % 1_000_000_000)
        return self.ty['std_msgs/msg/Header'](stamp=stamp, frame_id=frame_id), ns

    def _vec(self, v):
        return self.ty['geometry_msgs/msg/Vector3'](x=float(v[0]), y=float(v[1]),
                                                    z=float(v[2]))

    def _add(self, log_t, topic, msg):
        self.records.append((int(round(log_t * 1e9)), topic,
                             self.ts.serialize_cdr(msg, msg.__msgtype__)))

    def imu(self, t, gyro, accel, frame_id='imu_link'):
        """Add a sensor_msgs/Imu: rates [rad/s] and specific force [m/s^2] in the IMU's axes."""
        header, _ = self._header(t, frame_id)
        cov_o = np.zeros(9)
        cov_o[0] = -1.0                                  # no orientation
        q = self.ty['geometry_msgs/msg/Quaternion'](x=0.0, y=0.0, z=0.0, w=1.0)
        self._add(t, TOPIC_IMU, self.ty['sensor_msgs/msg/Imu'](
            header=header, orientation=q, orientation_covariance=cov_o,
            angular_velocity=self._vec(gyro), angular_velocity_covariance=np.zeros(9),
            linear_acceleration=self._vec(accel), linear_acceleration_covariance=np.zeros(9)))

    def _navsatfix(self, t, lat_deg, lon_deg, h, cov_enu, frame_id, status):
        header, _ = self._header(t, frame_id)
        fix_t = self.ty['sensor_msgs/msg/NavSatFix']
        return fix_t(header=header, status=status, latitude=float(lat_deg),
                     longitude=float(lon_deg), altitude=float(h),
                     position_covariance=np.asarray(cov_enu, dtype=float).ravel(),
                     position_covariance_type=fix_t.COVARIANCE_TYPE_KNOWN)

    def fix(self, t, lat_deg, lon_deg, h, cov_enu, arrival=None):
        """Add a NavSatFix stamped ``t``, logged at ``arrival`` (default ``t``)."""
        self._add(t if arrival is None else arrival, TOPIC_FIX, self._navsatfix(
            t, lat_deg, lon_deg, h, cov_enu, 'gnss_link', self._fix_status))

    def truth(self, t, lat_deg, lon_deg, h):
        """Add a reference position as /ground_truth/fix (zero covariance)."""
        self._add(t, TOPIC_TRUTH, self._navsatfix(t, lat_deg, lon_deg, h, np.zeros(9),
                                                  'base_link', self._truth_status))

    def velocity(self, t, vel_enu, cov_enu, arrival=None):
        """Add a GNSS antenna velocity, ENU, with its 3x3 covariance (a Twist message)."""
        header, _ = self._header(t, 'gnss_link')
        cov6 = np.zeros((6, 6))
        cov6[:3, :3] = cov_enu
        cov6[3:, 3:] = np.eye(3) * UNKNOWN_VAR
        twist = self.ty['geometry_msgs/msg/Twist'](linear=self._vec(vel_enu),
                                                   angular=self._vec((0.0, 0.0, 0.0)))
        self._add(t if arrival is None else arrival, TOPIC_VEL,
                  self.ty['geometry_msgs/msg/TwistWithCovarianceStamped'](
                      header=header, twist=self.ty['geometry_msgs/msg/TwistWithCovariance'](
                          twist=twist, covariance=cov6.ravel())))

    def wheel_speed(self, t, speed, sigma):
        """Add a wheel-odometry forward speed (nav_msgs/Odometry twist, body FLU); no yaw rate."""
        header, _ = self._header(t, 'odom')
        cov6 = np.eye(6) * UNKNOWN_VAR
        cov6[0, 0] = sigma ** 2
        ty = self.ty
        pose = ty['geometry_msgs/msg/PoseWithCovariance'](
            pose=ty['geometry_msgs/msg/Pose'](
                position=ty['geometry_msgs/msg/Point'](x=0.0, y=0.0, z=0.0),
                orientation=ty['geometry_msgs/msg/Quaternion'](x=0.0, y=0.0, z=0.0, w=1.0)),
            covariance=(np.eye(6) * UNKNOWN_VAR).ravel())
        twist = ty['geometry_msgs/msg/TwistWithCovariance'](
            twist=ty['geometry_msgs/msg/Twist'](linear=self._vec((speed, 0.0, 0.0)),
                                                angular=self._vec((0.0, 0.0, 0.0))),
            covariance=cov6.ravel())
        self._add(t, TOPIC_WHEEL, ty['nav_msgs/msg/Odometry'](
            header=header, child_frame_id='base_link', pose=pose, twist=twist))

    def write(self, path):
        """Write the bag directory ``path`` (must not exist); return messages per topic."""
        self.records.sort(key=lambda r: r[0])
        counts = {}
        with Writer(pathlib.Path(path), version=9) as writer:
            conns = {}
            for topic in dict.fromkeys(r[1] for r in self.records):
                conns[topic] = writer.add_connection(topic, self._TYPES[topic],
                                                     typestore=self.ts)
            for log_ns, topic, raw in self.records:
                writer.write(conns[topic], log_ns, raw)
                counts[topic] = counts.get(topic, 0) + 1
        return counts


def gauss_markov(rng, n, dt, sigma, tau):
    """
    Return (n,) samples of a first-order Gauss-Markov process at interval ``dt``.

    Stationary from the first sample: x_k+1 = phi x_k + w_k, phi = exp(-dt/tau),
    var(w) = sigma^2 (1 - phi^2) [Groves Sec. 3.5 / Gelb].
    """
    phi = math.exp(-dt / tau)
    w = rng.standard_normal(n) * sigma * math.sqrt(1.0 - phi * phi)
    x = np.empty(n)
    x[0] = rng.standard_normal() * sigma
    for k in range(1, n):
        x[k] = phi * x[k - 1] + w[k]
    return x


def horizontal_errors(t, lat, lon, ref_t, ref_lat, ref_lon, max_gap=0.6):
    """
    Horizontal distance [m] of (lat, lon) [rad] from the reference interpolated at ``t``.

    NaN where ``t`` is outside the reference or between reference epochs further apart than
    ``max_gap`` [s] (no interpolation across the reference's own gaps).
    """
    t = np.asarray(t, dtype=float)
    la = np.interp(t, ref_t, ref_lat)
    lo = np.interp(t, ref_t, ref_lon)
    d = _ned_offsets(lat, lon, la, lo)
    err = np.hypot(d[:, 0], d[:, 1])
    k = np.searchsorted(ref_t, t)
    ok = (k > 0) & (k < len(ref_t))
    kk = np.clip(k, 1, len(ref_t) - 1)
    ok &= (ref_t[kk] - ref_t[kk - 1]) <= max_gap
    err[~ok] = np.nan
    return err


def _ned_offsets(lat, lon, lat_ref, lon_ref):
    """
    North and east offsets [m] of (lat, lon) from per-epoch references.

    Radii at the mean latitude [Groves eq. 2.119]: a recording spans a few km at most.
    """
    lat, lon = np.asarray(lat, dtype=float), np.asarray(lon, dtype=float)
    r_m, r_n = earth.radii(float(np.mean(lat_ref)))
    return np.column_stack([(lat - lat_ref) * r_m, (lon - lon_ref) * r_n * np.cos(lat_ref)])


def inside_windows(t, windows):
    """Return whether each time of ``t`` lies in one of the [a, b) ``windows``."""
    m = np.zeros(len(t), dtype=bool)
    for a, b in windows:
        m |= (t >= a) & (t < b)
    return m


def score_gap(sol, truth, gap):
    """
    Score a logging gap: whether and when output resumes, and the RMSE after it.

    ``sol`` {t [s], lat, lon [rad]}; ``truth`` {t, lat, lon [deg]}; ``gap`` (start, end) in
    seconds after the first truth epoch.
    """
    t_ref = truth['t'][0]
    t = np.asarray(sol['t'])
    end = t_ref + gap[1]
    after = t >= end
    err = horizontal_errors(t, sol['lat'], sol['lon'], truth['t'],
                            np.radians(truth['lat']), np.radians(truth['lon']))
    last_truth = truth['t'][-1]
    return {'gap_s': list(gap), 'output_after_gap': bool(after.any()),
            'resumed_after_s': float(t[after][0] - end) if after.any() else math.nan,
            'output_until_s': float(t[-1] - t_ref) if t.size else math.nan,
            'truth_until_s': float(last_truth - t_ref),
            'rmse_after_gap_m': rms(err[after])}


def causal_average(t, z, var_z, vel=None, var_v=0.0):
    """
    Filter one axis of fix errors causally: the ideal filter of a known motion.

    ``z`` (N,) are the fixes minus the truth [m] at ``t`` [s], variance ``var_z`` each.  The
    filter knows the motion up to the integral of ``vel`` (N,), the errors of a velocity
    [m/s] of variance ``var_v`` (None: the motion exactly, a perfect INS): it is the scalar
    Kalman filter x_k = x_k-1 + vel dt (process variance var_v dt^2), z_k = x_k + noise,
    treating the fixes' noise as white as their marginal covariance says.  Returns its
    estimates (N,) after each fix, i.e. the errors of the filtered position [m].
    """
    x, p = float(z[0]), float(var_z)
    out = np.empty(len(z))
    out[0] = x
    for k in range(1, len(z)):
        dt = t[k] - t[k - 1]
        if vel is not None:
            x += 0.5 * (vel[k] + vel[k - 1]) * dt
            p += var_v * dt * dt
        gain = p / (p + var_z)
        x += gain * (z[k] - x)
        p *= 1.0 - gain
        out[k] = x
    return out


def noise_bounds(truth, fixes, used):
    """
    Return what the degraded fixes allow: RMSE of their parts and of causal filters.

    ``fixes`` from a ``degrade`` with ``white_enu``, ``gm_enu`` (E, N, U noise [m]) and
    ``vel_enu`` (the velocity given to the engine); ``used`` (N,) the fixes scored (outside
    outages).  Rows [m]: the fixes, their white part, their correlated (Gauss-Markov) part;
    ``perfect_motion``: the ideal causal filter that knows the motion exactly (a perfect
    INS: what is left is the mean of the fixes' errors so far, the correlated part
    dominating); ``gnss_velocity``: the same filter knowing the motion only as the integral
    of the degraded GNSS velocity; ``cv_baseline``: `analysis.cv_baseline` (constant
    velocity, no IMU) on the same fixes and velocities.  The first three are fixes' errors;
    the filters are scored at the fixes' epochs.
    """
    white, gm = fixes['white_enu'], fixes['gm_enu']
    noise = white + gm
    var = float(fixes['cov_enu'][0, 0])
    k = np.searchsorted(truth['t'], fixes['t'])
    k = np.clip(k, 0, len(truth['t']) - 1)
    dv = fixes['vel_enu'] - truth['vel_enu'][k]            # the velocity's own errors
    var_v = float(fixes['vel_cov_enu'][0, 0])
    t = fixes['t']

    def h_rms(e):
        return rms(np.hypot(e[used, 0], e[used, 1]))

    ideal = np.column_stack([causal_average(t, noise[:, a], var) for a in (0, 1)])
    vel = np.column_stack([causal_average(t, noise[:, a], var, dv[:, a], var_v)
                           for a in (0, 1)])
    origin = tuple(math.radians(float(x)) for x in (truth['lat'][0], truth['lon'][0])) + (
        float(truth['h'][0]),)
    p = to_local(np.radians(fixes['lat']), np.radians(fixes['lon']), fixes['h'], origin)
    enu_to_ned = np.array([[0.0, 1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, -1.0]])
    cov = enu_to_ned @ fixes['cov_enu'] @ enu_to_ned
    vcov = enu_to_ned @ fixes['vel_cov_enu'] @ enu_to_ned
    v = fixes['vel_enu'] @ enu_to_ned
    stamps = np.flatnonzero(used)
    pos, _, valid, _ = run_cv([(t[j], p[j], cov) for j in stamps],
                              [(t[j], v[j], vcov) for j in stamps], t)
    ref = to_local(np.radians(truth['lat'][k]), np.radians(truth['lon'][k]), truth['h'][k],
                   origin)
    cv = np.column_stack([pos[:, 1] - ref[:, 1], pos[:, 0] - ref[:, 0]])
    cv[~valid] = np.nan
    return {'fixes_m': h_rms(noise), 'white_part_m': h_rms(white), 'gm_part_m': h_rms(gm),
            'perfect_motion_m': h_rms(ideal), 'gnss_velocity_m': h_rms(vel),
            'cv_baseline_m': h_rms(cv)}


def rms(x):
    """Root mean square of the finite values (NaN when none)."""
    x = np.asarray(x, dtype=float)
    x = x[np.isfinite(x)]
    return float(np.sqrt(np.mean(x * x))) if x.size else math.nan


def windowed_nis(records, kind, window=NIS_WINDOW):
    """
    Windowed NIS/dof of one measurement kind: sum(NIS) / sum(dof) in ``window`` [s] windows.

    All updates count (accepted or rejected: the gate's view of consistency).  Returns
    {n, overall, median, p10, p90, windows} (NaN without records).
    """
    rows = [(r.time, r.nis, r.dof) for r in records if r.kind == kind and np.isfinite(r.nis)]
    if not rows:
        return {'n': 0, 'overall': math.nan, 'median': math.nan, 'p10': math.nan,
                'p90': math.nan, 'windows': 0}
    t, nis, dof = (np.array(c, dtype=float) for c in zip(*rows))
    k = np.floor((t - t[0]) / window).astype(int)
    ratios = np.array([nis[k == j].sum() / dof[k == j].sum() for j in np.unique(k)])
    return {'n': len(rows), 'overall': float(nis.sum() / dof.sum()),
            'median': float(np.median(ratios)), 'p10': float(np.percentile(ratios, 10)),
            'p90': float(np.percentile(ratios, 90)), 'windows': int(ratios.size)}


def engine_pass(bag, params):
    """
    Run the bag's events (the replay's reader and conversions) through an `InsEngine`.

    Returns (engine counters, innovation records, solution dict t/lat/lon at 0.1 s).
    """
    p, _ = validate(params, REPLAY)
    cfg = engine_config(p)
    topics = replay_topics(p)
    mount = imu_in.imu_mount(p['input.imu_mount_rpy_deg'])
    engine = InsEngine(cfg)
    records = []
    engine.on_innovation = records.append
    sol = {'t': [], 'lat': [], 'lon': []}
    next_t = None
    for _, _, events in bag_input.read_events(bag, topics, cfg, mount,
                                              tuple(p['input.default_fix_sigma_m'])):
        for ev in events:
            if ev[0] == bag_input.IMU:
                engine.add_imu(ev[1], ev[2], ev[3])
                if engine.kf is None:
                    continue
                if next_t is None or ev[1] >= next_t:
                    next_t = ev[1] + 0.1
                    nav = engine.nav_state()
                    sol['t'].append(nav.t)
                    sol['lat'].append(nav.lat)
                    sol['lon'].append(nav.lon)
            elif ev[0] in (bag_input.FIX, bag_input.MEAS):
                engine.add_measurement(ev[1])
    return dict(engine.counters), records, {k: np.array(v) for k, v in sol.items()}


def run_replay(bag, params):
    """Replay ``bag`` with the product's `replay` (no output bag, in-process reader)."""
    return replay(str(bag), None, params=params, helper=False)


def counter_summary(counters):
    """Return the engine counters a report quotes: accepted/rejected per kind, starts, resets."""
    keys = ('starts', 'resets', 'imu_gap', 'imu_gap_bridged')
    out = {k: counters.get(k, 0) for k in keys}
    for kind in ('gnss_pos', 'gnss_vel', 'nhc', 'zupt', 'zaru', 'odom'):
        for what in ('accepted', 'rejected', 'downweighted'):
            n = counters.get(f'{kind}_{what}', 0)
            if n:
                out[f'{kind}_{what}'] = n
    return out


def nice():
    """Lower this process's priority (the machine is shared)."""
    try:
        os.nice(5)
    except OSError:
        pass
