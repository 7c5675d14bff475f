"""
The integrity monitor's parts on known inputs (seeded), then drives through its path.

Nuisance elimination, snapshot RAIM, the NavSatFix tests, the prediction from Odometry
values, the session's timing rule, the ramp test's AR(1) variance; then short simulated
drives through the node's path (`run_monitored`).  The Monte Carlo figures come from
bench/integrity.py.
"""

import math

from gnss_ins_fusion.core.aiding.gnss import GnssPosition
from gnss_ins_fusion.core.aiding.gnss_raw import GnssRaw
from gnss_ins_fusion.core.config import monitor_config, raw_settings
from gnss_ins_fusion.core.gnss import obs_table
from gnss_ins_fusion.core.integrity import fault_detection as ig
from gnss_ins_fusion.core.integrity.monitor import IntegrityMonitor
from gnss_ins_fusion.core.nav import earth
from gnss_ins_fusion.core.nav.state import NavState, StateIndex
from gnss_ins_fusion.core.nav.strapdown import make_pva
from gnss_ins_fusion.msgs import odometry
from gnss_ins_fusion.msgs import prediction
from gnss_ins_fusion.sim.gnss_raw_sim import RawGnssConfig, simulate_raw_gnss
from gnss_ins_fusion.sim.scenarios import static
import numpy as np
import pytest

MATCHED = {'tight.iono_model_error': 0.2, 'tight.tropo_model_error': 0.12}


@pytest.fixture
def nav_file(shared_data):
    return str(shared_data / 'gsdc2022' / 'brdc1190.21n')


def test_eliminating_the_clock_is_the_limit_of_an_unknown_clock():
    rng = np.random.default_rng(3)
    m = 9
    A = rng.normal(size=(m, 3))
    S = A @ A.T + np.diag(rng.uniform(0.5, 2.0, m))
    G = np.ones((m, 1))
    y = rng.normal(size=m) * 2.0 + 1e3            # a large common clock offset in y
    W, dof = ig.information(S, G)
    assert dof == m - 1
    # the clock as a state with a very large prior variance tends to the same statistic
    big = S + 1e10 * (G @ G.T)
    assert y @ W @ y == pytest.approx(y @ np.linalg.solve(big, y), rel=1e-5)
    # and the common offset itself is invisible to it
    assert (y - 1e3) @ W @ (y - 1e3) == pytest.approx(y @ W @ y, rel=1e-9)
    # false alarms at the configured rate with the clock eliminated (m - 1 dof)
    L = np.linalg.cholesky(S)
    groups = {k: [k] for k in range(m)}
    n, p_fa = 10000, 0.01
    alarms = sum(ig.detect_exclude(L @ rng.normal(size=m) + 5e3 * rng.normal(), S, groups,
                                   p_fa, nuisance=G).status != 'ok' for _ in range(n))
    assert abs(alarms - p_fa * n) < 4.0 * math.sqrt(p_fa * n)


def test_ramp_test_accounts_for_correlated_innovations():
    """
    Account for correlated innovations in the ramp test.

    An AR(1) sequence with a 60 s correlation time: with that variance of the windowed
    mean the ramp test false-alarms at about its probability; taken as white, far more.
    """
    rng = np.random.default_rng(4)
    phi = math.exp(-1.0 / 60.0)
    n_epochs = 4000
    w = np.empty(n_epochs)
    w[0] = rng.normal()
    for k in range(1, n_epochs):
        w[k] = phi * w[k - 1] + math.sqrt(1.0 - phi * phi) * rng.normal()
    alarms = {}
    for tau in (60.0, 0.0):
        det = ig.RampDetector((30.0,), p_fa=1e-2, correlation_time=tau)
        alarms[tau] = sum(bool(det.update(float(k), {'G01': w[k]})) for k in range(n_epochs))
    assert alarms[60.0] < 3.0 * 0.01 * n_epochs
    assert alarms[0.0] > 10.0 * alarms[60.0]


