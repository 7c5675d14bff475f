"""GNSS simulator: noise statistics, epochs and outages, faults, lever arm, latency."""

import math

from gnss_ins_fusion.core.nav import earth
from gnss_ins_fusion.core.nav.attitude import quat_to_mat
from gnss_ins_fusion.sim import scenarios
from gnss_ins_fusion.sim.gnss_sim import GnssConfig, simulate_gnss
from gnss_ins_fusion.sim.trajectory import generate_truth, Segment
import numpy as np
import pytest


@pytest.fixture(scope='module')
def still():
    return scenarios.static(duration=1000.0, rate=20.0, heading=math.radians(90.0))


@pytest.fixture(scope='module')
def moving():
    segs = [Segment('accelerate', 5.0, speed=12.0), Segment('turn', 8.0, turn_angle=1.5),
            Segment('climb', 5.0, climb_rate=0.5), Segment('cruise', 2.0)]
    return generate_truth(segs, 'car', rate=100.0)


def _err_ned(g):
    """Measured minus true antenna position, NED [m], per epoch."""
    return np.array([earth.lla_to_ned(a, b, c, d, e, f) for a, b, c, d, e, f in
                     zip(g.lat, g.lon, g.h, g.true_lat, g.true_lon, g.true_h)])


def test_noise_statistics(still):
    cfg = GnssConfig(rate=10.0, sigma_h=1.2, sigma_v=2.5, sigma_vel=0.08)
    g = simulate_gnss(still, cfg, seed=1)
    assert len(g) == 10001
    np.testing.assert_allclose(g.t, np.arange(10001) * 0.1, atol=1e-12)   # exact epochs
    err = _err_ned(g)
    np.testing.assert_allclose(err, g.pos_error_ned, atol=1e-6)          # applied exactly
    np.testing.assert_allclose(err.std(axis=0), [1.2, 1.2, 2.5], rtol=0.04)
    np.testing.assert_allclose((g.vel_ned - g.true_vel_ned).std(axis=0), 0.08, rtol=0.04)
    np.testing.assert_allclose(g.pos_cov_ned[5], np.diag([1.44, 1.44, 6.25]))
    np.testing.assert_allclose(g.vel_cov_ned[5], np.eye(3) * 0.0064)
    assert not g.fault.any()
    # Deterministic per seed, different across seeds.
    assert np.array_equal(simulate_gnss(still, cfg, seed=1).lat, g.lat)
    assert not np.array_equal(simulate_gnss(still, cfg, seed=2).lat, g.lat)


def test_correlated_noise(still):
    cfg = GnssConfig(rate=10.0, sigma_h=1.0, sigma_v=1.0, corr_time=2.0)
    e = simulate_gnss(still, cfg, seed=3).pos_error_ned
    lag1 = np.mean(e[1:] * e[:-1]) / np.mean(e * e)
    assert lag1 == pytest.approx(math.exp(-0.1 / 2.0), abs=0.01)
    assert e.std() == pytest.approx(1.0, rel=0.1)


def test_outages_and_latency(moving):
    cfg = GnssConfig(rate=5.0, latency=0.12, outages=((4.0, 7.0), (15.0, 15.5)))
    g = simulate_gnss(moving, cfg, seed=4)
    full = simulate_gnss(moving, cfg.replace(outages=()), seed=4)
    assert len(full) == 101 and len(g) == 101 - 15 - 3
    for t0, t1 in cfg.outages:
        assert not np.any((g.t >= t0) & (g.t < t1))
    np.testing.assert_allclose(g.arrival_t, g.t + 0.12)
    keep = np.isin(full.t, g.t)
    assert np.array_equal(full.lat[keep], g.lat)          # outages do not reshuffle noise


def test_step_ramp_burst_faults(moving):
    step = np.array([3.0, -2.0, 5.0])
    cfg = GnssConfig(rate=10.0, sigma_h=0.0, sigma_v=0.0, sigma_vel=0.0,
                     steps=((2.0, 4.0, step),), ramps=((6.0, 10.0, 0.5, (0.0, 1.0, 0.0)),),
                     bursts=((12.0, 18.0, 0.5, 10.0),))
    g = simulate_gnss(moving, cfg, seed=5)
    err = _err_ned(g)
    on = (g.t >= 2.0) & (g.t < 4.0)
    np.testing.assert_allclose(err[on], np.tile(step, (on.sum(), 1)), atol=1e-6)
    ramp = (g.t >= 6.0) & (g.t < 10.0)
    np.testing.assert_allclose(err[ramp, 1], 0.5 * (g.t[ramp] - 6.0), atol=1e-6)
    np.testing.assert_allclose(err[ramp][:, [0, 2]], 0.0, atol=1e-6)
    burst = (g.t >= 12.0) & (g.t < 18.0)
    hit = g.fault & burst
    assert 0.25 < hit.sum() / burst.sum() < 0.75
    assert np.abs(err[hit]).max() > 3.0
    clean = ~(on | ramp | burst)
    np.testing.assert_allclose(err[clean], 0.0, atol=1e-6)
    assert np.array_equal(g.fault[~burst], (on | ramp)[~burst])
    np.testing.assert_allclose(g.vel_ned, g.true_vel_ned, atol=0.0)   # velocity unaffected


def test_lever_arm(still, moving):
    lever = np.array([1.0, 0.5, -1.5])                    # forward, right, up (FRD)
    cfg = GnssConfig(rate=1.0, sigma_h=0.0, sigma_v=0.0, sigma_vel=0.0, lever_arm=lever)
    g = simulate_gnss(still, cfg, seed=0)                 # heading east
    off = earth.lla_to_ned(g.true_lat[0], g.true_lon[0], g.true_h[0],
                           still.lat[0], still.lon[0], still.h[0])
    np.testing.assert_allclose(off, [-0.5, 1.0, -1.5], atol=1e-6)
    # Moving and turning: velocity = derivative of the antenna position (incl. omega x l).
    cfg = cfg.replace(rate=100.0)
    g = simulate_gnss(moving, cfg, seed=0)
    k = np.arange(600, 1200)                              # inside the turn
    r_e = earth.lla_to_ecef(g.true_lat, g.true_lon, g.true_h)
    v_e = (r_e[k + 1] - r_e[k - 1]) / 0.02
    v_n = np.array([earth.mat_en(la, lo).T @ v for la, lo, v in
                    zip(g.true_lat[k], g.true_lon[k], v_e)])
    np.testing.assert_allclose(v_n, g.true_vel_ned[k], atol=2e-4)
    lever_term = g.true_vel_ned[k] - moving.interpolate(g.t[k]).vel_ned
    assert np.abs(lever_term).max() > 0.1                 # the lever arm mattered
    tr = moving.interpolate(g.t[900:901])
    d = earth.lla_to_ned(g.true_lat[900], g.true_lon[900], g.true_h[900],
                         tr.lat[0], tr.lon[0], tr.h[0])
    np.testing.assert_allclose(d, quat_to_mat(tr.quat_nb[0]) @ lever, atol=1e-6)
