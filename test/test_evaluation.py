"""Tests of the accuracy/consistency metrics against hand-computed values."""

import math
import time

from gnss_ins_fusion.analysis.evaluation import (aggregate, evaluate, from_json, interpolate_truth,
                                                 Metrics, nav_errors, nees_band, to_json,
                                                 Trajectory)
from gnss_ins_fusion.analysis.metrics_table import format_table
from gnss_ins_fusion.core.nav import earth
from gnss_ins_fusion.core.nav.attitude import euler_to_quat, quat_normalize
from gnss_ins_fusion.core.nav.state import error_between, NavState, perturb, StateIndex
import numpy as np
import pytest
from scipy import stats

LAT0, LON0, H0 = math.radians(45.0), math.radians(7.0), 200.0


def straight_truth(n=2001, dt=0.01, yaw=0.3):
    """Make a dense truth: constant velocity north-east, constant attitude."""
    t = np.arange(n) * dt
    r_m, r_n = earth.radii(LAT0)
    vel = np.tile([3.0, 4.0, 0.0], (n, 1))
    lat = LAT0 + vel[:, 0] * t / (r_m + H0)
    lon = LON0 + vel[:, 1] * t / ((r_n + H0) * math.cos(LAT0))
    q = np.tile(euler_to_quat(0.01, -0.02, yaw), (n, 1))
    return Trajectory(t, lat, lon, np.full(n, H0), vel, q)


def offset(truth, d_ned, t=None):
    """Estimate = truth shifted by a constant NED offset [m] at the truth epochs (or ``t``)."""
    est = interpolate_truth(truth, truth.t if t is None else t)
    r_m, r_n = earth.radii(LAT0)
    est.lat = est.lat + d_ned[0] / (r_m + H0)
    est.lon = est.lon + d_ned[1] / ((r_n + H0) * math.cos(LAT0))
    est.h = est.h - d_ned[2]
    return est


def test_constant_3_4_0_offset_gives_5_m_horizontal():
    truth = straight_truth()
    est = offset(truth, [3.0, 4.0, 0.0], t=truth.t[::10] + 0.003)
    m = evaluate(est, truth)
    assert m.horiz_rmse_m == pytest.approx(5.0, abs=1e-4)
    assert m.vert_rmse_m == pytest.approx(0.0, abs=1e-6)
    assert m.vel_rmse_m_s == pytest.approx(0.0, abs=1e-9)
    assert m.heading_rmse_deg == pytest.approx(0.0, abs=1e-6)
    m2 = evaluate(offset(truth, [0.0, 0.0, -2.0]), truth)
    assert m2.vert_rmse_m == pytest.approx(2.0, abs=1e-4)
    assert m2.pos3d_rmse_m == pytest.approx(2.0, abs=1e-4)


def test_heading_wrap_at_180():
    truth = straight_truth(n=101, yaw=math.radians(179.5))
    est = interpolate_truth(truth, truth.t)
    est.quat_nb = np.tile(euler_to_quat(0.01, -0.02, math.radians(-179.5)), (101, 1))
    m = evaluate(est, truth)
    assert m.heading_rmse_deg == pytest.approx(1.0, abs=1e-6)
    assert m.roll_rmse_deg == pytest.approx(0.0, abs=1e-6)


def test_outage_drift_picks_max_in_window():
    truth = straight_truth()
    est = interpolate_truth(truth, truth.t)
    r_m, _ = earth.radii(LAT0)
    north = np.zeros(truth.t.size)
    north[(truth.t >= 5) & (truth.t <= 8)] = np.linspace(0.0, 6.0, 301)   # peaks at t = 8
    north[(truth.t >= 12) & (truth.t <= 13)] = 2.0
    north[truth.t > 18] = 50.0                        # outside every window
    est.lat = est.lat + north / (r_m + H0)
    m = evaluate(est, truth, outages=[(5.0, 8.0), (12.0, 14.0), (15.0, 16.0), (30.0, 31.0)])
    assert m.outage_drift_m[0] == pytest.approx(6.0, abs=1e-4)
    assert m.outage_drift_m[1] == pytest.approx(2.0, abs=1e-4)
    assert m.outage_drift_m[2] == pytest.approx(0.0, abs=1e-4)
    assert math.isnan(m.outage_drift_m[3])           # no epochs in the window
    assert m.outage_drift_max_m == pytest.approx(6.0, abs=1e-4)
    assert m.outage_drift_median_m == pytest.approx(2.0, abs=1e-4)
    # Time window: only t >= 10 -> the first outage has no epochs.
    mw = evaluate(est, truth, outages=[(5.0, 8.0)], t_start=10.0)
    assert math.isnan(mw.outage_drift_m[0]) and mw.t_start >= 10.0


