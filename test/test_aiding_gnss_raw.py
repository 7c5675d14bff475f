"""
Tightly coupled pseudorange/rate aiding.

Exact measurements give zero innovation, Jacobians against central differences, the
clock-jump offset, any number of satellites.
"""

import dataclasses
import math

from gnss_ins_fusion.core.aiding.gnss import antenna_lla
from gnss_ins_fusion.core.aiding.gnss_raw import GnssRaw
from gnss_ins_fusion.core.config import raw_settings
from gnss_ins_fusion.core.gnss.ephemeris import C_LIGHT, sagnac_rotate
from gnss_ins_fusion.core.nav import earth
from gnss_ins_fusion.core.nav.attitude import cross3, euler_to_quat
from gnss_ins_fusion.core.nav.state import NavState, StateIndex
from gnss_ins_fusion.core.nav.units import deg
from jacobian_check import check_fd, LAYOUTS, rate_est
import numpy as np
import pytest

_W = 7.2921151467e-5


def _truth(seed=0):
    rng = np.random.default_rng(seed)
    nav = NavState(
        t=10.0, lat=deg(47.4), lon=deg(8.55), h=420.0, vel_ned=np.array([12.0, -5.0, 0.7]),
        quat_nb=euler_to_quat(deg(6.0), deg(-9.0), deg(130.0)),
        gyro_bias=rng.normal(0, 1e-3, 3), accel_bias=rng.normal(0, 0.05, 3),
        gyro_scale=rng.normal(0, 3e-3, 3), accel_scale=rng.normal(0, 3e-3, 3),
        lever_arm=np.array([1.2, -0.4, -0.9]), clock_bias=3.0e5, clock_drift=40.0,
        isb=np.array([12.0]))
    omega_true = np.array([0.15, -0.3, 0.45])
    raw = (1.0 + nav.gyro_scale) * omega_true + nav.gyro_bias
    nav.omega_ib_b = rate_est(nav, raw)
    return nav, raw


def _exact_epoch(nav, n_sats=8, systems='GE', seed=3):
    """
    Return satellites around the antenna and the pseudoranges/rates of the true state.

    The pseudoranges/rates the model predicts for the true state, computed here independently
    with the ephemeris helpers.
    """
    rng = np.random.default_rng(seed)
    lever = nav.lever_arm
    lat, lon, h = antenna_lla(nav, lever)
    r_a = earth.lla_to_ecef(lat, lon, h)
    mat_en = earth.mat_en(lat, lon)                  # ECEF <- NED
    c_l = nav.mat_nb @ lever
    v_a = mat_en @ (nav.vel_ned + nav.mat_nb @ cross3(nav.omega_ib_b, lever)
                    - cross3(earth.earth_rate_ned(nav.lat), c_l))
    up = r_a / np.linalg.norm(r_a)
    sats, pr, rate, pos, vel, clk, drift = [], [], [], [], [], [], []
    for k in range(n_sats):
        d = rng.normal(size=3)
        d = d / np.linalg.norm(d) + 1.5 * up
        p_rx = r_a + 2.2e7 * d / np.linalg.norm(d)      # where it is at reception
        v_s = rng.normal(scale=2500.0, size=3)
        # its transmit-time position in the transmit-time frame: undo the rotation
        tau = np.linalg.norm(p_rx - r_a) / C_LIGHT
        p_tx, v_tx = sagnac_rotate(p_rx, v_s, -tau)
        p, v = sagnac_rotate(p_tx, v_tx, np.linalg.norm(p_tx - r_a) / C_LIGHT)
        p, v = sagnac_rotate(p_tx, v_tx, np.linalg.norm(p - r_a) / C_LIGHT)
        p, v = sagnac_rotate(p_tx, v_tx, np.linalg.norm(p - r_a) / C_LIGHT)
        u = (p - r_a) / np.linalg.norm(p - r_a)
        system = systems[k % len(systems)]
        isb = 0.0 if system == systems[0] else nav.isb[0]
        sats.append(f'{system}{k + 1:02d}')
        clk.append(30.0 * k)
        drift.append(0.01 * k)
        pr.append(np.linalg.norm(p - r_a) + nav.clock_bias + isb - clk[-1])
        rate.append(u @ (v - v_a) + nav.clock_drift - drift[-1]
                    + _W / C_LIGHT * (v[1] * r_a[0] + p[1] * v_a[0] - v[0] * r_a[1]
                                      - p[0] * v_a[1]))
        pos.append(p_tx)
        vel.append(v_tx)
    n = len(sats)
    zeros = np.zeros(n)
    return {'sats': sats, 'pseudorange': np.array(pr), 'pseudorange_sigma': np.full(n, np.nan),
            'rate': np.array(rate), 'rate_sigma': np.full(n, np.nan), 'sat_pos': np.array(pos),
            'sat_vel': np.array(vel), 'sat_clock': np.array(clk),
            'sat_clock_drift': np.array(drift), 'iono': zeros, 'tropo': zeros}


def _raw(**fields):
    """`RawSettings` from the registry's defaults, with test-only values (a -90 deg mask)."""
    return dataclasses.replace(raw_settings(), **fields)


def _meas(nav, epoch, **settings):
    s = _raw(systems='GE', elevation_mask_deg=-90.0, **settings)
    return GnssRaw(10.0, 1.3e9, settings=s, **epoch)


