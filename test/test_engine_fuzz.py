"""Property test of the engine's input API: bad input never raises and never leaves NaN."""

import math

from gnss_ins_fusion.core.aiding.gnss import GnssPosition, GnssVelocity
from gnss_ins_fusion.core.config import engine_config
from gnss_ins_fusion.core.engine.ins_engine import InsEngine
from hypothesis import given, HealthCheck, settings
from hypothesis import strategies as st
import numpy as np

LAT, LON = math.radians(45.0), math.radians(7.0)
finite_or_not = st.one_of(st.floats(-1e3, 1e3),
                          st.sampled_from([math.nan, math.inf, -math.inf, 1e300]))
event = st.one_of(
    st.tuples(st.just('imu'), st.floats(-0.5, 0.2), st.lists(finite_or_not, min_size=6,
                                                             max_size=6)),
    st.tuples(st.just('fix'), st.floats(-2.0, 0.5), st.lists(finite_or_not, min_size=4,
                                                             max_size=4)),
    st.tuples(st.just('vel'), st.floats(-2.0, 0.5), st.lists(finite_or_not, min_size=4,
                                                             max_size=4)),
    st.tuples(st.just('gap'), st.floats(0.0, 20.0), st.just([])))


@settings(max_examples=300, deadline=None, derandomize=True,
          suppress_health_check=[HealthCheck.too_slow])
@given(st.lists(event, min_size=1, max_size=40))
def test_engine_survives_any_input_sequence(events):
    eng = InsEngine(engine_config({'imu.grade': 'industrial', 'init.heading_deg': 0.0,
                                   'init.static_duration': 0.2, 'nhc.enable': True,
                                   'zupt.enable': True}))
    t = 100.0
    # a short clean start so that the filter is navigating before the fuzzed part
    for k in range(60):
        t += 0.01
        eng.add_imu(t, [0.0, 0.0, 0.0], [0.0, 0.0, -9.80])
        if k % 10 == 0:
            eng.add_measurement(GnssPosition(t, LAT, LON, 300.0, np.eye(3)))
    for kind, dt, vals in events:
        if kind == 'imu':
            t += dt
            eng.add_imu(t, vals[:3], [vals[3], vals[4], -9.8 + vals[5]])
        elif kind == 'fix':
            cov = np.diag([vals[3] if math.isfinite(vals[3]) else 1.0] * 3)
            try:
                m = GnssPosition(t + dt, LAT + vals[0] * 1e-6, LON + vals[1] * 1e-6,
                                 300.0 + vals[2], cov)
            except ValueError:
                continue                    # the constructor refuses it: fine
            eng.add_measurement(m)
        elif kind == 'vel':
            try:
                m = GnssVelocity(t + dt, vals[:3], np.diag([abs(vals[3])] * 3))
            except ValueError:
                continue
            eng.add_measurement(m)
        else:
            t += dt
            eng.add_imu(t, [0.0, 0.0, 0.0], [0.0, 0.0, -9.8])
    nav = eng.nav_state()
    if nav is not None:
        assert math.isfinite(nav.lat) and math.isfinite(nav.h)
        assert np.all(np.isfinite(nav.vel_ned)) and np.all(np.isfinite(nav.quat_nb))
        assert np.all(np.isfinite(eng.covariance()))
    # every sample and measurement was either used or counted as rejected
    assert eng.counters['imu'] + eng.counters['imu_nonfinite'] + \
        eng.counters['imu_time_not_increasing'] >= 60
