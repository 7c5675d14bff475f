"""Shared test helper: an engine started from a truth state, run over simulated data."""

from gnss_ins_fusion.core.config import engine_config
from gnss_ins_fusion.core.engine import runner
from gnss_ins_fusion.core.engine.ins_engine import InsEngine
from gnss_ins_fusion.core.nav.state import NavState
from gnss_ins_fusion.sim.experiment import gnss_measurements
from gnss_ins_fusion.sim.gnss_sim import simulate_gnss
import numpy as np

# P0 of the 15 basic states: 1 m, 0.1 m/s, 0.01 rad, 1e-4 rad/s, 0.01 m/s^2
P0_BASIC = np.diag([1.0] * 3 + [0.01] * 3 + [1e-4] * 3 + [1e-8] * 3 + [1e-4] * 3)


def run_from_truth(truth, imu, k0, gnss_config, params=None, seed=8):
    """
    Start an engine at truth sample k0 and run it on the rest, with simulated GNSS.

    Fixes stamped in the last second are left out so that late ones all arrive before the
    data ends.  Returns (engine, runner.Solution).
    """
    gnss = simulate_gnss(truth, gnss_config, seed=seed)
    p = {'imu.grade': 'industrial'}
    p.update(params or {})
    eng = InsEngine(engine_config(p))
    nav = NavState(t=truth.t[k0], lat=truth.lat[k0], lon=truth.lon[k0], h=truth.h[k0],
                   vel_ned=truth.vel_ned[k0], quat_nb=truth.quat_nb[k0])
    eng.add_imu(imu.t[k0], imu.gyro[k0], imu.accel[k0])
    eng.initialize(nav, P0_BASIC)
    meas = [(a, m) for a, m in gnss_measurements(gnss)
            if truth.t[k0] < m.time < truth.t[-1] - 1.0]
    sol = runner.run(eng, imu.t[k0 + 1:], imu.gyro[k0 + 1:], imu.accel[k0 + 1:], meas)
    return eng, sol


def start_from(engine, imu, measurements, probe=None):
    """
    Feed data in arrival order until navigation starts.

    Returns (nav, P0, t_fix): the state and covariance at the start and the stamp of the
    measurement that triggered it; (None, None, None) if it never started.  ``probe(engine,
    t)`` is called before every IMU sample while not navigating.
    """
    meas = sorted(measurements, key=lambda e: e[0])
    j = 0
    for k in range(len(imu.t)):
        t = float(imu.t[k])
        while j < len(meas) and meas[j][0] <= t:
            engine.add_measurement(meas[j][1])
            j += 1
            if engine.kf is not None:
                return engine.nav_state(), engine.kf.P.copy(), meas[j - 1][1].time
        if probe is not None:
            probe(engine, t)
        engine.add_imu(t, imu.gyro[k], imu.accel[k])
        if engine.kf is not None:
            # the start waited for the IMU to reach the fix (the fix came first)
            return engine.nav_state(), engine.kf.P.copy(), meas[j - 1][1].time
    return None, None, None


def feed(engine, imu, measurements):
    """
    Feed data in arrival order; yield (index, stamp) of each IMU sample after adding it.

    ``measurements``: (arrival time, `Measurement`) pairs, in any order (sorted here by
    arrival, stably); each is added before the first IMU sample at or after its arrival.
    """
    meas = sorted(measurements, key=lambda e: e[0])
    j = 0
    for k in range(len(imu.t)):
        t = float(imu.t[k])
        while j < len(meas) and meas[j][0] <= t:
            engine.add_measurement(meas[j][1])
            j += 1
        engine.add_imu(t, imu.gyro[k], imu.accel[k])
        yield k, t


def drive_bag(path, seeds=(3, 4), duration=40.0):
    """
    Write a simulated car drive's bag at ``path`` and return the path.

    100 Hz industrial IMU (``seeds[0]``, no misalignment), 1 Hz GNSS (``seeds[1]``), 10 Hz
    wheel odometry and the truth: the replay tests' input.
    """
    from gnss_ins_fusion.core.nav.imu_grades import preset
    from gnss_ins_fusion.drivers.sim_bag import write_bag
    from gnss_ins_fusion.sim import car_drive, GnssConfig, simulate_imu
    truth = car_drive(duration=duration, rate=100.0)
    imu = simulate_imu(truth, preset('industrial'), seed=seeds[0], misalignment=False)
    gnss = simulate_gnss(truth, GnssConfig(rate=1.0), seed=seeds[1])
    write_bag(path, truth, imu, gnss, odom_rate=10.0)
    return path
