"""
`gnss-ins-fusion convert`.

RINEX 2, RINEX 3 and GSDC logs to bags of observation tables, read back with rosbags and checked
against the source files.
"""

import calendar
import math

from gnss_ins_fusion.apps import cli
from gnss_ins_fusion.core.gnss import gnss_time, gsdc, obs_table, rinex_nav, rinex_obs, spp
from gnss_ins_fusion.core.gnss.ephemeris import (C_LIGHT, EphemerisStore, group_delay,
                                                 satellite_state, SatState)
from gnss_ins_fusion.drivers import convert
from gnss_ins_fusion.msgs import obs_cloud
import numpy as np
import pytest
from rosbags.rosbag2 import Reader
from rosbags.typesys import get_typestore, Stores

TS = get_typestore(Stores.ROS2_JAZZY)


def _read(bag):
    """Return topic -> list of (log time [ns], message)."""
    out = {}
    with Reader(bag) as r:
        for con, ns, raw in r.messages():
            out.setdefault(con.topic, []).append((ns, TS.deserialize_cdr(raw, con.msgtype)))
    return out


def _tables(bag, topic=convert.TOPIC_OBS):
    tables = []
    for ns, m in _read(bag)[topic]:
        t, why = obs_cloud.obs_table_from_pointcloud2(m)
        assert why == '' and m.header.stamp.sec * 1_000_000_000 + m.header.stamp.nanosec == ns
        tables.append((m, t))
    return tables


def _given(t):
    """`spp.GivenSource` states and the receiver time of a decoded table."""
    states = {s: SatState(pos=np.array([r['sat_x'], r['sat_y'], r['sat_z']]),
                          vel=np.array([r['sat_vx'], r['sat_vy'], r['sat_vz']]),
                          clock_bias=r['sat_clock_bias'] / C_LIGHT,
                          clock_drift=r['sat_clock_drift'] / C_LIGHT)
              for s, r in zip(obs_table.sat_ids(t), t)}
    return states, gnss_time.gpst_from_week_tow(int(t['gps_week'][0]), float(t['gps_tow'][0]))


def test_rinex2_station_with_satellite_states(shared_data, tmp_path):
    d = shared_data / 'rinex'
    obs, nav = d / '07590920.05o', d / '07590920.05n'
    s = convert.convert_rinex(obs, nav, tmp_path / 'bag', sat_states=True)
    header, epochs = rinex_obs.read_obs(obs)
    assert (s.epochs, s.rows) == (120, 948) and not s.notes
    assert s.skipped == {'G C2W (not the reference signal)': 924}
    tables = _tables(tmp_path / 'bag')
    assert len(tables) == len(epochs)
    store = EphemerisStore(rinex_nav.read_nav(nav))
    x_station = header.approx_position_ecef
    for (m, t), ep in zip(tables, epochs):
        assert obs_table.sat_ids(t) == [s for s, c in zip(ep.sats, ep.obs['C1C'])
                                        if math.isfinite(c)]
        assert m.header.frame_id == 'gnss_link'
        assert set(t['band']) == {1} and set(t['attribute']) == {ord('C')}
        assert np.isnan(t['pseudorange_rate']).all()          # no Doppler in this file
        states, t_rx = _given(t)
        assert t_rx == pytest.approx(ep.t_gpst, abs=1e-6)
        mine = spp.solve_epoch(t_rx, obs_table.sat_ids(t), t['pseudorange'],
                               spp.GivenSource(states))
        ref = spp.solve_epoch(ep.t_gpst, ep.sats, ep.obs['C1C'], spp.BroadcastSource(store))
        assert np.linalg.norm(mine.pos_ecef - ref.pos_ecef) < 1e-3
        assert np.linalg.norm(mine.pos_ecef - x_station) < 10.0
    m, t = tables[0]
    # 2005-04-02 00:00:00 GPST, 13 leap seconds: UTC 2005-04-01 23:59:47
    assert (m.header.stamp.sec, m.header.stamp.nanosec) == (
        calendar.timegm((2005, 4, 2, 0, 0, 0)) - 13, 0)
    assert (t['gps_week'][0], t['gps_tow'][0]) == (1316, 6 * 86400.0)
    g03 = obs_table.sat_ids(t).index('G03')
    assert t['pseudorange'][g03] == 24767686.375
    assert t['carrier_phase'][g03] == 55923622.160
    # satellite fields: broadcast state at transmit time, not rotated; clock minus TGD
    eph = store.select('G03', epochs[0].t_gpst - t['pseudorange'][g03] / C_LIGHT)
    t_sv = epochs[0].t_gpst - t['pseudorange'][g03] / C_LIGHT
    st = satellite_state(eph, t_sv - satellite_state(eph, t_sv).clock_bias)
    np.testing.assert_allclose([t['sat_x'][g03], t['sat_y'][g03], t['sat_z'][g03]], st.pos,
                               rtol=0, atol=1e-6)
    assert t['sat_clock_bias'][g03] == pytest.approx(
        C_LIGHT * (st.clock_bias - group_delay(eph)), abs=1e-6)


