"""
Property tests of every input path: message conversions, header checks and the engine's input API.

Any value in any field: no exception, no NaN reaches a measurement or the state, and every input is
accounted for (used, repaired, or rejected and counted).
"""

import math
import types

from gnss_ins_fusion.core.config import engine_config
from gnss_ins_fusion.core.engine.ins_engine import InsEngine
from gnss_ins_fusion.msgs import gnss_in, imu_in, wheel_in
from gnss_ins_fusion.msgs.input_guard import InputGuard
from hypothesis import given, HealthCheck, settings
from hypothesis import strategies as st
import numpy as np
import pytest

# a numpy overflow or invalid operation on an input path is a defect, never a silent warning
pytestmark = pytest.mark.filterwarnings('error::RuntimeWarning')

SETTINGS = {'deadline': None, 'derandomize': True,
            'suppress_health_check': [HealthCheck.too_slow]}
any_float = st.one_of(st.floats(allow_nan=True, allow_infinity=True),
                      st.sampled_from([0.0, -1.0, 1e300, -1e300, 5e-324, 90.0, 180.0]))
small = st.floats(-50.0, 50.0)
value = st.one_of(small, any_float)
NS = types.SimpleNamespace


def _stamp(sec, nsec):
    return NS(sec=sec, nanosec=nsec)


stamps = st.builds(_stamp, st.integers(0, 2 ** 31 - 1), st.integers(0, 999_999_999))


def _vec(x, y, z):
    return NS(x=x, y=y, z=z)


vec = st.builds(_vec, value, value, value)
cov9 = st.lists(value, min_size=9, max_size=9)
cov36 = st.lists(value, min_size=36, max_size=36)


def _finite_pd(cov):
    c = np.asarray(cov, dtype=float)
    return np.isfinite(c).all() and np.min(np.linalg.eigvalsh(0.5 * (c + c.T))) > 0.0


@settings(max_examples=400, **SETTINGS)
@given(stamps, st.integers(-4, 4), st.integers(-1, 5), value, value, value, cov9)
def test_navsatfix(stamp, status, cov_type, lat, lon, alt, cov):
    msg = NS(header=NS(stamp=stamp, frame_id='gnss'), status=NS(status=status), latitude=lat,
             longitude=lon, altitude=alt, position_covariance=cov,
             position_covariance_type=cov_type)
    m, why = gnss_in.navsatfix_measurement(msg, None, (5.0, 10.0))
    if m is None:
        assert why
        return
    assert not m.check(), m.check()
    assert all(map(math.isfinite, (m.time, m.lat, m.lon, m.h))) and _finite_pd(m.cov_ned)
    assert status != gnss_in.STATUS_NO_FIX
    assert -2 <= status <= 2 and 0 <= cov_type <= 3       # defined values only (rt16 N10)


@settings(max_examples=300, **SETTINGS)
@given(stamps, vec, vec, cov36)
def test_twist_velocity(stamp, lin, ang, cov):
    msg = NS(header=NS(stamp=stamp, frame_id='gnss'), twist=NS(twist=NS(linear=lin, angular=ang),
                                                               covariance=cov))
    m, why = gnss_in.twist_velocity(msg)
    if m is None:
        assert why
        return
    assert not m.check() and np.isfinite(m.vel_ned).all() and _finite_pd(m.cov_ned)
    assert np.linalg.norm(m.vel_ned) <= gnss_in.MAX_SPEED


@settings(max_examples=300, **SETTINGS)
@given(stamps, vec, vec, cov36, st.one_of(st.none(), st.floats(1e-3, 1.0)))
def test_wheel_odometry(stamp, lin, ang, cov, sigma):
    cfg = engine_config({} if sigma is None else {'odom.sigma_speed': sigma})
    msg = NS(header=NS(stamp=stamp, frame_id='odom'), twist=NS(twist=NS(linear=lin, angular=ang),
                                                               covariance=cov))
    m, why = wheel_in.odometry_speed(msg, cfg)
    if m is None:
        assert why
        return
    assert not m.check(), m.check()


@settings(max_examples=400, **SETTINGS)
@given(stamps, vec, vec, vec, st.tuples(value, value, value, value), cov9, cov9, cov9,
       st.booleans())
def test_imu_message(stamp, w, f, _, quat, cov_o, cov_w, cov_f, fast):
    t = stamp.sec + stamp.nanosec * 1e-9
    if fast:       # the direct CDR path: the 37 doubles in message order
        vals = (*quat, *cov_o, w.x, w.y, w.z, *cov_w, f.x, f.y, f.z, *cov_f)
        s, why, o = imu_in.imu_inputs((stamp.sec, stamp.nanosec, vals), None)
    else:
        msg = NS(header=NS(stamp=stamp), angular_velocity=w, linear_acceleration=f,
                 orientation=NS(x=quat[0], y=quat[1], z=quat[2], w=quat[3]),
                 orientation_covariance=cov_o, angular_velocity_covariance=cov_w,
                 linear_acceleration_covariance=cov_f)
        s, why, o = imu_in.imu_inputs(None, msg)
    if s is None:
        assert why
    else:
        assert s[0] == t and all(map(math.isfinite, (*s[1], *s[2])))
        assert cov_w[0] != -1.0 and cov_f[0] != -1.0
    # the orientation, as the AHRS path reads it
    q, why = imu_in.imu_orientation_values(o[0:4], o[4:13])
    if q is None:
        assert why
    else:
        assert np.isfinite(q[0]).all() and abs(np.linalg.norm(q[0]) - 1.0) < 1e-9


