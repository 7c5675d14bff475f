"""
Consistency through a stand-then-drive start (issue 15): heading-free, then the INS.

A car with its antenna on the roof (1.2 m ahead of the IMU, 1.4 m above it) stands with the
engine idling, then drives off: the position NEES stays near its dimension in the heading-free
mode (the IMU's height is known from the lever arm and the level, its horizontal place only
to the lever's length) and after the handover to the INS, and the height does not step.
"""

from gnss_ins_fusion.analysis.evaluation import evaluate, nav_errors, Trajectory
from gnss_ins_fusion.core.config import engine_config
from gnss_ins_fusion.core.engine import runner
from gnss_ins_fusion.core.engine.ins_engine import InsEngine
from gnss_ins_fusion.core.init.alignment import AlignmentStatus
from gnss_ins_fusion.core.init.free_output import lever_in_level
from gnss_ins_fusion.core.init.start_state import handover_covariance, PV_FLOOR
from gnss_ins_fusion.core.nav import units
from gnss_ins_fusion.core.nav.attitude import euler_to_mat
from gnss_ins_fusion.core.nav.imu_grades import preset
from gnss_ins_fusion.sim import scenario_set
from gnss_ins_fusion.sim.gnss_sim import simulate_gnss
from gnss_ins_fusion.sim.imu_record import record_imu
from gnss_ins_fusion.sim.trajectory import generate_truth, Segment
import numpy as np
import pytest

RATE = 50.0
STAND = 40.0      # [s]


def _run(seed):
    S = Segment
    segs = [S('cruise', STAND), S('accelerate', 8.0, speed=8.0), S('cruise', 10.0),
            S('turn', 8.0, turn_angle=units.deg(90.0), speed=8.0), S('cruise', 10.0)]
    truth = generate_truth(segs, 'car', rate=RATE, heading0=1.0 + seed)
    gnss_cfg = scenario_set.CAR_GNSS
    imu = record_imu(truth, preset('industrial'), seed, vibration=scenario_set.CAR_VIBRATION)
    gnss = simulate_gnss(truth, gnss_cfg, seed=seed + 100)
    meas = scenario_set.measurements(gnss, gnss_cfg.lever_arm)
    eng = InsEngine(engine_config({'imu.grade': 'industrial',
                                   'gnss.lever_arm': list(gnss_cfg.lever_arm)}))
    sol = runner.run(eng, imu.t, imu.gyro, imu.accel, meas, interval=0.1)
    est = {'t': sol.t, 'lat': sol.lat, 'lon': sol.lon, 'h': sol.h, 'vel_ned': sol.vel_ned,
           'quat_nb': sol.quat_nb}
    m = evaluate(est, truth, P=sol.P, t_start=float(gnss.t[0]) + 5.0)
    e = Trajectory.of(est)
    e = e.select((e.t >= m.t_start) & (e.t <= truth.t[-1]))
    ref = Trajectory.of({'t': e.t, 'lat': np.interp(e.t, truth.t, truth.lat),
                         'lon': np.interp(e.t, truth.t, truth.lon),
                         'h': np.interp(e.t, truth.t, truth.h),
                         'vel_ned': e.vel_ned, 'quat_nb': e.quat_nb})
    return eng, m, nav_errors(e, ref)


@pytest.mark.parametrize('seed', [1, 2])
def test_position_nees_is_consistent_before_and_after_the_handover(seed):
    eng, m, err = _run(seed)
    assert eng.status is AlignmentStatus.NAVIGATING
    t_start = eng.startup.t_start
    assert STAND < t_start < STAND + 6.0
    t, nees = m.series['t'], m.series['nees_pos'] / 3.0
    free = t < t_start
    ins = (t >= t_start) & (t < t_start + 30.0)
    # heading-free: before, the antenna's height was output for the IMU's (1.4 m, sigma
    # 0.2-0.6 m) and NEES/3 was 5-20
    assert 0.5 < nees[free].mean() < 2.0, nees[free].mean()
    assert abs(np.median(err[free, 2])) < 0.4
    # the horizontal error while standing is the lever's horizontal part, 1.2 m
    hz = np.hypot(err[free, 0], err[free, 1])
    assert np.median(hz) == pytest.approx(1.2, abs=0.4)
    # the INS after the handover: neither overconfident nor far too cautious
    assert 0.15 < nees[ins].mean() < 3.0, nees[ins].mean()
    assert nees[ins].max() < 12.0
    # no height step at the handover (before: the vertical lever arm, 1.4 m)
    k = int(np.searchsorted(t, t_start))
    assert abs(err[k + 1, 2] - err[k - 2, 2]) < 0.5


