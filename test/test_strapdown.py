"""Strapdown mechanization against hand-derived answers and the simulator's exact truth."""

import math

from gnss_ins_fusion.core.nav import earth, strapdown
from gnss_ins_fusion.core.nav.attitude import euler_to_quat, quat_to_euler, quat_to_mat
from gnss_ins_fusion.core.nav.strapdown import make_pva, PVA_LON, PVA_POS, PVA_QUAT, PVA_VEL
from gnss_ins_fusion.sim import scenarios
import numpy as np
import pytest


def _static_inputs(lat, h, quat, dt):
    mat_nb = quat_to_mat(quat)
    w = mat_nb.T @ earth.earth_rate_ned(lat)
    f = mat_nb.T @ np.array([0.0, 0.0, -earth.gravity(lat, h)])
    return tuple(float(x) for x in w * dt), tuple(float(x) for x in f * dt)


def _integrate(truth, k0=0, k1=None):
    """Mechanize the truth's ideal IMU outputs from the truth's first state."""
    t, w, f = truth.t, truth.omega_ib_b, truth.f_ib_b
    k1 = len(t) if k1 is None else k1
    pva = make_pva(truth.lat[k0], truth.lon[k0], truth.h[k0], truth.vel_ned[k0],
                   truth.quat_nb[k0])
    vp = pva[PVA_VEL]
    dth_p = dv_p = None
    dt_p = None
    for k in range(k0 + 1, k1):
        dt = t[k] - t[k - 1]
        dth = strapdown.rates_to_increments(dt, w[k - 1], w[k])
        dv = strapdown.rates_to_increments(dt, f[k - 1], f[k])
        if dth_p is None:
            dth_p, dv_p = dth, dv
        else:
            r = dt / dt_p
            dth_p = tuple(x * r for x in dth_p)
            dv_p = tuple(x * r for x in dv_p)
        new = strapdown.step(pva, vp, dth_p, dv_p, dth, dv, dt)
        vp, pva = pva[PVA_VEL], new
        dth_p, dv_p, dt_p = dth, dv, dt
    return pva


def test_static_is_a_fixed_point():
    """At rest the sensed Earth rate and gravity reaction must leave the state unchanged."""
    lat, h = math.radians(45.0), 300.0
    q = tuple(euler_to_quat(0.1, -0.05, 2.0))
    dth, dv = _static_inputs(lat, h, q, 0.01)
    pva = make_pva(lat, 0.1, h, (0.0, 0.0, 0.0), q)
    vp = pva[PVA_VEL]
    for _ in range(6000):           # one minute
        new = strapdown.step(pva, vp, dth, dv, dth, dv, 0.01)
        vp, pva = pva[PVA_VEL], new
    d = earth.lla_to_ned(*pva[PVA_POS], lat, 0.1, h)
    assert np.linalg.norm(d) < 1e-4
    assert np.linalg.norm(pva[PVA_VEL]) < 1e-6
    np.testing.assert_allclose(pva[PVA_QUAT], q, atol=1e-10)


def test_free_fall_and_constant_velocity_by_hand():
    """Zero specific force: v_D grows by g dt; east motion changes the longitude as v/(R_N cos)."""
    lat, h = math.radians(30.0), 0.0
    q = (1.0, 0.0, 0.0, 0.0)
    pva = make_pva(lat, 0.0, h, (0.0, 10.0, 0.0), q)
    dt = 0.01
    # body rate = Earth + transport rate so the level attitude is held (north-aligned body)
    w = earth.earth_rate_ned(lat) + earth.transport_rate_ned(lat, h, [0.0, 10.0, 0.0])
    dth = tuple(float(x) for x in w * dt)
    zero = (0.0, 0.0, 0.0)
    new = strapdown.step(pva, pva[PVA_VEL], dth, zero, dth, zero, dt)
    g = earth.gravity(lat, h)
    # Coriolis 2 w_ie x v has a Down component -2 W cos(lat) v_E; centripetal v_E^2/(R_N) too
    r_m, r_n = earth.radii(lat)
    vd_expected = (g - 2 * earth.OMEGA_IE * math.cos(lat) * 10.0 - 100.0 / r_n) * dt
    assert new[PVA_VEL][2] == pytest.approx(vd_expected, rel=1e-4)
    assert new[PVA_LON] == pytest.approx(10.0 * dt / (r_n * math.cos(lat)), rel=1e-6)
    # the attitude stays level and north-aligned relative to the rotating NED frame
    np.testing.assert_allclose(quat_to_euler(new[PVA_QUAT]), 0.0, atol=1e-9)