@settings(max_examples=300, **SETTINGS)
@given(st.lists(st.tuples(st.sampled_from(['imu', 'fix']), st.integers(0, 3),
                          st.integers(0, 999_999_999), st.sampled_from(['a', 'b', '']),
                          st.one_of(st.none(), st.floats(0.0, 10.0))), max_size=30),
       st.sampled_from([{}, {'imu': 'a'}]))
def test_header_checks_count_every_rejection(headers, expected):
    guard = InputGuard(expected, max_ahead=1.0)
    passed = 0
    for topic, sec, nsec, frame, received in headers:
        why = guard.header(topic, sec, nsec, frame, received)
        if why:
            guard.reject(topic, why)
        else:
            passed += 1
            assert sec or nsec
            if received:
                assert sec + nsec * 1e-9 <= received + 1.0
    assert passed + sum(guard.rejected.values()) == len(headers)


finite_or_not = st.one_of(st.floats(-1e3, 1e3), st.sampled_from(
    [math.nan, math.inf, -math.inf, 1e300, 156.9, -156.9]))
imu_event = st.tuples(st.sampled_from([0.01, 0.01, 0.01, 0.0, -0.01, -3.0, 0.3, 2.0, 40.0,
                                       3600.0]),
                      st.lists(finite_or_not, min_size=6, max_size=6))


@settings(max_examples=200, **SETTINGS)
@given(st.lists(imu_event, min_size=1, max_size=60), st.booleans())
def test_engine_accounts_for_every_imu_sample(events, saturating):
    """
    Count every add_imu call once.

    Used ('imu'), rejected (non-finite, out of range, not increasing), dropped as a stamp
    outlier, or still held at the end; the state stays finite whatever the stream does.
    """
    from gnss_ins_fusion.core.aiding.gnss import GnssPosition
    params = {'imu.grade': 'industrial', 'init.heading_deg': 0.0,
              'init.static_duration': 0.2}
    if saturating:
        params['imu.accel_range'] = 16.0
    eng = InsEngine(engine_config(params))
    lat, lon = math.radians(45.0), math.radians(7.0)
    t, calls = 100.0, 0
    for k in range(60):
        t += 0.01
        eng.add_imu(t, [0.0, 0.0, 0.0], [0.0, 0.0, -9.80])
        calls += 1
        if k % 10 == 0:
            eng.add_measurement(GnssPosition(t, lat, lon, 300.0, np.eye(3)))
    for dt, v in events:
        t += dt
        eng.add_imu(t, v[:3], [v[3], v[4], -9.8 + v[5]])
        calls += 1
        if eng.kf is not None:
            n = eng.nav_state()
            assert np.isfinite([n.lat, n.lon, n.h, *n.vel_ned, *n.quat_nb]).all()
            assert np.isfinite(eng.kf.P).all()
    c = eng.counters
    held = int(eng.imu_guard.jump_held is not None)
    assert (c['imu'] + c['imu_nonfinite'] + c['imu_out_of_range']
            + c['imu_time_not_increasing'] + c['imu_stamp_outliers'] + held) == calls, dict(c)


@settings(max_examples=300, **SETTINGS)
@given(st.lists(st.tuples(st.sampled_from([0.01, 0.01, 0.01, 0.0, -0.005, -0.03, -0.1, 0.3,
                                           0.7, -1.5, 5.0, -60.0]),
                          st.sampled_from(['imu', 'imu', 'imu', 'other', 'stray']),
                          st.booleans()),
                max_size=150),
       st.sampled_from([0.0, 0.05]))
def test_imu_streams_account_for_every_sample(events, window):
    """
    Pass on, hold or reject (counted) every sample, in stamp order.

    Whatever the stamps and frame_ids do (`core.engine.imu_streams`), and never backwards
    except across a jump back beyond ``jump_reset`` (a clock restart, for the engine).
    """
    from gnss_ins_fusion.core.engine.imu_streams import ImuStreams
    out, rejected = [], []
    streams = ImuStreams(lambda t, w, f, x: out.append(t), lambda why, d: rejected.append(why),
                         lambda key, text: None, window=window, jump_reset=1.0)
    t = 100.0
    for k, (dt, frame, second) in enumerate(events):
        t += dt
        streams.add(t, (0.0, 0.0, 0.0), (0.0, 0.0, -9.8), frame, 50.0 + 0.01 * k)
        if second:                      # a second publisher 1.5 s behind
            streams.add(t - 1.5, (0.0, 0.0, 0.0), (0.0, 0.0, -9.8), frame, 50.0 + 0.01 * k)
    n_in = len(events) + sum(1 for e in events if e[2])
    assert len(out) + len(rejected) + streams.n_held() == n_in
    streams.flush()
    assert len(out) + len(rejected) + streams.n_held() == n_in
    for a, b in zip(out, out[1:]):
        assert b > a or a - b >= 1.0
    assert all(isinstance(why, str) and not any(c.isdigit() for c in why) for why in rejected)
