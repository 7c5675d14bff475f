"""
Done-1: one hour of free inertial navigation at rest with a perfect IMU (numerical error).

    python bench/free_inertial.py [--hours 1] [--rate 200]

A perfect IMU at rest at 45 deg N senses exactly C_n^b (0, 0, -g) and C_n^b w_ie; whatever
the mechanization drifts is its own numerical error.  Reports the horizontal and vertical
drift at the end and the largest 3-D drift over the run.
"""

import argparse
import math
import time

from _common import write
from gnss_ins_fusion.core.config import engine_config
from gnss_ins_fusion.core.engine.ins_engine import InsEngine
from gnss_ins_fusion.core.nav import earth
from gnss_ins_fusion.core.nav.imu_grades import preset
from gnss_ins_fusion.core.nav.state import NavState
from gnss_ins_fusion.sim import scenarios
from gnss_ins_fusion.sim.imu_sim import simulate_imu
import numpy as np


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument('--hours', type=float, default=1.0)
    ap.add_argument('--rate', type=float, default=200.0)
    a = ap.parse_args()
    lat = math.radians(45.0)
    truth = scenarios.static(duration=3600.0 * a.hours, lat=lat, heading=math.radians(30.0),
                             rate=a.rate, roll=0.01, pitch=-0.02)
    imu = simulate_imu(truth, preset('perfect'), seed=0)
    eng = InsEngine(engine_config({'imu.grade': 'perfect', 'filter.max_delay': 0.0,
                                   'vehicle.kind': 'free'}))
    nav = NavState(t=truth.t[0], lat=truth.lat[0], lon=truth.lon[0], h=truth.h[0],
                   vel_ned=np.zeros(3), quat_nb=truth.quat_nb[0])
    eng.add_imu(imu.t[0], imu.gyro[0], imu.accel[0])
    eng.initialize(nav, np.eye(eng.idx.dim) * 1e-6)
    tt, gg, aa = imu.t.tolist(), imu.gyro.tolist(), imu.accel.tolist()
    worst = 0.0
    t0 = time.perf_counter()
    step = int(a.rate * 60)
    for k in range(1, len(tt)):
        eng.add_imu(tt[k], gg[k], aa[k])
        if k % step == 0:
            n = eng.nav_state()
            d = earth.lla_to_ned(n.lat, n.lon, n.h, truth.lat[0], truth.lon[0], truth.h[0])
            worst = max(worst, float(np.linalg.norm(d)))
    elapsed = time.perf_counter() - t0
    n = eng.nav_state()
    d = earth.lla_to_ned(n.lat, n.lon, n.h, truth.lat[0], truth.lon[0], truth.h[0])
    out = {'duration_s': float(tt[-1] - tt[0]), 'imu_rate_hz': a.rate,
           'horizontal_drift_m': float(math.hypot(d[0], d[1])),
           'vertical_drift_m': float(abs(d[2])),
           'max_3d_drift_m': max(worst, float(np.linalg.norm(d))),
           'final_speed_m_s': float(np.linalg.norm(n.vel_ned)), 'elapsed_s': elapsed}
    print('free inertial, perfect IMU at rest, 45 deg N')
    for k, v in out.items():
        print(f'  {k:22s} {v:.6g}')
    print('wrote', write('free_inertial', out))


if __name__ == '__main__':
    main()
