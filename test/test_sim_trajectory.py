"""Trajectory generator: exact ideal IMU outputs, strapdown consistency, scenario content."""

import math

from gnss_ins_fusion.core.nav import earth
from gnss_ins_fusion.core.nav.attitude import (euler_to_mat, euler_to_quat, quat_conj, quat_mult,
                                               quat_to_mat, wrap_angle)
from gnss_ins_fusion.sim import kinematics, scenarios, trajectory
from gnss_ins_fusion.sim.trajectory import generate_truth, Segment
import numpy as np
import pytest


def _deriv(x, w_ib, f_ib):
    """Independent NED strapdown ODE: lat, lon, h, v_ned, quat_nb [Groves Ch. 5]."""
    lat, lon, h = x[:3]
    v, q = x[3:6], x[6:]
    r_m, r_n = earth.radii(lat)
    w_ie = earth.earth_rate_ned(lat)
    w_en = earth.transport_rate_ned(lat, h, v)
    dv = quat_to_mat(q) @ f_ib + earth.gravity_ned(lat, h) - np.cross(2 * w_ie + w_en, v)
    dq = 0.5 * quat_mult(q, np.r_[0.0, w_ib]) - 0.5 * quat_mult(np.r_[0.0, w_ie + w_en], q)
    return np.r_[v[0] / (r_m + h), v[1] / ((r_n + h) * math.cos(lat)), -v[2], dv, dq]


def _strapdown(tr, i0, i1):
    """RK4 over sample pairs (k, k+1, k+2 = start, mid, end) from i0 to i1 (i1 - i0 even)."""
    x = np.r_[tr.lat[i0], tr.lon[i0], tr.h[i0], tr.vel_ned[i0], tr.quat_nb[i0]]
    for k in range(i0, i1, 2):
        dt = tr.t[k + 2] - tr.t[k]
        a, b, c = ((tr.omega_ib_b[j], tr.f_ib_b[j]) for j in (k, k + 1, k + 2))
        k1 = _deriv(x, *a)
        k2 = _deriv(x + dt / 2 * k1, *b)
        k3 = _deriv(x + dt / 2 * k2, *b)
        k4 = _deriv(x + dt * k3, *c)
        x = x + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        x[6:] /= np.linalg.norm(x[6:])
    pos_err = earth.lla_to_ned(x[0], x[1], x[2], tr.lat[i1], tr.lon[i1], tr.h[i1])
    dq = quat_mult(quat_conj(tr.quat_nb[i1]), x[6:])
    return pos_err, x[3:6] - tr.vel_ned[i1], 2.0 * np.abs(dq[1:]).max()


def test_static_exact():
    tr = scenarios.static(duration=5.0, heading=0.7, roll=0.1, pitch=-0.05, rate=100.0)
    assert np.all(tr.vel_ned == 0.0) and np.all(tr.acc_ned == 0.0)
    assert np.all(tr.lat == tr.lat[0]) and np.all(tr.h == 300.0)
    c_nb = euler_to_mat(0.1, -0.05, 0.7)
    g = earth.gravity(tr.lat[0], 300.0)
    f_expect = c_nb.T @ np.array([0.0, 0.0, -g])
    w_expect = c_nb.T @ earth.earth_rate_ned(tr.lat[0])
    np.testing.assert_allclose(tr.f_ib_b, np.tile(f_expect, (len(tr), 1)), rtol=0, atol=1e-14)
    np.testing.assert_allclose(tr.omega_ib_b, np.tile(w_expect, (len(tr), 1)), rtol=0,
                               atol=1e-19)
    np.testing.assert_allclose(tr.quat_nb[3], euler_to_quat(0.1, -0.05, 0.7), atol=1e-15)
    np.testing.assert_allclose(tr.euler[0], [0.1, -0.05, 0.7], atol=1e-15)


