"""The heading-free filter's process noise from the IMU's horizontal acceleration."""

import math
import types

from gnss_ins_fusion.core.config import engine_config
from gnss_ins_fusion.core.engine.ins_engine import InsEngine
from gnss_ins_fusion.core.init.heading_free import HeadingFree, Q_HORIZONTAL
import numpy as np
import pytest


@pytest.mark.parametrize('fix_interval', [0.2, 1.0, 3.0])
def test_the_psd_is_the_velocity_change_over_a_fix_interval(fix_interval):
    """PSD = Q_HORIZONTAL + a^2 dt: (a dt)^2 = q dt, dt the fix interval up to 1 s."""
    ini = InsEngine(engine_config({'imu.grade': 'industrial'})).initializer
    ini.level.level(0.0, 0.0, 0.0, 1e-4, (0.0, 0.0, 0.0), 0.0)
    accel = 1.5                                   # [m/s^2] forward, level, no rotation
    for k in range(1, 201):
        ini.level.add(0.01 * k, (0.0, 0.0, 0.0), (accel, 0.0, -9.81))
    ini.free = HeadingFree(2.0, np.zeros(6), np.eye(6), (0.8, 0.2, 10.0))
    ini.fixes.extend(types.SimpleNamespace(time=2.0 - fix_interval * j) for j in (1, 0))
    ini._open_process_noise(2.0)
    a = accel - 2.0 * 9.81 * ini.level.tilt_sigma(2.0)      # less what a tilt error leaks
    dt = min(fix_interval, 1.0)
    assert ini.free.q[0] == pytest.approx(Q_HORIZONTAL + a * a * dt, rel=1e-6)
    assert ini.free.q[1] == ini.free.q[0]
    assert math.isclose(a, accel, rel_tol=0.01)