def test_rinex3_phone_file_and_a_navigation_file_of_another_day(shared_data, tmp_path):
    obs = shared_data / 'rinex3' / 'rinex_obs_mixed_types.20o'
    nav = shared_data / 'rinex3' / 'BRDM00DLR_S_20230730000_01D_MN.rnx'
    s = convert.convert_rinex(obs, nav, tmp_path / 'bag', sat_states=True,
                              topic='/phone/obs', frame_id='phone')
    header, epochs = rinex_obs.read_obs(obs)
    # 2020 observations, 2023 ephemerides: every row keeps NaN satellite fields, counted
    assert s.epochs == 5 and s.rows == 91
    assert sum(s.notes.values()) == s.rows and all('no ephemeris' in k for k in s.notes)
    assert s.skipped['G C5X (not the reference signal)'] == 10
    assert s.skipped['G C1C without a value'] == 4      # Doppler without a code
    tables = _tables(tmp_path / 'bag', '/phone/obs')
    assert len(tables) == 5 and tables[0][0].header.frame_id == 'phone'
    for (m, t), ep in zip(tables, epochs):
        assert len(t) == np.isfinite(ep.obs['C1C']).sum()
        assert np.isnan(t['sat_x']).all() and np.isnan(t['sat_clock_bias']).all()
        assert {chr(c) for c in t['constellation']} == {'G', 'R', 'E'}
    m, t = tables[0]
    ep = epochs[0]
    assert m.header.stamp.sec == 1590096122               # 2020-05-21 21:22:20 GPST - 18 s
    assert abs(m.header.stamp.nanosec - 443598000) < 1000
    ids = obs_table.sat_ids(t)
    j = ep.sats.index('R10')
    r10 = ids.index('R10')
    assert t['pseudorange'][r10] == 22221228.135
    assert header.glonass_slots['R10'] == -7 and ep.obs['D1C'][j] == -3802.022
    lam = C_LIGHT / (1602e6 - 7 * 0.5625e6)
    assert t['pseudorange_rate'][r10] == pytest.approx(3802.022 * lam, rel=1e-12)
    assert t['pseudorange_rate'][r10] > 0                  # negative Doppler: receding
    g05 = ids.index('G05')                                 # D1C +3540.744 Hz: approaching
    assert t['pseudorange_rate'][g05] == pytest.approx(-3540.744 * C_LIGHT / 1575.42e6)
    assert t['cn0'][g05] == pytest.approx(28.8, abs=1e-5) and t['svid'][g05] == 5
    e13 = ids.index('E13')
    assert (t['band'][e13], chr(t['attribute'][e13])) == (1, 'C')
    assert t['pseudorange_rate'][e13] == pytest.approx(-1576.75 * C_LIGHT / 1575.42e6)


