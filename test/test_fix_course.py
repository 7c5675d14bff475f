"""The IMU-GNSS time offset from position fixes alone (no GNSS velocity): `fix_course`."""

import math

from gnss_ins_fusion.analysis import evaluation
from gnss_ins_fusion.core.aiding.gnss import GnssPosition
from gnss_ins_fusion.core.config import engine_config
from gnss_ins_fusion.core.engine import runner
from gnss_ins_fusion.core.engine.fix_course import FixCourse, SPAN
from gnss_ins_fusion.core.engine.ins_engine import InsEngine
from gnss_ins_fusion.core.nav import earth
from gnss_ins_fusion.core.nav.imu_grades import preset
from gnss_ins_fusion.sim.experiment import gnss_measurements
from gnss_ins_fusion.sim.gnss_sim import GnssConfig, simulate_gnss
from gnss_ins_fusion.sim.imu_sim import simulate_imu
from gnss_ins_fusion.sim.trajectory import generate_truth, Segment
import numpy as np
import pytest

OFFSET = 0.3         # [s] GNSS stamps this much behind the truth: t_imu = t_gnss + 0.3


@pytest.fixture(scope='module')
def turns():
    """Drive off, then six 90 deg turns at 10 m/s; 1 Hz fixes of 0.5 m, no velocity."""
    seg = [Segment('accelerate', 5.0, speed=10.0)]
    for k in range(6):
        seg += [Segment('turn', 6.0, turn_angle=math.radians(90.0 if k % 2 else -90.0)),
                Segment('cruise', 6.0)]
    truth = generate_truth(seg, rate=50.0, speed0=2.0)
    gnss = simulate_gnss(truth, GnssConfig(rate=1.0, sigma_h=0.5, sigma_v=1.0), seed=5)
    imu = simulate_imu(truth, preset('industrial'), seed=3)
    return truth, imu, gnss


def _run(turns, offset):
    truth, imu, gnss = turns
    meas = gnss_measurements(gnss, velocity=False)
    for _, m in meas:
        m.time -= offset
    eng = InsEngine(engine_config({'imu.grade': 'industrial'}))
    sol = runner.run(eng, imu.t, imu.gyro, imu.accel, meas, interval=0.1)
    return eng, evaluation.evaluate(sol, truth, t_start=60.0).horiz_rmse_m


def test_offset_from_fixes_alone(turns):
    """
    Fixes only, stamped 0.3 s late: the offset is estimated and applied.

    Measured: 0.267 +- 0.029 s applied, RMSE from 60 s 0.85 m; main never estimated it
    (source 'configured', 3.71 m); with no offset 0.18 m, nothing applied.
    """
    eng, rmse = _run(turns, OFFSET)
    est, sigma, source = eng.time_offset.report()
    assert source == 'applied' and eng.time_offset.n_applied >= 1
    assert abs(est - OFFSET) < max(3.0 * sigma, 0.05)
    assert rmse < 1.5
    eng0, rmse_none = _run(turns, 0.0)
    assert eng0.time_offset.n_applied == 0
    assert rmse_none < rmse


def test_chord_direction_and_sigma():
    """A straight track due east at 10 m/s: chords of SPAN s, sigma from the fixes' P."""
    lat0, lon0, h0 = 0.7, 0.2, 100.0
    r_m, r_n = earth.radii(lat0)
    fc = FixCourse()
    hist_t = np.arange(0.0, 40.0, 0.02)
    hist = (hist_t, np.full(hist_t.size, 0.3), np.zeros(hist_t.size))
    n = 0
    for k in range(20):
        fix = GnssPosition(float(k), lat0, lon0 + 10.0 * k / ((r_n + h0) * math.cos(lat0)), h0,
                           np.eye(3))
        n = fc.add(fix, 0.0, lambda: hist)
    assert n >= 10
    t0, t1, chi, var, speed = fc.chords[0]
    assert t1 - t0 == pytest.approx(SPAN)
    assert chi == pytest.approx(0.5 * math.pi, abs=1e-6)
    assert speed == pytest.approx(10.0, rel=1e-6)
    # sigma^2 = g^T (P_j + P_k) g, g = (-d_E, d_N) / |d|^2: 2 / |d|^2
    assert var == pytest.approx(2.0 / (10.0 * SPAN) ** 2, rel=1e-6)
    # a straight track says nothing about the offset: no estimate, or a wide one
    est = fc.estimate(hist)
    assert est is None or est[1] > 0.1 or est[2] < 2.0