def test_array_helpers_match_core():
    rng = np.random.default_rng(0)
    eul = rng.uniform(-1.5, 1.5, (20, 3)) * [2.0, 1.0, 2.0]
    for e, m, q in zip(eul, kinematics.euler_to_mat(eul), kinematics.euler_to_quat(eul)):
        np.testing.assert_allclose(m, euler_to_mat(*e), atol=1e-15)
        np.testing.assert_allclose(q, euler_to_quat(*e), atol=1e-15)
    lat = rng.uniform(-1.5, 1.5, 20)
    r_m, r_n = kinematics.radii_vec(lat)
    np.testing.assert_allclose(np.c_[r_m, r_n], [earth.radii(la) for la in lat], rtol=1e-15)


CAR_MIX = [Segment('accelerate', 6.0, speed=12.0),
           Segment('turn', 8.0, turn_angle=math.radians(80.0), accel=0.5),
           Segment('climb', 5.0, climb_rate=0.8, yaw_rate=-0.1),
           Segment('turn', 5.0, turn_angle=-1.0, speed=6.0, climb_rate=0.0)]


DRONE_MIX = [Segment('move', 4.0, velocity=(6.0, 0.0), climb_rate=1.0),
             Segment('turn', 8.0, turn_angle=math.radians(90.0), velocity=(0.0, 6.0)),
             Segment('move', 5.0, velocity=(0.0, 3.0), climb_rate=0.0, yaw_rate=0.2),
             Segment('hover', 4.0, accel=(0.0, 0.0, 0.5))]


@pytest.mark.parametrize('vehicle,segments', [
    ('car', CAR_MIX),
    ('drone', DRONE_MIX),
])
def test_strapdown_reproduces_truth(vehicle, segments):
    tr = generate_truth(segments, vehicle, rate=100.0, heading0=0.3)
    i1 = len(tr) - 1 if (len(tr) - 1) % 2 == 0 else len(tr) - 2
    pos_err, vel_err, att_err = _strapdown(tr, 0, i1)
    assert tr.t[i1] > 20.0
    assert np.abs(pos_err).max() < 1e-5
    assert np.abs(vel_err).max() < 1e-7
    assert att_err < 1e-9


def test_car_drive_content():
    tr = scenarios.car_drive()                   # the reference 10-minute drive, 200 Hz
    assert len(tr) == 120001 and tr.t[-1] == 600.0
    speed = np.linalg.norm(tr.vel_ned, axis=1)
    assert speed[0] == 0.0 and speed[-1] == 0.0
    assert 19.9 < speed.max() <= 20.0 + 1e-9
    at = lambda t: int(round(t * 200))          # noqa: E731
    assert abs(speed[at(35.0)] - 15.0) < 1e-9   # after 'accelerate to 15 m/s'
    dyaw = wrap_angle(tr.euler[at(62.0), 2] - tr.euler[at(48.0), 2])
    assert abs(dyaw - math.radians(90.0)) < 1e-9              # right turn
    dyaw = wrap_angle(tr.euler[at(165.0), 2] - tr.euler[at(148.0), 2])
    assert abs(dyaw + math.radians(90.0)) < 1e-9              # left turn
    moving = speed > 0.0
    assert np.count_nonzero(np.diff(moving.astype(int)) == -1) >= 3   # several stops
    assert np.all(np.abs(tr.euler[:, 0]) == 0.0)              # a car does not roll
    assert 10.0 < tr.h.max() - 300.0 < 30.0                  # gentle climb
    grade = np.abs(tr.vel_ned[:, 2]) / np.maximum(speed, 1e-3)
    assert grade.max() < 0.05
    np.testing.assert_allclose(tr.euler[moving, 1], np.arcsin(-tr.vel_ned[moving, 2]
                                                              / speed[moving]), atol=1e-12)
    lateral = speed * np.abs(tr.euler_rate[:, 2])
    assert lateral.max() < 4.0
    # Random variants keep the structure.
    segs = scenarios.car_segments(seed=3)
    assert abs(sum(s.duration for s in segs) - 600.0) < 1e-9


