"""
Correlated GNSS fix errors on the real car: RMSE, horizontal NEES and the fixcorr statistics.

    python bench/fix_correlation.py [--case full|last300|mid100 ...] [--seed 1]
                                    [--param KEY=VALUE ...]

The car of `real_car` (drive_0708, its degraded 1 Hz fixes: 2 m white + 1 m 60 s
Gauss-Markov with the marginal covariance, seed ``--seed``), configured as README states
(`real_car.car_params('nominal')`) plus ``--param``, through an engine pass over the bag
(the replay's reader and conversions).  Cases: ``full`` the drive with its three 30 s
outages; ``last300`` from 249 s to the end and ``mid100`` 100-200 s, without outages (the
red team's drive slices: the engine starts mid-drive).  Per case: the horizontal RMSE with
GNSS against the fixes' own, the horizontal NEES / 2 with GNSS (the output's covariance,
0.1 s epochs), each outage's maximum against holding the last fix, and the last
`core.filter.whiteness` statistics (lag-1 autocorrelation, portmanteau over its bound,
white and correlated shares, the R factor, the warning).
"""

import argparse
import math
import pathlib
import sys
import tempfile

from gnss_ins_fusion.core.config import engine_config
from gnss_ins_fusion.core.engine.ins_engine import InsEngine
from gnss_ins_fusion.core.param_spec import REPLAY
from gnss_ins_fusion.core.params import validate
from gnss_ins_fusion.drivers import bag_input
from gnss_ins_fusion.drivers.replay import replay_topics
from gnss_ins_fusion.msgs import imu_in
import numpy as np
import real_car as rcar
import real_common as rc

CASES = {'full': (None, None, rcar.OUTAGES), 'last300': (249.0, None, ()),
         'mid100': (100.0, 200.0, ())}


def engine_pass(bag, params):
    """Run the bag through an engine; return (solution dict with P_nn, P_ee, the engine)."""
    p, _ = validate(params, REPLAY)
    cfg = engine_config(p)
    engine = InsEngine(cfg)
    mount = imu_in.imu_mount(p['input.imu_mount_rpy_deg'])
    sol = {k: [] for k in ('t', 'lat', 'lon', 'pn', 'pe')}
    next_t = None
    for _, _, events in bag_input.read_events(bag, replay_topics(p), cfg, mount,
                                              tuple(p['input.default_fix_sigma_m'])):
        for ev in events:
            if ev[0] == bag_input.IMU:
                engine.add_imu(ev[1], ev[2], ev[3])
                if engine.kf is None or (next_t is not None and ev[1] < next_t):
                    continue
                next_t = ev[1] + 0.1
                nav, P = engine.nav_state(), engine.covariance()
                for k, v in (('t', nav.t), ('lat', nav.lat), ('lon', nav.lon),
                             ('pn', P[0, 0]), ('pe', P[1, 1])):
                    sol[k].append(v)
            elif ev[0] in (bag_input.FIX, bag_input.MEAS):
                engine.add_measurement(ev[1])
    return {k: np.array(v) for k, v in sol.items()}, engine


def run_case(name, imu, truth, fixes, params, tmp):
    """Write the case's bag, run it, return its line."""
    t_start, t_end, outages = CASES[name]
    bag = pathlib.Path(tmp) / name
    rcar.write_car_bag(bag, imu, truth, fixes, outages=outages, t_start=t_start, t_end=t_end)
    s, engine = engine_pass(bag, params)
    sc = rcar.score(s, truth, fixes, outages)
    t_ref, lat0 = truth['t'][0], math.radians(float(truth['lat'][0]))
    r_m, r_n = rc.earth.radii(lat0)
    dn = (s['lat'] - np.interp(s['t'], truth['t'], np.radians(truth['lat']))) * r_m
    de = (s['lon'] - np.interp(s['t'], truth['t'], np.radians(truth['lon']))) * r_n * \
        math.cos(lat0)
    ok = ~rc.inside_windows(s['t'], [(t_ref + a, t_ref + b) for a, b in outages])
    nees = float(np.mean((dn * dn / s['pn'] + de * de / s['pe'])[ok])) / 2.0
    fc = engine.fix_correlation
    out = ' '.join(f"{o['fused_max_m']:.1f}/{o['hold_last_fix_max_m']:.0f} m"
                   for o in sc['outages'])
    return (f"{name:8s} fused {sc['fused_rmse_m']:.2f} m vs fixes {sc['fixes_rmse_m']:.2f} m "
            f"({sc['ratio']:.2f}x); NEES_h/2 {nees:.2f}; q_scale {engine.health.q_scale:.1f}; "
            f'rho1 {fc.rho1:.2f}, Q {fc.q_ratio:.2f}x bound, white {fc.white:.3f}, share '
            f'{fc.share:.3f}, R x {fc.factor:.1f}, warning {fc.warning is not None}'
            + (f'; outages max/hold {out}' if out else ''))


def _param(kv):
    key, value = kv.split('=', 1)
    try:
        return key, float(value)
    except ValueError:
        return key, {'true': True, 'false': False}.get(value, value)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split('\n')[1])
    ap.add_argument('--case', action='append', choices=tuple(CASES))
    ap.add_argument('--seed', type=int, default=1)
    ap.add_argument('--param', action='append', type=_param, default=[])
    a = ap.parse_args(argv)
    rc.nice()
    rc.data_dir()
    imu, truth = rcar.read_imu(), rcar.read_pos()
    fixes = rcar.degrade(truth, a.seed)
    params = rcar.car_params('nominal')
    params.update(dict(a.param))
    print(f'seed {a.seed}, params {params}')
    with tempfile.TemporaryDirectory() as tmp:
        for name in a.case or tuple(CASES):
            print(run_case(name, imu, truth, fixes, params, tmp), flush=True)
    return 0


if __name__ == '__main__':
    sys.exit(main())
