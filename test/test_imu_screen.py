"""InsEngine.add_imu's first screen: non-finite values and values beyond any IMU's range."""

import math

from gnss_ins_fusion.core.config import engine_config
from gnss_ins_fusion.core.engine.ins_engine import InsEngine
import pytest

INF, NAN = math.inf, math.nan
G = (0.0, 0.0, -9.8)


@pytest.mark.parametrize('t, gyro, accel, counter', [
    (1.0, (NAN, 0.0, 0.0), G, 'imu_nonfinite'),
    (1.0, (0.0, 0.0, 0.0), (0.0, -INF, -9.8), 'imu_nonfinite'),
    (1.0, (INF, -INF, 0.0), G, 'imu_nonfinite'),
    (NAN, (0.0, 0.0, 0.0), G, 'imu_nonfinite'),
    (-INF, (0.0, 0.0, 0.0), G, 'imu_nonfinite'),
    (-INF, (INF, 0.0, 0.0), G, 'imu_nonfinite'),
    # finite values whose squares overflow: out of range, not non-finite
    (1.0, (1e200, 0.0, 0.0), G, 'imu_out_of_range'),
    (1.0, (0.0, 0.0, 0.0), (0.0, 0.0, -1e300), 'imu_out_of_range'),
    # a finite sum of the values that overflows: non-finite, as the one test on the seven
    (1.0, (1.7e308, 1.7e308, 0.0), G, 'imu_nonfinite'),
])
def test_rejected_sample_is_counted_under_its_reason(t, gyro, accel, counter):
    eng = InsEngine(engine_config({}))
    assert eng.add_imu(t, gyro, accel) is False
    c = eng.counters
    assert c[counter] == 1
    assert c['imu_nonfinite'] + c['imu_out_of_range'] == 1
    assert c['imu'] == 0
    # the stream goes on: a good sample after it is used
    assert eng.add_imu(2.0, (0.0, 0.0, 0.0), G) is True
    assert eng.counters['imu'] == 1
