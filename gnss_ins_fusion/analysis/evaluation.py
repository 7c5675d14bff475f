"""
Accuracy and consistency metrics of a navigation solution against ground truth.

Errors follow `gnss_ins_fusion.core.nav.state.error_between` exactly (error = estimate - truth):
    position  NED [m]: ((R_M+h) dlat, (R_N+h) cos(lat) dlon, -dh) at the true position
    velocity  NED [m/s]
    attitude  phi [rad] from the skew part of C_est C_true^T = I - [phi x]
here vectorised over epochs.  Roll/pitch/heading RMSE use wrapped Euler differences.

Consistency [Bar-Shalom, Li, Kirubarajan, Estimation with Applications to Tracking and
Navigation, 2001, Sec. 5.4]: NEES e^T P^-1 e is chi-square with dof degrees of freedom for a
consistent filter; the average over N Monte Carlo runs times N is chi-square with N*dof, giving
the two-sided band of `nees_band`.  NIS (innovation) is checked per measurement kind.
"""

import dataclasses
import json
import math

from gnss_ins_fusion.core.filter.distributions import chi2_ppf
from gnss_ins_fusion.core.nav import earth
import numpy as np

RAD2DEG = 180.0 / math.pi
_FIELDS = ('t', 'lat', 'lon', 'h', 'vel_ned', 'quat_nb')


@dataclasses.dataclass
class Trajectory:
    """
    A navigation time series.

    t (N,) [s], lat, lon (N,) [rad], h (N,) [m], vel_ned (N, 3) [m/s], quat_nb (N, 4)
    [w, x, y, z].
    """

    t: np.ndarray
    lat: np.ndarray
    lon: np.ndarray
    h: np.ndarray
    vel_ned: np.ndarray
    quat_nb: np.ndarray

    @staticmethod
    def of(obj):
        """Make a Trajectory of a Trajectory, a mapping or any object with the six fields."""
        get = obj.__getitem__ if isinstance(obj, dict) else lambda k: getattr(obj, k)
        return Trajectory(*(np.asarray(get(k), dtype=float) for k in _FIELDS))

    def select(self, mask):
        """Return the epochs where ``mask`` is true."""
        return Trajectory(*(getattr(self, k)[mask] for k in _FIELDS))


def nees_band(dof, n_runs=1, alpha=0.05):
    """
    Two-sided (1 - alpha) band of the N-run average NEES (or NIS) of ``dof`` dimensions.

    lo = chi2.ppf(alpha/2, N dof) / N,  hi = chi2.ppf(1 - alpha/2, N dof) / N
    [Bar-Shalom Sec. 5.4.2].
    """
    k = n_runs * dof
    return (chi2_ppf(alpha / 2.0, k) / n_runs,
            chi2_ppf(1.0 - alpha / 2.0, k) / n_runs)


def quat_to_mat_batch(q):
    """(N, 4) unit quaternions [w, x, y, z] to (N, 3, 3) matrices [Groves eq. 2.34]."""
    q = np.asarray(q, dtype=float)
    q = q / np.linalg.norm(q, axis=1, keepdims=True)
    w, x, y, z = q.T
    return np.stack([
        np.stack([w * w + x * x - y * y - z * z, 2 * (x * y - w * z), 2 * (x * z + w * y)], -1),
        np.stack([2 * (x * y + w * z), w * w - x * x + y * y - z * z, 2 * (y * z - w * x)], -1),
        np.stack([2 * (x * z - w * y), 2 * (y * z + w * x), w * w - x * x - y * y + z * z], -1),
    ], axis=1)


def mat_to_euler_batch(m):
    """(N, 3, 3) mat_nb to (N, 3) ZYX Euler (roll, pitch, yaw) [rad] [Groves eq. 2.23]."""
    roll = np.arctan2(m[:, 2, 1], m[:, 2, 2])
    pitch = np.arctan2(-m[:, 2, 0], np.hypot(m[:, 2, 1], m[:, 2, 2]))
    yaw = np.arctan2(m[:, 1, 0], m[:, 0, 0])
    return np.stack([roll, pitch, yaw], axis=-1)