def _epoch(nav_file, fault=None, n_sats=None, seed=0):
    """One simulated static raw epoch with satellite states in the table, as `GnssRaw`."""
    truth = static(duration=3.0, rate=10.0)
    cfg = RawGnssConfig(nav_file=nav_file, with_satellite_states=True, multipath_sigma=0.0,
                        iono_error_frac=0.0, tropo_error_frac=0.0)
    raw = simulate_raw_gnss(truth, cfg, seed=seed)
    table = raw.tables[1].copy()
    if n_sats is not None:
        table = table[:n_sats]
    if fault is not None:
        table['pseudorange'][fault[0]] += fault[1]
    return GnssRaw.from_table(float(raw.t[1]), table, settings=raw_settings(
        {'tight.iono_model_error': 0.0, 'tight.tropo_model_error': 0.0})), obs_table.sat_ids(table)


def test_snapshot_raim_excludes_the_faulty_satellite(nav_file):
    idx = StateIndex.build(clock=True)
    mon = IntegrityMonitor(monitor_config({'integrity.ramp_window_short': 0.0,
                                           'integrity.ramp_window_long': 0.0}))
    clean, sats = _epoch(nav_file)
    res = mon.check_snapshot(clean, idx)
    assert res.status == 'ok' and res.mode == 'snapshot'
    # code + rate rows less position, velocity, clock bias and drift
    assert res.dof == 2 * len(sats) - 8
    assert 0.0 < res.hpl < 50.0 and 0.0 < res.vpl < 100.0
    faulty, _ = _epoch(nav_file, fault=(3, 40.0))
    res = mon.check_snapshot(faulty, idx)
    assert res.status == 'excluded' and res.excluded == [sats[3]]
    assert sats[3] not in res.screened.sats and len(res.screened.sats) == len(sats) - 1
    # three satellites: no solution, so passed on unchecked, with no protection
    few, _ = _epoch(nav_file, n_sats=3)
    res = mon.check_snapshot(few, idx)
    assert res.status == 'unchecked' and res.screened is few and res.alert


def _nav_at(lat, lon, h, vel=(10.0, 0.0, 0.0)):
    return NavState(t=0.0, lat=lat, lon=lon, h=h, vel_ned=np.array(vel),
                    quat_nb=np.array([1.0, 0.0, 0.0, 0.0]))


def _fix(t, lat, lon, h, north=0.0, east=0.0, sigma=1.5):
    r_m, r_n = earth.radii(lat)
    return GnssPosition(t, lat + north / (r_m + h), lon + east / ((r_n + h) * math.cos(lat)),
                        h, np.diag([sigma ** 2, sigma ** 2, (2 * sigma) ** 2]))


def test_fix_three_d_and_jump_tests():
    idx = StateIndex.build()
    P = np.diag([1.0] * 3 + [0.01] * 3 + [1e-4] * 3 + [1e-6] * 6)
    lat, lon, h = math.radians(37.4), math.radians(-122.1), 10.0
    mon = IntegrityMonitor(monitor_config({'integrity.p_fa': 1e-5}))
    rng = np.random.default_rng(5)
    for k in range(5):
        # the vehicle drives north at 10 m/s; fixes with 1.5 m noise
        nav = _nav_at(lat + 10.0 * k / 6.37e6, lon, h)
        fix = _fix(float(k), nav.lat, lon, h, *rng.normal(0.0, 1.5, 2))
        assert mon.check_fix(fix, nav, P, idx).status == 'ok'
    nav = _nav_at(lat + 50.0 / 6.37e6, lon, h)
    res = mon.check_fix(_fix(5.0, nav.lat, lon, h, 500.0, 500.0), nav, P, idx)
    assert res.status == 'excluded' and res.screened is None and res.alert
    assert res.nis > 1e4 and res.jump[0] > res.jump[1]
    # without a prediction, the jump test alone: 707 m in 1 s is beyond 70 m/s
    alone = IntegrityMonitor(monitor_config())
    assert alone.check_fix(_fix(0.0, lat, lon, h)).status == 'ok'
    assert alone.check_fix(_fix(1.0, lat, lon, h, 10.0)).status == 'ok'
    res = alone.check_fix(_fix(2.0, lat, lon, h, 510.0, 500.0))
    assert res.status == 'excluded' and math.isnan(res.nis)