def test_gsdc_sample_gives_the_same_positions(shared_data, tmp_path):
    d = shared_data / 'gsdc2022'
    s = convert.convert_gsdc(d / 'device_gnss.csv', tmp_path / 'bag')   # truth found beside
    epochs = gsdc.read_device_gnss(d / 'device_gnss.csv')
    assert (s.epochs, s.rows, s.truth_fixes) == (6, sum(len(e.sats) for e in epochs), 200)
    bag = _read(tmp_path / 'bag')
    truth = gsdc.read_ground_truth(d / 'ground_truth.csv')
    fixes = [m for _, m in bag[convert.TOPIC_TRUTH_FIX]]
    assert fixes[0].header.stamp.sec + fixes[0].header.stamp.nanosec * 1e-9 == pytest.approx(
        truth['utc_ms'][0] / 1000, abs=1e-9)
    assert fixes[0].latitude == pytest.approx(37.395817, abs=1e-12)
    assert fixes[0].status.status == 0 and fixes[0].position_covariance_type == 0
    nav = rinex_nav.read_nav(d / 'brdc1190.21n')
    tables = _tables(tmp_path / 'bag')
    assert len(tables) == 6
    for (m, t), ep in zip(tables, epochs):
        assert m.header.stamp.sec * 1000 + m.header.stamp.nanosec // 1_000_000 == ep.utc_ms
        assert obs_table.sat_ids(t) == ep.sats
        np.testing.assert_array_equal(t['pseudorange'], ep.pr)
        assert set(zip(t['band'], t['attribute'])) <= {(1, ord('C')), (2, ord('I'))}
        states, t_rx = _given(t)
        assert t_rx == pytest.approx(ep.t_rx, abs=1e-7)
        for kw in ({'iono': nav.iono}, {'extra_delay': ep.iono + ep.tropo}):
            tab_kw = kw if 'iono' in kw else {'extra_delay': t['iono_delay'] + t['tropo_delay']}
            mine = spp.solve_epoch(t_rx, obs_table.sat_ids(t), t['pseudorange'],
                                   spp.GivenSource(states), pr_rate=t['pseudorange_rate'],
                                   cn0=t['cn0'], **tab_kw)
            ref = spp.solve_epoch(ep.t_rx, ep.sats, ep.pr, spp.GivenSource(ep.states),
                                  pr_rate=ep.pr_rate, cn0=ep.cn0, **kw)
            assert mine.ok and ref.ok
            assert np.linalg.norm(mine.pos_ecef - ref.pos_ecef) < 1e-3
            assert np.linalg.norm(mine.vel_ecef - ref.vel_ecef) < 1e-3


def test_cli_convert_and_errors(shared_data, tmp_path, capsys):
    d = shared_data / 'rinex'
    obs, nav = str(d / '07590920.05o'), str(d / '07590920.05n')
    out = str(tmp_path / 'bag')
    assert cli.main(['convert', 'rinex', obs, nav, '--out', out]) == 0
    line = capsys.readouterr().out.strip()
    assert line.startswith(f'wrote {out}: 120 epochs, 948 rows') and '\n' not in line

    def error(*argv):
        assert cli.main(['convert', *argv]) == 2
        err = capsys.readouterr().err.strip()
        assert err.startswith('gnss-ins-fusion convert: error: ') and '\n' not in err
        return err
    assert 'exists' in error('rinex', obs, nav, '--out', out)
    assert 'no such file' in error('rinex', str(tmp_path / 'nope.05o'), nav, '--out',
                                   str(tmp_path / 'b2'))
    csv_path = str(shared_data / 'gsdc2022' / 'ground_truth.csv')
    assert 'not a RINEX file' in error('rinex', csv_path, nav, '--out', str(tmp_path / 'b3'))
    assert 'not RINEX observation' in error('rinex', nav, nav, '--out', str(tmp_path / 'b4'))
    assert 'not a GSDC device_gnss.csv' in error('gsdc', obs, '--out', str(tmp_path / 'b5'))
    assert not (tmp_path / 'b3').exists() and not (tmp_path / 'b5').exists()
    dev = str(shared_data / 'gsdc2022' / 'device_gnss.csv')
    assert 'no such file' in error('gsdc', dev, '--truth', str(tmp_path / 'gt.csv'), '--out',
                                   str(tmp_path / 'b6'))
    assert cli.main(['convert', 'gsdc', dev, '--out', str(tmp_path / 'g')]) == 0
    assert '6 epochs, 100 rows, 200 truth fixes' in capsys.readouterr().out