def _wrap(a):
    """Wrap to (-pi, pi] (same as attitude.wrap_angle)."""
    return -((-a + math.pi) % (2.0 * math.pi) - math.pi)


def _slerp(q0, q1, u):
    """Row-wise spherical linear interpolation of (N, 4) quaternions, u in [0, 1] (N,)."""
    d = np.sum(q0 * q1, axis=1)
    q1 = np.where(d[:, None] < 0.0, -q1, q1)          # shortest path
    d = np.abs(d).clip(max=1.0)
    ang = np.arccos(d)
    s = np.sin(ang)
    small = s < 1e-9
    s = np.where(small, 1.0, s)
    k0 = np.where(small, 1.0 - u, np.sin((1.0 - u) * ang) / s)
    k1 = np.where(small, u, np.sin(u * ang) / s)
    q = k0[:, None] * q0 + k1[:, None] * q1
    return q / np.linalg.norm(q, axis=1, keepdims=True)


def interpolate_truth(truth, t, attitude='slerp'):
    """
    Interpolate the truth at times ``t`` (inside the truth span).

    Linear for lat, unwrapped lon, h and velocity; ``attitude`` = 'slerp' or 'nearest' for
    quat_nb.
    """
    tr = Trajectory.of(truth)
    t = np.asarray(t, dtype=float)
    lon = np.unwrap(tr.lon)
    vel = np.stack([np.interp(t, tr.t, tr.vel_ned[:, k]) for k in range(3)], axis=-1)
    i = np.clip(np.searchsorted(tr.t, t, side='right') - 1, 0, max(len(tr.t) - 2, 0))
    if len(tr.t) < 2:
        q = np.repeat(tr.quat_nb[:1], len(t), axis=0)
    else:
        u = ((t - tr.t[i]) / (tr.t[i + 1] - tr.t[i])).clip(0.0, 1.0)
        if attitude == 'slerp':
            q = _slerp(tr.quat_nb[i], tr.quat_nb[i + 1], u)
        elif attitude == 'nearest':
            q = tr.quat_nb[np.where(u < 0.5, i, i + 1)]
        else:
            raise ValueError(f'unknown attitude interpolation {attitude!r}')
    return Trajectory(t, np.interp(t, tr.t, tr.lat), _wrap(np.interp(t, tr.t, lon)),
                      np.interp(t, tr.t, tr.h), vel, q)


def nav_errors(est, truth):
    """
    Compute the (N, 9) errors [POS NED m, VEL m/s, ATT phi rad] of two aligned trajectories.

    The trajectories are time-aligned; vectorised `state.error_between` (same formulas, same
    convention).
    """
    e, r = Trajectory.of(est), Trajectory.of(truth)
    s2 = np.sin(r.lat) ** 2
    r_n = earth.A / np.sqrt(1.0 - earth.E2 * s2)              # [Groves eq. 2.106]
    r_m = r_n * (1.0 - earth.E2) / (1.0 - earth.E2 * s2)      # [Groves eq. 2.105]
    pos = np.stack([(e.lat - r.lat) * (r_m + r.h),
                    _wrap(e.lon - r.lon) * (r_n + r.h) * np.cos(r.lat),
                    -(e.h - r.h)], axis=-1)                    # [Groves eq. 2.119]
    m = quat_to_mat_batch(e.quat_nb) @ np.swapaxes(quat_to_mat_batch(r.quat_nb), 1, 2)
    phi = 0.5 * np.stack([m[:, 1, 2] - m[:, 2, 1], m[:, 2, 0] - m[:, 0, 2],
                          m[:, 0, 1] - m[:, 1, 0]], axis=-1)
    return np.concatenate([pos, e.vel_ned - r.vel_ned, phi], axis=1)