def test_persistent_disagreement_is_passed_on_with_an_alert():
    """
    Pass a persistent disagreement on, with an alert.

    Fixes rejected for 10 s, then the next one goes through, flagged ERROR (a wrong
    prediction must not starve the filter for ever); it is not the jump test's reference.
    """
    idx = StateIndex.build()
    P = np.diag([1.0] * 3 + [0.01] * 3 + [1e-4] * 3 + [1e-6] * 6)
    lat, lon, h = math.radians(37.4), math.radians(-122.1), 10.0
    mon = IntegrityMonitor(monitor_config({'integrity.max_rejection_time': 10.0}))
    nav = _nav_at(lat, lon, h, vel=(0.0, 0.0, 0.0))
    assert mon.check_fix(_fix(0.0, lat, lon, h), nav, P, idx).status == 'ok'
    got = [mon.check_fix(_fix(1.0 + 0.5 * k, lat, lon, h, 300.0), nav, P, idx)
           for k in range(24)]
    assert [r.status for r in got[:20]] == ['excluded'] * 20         # 1.0 to 10.5 s
    assert got[20].status == 'alert' and got[20].screened is not None
    assert got[21].status == 'excluded' and got[21].jump[0] > got[21].jump[1]


def test_prediction_from_odometry_values_is_the_engine_state():
    idx = StateIndex.build(clock=True)
    rng = np.random.default_rng(6)
    A = rng.normal(size=(idx.dim, idx.dim)) * 0.1
    P = A @ A.T + np.eye(idx.dim) * 0.01
    lat, lon, h = math.radians(37.4), math.radians(-122.1), 30.0
    datum = (lat - 1e-5, lon + 2e-5, 25.0)
    q = np.array([0.9, 0.1, -0.2, 0.37])
    q /= np.linalg.norm(q)
    vel = (3.0, -4.0, 0.5)
    pva = make_pva(lat, lon, h, vel, q)
    values = odometry.OdometryValues(idx, datum).values(pva, (0.01, -0.02, 0.3), P)
    pred = prediction.from_odometry(12.0, values, datum, idx, (0.1, 0.0, -0.5))
    nav = pred.nav
    assert (nav.lat, nav.lon) == pytest.approx((lat, lon), abs=1e-11)
    assert nav.h == pytest.approx(h, abs=1e-6)
    assert nav.vel_ned == pytest.approx(vel, abs=1e-9)
    assert nav.quat_nb == pytest.approx(q * np.sign(q[0]), abs=1e-9)
    assert nav.omega_ib_b == pytest.approx((0.01, -0.02, 0.3))
    blocks = [idx.POS, idx.ATT]
    for a in blocks:
        for b in blocks:
            assert pred.P[a, b] == pytest.approx(P[a, b], abs=1e-12)
    assert pred.P[idx.VEL, idx.VEL] == pytest.approx(P[idx.VEL, idx.VEL], abs=1e-12)
    # moved on by 0.5 s at constant velocity
    later = pred.at(12.5)
    d = earth.lla_to_ned(later.nav.lat, later.nav.lon, later.nav.h, lat, lon, h)
    assert d == pytest.approx(0.5 * np.array(vel), abs=1e-3)
    assert np.trace(later.P[idx.POS, idx.POS]) > np.trace(P[idx.POS, idx.POS])
    assert prediction.from_odometry(12.0, [math.nan] * 85, datum, idx) is None