def test_rates_to_increments_trapezoid():
    assert strapdown.rates_to_increments(0.5, (1.0, 2.0, 3.0), (3.0, 2.0, 1.0)) == (1.0, 1.0, 1.0)


def test_car_drive_free_inertial_matches_truth():
    """Ideal IMU of a 2-minute drive (turns, accelerations) reproduces the truth to cm."""
    truth = scenarios.car_drive(duration=120.0, rate=100.0)
    pva = _integrate(truth)
    d = earth.lla_to_ned(*pva[PVA_POS], truth.lat[-1], truth.lon[-1], truth.h[-1])
    assert np.linalg.norm(d) < 0.05
    assert np.linalg.norm(np.array(pva[PVA_VEL]) - truth.vel_ned[-1]) < 1e-3


def test_irregular_sampling_is_handled():
    """Jittered stamps (+-30 % of the interval) still integrate the drive to decimetres."""
    truth = scenarios.car_drive(duration=120.0, rate=100.0, jitter=0.3, seed=3)
    dts = np.diff(truth.t)
    assert dts.std() > 0.1 * dts.mean()
    pva = _integrate(truth)
    d = earth.lla_to_ned(*pva[PVA_POS], truth.lat[-1], truth.lon[-1], truth.h[-1])
    assert np.linalg.norm(d) < 0.2


def test_coning_correction_reduces_error():
    """
    Classic coning motion: w_b = a W (cos Wt, sin Wt, 0).

    With integrated-rate increments the two-sample correction must cut the attitude error by at
    least 10x [Savage 1998].
    """
    from gnss_ins_fusion.core.nav.attitude import (quat_conj, quat_mult, quat_to_rotvec,
                                                   rotvec_to_quat)
    dt, n = 0.01, 500
    a, om = 0.02, 2.0 * math.pi * 4.0

    def rate(t):
        return np.array([a * om * math.cos(om * t), a * om * math.sin(om * t), 0.0])

    def increment(t0, t1):
        # exact integral of the rate over [t0, t1]
        return (a * (math.sin(om * t1) - math.sin(om * t0)),
                -a * (math.cos(om * t1) - math.cos(om * t0)), 0.0)

    # reference body attitude: very fine exponential-map integration of the rate
    q_ref = np.array([1.0, 0.0, 0.0, 0.0])
    sub = 400
    h = dt / sub
    for k in range(n * sub):
        q_ref = quat_mult(q_ref, rotvec_to_quat(rate((k + 0.5) * h) * h))
    # the NED frame at the equator rotates about North at the Earth rate (constant axis)
    q_ref = quat_mult(rotvec_to_quat([-earth.OMEGA_IE * n * dt, 0.0, 0.0]), q_ref)

    def run(coning):
        pva = make_pva(0.0, 0.0, 0.0, (0.0, 0.0, 0.0), (1.0, 0.0, 0.0, 0.0))
        prev = (0.0, 0.0, 0.0)
        zero = (0.0, 0.0, 0.0)
        for k in range(n):
            dth = increment(k * dt, (k + 1) * dt)
            new = strapdown.step(pva, pva[PVA_VEL], prev if coning else zero, zero, dth, zero, dt)
            pva = pva[PVA_POS] + pva[PVA_VEL] + new[PVA_QUAT]
            prev = dth
        return np.array(pva[PVA_QUAT])

    err_with = np.linalg.norm(quat_to_rotvec(quat_mult(quat_conj(q_ref), run(True))))
    err_without = np.linalg.norm(quat_to_rotvec(quat_mult(quat_conj(q_ref), run(False))))
    assert err_with < 0.1 * err_without


def test_rotation_vector_quaternion_series_and_exact_branches():
    """The small-angle series and the exact formula agree to rounding at the switch-over."""
    from gnss_ins_fusion.core.nav.attitude import rotvec_to_quat
    axis = np.array([0.3, -0.5, 0.8]) / np.linalg.norm([0.3, -0.5, 0.8])
    for a in (1e-9, 1e-4, 0.00999, 0.0101, 0.5, 3.0):
        np.testing.assert_allclose(strapdown.rotvec_quat(*(axis * a)),
                                   rotvec_to_quat(axis * a), rtol=0, atol=2e-16)
