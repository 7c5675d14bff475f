"""
Single-point positioning on real data, and a hand-made geometry.

The GSDC 2022 phone sample against its ground truth (satellite states given, and from
broadcast ephemeris), and a hand-made geometry.
"""

import math

from gnss_ins_fusion.core.gnss import gsdc, spp
from gnss_ins_fusion.core.gnss.ephemeris import C_LIGHT, EphemerisStore, SatState
from gnss_ins_fusion.core.gnss.rinex_nav import read_nav
from gnss_ins_fusion.core.nav import earth
import numpy as np
import pytest


def _horizontal_errors(epochs, truth, solve):
    out = []
    for ep in epochs:
        k = int(np.flatnonzero(truth['utc_ms'] == ep.utc_ms)[0])
        x = solve(ep)
        lat, lon, h = earth.ecef_to_lla(x)
        d = earth.lla_to_ned(lat, lon, h, truth['lat'][k], truth['lon'][k], truth['h'][k])
        out.append(math.hypot(d[0], d[1]))
    return np.array(out)


@pytest.fixture
def phone(shared_data):
    d = shared_data / 'gsdc2022'
    return (gsdc.read_device_gnss(d / 'device_gnss.csv'),
            gsdc.read_ground_truth(d / 'ground_truth.csv'), read_nav(d / 'brdc1190.21n'))


def test_gsdc_reader(phone):
    epochs, truth, _ = phone
    assert len(epochs) == 6 and len(truth['utc_ms']) == 200
    ep = epochs[0]
    # GPS L1, Galileo E1 and BeiDou B1I with derived values: 7 + 4 + 5 in the first epoch
    assert sorted({s[0] for s in ep.sats}) == ['C', 'E', 'G']
    assert len(ep.sats) == len(ep.pr) == len(ep.states) == 16
    # TimeNanos - (FullBiasNanos + BiasNanos): 2122186000000 + 1303768821813692247 ns
    assert ep.t_rx == pytest.approx(1303770943.999692247, abs=1e-6)
    assert truth['utc_ms'][0] == ep.utc_ms == 1619735725999


def test_gsdc_spp_all_systems_with_given_states(phone):
    """
    Beat Google's own WLS in the file with multi-system SPP from its satellite states.

    Multi-system SPP (a clock per system) from Google's satellite states, our own
    atmosphere models and weights: better than Google's own WLS in the file.
    """
    epochs, truth, nav = phone

    def ours(ep):
        sol = spp.solve_epoch(ep.t_rx, ep.sats, ep.pr, spp.GivenSource(ep.states),
                              iono=nav.iono, pr_rate=ep.pr_rate, cn0=ep.cn0)
        assert sol.ok and len(sol.sats) >= 12 and set(sol.clock_m) == {'C', 'E', 'G'}
        assert 0.5 < sol.dop['HDOP'] < 2.0 and sol.dop['PDOP'] > sol.dop['HDOP']
        # a phone at rest: Doppler velocity near zero, the clock drifting at ~118 m/s
        assert np.linalg.norm(sol.vel_ecef) < 1.0
        assert sol.clock_drift_m_s == pytest.approx(118.6, abs=1.0)
        return sol.pos_ecef

    err = _horizontal_errors(epochs, truth, ours)
    google = _horizontal_errors(epochs, truth, lambda ep: ep.wls_ecef)
    assert np.median(err) < 2.0 and err.max() < 4.0
    assert np.median(err) <= np.median(google)


def test_gsdc_spp_gps_from_broadcast_ephemeris(phone):
    epochs, truth, nav = phone
    source = spp.BroadcastSource(EphemerisStore(nav))

    def gps(ep):
        keep = [i for i, s in enumerate(ep.sats) if s[0] == 'G']
        sol = spp.solve_epoch(ep.t_rx, [ep.sats[i] for i in keep], ep.pr[keep], source,
                              iono=nav.iono)
        assert sol.ok and set(sol.clock_m) == {'G'}
        return sol.pos_ecef

    err = _horizontal_errors(epochs, truth, gps)
    assert np.median(err) < 10.0


