"""
Tightly against loosely coupled fusion on the same simulated raw GNSS observations.

    res = run_tight_loose(seed=0, raw_config=RawGnssConfig(nav_file=..., windows=...))
    res['tight'].metrics, res['loose'].metrics

Both filters get the same IMU and the same observation tables (`gnss_raw_sim`):
* tight: one `GnssRaw` per table (pseudoranges and rates; any number of satellites);
* loose: per table, the single-point position and Doppler velocity of those observations
  (`GnssRaw.startup_measurements`, the same SPP), only when the table has enough satellites
  for it, which is what a loosely coupled user of that receiver gets.
"""

import math

from gnss_ins_fusion.analysis import evaluation
from gnss_ins_fusion.core.aiding.gnss_raw import GnssRaw
from gnss_ins_fusion.core.config import engine_config
from gnss_ins_fusion.core.engine import runner
from gnss_ins_fusion.core.engine.ins_engine import InsEngine
from gnss_ins_fusion.core.nav.imu_grades import preset
from gnss_ins_fusion.sim.experiment import RunResult
from gnss_ins_fusion.sim.gnss_raw_sim import simulate_raw_gnss
from gnss_ins_fusion.sim.imu_sim import simulate_imu
from gnss_ins_fusion.sim.scenarios import car_drive


def raw_measurements(raw, cfg, tight=True):
    """
    Make (arrival_time, Measurement) pairs from `RawGnssData`.

    For an engine configured by ``cfg`` (`EngineConfig`): `GnssRaw` epochs, or their SPP
    fixes.
    """
    iono = raw.iono
    klob = (iono['GPSA'], iono['GPSB']) if iono and 'GPSA' in iono and 'GPSB' in iono else None
    out = []
    for t, a, table in zip(raw.t, raw.arrival_t, raw.tables):
        meas = GnssRaw.from_table(float(t), table, store=raw.store, klobuchar=klob,
                                  settings=cfg.raw, lever_arm=cfg.lever_arm)
        if tight:
            out.append((float(a), meas))
        else:
            out.extend((float(a), m) for m in meas.startup_measurements())
    return out


def run_tight_loose(grade='industrial', seed=0, truth=None, raw_config=None, params=None,
                    eval_start=60.0, interval=0.1, imu_rate=100.0, duration=600.0,
                    modes=('tight', 'loose')):
    """
    Simulate one drive and run both couplings over it; {mode: `RunResult`}.

    ``raw_config.windows`` (reduced-visibility windows) are evaluated as the outages of
    `evaluation.evaluate` (``outage_drift_m``: the largest horizontal error in each).  The
    metrics start ``eval_start`` after the INS started (`ins_start`).
    """
    if truth is None:
        truth = car_drive(duration=duration, rate=imu_rate)
    imu = simulate_imu(truth, preset(grade), seed=seed, misalignment=False)
    raw = simulate_raw_gnss(truth, raw_config, seed=seed + 2000)
    windows = tuple((w[0], w[1]) for w in raw_config.windows)
    out = {}
    for mode in modes:
        p = {'imu.grade': grade, 'gnss.lever_arm': list(raw_config.lever_arm),
             'gnss.mode': mode, 'tight.systems': raw_config.systems}
        p.update(params or {})
        cfg = engine_config(p)
        engine = InsEngine(cfg)
        verdicts = []
        engine.on_integrity = lambda t, res: verdicts.append((t, res))
        sol = runner.run(engine, imu.t, imu.gyro, imu.accel,
                         raw_measurements(raw, cfg, tight=mode == 'tight'), interval=interval)
        t0 = ins_start(engine, sol) + eval_start if len(sol.t) else None
        metrics = evaluation.evaluate(sol, truth, P=sol.P, outages=windows, t_start=t0)
        out[mode] = RunResult(metrics, float('nan'), sol, truth, imu, raw, engine)
        out[mode].integrity = verdicts          # (time, MonitorResult) of each raw epoch
    return out


def ins_start(engine, sol):
    """
    Return the time the INS started (the first output's when it started more than once).

    The heading-free output before it (`init.heading_free`) is the same GNSS-only filter on
    the same single-point fixes in both couplings; it begins about 12 s before the INS on
    the car drive.
    """
    t = engine.startup.t_start
    return t if t is not None and engine.counters.get('starts', 0) == 1 else sol.t[0]


def horizontal_error_in(result, t0, t1):
    """Largest horizontal error [m] of a run's solution with t0 <= t < t1."""
    from gnss_ins_fusion.core.nav import earth
    sol, tr = result.solution, result.truth
    k = (sol.t >= t0) & (sol.t < t1)
    if not k.any():
        return float('nan')
    ref = tr.interpolate(sol.t[k])
    d = [earth.lla_to_ned(a, b, c, a0, b0, c0) for a, b, c, a0, b0, c0 in zip(
        sol.lat[k], sol.lon[k], sol.h[k], ref.lat, ref.lon, ref.h)]
    return float(max(math.hypot(e[0], e[1]) for e in d))