def _quad(P, e):
    """Per-epoch e^T P^-1 e for stacks P (N, k, k), e (N, k)."""
    try:
        x = np.linalg.solve(P, e[..., None])[..., 0]
    except np.linalg.LinAlgError:
        x = np.einsum('nij,nj->ni', np.linalg.pinv(P, hermitian=True), e)
    return np.einsum('ni,ni->n', e, x)


def _rms(x):
    return float(np.sqrt(np.mean(x ** 2))) if x.size else math.nan


@dataclasses.dataclass
class Metrics:
    """
    Scalar metrics of one run (NaN when not computable).

    ``series`` holds per-epoch arrays (t, horiz_err_m, nees_pos, nees_full) for `aggregate`
    and is not serialised.
    """

    n_epochs: int = 0
    t_start: float = math.nan                  # [s] first evaluated epoch
    t_end: float = math.nan                    # [s] last evaluated epoch
    horiz_rmse_m: float = math.nan
    vert_rmse_m: float = math.nan
    pos3d_rmse_m: float = math.nan
    horiz_max_m: float = math.nan
    vel_rmse_m_s: float = math.nan              # 3-D
    roll_rmse_deg: float = math.nan
    pitch_rmse_deg: float = math.nan
    heading_rmse_deg: float = math.nan          # wrapped
    outage_drift_m: list = dataclasses.field(default_factory=list)  # max horiz err per outage
    outage_drift_max_m: float = math.nan
    outage_drift_median_m: float = math.nan
    nees_pos_mean: float = math.nan             # 3 dof
    nees_pos_lo: float = math.nan
    nees_pos_hi: float = math.nan
    nees_pos_in_band: float = math.nan          # fraction of epochs inside [lo, hi]
    nees_full_mean: float = math.nan            # 9 dof
    nees_full_lo: float = math.nan
    nees_full_hi: float = math.nan
    nees_full_in_band: float = math.nan
    nis: dict = dataclasses.field(default_factory=dict)   # kind -> stats (see `evaluate`)
    series: dict = dataclasses.field(default_factory=dict, repr=False, compare=False)

    def to_dict(self):
        """Return a JSON-ready dict (`json_ready`: NaN and inf -> None, ``series`` dropped)."""
        return {f.name: json_ready(getattr(self, f.name))
                for f in dataclasses.fields(self) if f.name != 'series'}

    @staticmethod
    def from_dict(d):
        """Inverse of `to_dict` (None -> NaN)."""
        def nan(v):
            if isinstance(v, dict):
                return {k: nan(x) for k, x in v.items()}
            if isinstance(v, list):
                return [nan(x) for x in v]
            return math.nan if v is None else v
        names = {f.name for f in dataclasses.fields(Metrics)} - {'series'}
        return Metrics(**{k: nan(v) for k, v in d.items() if k in names})


