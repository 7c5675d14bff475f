"""The time-offset estimate's IMU series (`toff_imu`): summed per sample, integrated at 50 Hz."""

from gnss_ins_fusion.core.config import engine_config
from gnss_ins_fusion.core.engine.time_offset import TimeOffset
from gnss_ins_fusion.core.engine.toff_imu import STORE_RATE
import numpy as np
import pytest

G = 9.80665
LEVEL = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0)     # pva: level, north


@pytest.mark.parametrize('pva', [None, LEVEL])
@pytest.mark.parametrize('rate', [100.0, 200.0, 125.0])
def test_the_sums_integrate_the_heading_and_the_speed(pva, rate):
    """Summed per sample, integrated at STORE_RATE: psi = int w_z, U = int f_x (both paths)."""
    tof = TimeOffset(engine_config({}))
    rng = np.random.default_rng(3)
    n = int(10.0 * rate)
    t = np.arange(n) / rate + 0.3 * rng.random(n) / rate      # jittered stamps
    t.sort()
    for k in range(n):
        w = (0.0, 0.0, 0.1 * np.sin(t[k]))
        f = (0.5, 0.0, -G)
        tof.add_imu(float(t[k]), w, f, pva)
    ht, hp, hu = tof._history()
    # stored at most at STORE_RATE (not every sample), each the integral since the first
    assert len(ht) <= 10.0 * STORE_RATE + 1
    assert np.diff(ht).min() >= 1.0 / STORE_RATE - 1e-9
    assert np.diff(ht).max() < 1.0 / STORE_RATE + 2.0 / rate
    expect_psi = 0.1 * (np.cos(t[0]) - np.cos(ht))
    # (the rectangle rule of a rate sampled at the end of its interval: 0.5 dt w, 5e-4 rad)
    np.testing.assert_allclose(hp, expect_psi, atol=1e-3)
    np.testing.assert_allclose(hu, 0.5 * (ht - t[0]), atol=1e-9)
