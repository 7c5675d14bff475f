"""
Raw GNSS simulator.

Consistency with the single-point solver, error statistics, visibility, receiver clock
model, optional satellite fields, determinism.
"""

import functools
import math

from gnss_ins_fusion.core.gnss import gnss_time, obs_table, spp
from gnss_ins_fusion.core.gnss.clock import clock_psd, discrete_noise
from gnss_ins_fusion.core.gnss.ephemeris import (C_LIGHT, group_delay, sagnac_rotate, SatState,
                                                 transmit_state)
from gnss_ins_fusion.sim import car_drive
from gnss_ins_fusion.sim.gnss_raw_sim import RawGnssConfig, simulate_raw_gnss
import numpy as np
import pytest

NAV = 'gsdc2022/brdc1190.21n'
ZERO = {'sigma_code_zenith': 0.0, 'sigma_rate_zenith': 0.0, 'multipath_sigma': 0.0,
        'iono_error_frac': 0.0, 'tropo_error_frac': 0.0, 'clock_h0': 0.0, 'clock_h_2': 0.0}
LEVER = (1.2, -0.4, -1.5)
SAT_FIELDS = ('sat_x', 'sat_y', 'sat_z', 'sat_vx', 'sat_vy', 'sat_vz', 'sat_clock_bias',
              'sat_clock_drift', 'iono_delay', 'tropo_delay')


@functools.lru_cache(maxsize=None)
def _truth(duration):
    return car_drive(duration=duration, rate=20.0)


@functools.lru_cache(maxsize=None)
def _sim(nav, duration=600.0, seed=0, **changes):
    """Simulate along the reference car drive, cached (``changes``: RawGnssConfig fields)."""
    cfg = RawGnssConfig(nav_file=str(nav), lever_arm=LEVER, **changes)
    return simulate_raw_gnss(_truth(duration), cfg, seed=seed)


@pytest.fixture
def nav(shared_data):
    return shared_data / NAV


def _spp(data, k, source=None, **kwargs):
    tb = data.tables[k]
    t_rx = gnss_time.gpst_from_week_tow(int(tb['gps_week'][0]), float(tb['gps_tow'][0]))
    return spp.solve_epoch(t_rx, obs_table.sat_ids(tb), tb['pseudorange'],
                           source or spp.BroadcastSource(data.store), iono=data.iono,
                           pr_rate=tb['pseudorange_rate'], cn0=tb['cn0'], **kwargs)


def _spp_errors(data, step):
    pos, clk, vel, drift = [], [], [], []
    for k in range(0, len(data), step):
        sol = _spp(data, k)
        assert sol.ok, sol.reason
        pos.append(np.linalg.norm(sol.pos_ecef - data.antenna_ecef[k]))
        clk.append(abs(sol.clock_m['G'] - data.clock_bias[k]))
        vel.append(np.linalg.norm(sol.vel_ecef - data.antenna_vel_ecef[k]))
        drift.append(abs(sol.clock_drift_m_s - data.clock_drift[k]))
    return np.array(pos), np.array(clk), np.array(vel), np.array(drift)


def _by_sat(data, values):
    """
    Arrange per-row ``values`` (one array per table) by satellite id.

    Returns an (M, n_sat) array, NaN where the satellite is not visible.
    """
    sats = sorted({s for tb in data.tables for s in obs_table.sat_ids(tb)})
    out = np.full((len(data), len(sats)), np.nan)
    for k, (tb, v) in enumerate(zip(data.tables, values)):
        out[k, [sats.index(s) for s in obs_table.sat_ids(tb)]] = v
    return out


def _stack(data, field):
    return _by_sat(data, [tb[field] for tb in data.tables])


def test_error_free_observations_are_what_spp_removes(nav):
    data = _sim(nav, **ZERO)
    pos, clk, vel, drift = _spp_errors(data, 10)
    assert pos.max() < 0.01
    assert clk.max() < 0.01
    assert vel.max() < 1e-3
    assert drift.max() < 1e-3


def test_default_errors_give_metre_level_spp(nav):
    data = _sim(nav)
    pos, clk, vel, _ = _spp_errors(data, 10)
    assert 0.5 < np.median(pos) < 10.0
    assert np.median(vel) < 0.5
    # the receiver clock is biased by the common part of the atmospheric errors: metres
    assert np.median(clk) < 20.0