def test_nav_errors_match_error_between():
    rng = np.random.default_rng(7)
    idx = StateIndex.build()
    truth = straight_truth(n=50)
    est = interpolate_truth(truth, truth.t)
    dxs = []
    for k in range(50):
        nav = NavState(t=truth.t[k], lat=truth.lat[k], lon=truth.lon[k], h=truth.h[k],
                       vel_ned=truth.vel_ned[k], quat_nb=truth.quat_nb[k])
        dx = np.zeros(idx.dim)
        dx[:9] = rng.normal(0.0, [5, 5, 5, 0.1, 0.1, 0.1, 0.01, 0.01, 0.02])
        p = perturb(nav, dx, idx)
        est.lat[k], est.lon[k], est.h[k] = p.lat, p.lon, p.h
        est.vel_ned[k], est.quat_nb[k] = p.vel_ned, p.quat_nb
        dxs.append(error_between(p, nav, idx)[:9])
    np.testing.assert_allclose(nav_errors(est, truth), np.array(dxs), atol=1e-9)


def test_nees_of_consistent_samples_is_in_band():
    rng = np.random.default_rng(8)
    idx = StateIndex.build()
    n = 1500
    truth = straight_truth(n=n)
    est = interpolate_truth(truth, truth.t)
    scale = np.array([2, 2, 3, 0.05, 0.05, 0.05, 1e-3, 1e-3, 3e-3])
    a = scale[:, None] * rng.normal(size=(9, 9)) / 3.0     # correlated, rows scaled
    P0 = a @ a.T + np.diag([0.1] * 3 + [1e-3] * 3 + [1e-7] * 3)
    P = np.tile(P0, (n, 1, 1))
    draws = rng.multivariate_normal(np.zeros(9), P0, n)
    for k in range(n):
        nav = NavState(t=truth.t[k], lat=truth.lat[k], lon=truth.lon[k], h=truth.h[k],
                       vel_ned=truth.vel_ned[k], quat_nb=truth.quat_nb[k])
        dx = np.zeros(idx.dim)
        dx[:9] = draws[k]
        p = perturb(nav, dx, idx)
        est.lat[k], est.lon[k], est.h[k] = p.lat, p.lon, p.h
        est.vel_ned[k], est.quat_nb[k] = p.vel_ned, quat_normalize(p.quat_nb)
    m = evaluate(est, truth, P=P)
    # Time-average over n independent epochs: mean within n-epoch band (n*dof chi-square).
    lo3, hi3 = nees_band(3, n)
    lo9, hi9 = nees_band(9, n)
    assert lo3 < m.nees_pos_mean < hi3
    assert lo9 < m.nees_full_mean < hi9
    assert (m.nees_pos_lo, m.nees_pos_hi) == nees_band(3, 1)
    assert m.nees_pos_in_band == pytest.approx(0.95, abs=0.025)
    assert m.nees_full_in_band == pytest.approx(0.95, abs=0.025)
    # Over-confident P (4x too small) -> NEES ~ 4x.
    m4 = evaluate(est, truth, P=P / 4.0)
    assert m4.nees_full_mean == pytest.approx(4 * m.nees_full_mean, rel=1e-6)


