"""
Simulated runs through the integrity monitor, as the `integrity_monitor` node runs it.

    res = run_monitored(seed=0, raw_config=RawGnssConfig(nav_file=..., faults=...))
    res.verdicts          # [(t, MonitorResult)] of every GNSS epoch
    res.solution          # the fused solution (the engine fed the screened epochs)

`integrity_session.NodeScreen` stands between the sensors and the engine as the node does: the
engine's odometry (`odometry.OdometryValues`, what `fusion_node` publishes) goes into a
`MonitorSession`, which tests each epoch against the prediction from it (clock eliminated)
or by snapshot RAIM before the engine starts; the engine gets the screened epoch
(``screen``) or the original (``screen=False``: the monitor reports, the filter does not
listen).  Raw GNSS comes from `gnss_raw_sim` (tight); fixes from `gnss_sim` (loose), with
``fix_jumps`` added to them.
"""

import dataclasses

from gnss_ins_fusion.analysis import evaluation
from gnss_ins_fusion.core.config import engine_config
from gnss_ins_fusion.core.engine import runner
from gnss_ins_fusion.core.engine.ins_engine import InsEngine
from gnss_ins_fusion.core.nav import earth
from gnss_ins_fusion.core.nav.imu_grades import preset
from gnss_ins_fusion.msgs.integrity_session import NodeScreen
from gnss_ins_fusion.sim.experiment import gnss_measurements
from gnss_ins_fusion.sim.experiment_tight import raw_measurements
from gnss_ins_fusion.sim.gnss_raw_sim import simulate_raw_gnss
from gnss_ins_fusion.sim.gnss_sim import GnssConfig, simulate_gnss
from gnss_ins_fusion.sim.imu_sim import simulate_imu
from gnss_ins_fusion.sim.scenarios import car_drive
import numpy as np


@dataclasses.dataclass
class MonitoredRun:
    metrics: object
    solution: object
    truth: object
    verdicts: list
    engine: object
    inputs: object          # RawGnssData (tight) or GnssData (loose)
    screen: object          # the NodeScreen (None without the monitor)


def run_monitored(seed=0, raw_config=None, gnss_config=None, duration=300.0, params=None,
                  monitor=True, screen=True, grade='industrial', imu_rate=100.0,
                  fix_jumps=(), eval_start=60.0, truth=None, screen_class=NodeScreen):
    """
    One drive through `NodeScreen` (``monitor`` False: no monitor at all).

    ``raw_config`` (`RawGnssConfig`) gives a tightly coupled run, else ``gnss_config``
    (`GnssConfig`, default as there) a loosely coupled one with ``fix_jumps`` ((t0, t1,
    north [m], east [m]), ...) added to the fixes stamped in [t0, t1) (the simulator's
    ``steps``).  ``screen_class``: a `NodeScreen` subclass (a probe of the benchmarks).
    """
    if truth is None:
        truth = car_drive(duration=duration, rate=imu_rate)
    imu = simulate_imu(truth, preset(grade), seed=seed, misalignment=False)
    p = {'imu.grade': grade}
    if raw_config is not None:
        p.update({'gnss.mode': 'tight', 'tight.systems': raw_config.systems,
                  'gnss.lever_arm': list(raw_config.lever_arm)})
    p.update(params or {})
    cfg = engine_config(p)
    if raw_config is not None:
        inputs = simulate_raw_gnss(truth, raw_config, seed=seed + 2000)
        meas = raw_measurements(inputs, cfg)
    else:
        gnss_config = gnss_config or GnssConfig()
        # the jumps as the simulator's position steps (NED offsets)
        steps = tuple(gnss_config.steps) + tuple((j[0], j[1], (j[2], j[3], 0.0))
                                                 for j in fix_jumps)
        inputs = simulate_gnss(truth, dataclasses.replace(gnss_config, steps=steps),
                               seed=seed + 1000)
        meas = gnss_measurements(inputs, lever_arm=cfg.lever_arm)
    engine = InsEngine(cfg)
    hook = screen_class(cfg, screen) if monitor else None
    sol = runner.run(engine, imu.t, imu.gyro, imu.accel, meas, interval=0.1, screen=hook)
    t0 = sol.t[0] + eval_start if len(sol.t) else None
    metrics = evaluation.evaluate(sol, truth, P=sol.P, t_start=t0)
    return MonitoredRun(metrics, sol, truth, hook.verdicts if hook else [], engine, inputs,
                        hook)


def errors_at(run, times):
    """
    Return the horizontal and vertical error [m] (arrays) of the fused solution.

    At the samples nearest ``times`` [s].
    """
    sol = run.solution
    times = np.atleast_1d(np.asarray(times, dtype=float))
    k = np.clip(np.searchsorted(sol.t, times), 1, len(sol.t) - 1)
    k -= (times - sol.t[k - 1]) < (sol.t[k] - times)
    ref = run.truth.interpolate(sol.t[k])
    d = np.array([earth.lla_to_ned(sol.lat[i], sol.lon[i], sol.h[i], a, b, c)
                  for i, a, b, c in zip(k, ref.lat, ref.lon, ref.h)]).reshape(-1, 3)
    return np.hypot(d[:, 0], d[:, 1]), np.abs(d[:, 2])