def test_white_noise_and_multipath_statistics(nav):
    ref = _sim(nav)
    sin_el = np.sin(_by_sat(ref, ref.elevation))
    white = _stack(ref, 'pseudorange') - _stack(_sim(nav, sigma_code_zenith=0.0,
                                                     sigma_rate_zenith=0.0), 'pseudorange')
    w = (white * sin_el)[np.isfinite(white)]
    assert abs(np.std(w) / 0.5 - 1.0) < 0.05 and abs(np.mean(w)) < 0.03
    rate = _stack(ref, 'pseudorange_rate') - _stack(_sim(nav, sigma_code_zenith=0.0,
                                                         sigma_rate_zenith=0.0),
                                                    'pseudorange_rate')
    r = (rate * sin_el)[np.isfinite(rate)]
    assert abs(np.std(r) / 0.05 - 1.0) < 0.05
    mp = (_stack(ref, 'pseudorange') - _stack(_sim(nav, multipath_sigma=0.0), 'pseudorange'))
    mp = mp * sin_el
    assert abs(np.nanstd(mp) / 0.5 - 1.0) < 0.25
    # lag-1 correlation exp(-dt / tau) = 0.967 of the Gauss-Markov process, per satellite
    x, y = mp[:-1].ravel(), mp[1:].ravel()
    ok = np.isfinite(x) & np.isfinite(y)
    assert np.corrcoef(x[ok], y[ok])[0, 1] == pytest.approx(math.exp(-1.0 / 30.0), abs=0.03)
    # the reported sigmas are the simulator's own
    np.testing.assert_allclose(_stack(ref, 'pseudorange_sigma') * sin_el, math.hypot(0.5, 0.5))
    np.testing.assert_allclose(_stack(ref, 'pseudorange_rate_sigma') * sin_el, 0.05)


def test_visible_satellites_mask_order_lock_time_and_cn0(nav):
    data = _sim(nav)
    assert np.all((data.n_visible >= 6) & (data.n_visible <= 14))
    for tb, el in zip(data.tables, data.elevation):
        ids = obs_table.sat_ids(tb)
        assert ids == sorted(ids)
        assert np.all(el >= math.radians(10.0))
        np.testing.assert_allclose(tb['cn0'], 35.0 + 15.0 * np.sin(el), rtol=1e-6)
    lock = _stack(data, 'lock_time')
    both = np.isfinite(lock[1:]) & np.isfinite(lock[:-1])
    np.testing.assert_allclose((lock[1:] - lock[:-1])[both], 1.0)
    new = np.isfinite(lock[1:]) & np.isnan(lock[:-1])
    assert np.all(lock[1:][new] == 0.0) and np.all(lock[0] == 0.0)
    np.testing.assert_allclose(data.arrival_t, data.t)


def test_visibility_windows_keep_the_highest_satellites(nav):
    ref, win = _sim(nav), _sim(nav, windows=((100.0, 200.0, 5),))
    inside = (ref.t >= 100.0) & (ref.t < 200.0)
    assert np.all(win.n_visible[inside] == 5)
    np.testing.assert_array_equal(win.n_visible[~inside], ref.n_visible[~inside])
    for k in np.flatnonzero(inside):
        ids = obs_table.sat_ids(ref.tables[k])
        highest = sorted(np.array(ids)[np.argsort(-ref.elevation[k])[:5]])
        assert obs_table.sat_ids(win.tables[k]) == highest
        # the same satellites get the same measurements
        keep = np.isin(ids, highest)
        np.testing.assert_array_equal(win.tables[k]['pseudorange'],
                                      ref.tables[k]['pseudorange'][keep])
    # a satellite lost in the window starts a new lock when it comes back
    k = np.flatnonzero(ref.t >= 200.0)[0]
    back = np.isin(obs_table.sat_ids(win.tables[k]), obs_table.sat_ids(win.tables[k - 1]))
    assert not back.all() and np.all(win.tables[k]['lock_time'][~back] == 0.0)


def test_street_canyon_keeps_satellites_along_the_street(nav):
    ref, can = _sim(nav), _sim(nav, canyon=((0.0, 1e9, 150.0, 60.0),))
    n_low_along = 0
    for k in range(len(ref)):
        ids = np.array(obs_table.sat_ids(ref.tables[k]))
        el, az = ref.elevation[k], ref.azimuth[k]
        expect = el > math.radians(60.0) * np.abs(np.sin(az - math.radians(150.0)))
        assert obs_table.sat_ids(can.tables[k]) == list(ids[expect])
        n_low_along += np.count_nonzero(expect & (el < math.radians(30.0)))
    assert n_low_along > 0
    assert can.n_visible.mean() < 0.8 * ref.n_visible.mean()


def test_receiver_clock_follows_the_two_state_model(nav):
    data = _sim(nav)
    q_b, q_d = clock_psd(2e-19, 2e-20)
    assert q_b == pytest.approx(C_LIGHT ** 2 * 1e-19)
    assert q_d == pytest.approx(2.0 * math.pi ** 2 * C_LIGHT ** 2 * 2e-20)
    dt = 1.0
    q = np.array(discrete_noise(q_b, q_d, dt))
    w_d = np.diff(data.clock_drift)
    w_b = np.diff(data.clock_bias) - data.clock_drift[:-1] * dt
    assert np.var(w_d) == pytest.approx(q[1, 1], rel=0.2)
    assert np.var(w_b) == pytest.approx(q[0, 0], rel=0.2)
    assert np.mean(w_b * w_d) == pytest.approx(q[0, 1], rel=0.3)
    assert data.clock_bias[0] == 3e5 and data.clock_drift[0] == 50.0


