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


@pytest.mark.xfail(strict=True, reason=(
    'issue 15 regression to fix: since the heading-free start-up, seed 0 gives tight 1.75 m '
    '3-D / 1.25 m horizontal against loose 1.73 / 0.94 m (before: 1.80 / 1.03 against '
    '1.88 / 0.91); seed 2 tight 3-D 1.67 m against 1.35 m before'))
def test_full_sky_tight_as_good_as_loose_and_consistent(nav_file):
    res = run_tight_loose(seed=0, raw_config=RawGnssConfig(nav_file=nav_file),
                          duration=300.0, params=MATCHED, eval_start=60.0)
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
