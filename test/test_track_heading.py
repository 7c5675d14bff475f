"""The heading from the shape of a slow vehicle's GNSS track (`track_heading.TrackHeading`)."""

import math
import types

from gnss_ins_fusion.core.config import engine_config
from gnss_ins_fusion.core.engine import runner
from gnss_ins_fusion.core.engine.ins_engine import InsEngine
from gnss_ins_fusion.core.init.track_heading import TrackHeading
from gnss_ins_fusion.core.nav.attitude import euler_to_quat, quat_to_euler
from gnss_ins_fusion.sim import scenario_set
import numpy as np
import pytest

SPEED, SIGMA_FIX = 0.4, 3.0      # the rover: 0.4 m/s, 3 m fixes at 1 Hz


def _drive(track, offset, rng, duration=60.0, bias=0.0, reverse_at=None, rest=(0.0, 0.0),
           lever=(0.0, 0.0, 0.0), wander=0.0, white=SIGMA_FIX, claimed=SIGMA_FIX):
    """
    Drive a rover with gentle turns, feeding ``track``; return the time at the end.

    heading = yaw_level + offset + bias t (the level frame drifts by -bias t); ``rest``:
    (t0, t1) standing still; ``reverse_at``: drives backwards from then on; ``wander``: the
    fixes' errors add a random walk of that step [m] to white noise of sigma ``white``, their
    covariance says ``claimed`` [m].
    """
    walk = np.zeros(2)
    level = types.SimpleNamespace(q=None)
    pos = np.zeros(2)
    dt = 0.05
    t = 0.0
    yaw_level = 0.0
    while t <= duration + 1e-9:
        still = rest[0] <= t < rest[1]
        yaw_rate = 0.0 if still else 0.15 * math.sin(2.0 * math.pi * t / 40.0)
        heading = yaw_level + offset + bias * t
        speed = 0.0 if still else SPEED * (1.0 + 0.1 * math.sin(t / 7.0))
        if reverse_at is not None and t >= reverse_at:
            speed = -speed
        pos += speed * dt * np.array([math.cos(heading), math.sin(heading)])
        level.q = list(euler_to_quat(0.02, -0.03, yaw_level))
        track.add_imu(t, level, still, lever)
        k = round(t / dt)
        if k % 20 == 0:
            c_l = _lever_ne(lever, heading)
            if wander:
                walk += wander * rng.standard_normal(2)
            noise = walk + (white * rng.standard_normal(2) if white else 0.0)
            track.add_fix(t, pos + c_l + noise, claimed ** 2)
        yaw_level += (yaw_rate - bias) * dt
        t = (k + 1) * dt
    return t - dt


def _lever_ne(lever, heading):
    c, s = math.cos(heading), math.sin(heading)
    return np.array([c * lever[0] - s * lever[1], s * lever[0] + c * lever[1]])


def _true_heading(track, t, offset, bias):
    return track.yaw_level_at(t) + offset + bias * t


def test_a_minute_of_3_m_fixes_gives_a_few_degrees_honestly():
    rng = np.random.default_rng(1)
    z, sigmas = [], []
    for trial in range(60):
        track = TrackHeading()
        offset = rng.uniform(-math.pi, math.pi)
        t = _drive(track, offset, rng, lever=(0.2, 0.1, -0.6))
        res = track.heading(t, gyro_bias_sigma=1e-4)
        if res is None:
            continue                       # the gate's false alarms (2 x 1.35e-3)
        yaw, sigma, speed = res
        err = math.remainder(yaw - _true_heading(track, t, offset, 0.0), 2.0 * math.pi)
        z.append(err / sigma)
        sigmas.append(sigma)
        assert abs(speed - SPEED) < 0.1
    assert len(z) >= 58
    assert np.median(sigmas) < math.radians(5.0), np.degrees(np.median(sigmas))
    nees = float(np.mean(np.square(z)))
    assert 0.3 < nees < 1.5, nees


