"""
Property-based fuzz tests of `GnssRaw.from_table` (hypothesis, seeded).

Decoded observation tables with any float values in the rows, with satellite states or with
an ephemeris store; rows no receiver can produce are left out and counted.
"""

import dataclasses
import functools
import math
import types

from fuzz_helpers import fuzz_settings
from gnss_ins_fusion.core.aiding.gnss import antenna_lla
from gnss_ins_fusion.core.aiding.gnss_raw import GnssRaw
from gnss_ins_fusion.core.config import raw_settings
from gnss_ins_fusion.core.gnss import gnss_time, obs_table, rinex_nav
from gnss_ins_fusion.core.gnss.ephemeris import C_LIGHT, EphemerisStore, MAX_AGE
from gnss_ins_fusion.core.nav import earth
from gnss_ins_fusion.core.nav.attitude import euler_to_quat
from gnss_ins_fusion.core.nav.state import NavState, StateIndex
from gnss_ins_fusion.core.nav.units import deg
from hypothesis import event, given, strategies as st
import numpy as np
import pytest


# ================================================================ GnssRaw.from_table

_SYSTEMS = 'GEC'
# from the registry, with what the fuzzer needs (every system, no mask)
_RAW = dataclasses.replace(raw_settings(), systems=_SYSTEMS, elevation_mask_deg=-90.0)
_ODD = [math.nan, math.inf, -math.inf, 1e300, -1e300, 0.0, -0.0, -2.2e7, 5e-324,
        1.7976931348623157e308, 604800.0, -1.0]
_ODD_VALUES = st.one_of(st.sampled_from(_ODD), st.floats(), st.floats(-1e8, 1e8))
_ROW_FLOATS = ['pseudorange', 'pseudorange_sigma', 'pseudorange_rate',
               'pseudorange_rate_sigma', 'carrier_phase', 'cn0', 'lock_time', 'sat_x',
               'sat_y', 'sat_z', 'sat_vx', 'sat_vy', 'sat_vz', 'sat_clock_bias',
               'sat_clock_drift', 'iono_delay', 'tropo_delay']
_WEEK, _TOW = 2150, 300000.0


def _nav():
    nav = NavState(t=10.0, lat=deg(47.4), lon=deg(8.55), h=420.0,
                   vel_ned=np.array([12.0, -5.0, 0.7]),
                   quat_nb=euler_to_quat(deg(6.0), deg(-9.0), deg(130.0)),
                   lever_arm=np.array([1.2, -0.4, -0.9]), clock_bias=3.0e5, clock_drift=40.0,
                   isb=np.array([12.0, -7.0]))
    nav.omega_ib_b = np.array([0.01, -0.02, 0.03])
    return nav


@functools.lru_cache(maxsize=None)
def _plausible_table(n=9):
    """
    Make a table of ``n`` satellites (GPS, Galileo, BeiDou) above the antenna of `_nav`.

    With states, pseudoranges near the truth and no delays (the models give them).
    """
    nav = _nav()
    rng = np.random.default_rng(7)
    r_a = earth.lla_to_ecef(*antenna_lla(nav, nav.lever_arm))
    up = r_a / np.linalg.norm(r_a)
    t = obs_table.empty(n)
    for k in range(n):
        d = rng.normal(size=3)
        d = d / np.linalg.norm(d) + 1.5 * up
        p = r_a + 2.2e7 * d / np.linalg.norm(d)
        t['constellation'][k] = ord(_SYSTEMS[k % 3])
        t['svid'][k] = k + 1
        t['band'][k], t['attribute'][k] = 1, ord('C')
        t['sat_x'][k], t['sat_y'][k], t['sat_z'][k] = p
        t['sat_vx'][k], t['sat_vy'][k], t['sat_vz'][k] = rng.normal(scale=2500.0, size=3)
        t['sat_clock_bias'][k], t['sat_clock_drift'][k] = 30.0 * k, 0.01 * k
        t['pseudorange'][k] = np.linalg.norm(p - r_a) + nav.clock_bias + rng.normal()
        t['pseudorange_rate'][k] = rng.normal(scale=500.0)
        t['cn0'][k] = 40.0
    t['gps_week'], t['gps_tow'] = _WEEK, _TOW
    return t


_CORRUPTIONS = st.lists(st.tuples(st.integers(0, 8), st.sampled_from(_ROW_FLOATS),
                                  _ODD_VALUES), max_size=14)