def evaluate(est, truth, P=None, nis=None, outages=(), t_start=None, t_end=None,
             attitude='slerp'):
    """
    Compare an estimate with (denser) ground truth.

    Parameters
    ----------
    est, truth : Trajectory, dict or object with fields t, lat, lon, h, vel_ned, quat_nb
        Estimate epochs outside the truth time span are dropped (no extrapolation).
    P : array_like, shape (N, k, k), k >= 9, optional
        Estimate covariance per epoch whose first 9 states are POS, VEL, ATT (the
        `StateIndex` order) [m^2, m^2/s^2, rad^2], for NEES.
    nis : iterable of (kind, nis, dof, accepted) or (t, kind, nis, dof, accepted), optional
        Innovation records; the 5-tuple form is windowed by t_start/t_end like the states.
        Per kind: n, accepted_frac, nis_mean, dof_mean, nis_over_dof (sum nis / sum dof) and
        frac_above_95 (nis > chi2.ppf(0.95, dof)).
    outages : iterable of (t0, t1), optional
        GNSS outage windows [s]; drift = max horizontal error with t0 <= t <= t1.
    t_start, t_end : float, optional
        Evaluate only t_start <= t <= t_end (e.g. after convergence).
    attitude : {'slerp', 'nearest'}
        Truth attitude interpolation.

    Returns
    -------
    Metrics

    """
    e = Trajectory.of(est)
    tr = Trajectory.of(truth)
    mask = (e.t >= tr.t[0]) & (e.t <= tr.t[-1])
    if t_start is not None:
        mask &= e.t >= t_start
    if t_end is not None:
        mask &= e.t <= t_end
    e = e.select(mask)
    m = Metrics(n_epochs=int(mask.sum()))
    m.nis = _nis_stats(nis, t_start, t_end)
    if m.n_epochs == 0:
        return m
    ref = interpolate_truth(tr, e.t, attitude)
    err = nav_errors(e, ref)
    horiz = np.hypot(err[:, 0], err[:, 1])
    m.t_start, m.t_end = float(e.t[0]), float(e.t[-1])
    m.horiz_rmse_m = _rms(horiz)
    m.vert_rmse_m = _rms(err[:, 2])
    m.pos3d_rmse_m = _rms(np.linalg.norm(err[:, :3], axis=1))
    m.horiz_max_m = float(horiz.max())
    m.vel_rmse_m_s = _rms(np.linalg.norm(err[:, 3:6], axis=1))
    d_eul = _wrap(mat_to_euler_batch(quat_to_mat_batch(e.quat_nb))
                  - mat_to_euler_batch(quat_to_mat_batch(ref.quat_nb)))
    m.roll_rmse_deg, m.pitch_rmse_deg, m.heading_rmse_deg = (
        _rms(d_eul[:, k]) * RAD2DEG for k in range(3))
    for t0, t1 in outages:
        inside = (e.t >= t0) & (e.t <= t1)
        m.outage_drift_m.append(float(horiz[inside].max()) if inside.any() else math.nan)
    drifts = np.array([d for d in m.outage_drift_m if not math.isnan(d)])
    if drifts.size:
        m.outage_drift_max_m = float(drifts.max())
        m.outage_drift_median_m = float(np.median(drifts))
    m.series = {'t': e.t, 'horiz_err_m': horiz}
    if P is not None:
        P = np.asarray(P, dtype=float)[mask][:, :9, :9]
        for name, sl, dof in (('pos', slice(0, 3), 3), ('full', slice(0, 9), 9)):
            nees = _quad(P[:, sl, sl], err[:, sl])
            lo, hi = nees_band(dof, 1)
            m.series['nees_' + name] = nees
            setattr(m, f'nees_{name}_mean', float(nees.mean()))
            setattr(m, f'nees_{name}_lo', lo)
            setattr(m, f'nees_{name}_hi', hi)
            setattr(m, f'nees_{name}_in_band', float(np.mean((nees >= lo) & (nees <= hi))))
    return m


def _nis_stats(records, t_start, t_end):
    """Per-kind NIS statistics (see `evaluate`)."""
    groups = {}
    for rec in records or ():
        if len(rec) == 5:
            t, kind, val, dof, acc = rec
            if (t_start is not None and t < t_start) or (t_end is not None and t > t_end):
                continue
        else:
            kind, val, dof, acc = rec
        groups.setdefault(str(kind), []).append((float(val), int(dof), bool(acc)))
    out = {}
    for kind, rows in sorted(groups.items()):
        val, dof, acc = (np.array(c) for c in zip(*rows))
        out[kind] = {'n': int(val.size), 'accepted_frac': float(acc.mean()),
                     'nis_mean': float(val.mean()), 'dof_mean': float(dof.mean()),
                     'nis_over_dof': float(val.sum() / dof.sum()),
                     'frac_above_95': float(np.mean(val > chi2_ppf(0.95, dof)))}
    return out


_SCALARS = [f.name for f in dataclasses.fields(Metrics)
            if f.type in (float, int, 'float', 'int')]