def test_session_uses_the_odometry_before_the_epoch(nav_file):
    from gnss_ins_fusion.core.config import engine_config
    from gnss_ins_fusion.msgs.integrity_session import MonitorSession
    cfg = engine_config({'gnss.mode': 'tight'})
    session = MonitorSession(cfg, max_prediction_age=0.5)
    idx = session.idx
    datum = (math.radians(37.4), math.radians(-122.1), 10.0)
    session.set_datum(*datum)
    values = odometry.OdometryValues(idx, datum).values(
        (*datum, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0), (0.0, 0.0, 0.0), np.eye(idx.dim))
    session.add_odometry(10.0, values)
    assert session.prediction(10.0) is None          # stamped at the epoch: maybe updated
    assert session.prediction(10.2).nav.t == 10.2
    assert session.prediction(10.6) is None          # too old
    assert session.waiting_for(10.2) and not session.waiting_for(9.9)
    session.add_odometry(9.0, values)                # time went back: history restarts
    assert session.counters['odometry_time_back'] == 1 and session.prediction(9.5)


def test_node_path_excludes_a_step_and_keeps_the_error(nav_file):
    """
    Exclude a step on the node path and keep the error.

    Through `NodeScreen` (the node's logic on the engine's odometry): a 20 m step on one
    satellite for 30 s is excluded in every faulty epoch and nowhere else; the error stays
    within 2x of the fault-free run, without the monitor it does not.
    """
    from gnss_ins_fusion.sim.experiment_integrity import run_monitored
    from gnss_ins_fusion.sim.experiment_tight import horizontal_error_in
    base = RawGnssConfig(nav_file=nav_file)
    clean = run_monitored(seed=0, raw_config=base, duration=180.0, params=MATCHED)
    assert not any(r.excluded for _, r in clean.verdicts)
    k = int(np.searchsorted(clean.inputs.t, 120.0))
    sat = obs_table.sat_ids(clean.inputs.tables[k])[2]
    faulty = base.replace(faults=((sat, 120.0, 150.0, 20.0, 0.0),))
    mon = run_monitored(seed=0, raw_config=faulty, duration=180.0, params=MATCHED)
    without = run_monitored(seed=0, raw_config=faulty, duration=180.0, params=MATCHED,
                            monitor=False)
    in_fault = [r for t, r in mon.verdicts if 120.0 <= t < 150.0]
    assert len(in_fault) == 30 and all(r.excluded == [sat] for r in in_fault)
    assert all(r.mode == 'ins_clock_free' for r in in_fault)
    assert not any(r.excluded for t, r in mon.verdicts if t < 120.0 or t >= 151.0)
    ref = horizontal_error_in(clean, 120.0, 155.0)
    assert horizontal_error_in(mon, 120.0, 155.0) <= 2.0 * ref
    assert horizontal_error_in(without, 120.0, 155.0) > 2.0 * ref


def test_a_707_m_fix_jump_does_not_move_the_fused_position():
    """
    Keep the fused position from following a 707 m fix jump.

    Loosely coupled, 1 Hz fixes: a jump of 500 m north and 500 m east for 5 s is
    excluded; the fused position stays within 1 m of the jump-free run's.
    """
    from gnss_ins_fusion.sim.experiment_integrity import run_monitored
    from gnss_ins_fusion.sim.gnss_sim import GnssConfig
    jump = ((120.0, 125.0, 500.0, 500.0),)
    gnss = GnssConfig(rate=1.0)
    ref = run_monitored(seed=1, duration=160.0, gnss_config=gnss)
    got = run_monitored(seed=1, duration=160.0, gnss_config=gnss, fix_jumps=jump)
    in_jump = [r for t, r in got.verdicts if 120.0 <= t < 125.0]
    assert len(in_jump) == 5 and all(r.status == 'excluded' for r in in_jump)
    assert not any(r.status != 'ok' for t, r in got.verdicts if t < 120.0 or t >= 126.0)
    a, b = ref.solution, got.solution
    assert np.array_equal(a.t, b.t)
    moved = max(math.hypot(*earth.lla_to_ned(b.lat[k], b.lon[k], b.h[k],
                                             a.lat[k], a.lon[k], a.h[k])[:2])
                for k in np.flatnonzero(a.t >= 119.0))
    assert moved < 1.0
