"""
Done-5: engine throughput in IMU samples per second, 200 Hz IMU with 10 Hz GNSS.

    python bench/throughput.py [--duration 600] [--repeat 3]

The simulated 10-minute drive (industrial IMU, GNSS position + velocity at 10 Hz) is generated
first; only the engine is timed, in four configurations: GNSS aiding with 15 states, with 21
states (scale factors), the land-vehicle configuration (21 states, NHC at 10 Hz, ZUPT), and
the defaults (vehicle.kind ground: 17 states with the mounting, NHC, ZUPT).
The baseline, measured in the same run on the same samples, is the bare mechanization loop
(strapdown.step only, no filter), so the ratio shows what the filter costs on top of it.
"""

import argparse
import time

from _common import CAR_PARAMS, GNSS_ONLY, write
from gnss_ins_fusion.core.config import engine_config
from gnss_ins_fusion.core.engine import runner
from gnss_ins_fusion.core.engine.ins_engine import InsEngine
from gnss_ins_fusion.core.nav import strapdown
from gnss_ins_fusion.core.nav.imu_grades import preset
from gnss_ins_fusion.sim import scenarios
from gnss_ins_fusion.sim.experiment import gnss_measurements
from gnss_ins_fusion.sim.gnss_sim import GnssConfig, simulate_gnss
from gnss_ins_fusion.sim.imu_sim import simulate_imu
import numpy as np


def bare_loop(truth, imu):
    """Baseline: strapdown.step over the same samples (trapezoidal increments)."""
    tt, gg, aa = imu.t.tolist(), imu.gyro.tolist(), imu.accel.tolist()
    pva = strapdown.make_pva(truth.lat[0], truth.lon[0], truth.h[0], truth.vel_ned[0],
                             truth.quat_nb[0])
    vp = pva[strapdown.PVA_VEL]
    t0 = time.perf_counter()
    for k in range(1, len(tt)):
        dt = tt[k] - tt[k - 1]
        dth = strapdown.rates_to_increments(dt, gg[k - 1], gg[k])
        dv = strapdown.rates_to_increments(dt, aa[k - 1], aa[k])
        new = strapdown.step(pva, vp, dth, dv, dth, dv, dt)
        vp, pva = pva[strapdown.PVA_VEL], new
    return (len(tt) - 1) / (time.perf_counter() - t0)


CONFIGS = {'gnss_15_states': GNSS_ONLY,
           'gnss_21_states': {**GNSS_ONLY, 'states.scale_factors': True},
           'car_21_states_nhc_zupt': CAR_PARAMS,
           # the defaults (vehicle.kind ground): 17 states (mounting), NHC 10 Hz, ZUPT
           'default_ground_17_states': {}}


def engine_loop(imu, meas, params):
    eng = InsEngine(engine_config(dict(params, **{'imu.grade': 'industrial'})))
    t0 = time.perf_counter()
    runner.run(eng, imu.t, imu.gyro, imu.accel, meas, interval=0.1)
    el = time.perf_counter() - t0
    return len(imu.t) / el, dict(eng.counters)


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument('--duration', type=float, default=600.0)
    ap.add_argument('--repeat', type=int, default=3)
    a = ap.parse_args()
    truth = scenarios.car_drive(duration=a.duration, rate=200.0)
    imu = simulate_imu(truth, preset('industrial'), seed=1)
    gnss = simulate_gnss(truth, GnssConfig(rate=10.0), seed=2)
    meas = gnss_measurements(gnss)
    base_rates = []
    runs = {name: [] for name in CONFIGS}
    counters = {}
    for _ in range(a.repeat):
        base_rates.append(bare_loop(truth, imu))
        for name, params in CONFIGS.items():
            r, counters[name] = engine_loop(imu, meas, params)
            runs[name].append(r)
    base = float(np.median(base_rates))
    out = {'imu_rate_hz': 200.0, 'gnss_rate_hz': 10.0, 'samples': len(imu.t),
           'baseline_strapdown_samples_per_s': base, 'baseline_runs': base_rates,
           'configs': {}}
    print(f'bare mechanization baseline: {base:.0f} samples/s (median of {a.repeat})')
    for name, rates in runs.items():
        eng = float(np.median(rates))
        out['configs'][name] = {
            'engine_samples_per_s': eng, 'real_time_factor': eng / 200.0,
            'engine_over_baseline': eng / base, 'runs': rates,
            'updates': {k: v for k, v in counters[name].items() if k.endswith('accepted')}}
        print(f'{name:24s}: {eng:7.0f} IMU samples/s = {eng / 200.0:4.0f}x real time at '
              f'200 Hz; engine/baseline = {eng / base:.3f}')
    print('wrote', write('throughput', out))


if __name__ == '__main__':
    main()