@st.composite
def odd_tables(draw, states=True):
    """
    Draw the plausible table with rows corrupted by odd values; and the corrupted rows.

    With or without satellite states; some rows flagged, some of other systems.
    """
    t = _plausible_table().copy()
    if not states:
        for name in obs_table._SAT_FIELDS:
            t[name] = np.nan
    touched = set()
    with np.errstate(all='ignore'):                   # 1e300 -> float32 cn0 is Inf
        for k, name, value in draw(_CORRUPTIONS):
            t[name][k] = value
            touched.add(k)
    for k in draw(st.lists(st.integers(0, 8), max_size=3)):
        t['integrity_flags'][k] = draw(st.sampled_from([1, 3, 2, 255]))
        touched.add(k)
    for k in draw(st.lists(st.integers(0, 8), max_size=2)):
        t['constellation'][k] = draw(st.sampled_from([ord('R'), ord('S'), 0, 255]))
        touched.add(k)
    if draw(st.booleans()):
        t['gps_tow'] = draw(st.sampled_from([math.nan, math.inf, -math.inf, 0.0, 604799.9]))
    # through the decoder, as the node receives it
    fields, step, data, width = obs_table.encode(t)
    return obs_table.decode(fields, step, data, width), touched


def _usable(table):
    """
    Count the rows `GnssRaw.check` counts, from the table itself.

    Finite positive pseudorange, not excluded, finite satellite position and clock.
    """
    pr = table['pseudorange']
    pos = np.column_stack([table['sat_x'], table['sat_y'], table['sat_z']])
    with np.errstate(invalid='ignore'):
        ok = np.isfinite(pr) & (pr > 0) & ~(table['integrity_flags'] & 1).astype(bool)
    return ok & np.isfinite(pos).all(axis=1) & np.isfinite(table['sat_clock_bias'])


def _raw_properties(table, touched, meas):
    ids = obs_table.sat_ids(table)
    mine = [k for k, s in enumerate(ids) if s[0] in _SYSTEMS]
    assert meas.sats == [ids[k] for k in mine]
    t_rx = _WEEK * 604800.0 + float(table['gps_tow'][0])
    usable = _usable(table)
    why = meas.check()
    event(f'check: {why or "ok"}')
    assert why == ('' if math.isfinite(t_rx) and usable[mine].any() else
                   'non-finite time' if not math.isfinite(t_rx) else
                   'no satellite with a usable pseudorange and position')
    if why or not 0.0 <= table['gps_tow'][0] < 604800.0:
        return            # the engine stops at check(); out-of-week times: see below
    nav, idx = _nav(), StateIndex.build(lever_arm=True, clock=True, n_isb=2)
    with np.errstate(all='ignore'):                    # 1e300 values overflow, as expected
        lin = meas.linearize(nav, idx)
    z, H, R = lin.z, lin.H, lin.R
    event(f'model: {len(lin.used)} of {len(meas.sats)} rows used')
    meas = lin                                          # used, used_rate of that model
    assert z.shape == (len(meas.used) + len(meas.used_rate),) and H.shape == (len(z), idx.dim)
    assert R.shape == (len(z), len(z))
    if len(set(ids)) == len(ids):
        rate_ok = np.isfinite(table['pseudorange_rate'])
        good = {ids[k] for k in mine if usable[k]}
        # non-finite, non-positive, excluded rows and rows without a state are never used
        assert set(meas.used) <= good and set(meas.used_rate) <= set(meas.used)
        assert set(meas.used_rate) <= {ids[k] for k in mine if rate_ok[k]}
        # the untouched rows are all used, with finite rows
        clean = [ids[k] for k in mine if k not in touched]
        assert set(clean) <= set(meas.used)
        rows = [j for j, s in enumerate(meas.used) if s in clean]
        assert np.isfinite(z[rows]).all() and np.isfinite(H[rows]).all()


@given(case=odd_tables())
@fuzz_settings(200)
def test_gnss_raw_from_table_with_odd_values(case):
    """Tables that carry satellite states (no ephemeris store, no Klobuchar)."""
    table, touched = case
    meas = GnssRaw.from_table(10.0, table, None, None, settings=_RAW,
                              lever_arm=np.array([1.2, -0.4, -0.9]))
    _raw_properties(table, touched, meas)


