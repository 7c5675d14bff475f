"""
Broadcast ephemeris.

Satellite positions against real derived data, rates against finite differences, the
BeiDou GEO rotation, ephemeris selection, Sagnac.
"""

import csv
import math

from gnss_ins_fusion.core.gnss.ephemeris import (C_LIGHT, EphemerisStore, group_delay,
                                                 sagnac_rotate, satellite_state, transmit_state)
from gnss_ins_fusion.core.gnss.rinex_nav import read_nav
from gnss_ins_fusion.core.nav import earth
import numpy as np
import pytest


def _gsdc_gps_rows(shared_data):
    with open(shared_data / 'gsdc2022' / 'device_gnss.csv') as fh:
        return [r for r in csv.DictReader(fh)
                if r['ConstellationType'] == '1' and r['ReceivedSvTimeNanosSinceGpsEpoch']]


def test_gps_positions_match_the_gsdc_derived_positions(shared_data):
    """
    Issue 4, Done 3: every GPS measurement of the GSDC 2022 sample.

    Google's SvPosition is the ECEF position at the transmit time in GPS time, which is the
    received satellite time minus the satellite clock offset [IS-GPS-200 20.3.3.3.3.1].
    """
    store = EphemerisStore(read_nav(shared_data / 'gsdc2022' / 'brdc1190.21n'))
    rows = _gsdc_gps_rows(shared_data)
    assert len(rows) == 60
    pos_err, vel_err, clk_err = [], [], []
    for r in rows:
        sat = f'G{int(r["Svid"]):02d}'
        t_sv = float(r['ReceivedSvTimeNanosSinceGpsEpoch']) * 1e-9    # written as a float
        eph = store.select(sat, t_sv)
        t_tx = t_sv - satellite_state(eph, t_sv).clock_bias
        st = satellite_state(eph, t_tx)
        ref = [float(r[f'SvPosition{a}EcefMeters']) for a in 'XYZ']
        vref = [float(r[f'SvVelocity{a}EcefMetersPerSecond']) for a in 'XYZ']
        pos_err.append(np.linalg.norm(st.pos - ref))
        vel_err.append(np.linalg.norm(st.vel - vref))
        # Google's clock bias includes the relativistic term and the L1 group delay
        clk_err.append((st.clock_bias - group_delay(eph)) * C_LIGHT
                       - float(r['SvClockBiasMeters']))
    assert max(pos_err) < 0.01                     # the issue asks for 1 m
    assert max(vel_err) < 0.005
    # the clocks agree exactly for most; a few differ by up to 1.3 m whichever of the day's
    # ephemerides is used (Google's clock source, not the selection)
    assert np.median(np.abs(clk_err)) < 0.001 and max(np.abs(clk_err)) < 1.5


@pytest.fixture(scope='module')
def mixed_store():
    from conftest import SHARED_DATA
    if not SHARED_DATA.is_dir():
        pytest.skip('shared data not found')
    return EphemerisStore(read_nav(SHARED_DATA / 'rinex3' / 'BRDM00DLR_S_20230730000_01D_MN.rnx'))


def test_rates_are_the_derivatives_of_position_and_clock(shared_data, mixed_store):
    """
    Match velocity and clock drift to the derivatives of position and clock.

    Against central differences of position and clock, for every Kepler system and BeiDou
    MEO, IGSO and GEO orbits.
    """
    checked = set()
    for sat, ephs in mixed_store.by_sat.items():
        eph = ephs[0]
        t = eph.toe + 1234.5
        h = 0.5
        a, b = satellite_state(eph, t - h), satellite_state(eph, t + h)
        st = satellite_state(eph, t)
        np.testing.assert_allclose(st.vel, (b.pos - a.pos) / (2 * h), atol=2e-4)
        assert st.clock_drift == pytest.approx((b.clock_bias - a.clock_bias) / (2 * h),
                                               abs=1e-15)
        checked.add(sat[0])
    assert checked == set('GECJ')


def test_orbit_radii_and_the_beidou_geo_satellite(shared_data, mixed_store):
    for sat, ephs in mixed_store.by_sat.items():
        r = np.linalg.norm(satellite_state(ephs[0], ephs[0].toe).pos)
        expect = {'G': 26.56e6, 'E': 29.6e6, 'J': 42.16e6}.get(sat[0])
        if expect is not None:
            assert abs(r - expect) < 0.35e6 if sat[0] != 'J' else 39e6 < r < 46e6, sat
    # C01 is a GEO satellite at 144.5 E with 1.5 deg inclination: with the GEO rotation of the
    # BDS ICD it stays within 1.6 deg of the equator and 0.1 deg of its slot over a day, at
    # under 100 m/s in ECEF (without the rotation: latitude -4.1 deg, 171 m/s)
    eph = mixed_store.by_sat['C01'][0]
    for dt in np.arange(0.0, 86400.0, 3600.0):
        st = satellite_state(eph, eph.toe + dt)
        lat, lon, _ = earth.ecef_to_lla(st.pos)
        assert abs(math.degrees(lat)) < 1.6 and abs(math.degrees(lon) - 144.5) < 0.1
        assert np.linalg.norm(st.vel) < 100.0
        assert abs(np.linalg.norm(st.pos) - 42.164e6) < 0.05e6


def test_selection_health_age_and_galileo_inav(shared_data, mixed_store):
    ephs = mixed_store.by_sat['G01']
    t = ephs[1].toe + 100.0
    assert mixed_store.select('G01', t) is ephs[1]
    assert mixed_store.select('G01', ephs[-1].toe + 3 * 3600.0) is None     # too old
    assert mixed_store.select('R05', t) is None and mixed_store.select('G99', t) is None
    ephs[1].health = 1
    try:
        assert mixed_store.select('G01', t) is not ephs[1]
        assert mixed_store.select('G01', t, allow_unhealthy=True) is ephs[1]
    finally:
        ephs[1].health = 0
    e = mixed_store.select('E01', mixed_store.by_sat['E01'][0].toe)
    assert e.data_sources & (1 << 9)


def test_sagnac_rotation_and_transmit_state(shared_data, mixed_store):
    eph = mixed_store.by_sat['G01'][0]
    st = satellite_state(eph, eph.toe)
    # 75 ms of Earth rotation moves a GPS satellite's ECEF coordinates by w r tau ~ 145 m
    pos, _ = sagnac_rotate(st.pos, st.vel, 0.075)
    xy = np.hypot(st.pos[0], st.pos[1])
    assert np.linalg.norm(pos - st.pos) == pytest.approx(7.2921151467e-5 * 0.075 * xy,
                                                         rel=1e-6)
    assert pos[2] == st.pos[2]
    # a receiver on the ground: the pseudorange P = rho + c (dt_r - dt_s) gives back the
    # geometric range to the satellite at its transmit time, in the receive-time frame
    rx = earth.lla_to_ecef(math.radians(48.0), math.radians(11.0), 600.0)
    t_rx = eph.toe + 300.0
    rho = 21_000_000.0
    for _ in range(3):
        t_tx = t_rx - rho / C_LIGHT
        s = satellite_state(eph, t_tx)
        p, _ = sagnac_rotate(s.pos, s.vel, t_rx - t_tx)
        rho = np.linalg.norm(p - rx)
    pseudorange = rho - C_LIGHT * satellite_state(eph, t_tx).clock_bias
    got, t_tx2 = transmit_state(eph, t_rx, pseudorange, rx_pos=rx)
    assert t_tx2 == pytest.approx(t_tx, abs=1e-9)
    assert np.linalg.norm(got.pos - rx) == pytest.approx(rho, abs=1e-3)