def test_exact_measurements_give_zero_innovation():
    nav, _ = _truth()
    idx = LAYOUTS['full_clock']
    meas = _meas(nav, _exact_epoch(nav))
    assert meas.check() == ''
    z, H, R = meas.model(nav, idx)
    assert z.shape == (16,) and H.shape == (16, idx.dim) and R.shape == (16, 16)
    np.testing.assert_allclose(z[:8], 0.0, atol=2e-6)        # code rows [m]
    np.testing.assert_allclose(z[8:], 0.0, atol=1e-8)        # rate rows [m/s]
    # the clock and the ISB enter as they should
    assert np.all(H[:8, idx.CLK.start] == 1.0) and np.all(H[8:, idx.CLK.start + 1] == 1.0)
    np.testing.assert_array_equal(H[:8, idx.ISB.start], [0, 1, 0, 1, 0, 1, 0, 1])
    assert np.all(H[8:, idx.ISB.start] == 0.0)


@pytest.mark.parametrize('use_rate', [True, False])
def test_jacobian_finite_difference(use_rate):
    idx = LAYOUTS['full_clock']
    nav, raw = _truth(seed=1)
    epoch = _exact_epoch(nav, seed=4)
    epoch['pseudorange'] = epoch['pseudorange'] + np.linspace(-3.0, 3.0, 8)
    meas = _meas(nav, epoch, use_rate=use_rate)
    # z is the difference of ~2e7 m ranges: rounding (5e-9 m) needs larger angle steps
    H = check_fd(meas, nav, idx, raw, atol=2e-6, rtol=2e-5,
                 eps={'ATT': 1e-3, 'BG': 1e-4, 'SG': 1e-3})
    assert H.shape[0] == (16 if use_rate else 8)
    assert np.abs(H[:8, idx.LEVER]).max() > 0.1


def test_one_satellite_is_one_row_and_elevation_mask():
    nav, _ = _truth()
    epoch = _exact_epoch(nav, n_sats=1, systems='G')
    meas = GnssRaw(10.0, 1.3e9, settings=_raw(systems='G', elevation_mask_deg=-90.0),
                   **epoch)
    lin = meas.linearize(nav, StateIndex.build(clock=True))
    assert lin.z.shape == (2,) and lin.used == ['G01'] and lin.groups == {'G01': [0, 1]}
    # a mask above the satellite removes it
    high = GnssRaw(10.0, 1.3e9, settings=_raw(systems='G', elevation_mask_deg=89.9),
                   **epoch)
    lin = high.linearize(nav, StateIndex.build(clock=True))
    assert lin.z.shape == (0,) and lin.used == []


def test_common_code_offset_is_the_clock_jump():
    nav, _ = _truth()
    idx = LAYOUTS['full_clock']
    epoch = _exact_epoch(nav)
    epoch['pseudorange'] = epoch['pseudorange'] + C_LIGHT * 1e-3       # a 1 ms clock reset
    meas = _meas(nav, epoch)
    offset, spread, n = meas.common_code_offset(nav, idx)
    assert offset == pytest.approx(-C_LIGHT * 1e-3, abs=1e-3) and spread < 1e-3 and n == 8


def test_sigmas_from_the_table_or_the_elevation_model():
    nav, _ = _truth()
    epoch = _exact_epoch(nav, n_sats=4, systems='G')
    epoch['pseudorange_sigma'] = np.array([2.0, np.nan, 3.0, np.nan])
    plain = _raw(systems='G', elevation_mask_deg=-90.0, code_sigma_zenith=0.7,
                 iono_model_error=0.0, tropo_model_error=0.0)
    meas = GnssRaw(10.0, 1.3e9, settings=plain, **epoch)
    _, _, R = meas.model(nav, StateIndex.build(clock=True))
    sig = np.sqrt(np.diag(R))[:4]
    assert sig[0] == 2.0 and sig[2] == 3.0
    assert sig[1] >= 0.7 and sig[3] >= 0.7 and math.isfinite(sig[1])
    # the atmosphere models' errors add, inflated for their correlation over epochs
    iono = np.array([4.0, 4.0, 4.0, 4.0])
    s2 = dataclasses.replace(plain, iono_model_error=0.5, error_correlation_time=0.0)
    _, _, R2 = GnssRaw(10.0, 1.3e9, settings=s2, **dict(epoch, iono=iono)).model(
        nav, StateIndex.build(clock=True))
    assert R2[0, 0] == pytest.approx(4.0 + 2.0 ** 2)
    s3 = dataclasses.replace(s2, error_correlation_time=120.0, epoch_interval=1.0)
    phi = math.exp(-1.0 / 120.0)
    assert s3.correlated_inflation == pytest.approx((1 + phi) / (1 - phi))
    _, _, R3 = GnssRaw(10.0, 1.3e9, settings=s3, **dict(epoch, iono=iono)).model(
        nav, StateIndex.build(clock=True))
    assert R3[0, 0] == pytest.approx(4.0 + s3.correlated_inflation * 2.0 ** 2)
    bad = GnssRaw(10.0, 1.3e9, settings=_raw(systems='G'),
                  **dict(epoch, pseudorange=np.full(4, np.nan)))
    assert 'no satellite' in bad.check()
