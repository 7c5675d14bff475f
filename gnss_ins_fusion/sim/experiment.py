"""
One simulated run end to end: truth, IMU, GNSS, the engine, the evaluation.

Used by the tests (short seeded runs), the benchmarks (Monte Carlo) and the demo, so that
every figure we quote comes from the same code path.
"""

import dataclasses

from gnss_ins_fusion.analysis import evaluation
from gnss_ins_fusion.core.aiding.gnss import GnssPosition, GnssVelocity
from gnss_ins_fusion.core.config import engine_config
from gnss_ins_fusion.core.engine import runner
from gnss_ins_fusion.core.engine.ins_engine import InsEngine
from gnss_ins_fusion.core.nav.imu_grades import preset
from gnss_ins_fusion.sim.gnss_sim import GnssConfig, simulate_gnss
from gnss_ins_fusion.sim.imu_sim import simulate_imu
from gnss_ins_fusion.sim.scenarios import car_drive
import numpy as np


def gnss_measurements(gnss, velocity=True, lever_arm=None):
    """(arrival_time, Measurement) pairs from simulated `GnssData`."""
    out = []
    for k in range(len(gnss.t)):
        t = float(gnss.t[k])
        a = float(gnss.arrival_t[k])
        out.append((a, GnssPosition(t, float(gnss.lat[k]), float(gnss.lon[k]),
                                    float(gnss.h[k]), gnss.pos_cov_ned[k], lever_arm)))
        if velocity:
            out.append((a, GnssVelocity(t, gnss.vel_ned[k], gnss.vel_cov_ned[k], lever_arm)))
    return out


@dataclasses.dataclass
class RunResult:
    """A finished run: the metrics, the raw GNSS error, the engine output and the inputs."""

    metrics: evaluation.Metrics
    raw_gnss_horiz_rmse_m: float
    solution: runner.Solution
    truth: object
    imu: object
    gnss: object
    engine: InsEngine


def run_drive(grade='industrial', seed=0, truth=None, gnss_config=None, params=None,
              velocity=True, misalignment=False, eval_start=60.0, interval=0.1,
              imu_rate=200.0, duration=600.0, bias_model='gauss_markov'):
    """
    Simulate a car drive and run the engine over it.

    Parameters
    ----------
    grade : str
        IMU grade preset for both the simulated IMU and the filter.
    seed : int
        Seeds the IMU (seed), the GNSS noise (seed + 1000).
    truth : Truth, optional
        Default: the reference 10-minute `car_drive`.
    gnss_config : GnssConfig, optional
        Default 1 Hz, 1.5 m horizontal, 3 m vertical.
    params : dict, optional
        Engine parameters (dotted keys) on top of ``imu.grade``.
    velocity : bool
        Also feed the GNSS velocity.
    misalignment : bool
        Simulate sensor-axis misalignment (not modelled by the filter).
    eval_start : float
        Seconds after navigation starts before errors count (convergence).
    interval : float
        Output sampling interval of the run [s] (`runner.run`).
    imu_rate : float
        IMU rate of the default drive (``truth`` None) [Hz].
    duration : float
        Length of the default drive (``truth`` None) [s].
    bias_model : str
        The simulated in-run bias ('gauss_markov' or 'flicker', `simulate_imu`).

    """
    if truth is None:
        truth = car_drive(duration=duration, rate=imu_rate)
    spec = preset(grade)
    imu = simulate_imu(truth, spec, seed=seed, misalignment=misalignment,
                       bias_model=bias_model)
    cfg = gnss_config if gnss_config is not None else GnssConfig(rate=1.0, sigma_h=1.5,
                                                                 sigma_v=3.0, sigma_vel=0.1)
    gnss = simulate_gnss(truth, cfg, seed=seed + 1000)
    p = {'imu.grade': grade, 'gnss.lever_arm': list(cfg.lever_arm)}
    p.update(params or {})
    engine = InsEngine(engine_config(p))
    sol = runner.run(engine, imu.t, imu.gyro, imu.accel, gnss_measurements(gnss, velocity),
                     interval=interval)
    t0 = sol.t[0] + eval_start if len(sol.t) else None
    metrics = evaluation.evaluate(sol, truth, P=sol.P, outages=cfg.outages, t_start=t0,
                                  nis=[(r.time, r.kind, r.nis, r.dof, r.accepted)
                                       for r in sol.records])
    keep = gnss.t >= (t0 if t0 is not None else 0.0)
    err = gnss.pos_error_ned[keep]
    raw = float(np.sqrt(np.mean(err[:, 0] ** 2 + err[:, 1] ** 2))) if len(err) else float('nan')
    return RunResult(metrics, raw, sol, truth, imu, gnss, engine)