def aggregate(metrics_list):
    """
    Monte Carlo summary of several runs' `Metrics` (a JSON-ready dict).

    Returns ``{'n_runs', 'scalars': {key: {'mean', 'median', 'max'}}, 'mc_nees': {'pos',
    'full': {'mean', 'lo', 'hi', 'in_band', 'per_epoch'}}}``.  The Monte Carlo NEES is the
    per-epoch average over runs (when all runs share the same epochs) checked against
    `nees_band`(dof, n_runs); otherwise the average of the run means is given with that band.
    """
    runs = list(metrics_list)
    n = len(runs)
    out = {'n_runs': n, 'scalars': {}, 'mc_nees': {}}
    for key in _SCALARS:
        v = np.array([getattr(r, key) for r in runs], dtype=float)
        v = v[~np.isnan(v)]
        out['scalars'][key] = ({'mean': float(v.mean()), 'median': float(np.median(v)),
                                'max': float(v.max())} if v.size else
                               {'mean': None, 'median': None, 'max': None})
    for name, dof in (('pos', 3), ('full', 9)):
        if n == 0 or any(math.isnan(getattr(r, f'nees_{name}_mean')) for r in runs):
            continue
        lo, hi = nees_band(dof, n)
        series = [r.series.get('nees_' + name) for r in runs]
        ts = [r.series.get('t') for r in runs]
        same = all(s is not None and t is not None and len(t) == len(ts[0])
                   and np.allclose(t, ts[0]) for s, t in zip(series, ts))
        have = all(s is not None and t is not None and len(t) > 1 for s, t in zip(series, ts))
        if have and not same:
            # runs started at slightly different times: resample every run's NEES onto the
            # first run's epochs inside the common time span (linear interpolation)
            t0 = max(t[0] for t in ts)
            t1 = min(t[-1] for t in ts)
            grid = ts[0][(ts[0] >= t0) & (ts[0] <= t1)]
            if grid.size > 1:
                series = [np.interp(grid, t, s) for s, t in zip(series, ts)]
                same = True
        if same:
            avg = np.mean(np.stack(series), axis=0)
            out['mc_nees'][name] = {'mean': float(avg.mean()), 'lo': lo, 'hi': hi,
                                    'in_band': float(np.mean((avg >= lo) & (avg <= hi))),
                                    'per_epoch': True}
        else:
            avg = float(np.mean([getattr(r, f'nees_{name}_mean') for r in runs]))
            out['mc_nees'][name] = {'mean': avg, 'lo': lo, 'hi': hi,
                                    'in_band': float(lo <= avg <= hi), 'per_epoch': False}
    return out


def json_ready(obj):
    """
    Return ``obj`` as strict JSON values, recursively.

    NaN and inf become None, numpy scalars Python numbers; dicts, lists and tuples are walked.
    """
    if isinstance(obj, dict):
        return {k: json_ready(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [json_ready(v) for v in obj]
    if isinstance(obj, (float, np.floating)):
        return float(obj) if math.isfinite(obj) else None
    return int(obj) if isinstance(obj, np.integer) else obj


def json_value(x):
    """Return ``x`` as a JSON value (`json.dumps` ``default``): numpy scalars as numbers."""
    if isinstance(x, (np.floating, np.integer)):
        return x.item()
    if isinstance(x, float) and not math.isfinite(x):
        return None
    return str(x)


def to_json(metrics, path):
    """Write `Metrics` (or an `aggregate` dict) to ``path`` as standard JSON (NaN -> null)."""
    d = metrics.to_dict() if isinstance(metrics, Metrics) else metrics
    with open(path, 'w', encoding='utf-8') as fh:
        json.dump(d, fh, indent=2, sort_keys=False, allow_nan=False)


def from_json(path):
    """Read `Metrics` written by `to_json` (an aggregate dict is returned as a dict)."""
    with open(path, encoding='utf-8') as fh:
        d = json.load(fh)
    return d if 'scalars' in d else Metrics.from_dict(d)