def test_lever_in_level_splits_the_arm_into_a_known_height_and_an_unknown_circle():
    # level: the down part is l_z, the horizontal circle has the radius of (l_x, l_y)
    l_down, var_h, var_down = lever_in_level((1.2, 0.0, -1.4), 0.0, 0.0, 0.01)
    assert l_down == pytest.approx(-1.4)
    assert var_h == pytest.approx(1.2 ** 2 / 2.0)
    assert var_down == pytest.approx((1.2 * 0.01) ** 2)
    # pitched up 10 deg (nose up): the forward arm rises, l_D = -sin(theta) l_x + cos l_z
    th = units.deg(10.0)
    l_down, var_h, _ = lever_in_level((1.2, 0.0, -1.4), 0.0, th, 0.0)
    assert l_down == pytest.approx(-np.sin(th) * 1.2 - np.cos(th) * 1.4)
    assert 2.0 * var_h == pytest.approx(1.2 ** 2 + 1.4 ** 2 - l_down ** 2)


def _euler_to_mat_batch(roll, pitch, yaw):
    """Stack of `euler_to_mat` (N, 3, 3)."""
    return np.array([euler_to_mat(*a) for a in zip(roll, pitch, yaw)])


def test_handover_covariance_matches_a_monte_carlo_of_the_lever_and_the_course():
    """Sample the heading-free errors, build the INS start exactly, compare covariances."""
    rng = np.random.default_rng(5)
    lever = np.array([1.2, 0.3, -1.4])
    roll, pitch, yaw = 0.02, -0.03, 0.7
    v_true = np.array([6.0 * np.cos(yaw), 6.0 * np.sin(yaw), 0.1])
    r_ant_true = np.zeros(3)
    half = rng.standard_normal((6, 6)) * 0.1
    p_free = half @ half.T + np.diag([0.02, 0.02, 0.05, 0.01, 0.01, 0.01])
    tilt, yaw_sigma = 0.002, 0.08
    c_true = euler_to_mat(roll, pitch, yaw)
    n = 40000
    x = rng.multivariate_normal(np.zeros(6), p_free, n)
    v_est = v_true + x[:, 3:6]
    course = np.arctan2(v_est[:, 1], v_est[:, 0])
    jac_var = yaw_sigma ** 2 - (v_true[1] ** 2 * p_free[3, 3] + v_true[0] ** 2 * p_free[4, 4]
                                - 2 * v_true[0] * v_true[1] * p_free[3, 4]) / 36.0 ** 2
    c_est = _euler_to_mat_batch(roll + tilt * rng.standard_normal(n),
                                pitch + tilt * rng.standard_normal(n),
                                course + np.sqrt(jac_var) * rng.standard_normal(n))
    r_imu_est = r_ant_true + x[:, 0:3] - c_est @ lever
    m = c_true @ np.swapaxes(c_est, 1, 2)     # = I + [phi x] (mat_nb_true = (I + [phi x]) est)
    phi = 0.5 * np.stack([m[:, 2, 1] - m[:, 1, 2], m[:, 0, 2] - m[:, 2, 0],
                          m[:, 1, 0] - m[:, 0, 1]], axis=1)
    errors = np.hstack([r_imu_est - (r_ant_true - c_true @ lever), x[:, 3:6], phi])
    mc = np.cov(errors.T)
    model = handover_covariance(p_free, c_true @ lever, tilt, yaw_sigma, v_true) - np.diag(
        [PV_FLOOR] * 6 + [0.0] * 3)
    scale = np.sqrt(np.outer(np.diag(model), np.diag(model)))
    assert np.abs(mc - model).max() < 1.0 and np.all(np.abs(mc - model) < 0.04 * scale)
    # the lever makes the yaw reach the position (about 1.2 m x 0.08 rad), correlated
    assert abs(model[1, 8]) > 0.005 and np.abs(model[3:5, 8]).max() > 0.001
