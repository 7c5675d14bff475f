"""The IMU-GNSS time offset from position fixes alone (no GNSS velocity): `fix_course`."""

import math

from gnss_ins_fusion.analysis import evaluation
from gnss_ins_fusion.core.aiding.gnss import GnssPosition
from gnss_ins_fusion.core.config import engine_config
from gnss_ins_fusion.core.engine import fix_course, runner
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


@pytest.fixture(scope='module')
def braking():
    """
    Six 90 deg turns taken at 4 m/s between 14 m/s straights, antenna 1.2 m forward.

    1 Hz fixes of 0.5 m, no velocity, no offset: the car brakes into each turn and speeds
    out of it, so its chord leans to the fast part after the turn; the antenna leads the
    heading by w_z l_x / u.  Each read as an offset.
    """
    seg = [Segment('accelerate', 5.0, speed=14.0)]
    for k in range(6):
        seg += [Segment('turn', 7.0, turn_angle=math.radians(90.0 if k % 2 else -90.0),
                        speed=4.0),
                Segment('accelerate', 5.0, speed=14.0), Segment('cruise', 3.0)]
    truth = generate_truth(seg, rate=50.0, speed0=2.0)
    gnss = simulate_gnss(truth, GnssConfig(rate=1.0, sigma_h=0.5, sigma_v=1.0,
                                           lever_arm=(1.2, 0.0, -1.4)), seed=7)
    imu = simulate_imu(truth, preset('industrial'), seed=8)
    return truth, imu, gnss


def _run(turns, offset, params=None):
    truth, imu, gnss = turns
    meas = gnss_measurements(gnss, velocity=False)
    for _, m in meas:
        m.time -= offset
    eng = InsEngine(engine_config({'imu.grade': 'industrial', **(params or {})}))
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


def test_no_offset_read_from_braking_turns_or_a_forward_antenna(braking):
    """
    No offset, a car braking into its turns, the antenna 1.2 m forward: nothing applied.

    Measured: -0.008 +- 0.014 s, none applied; 55b0bf9 (constant speed, the antenna's chords
    taken for the IMU's, the independent sigma) read -0.21 +- 0.024 s and applied -0.245 s.
    """
    eng, _ = _run(braking, 0.0, {'gnss.lever_arm': [1.2, 0.0, -1.4]})
    est, sigma, source = eng.time_offset.report()
    assert eng.time_offset.n_applied == 0 and source == 'estimated'
    assert abs(est) < 3.0 * sigma and sigma < 0.1


def _sigmas(errors):
    """Return (sandwich, independent) sigma of chords along S-bends with these errors."""
    hist_t = np.arange(0.0, 120.0, 0.02)
    psi = 0.5 * np.sin(2.0 * np.pi * hist_t / 20.0)          # S-bends
    hist = (hist_t, psi, np.zeros(hist_t.size))
    t1 = np.arange(10.0, 10.0 + len(errors))
    grid = np.linspace(0.0, 1.0, fix_course.POINTS)
    chi = []
    for t in t1:
        p = np.interp(t - SPAN + SPAN * grid, hist_t, psi)
        chi.append(math.atan2(np.sin(p).mean(), np.cos(p).mean()))
    ch = np.array([(t - SPAN, t, c + e, 1e-4, 10.0) for t, c, e in zip(t1, chi, errors)])
    speed = fix_course._speed_weights(ch, ())
    w, x, res = fix_course._residuals(np.array([0.0]), ch, hist, speed)
    g = fix_course._slope(0.0, ch, hist, speed, w, x)
    independent = math.sqrt(float(np.sum(w * res[0] ** 2)) / (len(ch) - 3)
                            / float(np.sum(w * g * g)))
    return fix_course._sandwich(0.0, ch, hist, speed), independent


def test_sandwich_sigma_counts_correlated_chords():
    """
    Chord errors shared by neighbours (chords overlap, slow fix errors): a wider sigma.

    White errors: the sandwich sigma is about the independent (Gauss-Newton) one; errors
    correlated over five chords: about twice it (the independent one would be overconfident).
    """
    rng = np.random.default_rng(1)
    white = rng.normal(0.0, 0.02, 100)
    sandwich, independent = _sigmas(white)
    assert 0.7 * independent < sandwich < 1.3 * independent
    slow = np.convolve(rng.normal(0.0, 0.02, 104), np.ones(5) / math.sqrt(5.0), 'valid')
    sandwich, independent = _sigmas(slow)
    assert sandwich > 1.5 * independent