def test_position_accuracy_and_consistency():
    segs = scenarios.car_segments()
    a = generate_truth(segs, 'car', duration=600.0, rate=50.0, substeps=1)
    b = generate_truth(segs, 'car', duration=600.0, rate=50.0, substeps=4)
    d = earth.lla_to_ecef(a.lat, a.lon, a.h) - earth.lla_to_ecef(b.lat, b.lon, b.h)
    assert np.abs(d).max() < 1e-6              # converged to far below a millimetre
    # Central differences of the position match the velocity.
    ned = earth.lla_to_ned(b.lat, b.lon, b.h, b.lat[0], b.lon[0], b.h[0])
    assert np.linalg.norm(ned[-1]) > 1000.0
    k = slice(1000, 1100)
    r_m, r_n = earth.radii(b.lat[1050])
    dlat = (b.lat[1001:1101] - b.lat[999:1099]) / 0.04 * (r_m + b.h[1050])
    np.testing.assert_allclose(dlat, b.vel_ned[k, 0], atol=1e-3)


def test_jitter_and_interpolation():
    segs = CAR_MIX
    reg = generate_truth(segs, 'car', rate=100.0)
    jit = generate_truth(segs, 'car', rate=100.0, jitter=0.3, seed=4)
    dt = np.diff(jit.t)
    assert dt.min() > 0.0039 and dt.max() < 0.0161 and np.std(dt) > 1e-4
    itp = reg.interpolate(jit.t)
    np.testing.assert_allclose(itp.vel_ned, jit.vel_ned, atol=1e-8)
    np.testing.assert_allclose(itp.quat_nb, jit.quat_nb, atol=1e-9)
    d = earth.lla_to_ecef(itp.lat, itp.lon, itp.h) - earth.lla_to_ecef(jit.lat, jit.lon, jit.h)
    assert np.abs(d).max() < 1e-6
    np.testing.assert_allclose(itp.f_ib_b, jit.f_ib_b, atol=2e-3)   # linear for the rates
    same = reg.interpolate(reg.t)
    np.testing.assert_allclose(same.vel_ned, reg.vel_ned, atol=1e-12)


def test_drone_motion():
    tr = scenarios.drone_flight(rate=100.0)
    at = lambda t: int(round(t * 100))          # noqa: E731
    hover = at(5.0)
    np.testing.assert_allclose(tr.vel_ned[hover], 0.0, atol=0.0)
    assert abs(tr.f_ib_b[hover, 2] + earth.gravity(tr.lat[0], 300.0)) < 1e-9
    assert abs(tr.vel_ned[at(15.0), 2] + 2.0) < 1e-9            # vertical climb at 2 m/s
    assert abs(tr.h[at(27.0)] - 300.0 - 2.0 * 12.0) < 1e-6     # climbed 2 m/s * (4+8+4-4) s
    # Sideways flight to the right of the heading, nose not along the velocity.
    k = at(80.0)
    vel_b = quat_to_mat(tr.quat_nb[k]).T @ tr.vel_ned[k]
    assert abs(vel_b[1] - 4.0) < 0.05 and abs(vel_b[0]) < 0.05
    # Multirotor: the specific force stays (nearly) along -z body.
    assert np.abs(tr.f_ib_b[:, :2]).max() < 5e-3
    assert np.degrees(np.abs(tr.euler[:, :2]).max()) > 5.0
    level = scenarios.drone_flight(rate=50.0, tilt=False)
    assert np.all(level.euler[:, :2] == 0.0)


def test_segment_validation():
    with pytest.raises(ValueError):
        generate_truth([Segment('hover', 5.0)], 'car')
    with pytest.raises(ValueError):
        generate_truth([Segment('cruise', 0.0)], 'car')
    with pytest.raises(ValueError):
        generate_truth([Segment('climb', 5.0, climb_rate=1.0)], 'car')   # at standstill
    with pytest.raises(ValueError):
        trajectory.sample_times(1.0, 10.0, jitter=0.6)