def _store():
    """
    Make GPS/Galileo/BeiDou ephemerides of the satellites of `_plausible_table`.

    Toe at its epoch (rough orbits: only the reading path matters here).
    """
    toe = _WEEK * 604800.0 + _TOW
    ephs = {}
    for k in range(9):
        sat = f'{_SYSTEMS[k % 3]}{k + 1:02d}'
        ephs[sat] = [rinex_nav.KeplerEphemeris(
            sat=sat, toc=toe, af0=1e-5 * k, af1=1e-12, af2=0.0, iode=1.0, crs=10.0,
            delta_n=4e-9, m0=0.7 * k, cuc=1e-6, e=0.01, cus=1e-6,
            sqrt_a=5153.7 if k % 3 != 2 else 6493.0, toe=toe, toe_sow=_TOW, cic=1e-7,
            omega0=0.8 * k, cis=1e-7, i0=0.95, crc=200.0, omega=0.5, omega_dot=-8e-9,
            idot=1e-10, week=_WEEK, accuracy=2.0, health=0, tgd=1e-9, tgd2=math.nan,
            t_transmit=toe - 30.0)]
    return EphemerisStore(types.SimpleNamespace(ephemerides=ephs))


@given(case=odd_tables(states=False))
@fuzz_settings(150)
def test_gnss_raw_from_table_with_an_ephemeris_store(case):
    """Tables without satellite states: the store gives them at transmit time."""
    table, touched = case
    store = _store()
    klob = ([1.1e-8, 1.5e-8, -6e-8, -6e-8], [8.8e4, 1.6e4, -2e5, -1.3e5])
    meas = GnssRaw.from_table(10.0, table, store, klob, settings=_RAW)
    # the rows whose state the store gave (finite pseudorange, transmit time in the store's
    # validity) now carry one; the table's NaN stays for the others
    pos, toe = meas.sat_pos, _WEEK * 604800.0 + _TOW
    for j, sat in enumerate(meas.sats):
        k = obs_table.sat_ids(table).index(sat)
        pr = float(table['pseudorange'][k])
        t_sv = gnss_time.gpst_from_week_tow(_WEEK, float(table['gps_tow'][0])) - pr / C_LIGHT
        own = np.array([table[f'sat_{a}'][k] for a in 'xyz'])
        if np.isfinite(own).all() and math.isfinite(table['sat_clock_bias'][k]):
            np.testing.assert_array_equal(pos[j], own)          # the table's own state
        elif math.isfinite(pr) and abs(t_sv - toe) <= MAX_AGE[sat[0]]:
            assert np.isfinite(pos[j]).all() and np.linalg.norm(pos[j]) > 2e7
        elif not math.isnan(t_sv):
            np.testing.assert_array_equal(pos[j], own)          # none: as the table has it
    filled = table.copy()
    for j, sat in enumerate(meas.sats):
        k = obs_table.sat_ids(table).index(sat)
        filled['sat_x'][k], filled['sat_y'][k], filled['sat_z'][k] = pos[j]
        filled['sat_clock_bias'][k] = meas.sat_clock[j]
    _raw_properties(filled, touched, meas)


# Rows no receiver can produce are left out and counted (`GnssRaw._screen_rows`, found by
# the properties above: they used to reach the filter as they were).

@pytest.mark.parametrize('column, bad', [('pseudorange', 1e300), ('sat_clock_bias', 1e300),
                                         ('pseudorange_sigma', 1e300), ('iono_delay', 1e300),
                                         ('cn0', np.inf), ('pseudorange', -2e7)])
def test_gnss_raw_drops_absurd_rows(column, bad):
    t = _plausible_table().copy()
    t[column][0] = bad
    meas = GnssRaw.from_table(10.0, t, None, None, settings=_RAW)
    lin = meas.linearize(_nav(), StateIndex.build(clock=True, n_isb=2))
    z, R = lin.z, lin.R
    assert 'G01' not in lin.used and np.isfinite(z).all() and abs(z).max() < 1e7
    assert np.isfinite(R).all() and sum(meas.dropped.values()) == 1


def test_gnss_raw_rate_row_needs_the_satellite_velocity():
    t = _plausible_table().copy()
    t['sat_vx'][0] = t['sat_vy'][0] = t['sat_vz'][0] = np.nan
    meas = GnssRaw.from_table(10.0, t, None, None, settings=_RAW)
    lin = meas.linearize(_nav(), StateIndex.build(clock=True, n_isb=2))
    assert 'G01' not in lin.used_rate and 'G01' in lin.used
    assert meas.dropped == {'satellite velocity': 1}


@pytest.mark.parametrize('tow', [1e300, 3e11, -1.0, 604800.0])
def test_gnss_raw_time_far_outside_the_week(tow):
    t = _plausible_table().copy()
    t['gps_tow'] = tow
    meas = GnssRaw.from_table(10.0, t, None, None, settings=_RAW)
    assert meas.check() == 'non-finite time'