def test_clock_jump_shifts_pseudoranges_and_receiver_time(nav):
    jump = 1e-3 * C_LIGHT
    ref, jmp = _sim(nav, 120.0), _sim(nav, 120.0, clock_jumps=((60.0, jump),))
    for k, t in enumerate(ref.t):
        shift = jump if t >= 60.0 else 0.0
        a, b = ref.tables[k], jmp.tables[k]
        np.testing.assert_allclose(b['pseudorange'] - a['pseudorange'], shift, atol=1e-6)
        np.testing.assert_allclose(b['gps_tow'] - a['gps_tow'], shift / C_LIGHT, atol=1e-12)
        np.testing.assert_array_equal(b['pseudorange_rate'], a['pseudorange_rate'])
    k = np.flatnonzero(jmp.t >= 60.0)[0]
    assert jmp.clock_bias[k] - jmp.clock_bias[k - 1] == pytest.approx(
        jump + jmp.clock_drift[k - 1], abs=1.0)


def test_satellite_state_fields(nav):
    plain = _sim(nav, 120.0, **ZERO)
    data = _sim(nav, 120.0, with_satellite_states=True, **ZERO)
    for name in SAT_FIELDS:
        assert np.all(np.isnan(plain.tables[5][name]))
    for k in range(0, len(data), 30):
        tb = data.tables[k]
        np.testing.assert_array_equal(tb['pseudorange'], plain.tables[k]['pseudorange'])
        t_rx = gnss_time.gpst_from_week_tow(int(tb['gps_week'][0]), float(tb['gps_tow'][0]))
        states = {}
        for row, sat in enumerate(obs_table.sat_ids(tb)):
            eph = data.store.select(sat, data.t_gpst[k])
            # the ephemeris module's own transmit-time solution, in the frame of reception
            ref, _ = transmit_state(eph, t_rx, tb['pseudorange'][row], data.antenna_ecef[k])
            pos = np.array([tb['sat_x'][row], tb['sat_y'][row], tb['sat_z'][row]])
            vel = np.array([tb['sat_vx'][row], tb['sat_vy'][row], tb['sat_vz'][row]])
            tau = np.linalg.norm(ref.pos - data.antenna_ecef[k]) / C_LIGHT
            rot_pos, rot_vel = sagnac_rotate(pos, vel, tau)
            np.testing.assert_allclose(rot_pos, ref.pos, atol=2e-3)
            np.testing.assert_allclose(rot_vel, ref.vel, atol=1e-5)
            assert tb['sat_clock_bias'][row] == pytest.approx(
                C_LIGHT * (ref.clock_bias - group_delay(eph)), abs=1e-3)
            assert tb['sat_clock_drift'][row] == pytest.approx(C_LIGHT * ref.clock_drift,
                                                               abs=1e-6)
            states[sat] = SatState(pos=pos, vel=vel, clock_bias=tb['sat_clock_bias'][row]
                                   / C_LIGHT, clock_drift=tb['sat_clock_drift'][row] / C_LIGHT)
        # the table alone (given states and modelled delays) solves the epoch exactly
        sol = _spp(data, k, spp.GivenSource(states),
                   extra_delay=tb['iono_delay'] + tb['tropo_delay'])
        assert np.linalg.norm(sol.pos_ecef - data.antenna_ecef[k]) < 0.01
        assert np.linalg.norm(sol.vel_ecef - data.antenna_vel_ecef[k]) < 1e-3
    # the delay fields are the models: the hidden error is a per-satellite factor on top
    iono = _sim(nav, 120.0, with_satellite_states=True, **dict(ZERO, iono_error_frac=0.2))
    ratio = ((_stack(iono, 'pseudorange') - _stack(data, 'pseudorange'))
             / _stack(data, 'iono_delay'))
    np.testing.assert_allclose(np.nanstd(ratio, axis=0), 0.0, atol=1e-6)
    assert 0.05 < np.nanstd(np.nanmean(ratio, axis=0)) < 0.5


def test_seeded_and_requires_a_nav_file(nav):
    a, b, c = (_sim(nav, 60.0, seed=s) for s in (3, 3, 4))
    assert all(x.tobytes() == y.tobytes() for x, y in zip(a.tables, b.tables))
    assert not np.array_equal(a.tables[10]['pseudorange'], c.tables[10]['pseudorange'])
    with pytest.raises(ValueError):
        simulate_raw_gnss(_truth(60.0), RawGnssConfig())
