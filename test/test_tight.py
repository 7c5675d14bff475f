"""
Tightly coupled fusion end to end on simulated raw observations.

A real GPS broadcast constellation: urban canyon with 3 and 1 satellites, a receiver clock
jump, full sky.  Short seeded runs; the figures of the issue come from
bench/tight_coupling.py.
"""

from gnss_ins_fusion.sim.experiment_tight import horizontal_error_in, run_tight_loose
from gnss_ins_fusion.sim.gnss_raw_sim import RawGnssConfig
import numpy as np
import pytest

# the filter told the truth about the simulator's atmosphere model errors (its defaults,
# 0.5 and 0.3 m, are those of real receivers and Klobuchar)
MATCHED = {'tight.iono_model_error': 0.2, 'tight.tropo_model_error': 0.12}


@pytest.fixture
def nav_file(shared_data):
    return str(shared_data / 'gsdc2022' / 'brdc1190.21n')


def test_urban_canyon_three_satellites(nav_file):
    cfg = RawGnssConfig(nav_file=nav_file, windows=((100.0, 160.0, 3),))
    res = run_tight_loose(seed=1, raw_config=cfg, duration=200.0, params=MATCHED)
    tight, loose = res['tight'], res['loose']
    assert tight.engine.counters.get('resets', 0) == 0
    assert tight.engine.counters['gnss_raw_clock_starts'] == 1
    assert tight.engine.counters.get('gnss_raw_rejected', 0) == 0
    # loosely coupled: no fix from 3 satellites, so free inertial for 60 s
    err_t = horizontal_error_in(tight, 100.0, 160.0)
    err_l = horizontal_error_in(loose, 100.0, 160.0)
    assert err_t <= 0.5 * err_l and err_t < 5.0
    in_window = [r for r in tight.solution.records
                 if r.kind == 'gnss_raw' and 100.0 <= r.time < 160.0]
    assert in_window and all(r.accepted and r.dof == 6 for r in in_window)


def test_one_satellite_still_corrects(nav_file):
    cfg = RawGnssConfig(nav_file=nav_file, windows=((100.0, 150.0, 1),))
    res = run_tight_loose(seed=2, raw_config=cfg, duration=170.0, params=MATCHED)
    tight, loose = res['tight'], res['loose']
    in_window = [r for r in tight.solution.records if 100.0 <= r.time < 150.0]
    assert len(in_window) >= 45 and all(r.dof == 2 for r in in_window)
    assert sum(r.accepted for r in in_window) >= 45
    # one satellite does not always beat free inertial (bench/tight_coupling.py: median
    # 0.51x, worst 3.5x); what must hold is that the filter knows how good it is: within its
    # own 3-sigma horizontal bound through the window, where free inertial is not
    from gnss_ins_fusion.core.nav import earth

    def worst_sigma_ratio(run):
        sol = run.solution
        k = np.flatnonzero((sol.t >= 100.0) & (sol.t < 150.0))
        ref = run.truth.interpolate(sol.t[k])
        d = np.array([earth.lla_to_ned(*x) for x in zip(sol.lat[k], sol.lon[k], sol.h[k],
                                                        ref.lat, ref.lon, ref.h)])
        return float((np.hypot(d[:, 0], d[:, 1])
                      / np.sqrt(sol.P[k, 0, 0] + sol.P[k, 1, 1])).max())
    assert worst_sigma_ratio(tight) < 3.0
    assert (horizontal_error_in(tight, 100.0, 150.0)
            < 2.0 * horizontal_error_in(loose, 100.0, 150.0))


def test_receiver_clock_jump_is_absorbed(nav_file):
    """
    Absorb a 1 ms receiver clock reset in the clock state; the position does not move.

    A 1 ms receiver clock reset moves every pseudorange by 299.8 km: it goes into the
    clock state, and the position does not move.
    """
    base = RawGnssConfig(nav_file=nav_file)
    jump = base.replace(clock_jumps=((90.0, 299792.458),))
    a = run_tight_loose(seed=3, raw_config=base, duration=130.0, params=MATCHED,
                        modes=('tight',))['tight']
    b = run_tight_loose(seed=3, raw_config=jump, duration=130.0, params=MATCHED,
                        modes=('tight',))['tight']
    assert b.engine.counters['gnss_raw_clock_jumps'] == 1
    assert b.engine.counters.get('gnss_raw_rejected', 0) == 0
    k = (a.solution.t > 80.0)
    d = np.hypot((a.solution.lat[k] - b.solution.lat[k]) * 6.4e6,
                 (a.solution.lon[k] - b.solution.lon[k]) * 6.4e6 * np.cos(a.solution.lat[k]))
    assert d.max() < 0.05


def test_free_running_clock_drift_is_taken_at_the_start(nav_file):
    """
    Take a 3000 m/s (10 ppm) receiver clock drift into the drift state at the first epoch.

    The drift starts with a sigma of 100 m/s; without the start from the rates' common
    offset every epoch's rates were rejected and the engine reset twice in 100 s.
    """
    cfg = RawGnssConfig(nav_file=nav_file, clock_drift0=3000.0)
    res = run_tight_loose(seed=0, raw_config=cfg, duration=60.0, params=MATCHED,
                          modes=('tight',))['tight']
    c = res.engine.counters
    assert c['gnss_raw_clock_starts'] == 1 and c.get('gnss_raw_clock_jumps', 0) == 0
    assert c.get('gnss_raw_rejected', 0) == 0 and c.get('resets', 0) == 0
    assert c['gnss_raw_accepted'] >= 40
    assert horizontal_error_in(res, 20.0, 60.0) < 5.0