def test_exact_geometry_recovers_position_clocks_and_velocity():
    """
    Solve noise-free pseudoranges and rates from a known receiver exactly.

    Noise-free pseudoranges and rates from a known receiver: the solution is exact (no
    atmosphere), with one clock per system and the receiver's velocity and drift.
    """
    rx = earth.lla_to_ecef(math.radians(37.0), math.radians(-122.0), 30.0)
    v_rx = np.array([3.0, -4.0, 1.0])
    t_rx = 1.3e9
    rng = np.random.default_rng(5)
    states, sats, pr, rate = {}, [], [], []
    clocks = {'G': 1500.0, 'E': 1520.0}
    for k in range(9):
        sat = ('G' if k < 5 else 'E') + f'{k + 1:02d}'
        d = rng.normal(size=3)
        d[2] = abs(d[2])
        up = rx / np.linalg.norm(rx)
        d = d / np.linalg.norm(d) + 1.2 * up
        pos = rx + 2.2e7 * d / np.linalg.norm(d)
        vel = rng.normal(scale=2000.0, size=3)
        states[sat] = SatState(pos=pos, vel=vel, clock_bias=1e-5 * k, clock_drift=1e-10)
        # the given state is at transmit time in its own ECEF frame: rotate as the solver
        p, vv = spp.sagnac_rotate(pos, vel, np.linalg.norm(pos - rx) / C_LIGHT)
        p, vv = spp.sagnac_rotate(pos, vel, np.linalg.norm(p - rx) / C_LIGHT)
        u = (p - rx) / np.linalg.norm(p - rx)
        sats.append(sat)
        pr.append(np.linalg.norm(p - rx) + clocks[sat[0]] - C_LIGHT * 1e-5 * k)
        rate.append(u @ (vv - v_rx) + 50.0 - C_LIGHT * 1e-10
                    + spp._OMEGA_E / C_LIGHT * (vv[1] * rx[0] + p[1] * v_rx[0]
                                                - vv[0] * rx[1] - p[0] * v_rx[1]))
    cfg = spp.SppConfig(use_iono=False, use_tropo=False, elevation_mask_deg=0.0)
    sol = spp.solve_epoch(t_rx, sats, np.array(pr), spp.GivenSource(states),
                          pr_rate=np.array(rate), config=cfg)
    assert sol.ok
    np.testing.assert_allclose(sol.pos_ecef, rx, atol=1e-3)
    assert sol.clock_m['G'] == pytest.approx(1500.0, abs=1e-3)
    assert sol.clock_m['E'] == pytest.approx(1520.0, abs=1e-3)
    np.testing.assert_allclose(sol.vel_ecef, v_rx, atol=1e-6)
    assert sol.clock_drift_m_s == pytest.approx(50.0, abs=1e-6)
    # too few satellites for position and two clocks: a clear failure, not a wrong answer
    few = spp.solve_epoch(t_rx, sats[:4], np.array(pr[:4]), spp.GivenSource(states),
                          config=cfg)
    assert few.ok and set(few.clock_m) == {'G'}
    none = spp.solve_epoch(t_rx, sats[:3], np.array(pr[:3]), spp.GivenSource(states),
                           config=cfg)
    assert not none.ok and 'usable satellites' in none.reason


def test_static_rinex2_station_against_its_header_position(shared_data):
    """
    Locate a static RINEX 2 station at its header position; both atmosphere models matter.

    Issue 4, Done 2 (short form; bench/spp_static.py is the full figure): the GSI station
    0759, RINEX 2.10 C/A code with its broadcast file, against APPROX POSITION XYZ.  The
    ionosphere and troposphere models must each matter: without them the height is metres
    off.
    """
    from gnss_ins_fusion.core.gnss.rinex_obs import read_obs
    d = shared_data / 'rinex'
    header, epochs = read_obs(d / '07590920.05o')
    nav = read_nav(d / '07590920.05n')
    source = spp.BroadcastSource(EphemerisStore(nav))
    ref = header.approx_position_ecef
    lat, lon, _ = earth.ecef_to_lla(ref)

    def errors(cfg, every=6):
        out = []
        for ep in epochs[::every]:
            sol = spp.solve_epoch(ep.t_gpst, ep.sats, ep.obs['C1C'], source, iono=nav.iono,
                                  config=cfg)
            assert sol.ok and len(sol.sats) >= 6
            out.append(earth.mat_en(lat, lon).T @ (sol.pos_ecef - ref))
        return np.array(out)

    full = errors(spp.SppConfig())
    assert np.median(np.linalg.norm(full, axis=1)) < 2.0
    bare = errors(spp.SppConfig(use_iono=False, use_tropo=False))
    # without corrections the solution rises ~11 m above the antenna (NED: down is +)
    assert np.median(bare[:, 2]) < -5.0 < np.median(full[:, 2])