def test_nees_band_values():
    assert nees_band(3, 1) == pytest.approx((stats.chi2.ppf(0.025, 3), stats.chi2.ppf(0.975, 3)))
    lo, hi = nees_band(9, 50, alpha=0.05)
    assert lo == pytest.approx(stats.chi2.ppf(0.025, 450) / 50)
    assert hi == pytest.approx(stats.chi2.ppf(0.975, 450) / 50)
    # Known table values: chi2(3) 2.5 % / 97.5 % points.
    assert nees_band(3)[0] == pytest.approx(0.2158, abs=1e-4)
    assert nees_band(3)[1] == pytest.approx(9.3484, abs=1e-4)


def test_nis_statistics():
    rng = np.random.default_rng(9)
    recs = [('gnss_pos', float(v), 3, True) for v in rng.chisquare(3, 4000)]
    recs += [(1.0, 'gnss_vel', 100.0, 2, False), (50.0, 'gnss_vel', 2.0, 2, True)]
    truth = straight_truth(n=101)
    m = evaluate(interpolate_truth(truth, truth.t), truth, nis=recs, t_start=20.0)
    s = m.nis['gnss_pos']
    assert s['n'] == 4000 and s['accepted_frac'] == 1.0
    assert s['nis_over_dof'] == pytest.approx(1.0, abs=0.05)
    assert s['frac_above_95'] == pytest.approx(0.05, abs=0.012)
    v = m.nis['gnss_vel']                          # the t = 1 record is before t_start
    assert v['n'] == 1 and v['nis_mean'] == 2.0 and v['frac_above_95'] == 0.0


def test_json_round_trip_and_table(tmp_path):
    truth = straight_truth()
    est = offset(truth, [3.0, 4.0, 1.0])
    P = np.tile(np.eye(9), (truth.t.size, 1, 1))
    m = evaluate(est, truth, P=P, outages=[(2.0, 3.0), (40.0, 41.0)],
                 nis=[('gnss_pos', 2.5, 3, True)])
    path = tmp_path / 'm.json'
    to_json(m, path)
    back = from_json(path)
    assert isinstance(back, Metrics)
    for key, val in m.to_dict().items():
        if isinstance(val, float):
            assert getattr(back, key) == pytest.approx(val)
    assert math.isnan(back.outage_drift_m[1])
    assert back.nis == m.nis
    text = format_table(m)
    for row in ('Horizontal position RMSE', 'Vertical position RMSE', '3-D velocity RMSE',
                'Heading RMSE', 'Outage drift max', 'NEES pos mean', 'NIS gnss_pos'):
        assert row in text
    assert ' m' in text and 'deg' in text


def test_aggregate_monte_carlo():
    rng = np.random.default_rng(10)
    truth = straight_truth(n=301)
    runs = []
    for _ in range(20):
        d = rng.normal(0.0, 1.0, 3)
        runs.append(evaluate(offset(truth, d), truth, P=np.tile(np.eye(9), (301, 1, 1))))
    agg = aggregate(runs)
    assert agg['n_runs'] == 20
    h = [r.horiz_rmse_m for r in runs]
    assert agg['scalars']['horiz_rmse_m']['mean'] == pytest.approx(np.mean(h))
    assert agg['scalars']['horiz_rmse_m']['max'] == pytest.approx(np.max(h))
    assert agg['scalars']['horiz_rmse_m']['median'] == pytest.approx(np.median(h))
    pos = agg['mc_nees']['pos']
    assert pos['per_epoch'] and (pos['lo'], pos['hi']) == nees_band(3, 20)
    assert pos['mean'] == pytest.approx(np.mean([r.nees_pos_mean for r in runs]))
    assert 'MC NEES pos' in format_table(agg)


def test_vectorised_speed():
    n = 120000
    truth = straight_truth(n=n + 1, dt=0.01)
    est = offset(truth, [1.0, 0.0, 0.0], t=truth.t[:-1] + 0.005)
    P = np.tile(np.eye(9), (n, 1, 1))
    t0 = time.perf_counter()
    m = evaluate(est, truth, P=P, outages=[(100.0, 200.0)] * 10)
    assert time.perf_counter() - t0 < 5.0
    assert m.n_epochs == n and m.horiz_rmse_m == pytest.approx(1.0, abs=1e-3)