def test_full_sky_tight_as_good_as_loose_and_consistent(nav_file):
    # the two couplings compared on GNSS alone (vehicle.kind free): with ground's NHC and
    # ZUPT the tight 3-D RMSE is 1.80 m against 1.59 m loose, NEES 4.4 (open, issue 15)
    res = run_tight_loose(seed=0, raw_config=RawGnssConfig(nav_file=nav_file),
                          duration=300.0, params=dict(MATCHED, **{'vehicle.kind': 'free'}),
                          eval_start=60.0)
    tight, loose = res['tight'].metrics, res['loose'].metrics
    assert tight.pos3d_rmse_m <= loose.pos3d_rmse_m
    assert tight.horiz_rmse_m <= 1.25 * loose.horiz_rmse_m
    # consistent; the loosely coupled filter, fed SPP fixes whose errors are correlated for
    # minutes, is not (its covariance claims several times less than its error)
    assert 1.0 < tight.nees_pos_mean < 6.0 < loose.nees_pos_mean


def test_integrity_monitor_excludes_a_step_fault(nav_file):
    """
    Exclude a 20 m pseudorange step on one satellite with integrity.enable.

    integrity.enable: a 20 m pseudorange step on one satellite for 30 s is excluded, the
    error stays within 2x of the fault-free run; without the monitor it is not; fault-free,
    nothing is excluded.
    """
    from gnss_ins_fusion.core.gnss import obs_table
    base = RawGnssConfig(nav_file=nav_file)
    on = dict(MATCHED, **{'integrity.enable': True})
    clean = run_tight_loose(seed=0, raw_config=base, duration=200.0, params=on,
                            modes=('tight',))['tight']
    assert clean.engine.counters.get('integrity_satellites_excluded', 0) == 0
    k = int(np.searchsorted(clean.gnss.t, 120.0))
    sat = obs_table.sat_ids(clean.gnss.tables[k])[2]
    faulty = base.replace(faults=((sat, 120.0, 150.0, 20.0, 0.0),))
    with_mon = run_tight_loose(seed=0, raw_config=faulty, duration=200.0, params=on,
                               modes=('tight',))['tight']
    without = run_tight_loose(seed=0, raw_config=faulty, duration=200.0, params=MATCHED,
                              modes=('tight',))['tight']
    c = with_mon.engine.counters
    assert c['integrity_excluded'] >= 28 and c['integrity_satellites_excluded'] <= 32
    ref = horizontal_error_in(clean, 120.0, 155.0)
    assert horizontal_error_in(with_mon, 120.0, 155.0) <= 2.0 * ref
    assert horizontal_error_in(without, 120.0, 155.0) > 2.0 * ref


def test_tight_start_trusts_the_start_fix_no_more_than_one_epoch(nav_file):
    """
    Raise the tight INS start's position covariance to one raw epoch's (`raw_start`).

    The heading-free filter averages the start fixes as independent; the tight filter's own
    model says one epoch knows the position to its correlation-inflated covariance, and the
    INS must not start more certain than that.  A loosely coupled start keeps the average.
    """
    from gnss_ins_fusion.core.config import engine_config
    from gnss_ins_fusion.core.init.heading_free import HeadingFree
    from gnss_ins_fusion.core.init.start_state import start_nav
    from gnss_ins_fusion.core.nav.state import StateIndex
    from gnss_ins_fusion.sim.experiment_tight import raw_measurements
    from gnss_ins_fusion.sim.gnss_raw_sim import simulate_raw_gnss
    from gnss_ins_fusion.sim.scenarios import car_drive
    truth = car_drive(duration=12.0, rate=20.0)
    raw = simulate_raw_gnss(truth, RawGnssConfig(nav_file=nav_file), seed=5)
    cfg = engine_config(dict(MATCHED, **{'gnss.mode': 'tight'}))
    epoch = raw_measurements(raw, cfg)[10][1]
    fix = epoch.startup_measurements()[0]
    tight, loose = StateIndex.build(clock=True), StateIndex.build()
    assert fix.start_cov_floor(loose) is None
    floor = fix.start_cov_floor(tight)
    # more than the single-point solution's own covariance (white weights), here metres
    assert np.linalg.eigvalsh(floor - fix.cov_ned).min() > 0.0
    assert 1.0 < np.sqrt(floor[0, 0]) < 50.0 and floor[2, 2] > floor[0, 0]
    pv = np.diag([0.25, 0.25, 0.3, 0.1, 0.1, 0.1]) ** 2
    pv[0, 3] = pv[3, 0] = 0.5 * 0.25 * 0.1
    free = HeadingFree(fix.time, np.r_[0.0, 0.0, 0.0, 10.0, 0.0, 0.0], pv,
                       (fix.lat, fix.lon, fix.h))
    for idx in (tight, loose):
        _, P0 = start_nav(cfg, idx, free, 0.0, 0.0, 0.0, 1e-3, 0.05, None, None, fix=fix)
        p_pos = P0[idx.POS, idx.POS]
        assert np.linalg.eigvalsh(p_pos - pv[0:3, 0:3]).min() > -1e-9
        assert np.all(np.linalg.eigvalsh(P0) > 0.0)
        np.testing.assert_allclose(P0[idx.POS, idx.VEL], pv[0:3, 3:6])
    np.testing.assert_allclose(P0[loose.POS, loose.POS], pv[0:3, 0:3] + 1e-4 * np.eye(3))
    _, P0 = start_nav(cfg, tight, free, 0.0, 0.0, 0.0, 1e-3, 0.05, None, None, fix=fix)
    assert np.linalg.eigvalsh(P0[tight.POS, tight.POS] - floor).min() > -1e-9