def test_the_gyro_drift_is_estimated_not_ignored():
    rng = np.random.default_rng(2)
    bias = math.radians(0.3)              # 1080 deg/h, no rest to take it out: 18 deg a minute
    z_free, z_fixed = [], []
    for trial in range(40):
        offset = rng.uniform(-math.pi, math.pi)
        for sigma_b, out in ((math.radians(0.5), z_free), (1e-6, z_fixed)):
            track = TrackHeading()
            t = _drive(track, offset, np.random.default_rng(trial), bias=bias)
            res = track.heading(t, gyro_bias_sigma=sigma_b)
            if res is None:
                out.append(math.inf)
                continue
            err = math.remainder(res[0] - _true_heading(track, t, offset, bias), 2.0 * math.pi)
            out.append(err / res[1])
    # with the bias allowed the heading is honest (0.9); held at zero it is not (6)
    assert float(np.mean(np.square(z_free))) < 2.0
    assert float(np.mean(np.square(np.minimum(np.abs(z_fixed), 10.0)))) > 3.0


def test_little_travel_or_a_reversal_gives_nothing():
    rng = np.random.default_rng(3)
    track = TrackHeading()
    t = _drive(track, 0.5, rng, duration=12.0)          # 5 m: too few fixes, too short
    assert track.heading(t, 1e-4) is None
    track = TrackHeading()
    t = _drive(track, 0.5, rng, rest=(2.0, 58.0))        # standing most of the minute
    assert track.heading(t, 1e-4) is None
    refused = 0
    for trial in range(10):
        track = TrackHeading()
        t = _drive(track, 0.5, rng, reverse_at=30.0)     # backs up half-way
        refused += track.heading(t, 1e-4) is None
    assert refused >= 9


def test_a_rest_stops_the_track():
    """Standing 20 s in the middle: the fit still holds (the track did not move then)."""
    rng = np.random.default_rng(4)
    z = []
    for trial in range(30):
        track = TrackHeading(window=80.0)
        offset = rng.uniform(-math.pi, math.pi)
        t = _drive(track, offset, rng, duration=80.0, rest=(30.0, 50.0))
        res = track.heading(t, 1e-4)
        if res is None:
            continue
        z.append(math.remainder(res[0] - _true_heading(track, t, offset, 0.0),
                                2.0 * math.pi) / res[1])
    assert len(z) >= 29
    assert float(np.mean(np.square(z))) < 1.5


def _first_start(params, n_imu):
    sc = scenario_set.build('rover_offset', 1)
    eng = InsEngine(engine_config({'imu.grade': sc.grade, 'gnss.lever_arm': list(sc.lever_arm),
                                   'gnss.time_offset': sc.clock_offset, **params}))
    sol = runner.run(eng, sc.imu.t[:n_imu], sc.imu.gyro[:n_imu], sc.imu.accel[:n_imu],
                     [m for m in sc.measurements if m[0] < sc.imu.t[n_imu - 1]], interval=1.0)
    starts = {k for k in eng.counters if k.startswith('start_heading_')}
    nav = np.flatnonzero(sol.status == 'NAVIGATING')
    if not len(nav):
        return starts, None
    j = nav[0]
    truth = sc.truth.interpolate(np.array([sol.t[j] - sc.clock_offset]))
    err = math.remainder(float(quat_to_euler(sol.quat_nb[j])[2]) - float(truth.euler[0, 2]),
                         2.0 * math.pi)
    a = eng.idx.ATT.start + 2
    return starts, err / math.sqrt(sol.P[j][a, a])


def test_the_rover_with_fixes_only_starts_from_its_track():
    """rover_offset: no Doppler, 0.4 m/s; heading from the track within 1 min, not otherwise."""
    n_imu = int(np.searchsorted(scenario_set.build('rover_offset', 1).imu.t, 70.0))
    starts, z = _first_start({}, n_imu)
    assert starts == {'start_heading_track_shape'}, starts
    assert abs(z) < 3.0
    for params in ({'vehicle.kind': 'pedestrian'}, {'nhc.enable': False}):
        starts, _ = _first_start(params, n_imu)
        assert 'start_heading_track_shape' not in starts, (params, starts)


@pytest.mark.parametrize('white, wander, claimed', [(0.0, 0.2, 3.0), (0.5, 0.3, 0.85)])
def test_fixes_with_correlated_errors_give_nothing(white, wander, claimed):
    """
    Fix errors that wander (SBAS): refused, not trusted.

    (0, 0.2, 3 m): far smoother than their covariance (the gate's lower tail); (0.5, 0.3,
    0.85 m): chi^2 / dof about 1, but the residuals are not white (the lag-1 test).
    """
    rng = np.random.default_rng(7)
    refused = 0
    for trial in range(10):
        track = TrackHeading()
        t = _drive(track, 0.3, rng, wander=wander, white=white, claimed=claimed)
        refused += track.heading(t, 1e-4) is None
    assert refused >= 9, refused
