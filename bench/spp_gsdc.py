"""
Issue 4, Done 1: single-point positioning on the GSDC 2022 phone sample.

Against its ground truth, side by side with gnss-lib-py's weighted least squares on the
same epochs.

    python bench/spp_gsdc.py [--glp-python .venv-glp/bin/python]     (or: make bench-glp)

Rows, all on the same receiver epochs of ``../shared/data/gsdc2022/device_gnss.csv``:
- ours, satellite states from the file (Google's derived SvPosition/SvClockBias), our own
  Klobuchar/Saastamoinen/Niell models and weights, GPS L1 + Galileo E1 + BeiDou B1I, one
  receiver clock per system;
- ours, GPS L1 only, satellite states from the broadcast ephemeris ``brdc1190.21n``;
- Google's WLS position stored in the file (WlsPosition*EcefMeters);
- gnss-lib-py 1.1.0 ``solve_wls`` on every measurement it loads, on the same three signals
  as ours, and weighted by the file's pseudorange sigmas (run in its own environment with
  ``--glp-python``; skipped without).
Reported: the horizontal error against the ground truth per epoch, its median and 95th
percentile.  The sample has 6 epochs, so the 95th percentile is nearly the largest.
"""

import argparse
import json
import math
import subprocess

from _common import ROOT, write
from gnss_ins_fusion.core.gnss import gsdc, spp
from gnss_ins_fusion.core.gnss.ephemeris import EphemerisStore
from gnss_ins_fusion.core.gnss.rinex_nav import read_nav
from gnss_ins_fusion.core.nav import earth
import numpy as np

DATA = ROOT.parent / 'shared' / 'data' / 'gsdc2022'


def horizontal_error(x_ecef, truth, k):
    lat, lon, h = earth.ecef_to_lla(np.asarray(x_ecef, dtype=float))
    d = earth.lla_to_ned(lat, lon, h, truth['lat'][k], truth['lon'][k], truth['h'][k])
    return math.hypot(d[0], d[1])


def glp_positions(python, signals=()):
    out = subprocess.run([python, str(ROOT / 'bench' / 'gnss_lib_py' / 'wls.py'),
                          str(DATA / 'device_gnss.csv'), *signals], capture_output=True,
                         text=True, check=True).stdout
    d = json.loads(out)
    return {ms: (x, y, z) for ms, x, y, z in zip(d['unix_millis'], d['x'], d['y'], d['z'])}


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument('--glp-python', help="the benchmark environment's interpreter")
    a = ap.parse_args()
    epochs = gsdc.read_device_gnss(DATA / 'device_gnss.csv')
    truth = gsdc.read_ground_truth(DATA / 'ground_truth.csv')
    nav = read_nav(DATA / 'brdc1190.21n')
    broadcast = spp.BroadcastSource(EphemerisStore(nav))
    k_truth = [int(np.flatnonzero(truth['utc_ms'] == ep.utc_ms)[0]) for ep in epochs]
    rows = {}

    def ours(ep):
        sol = spp.solve_epoch(ep.t_rx, ep.sats, ep.pr, spp.GivenSource(ep.states),
                              iono=nav.iono, pr_rate=ep.pr_rate, cn0=ep.cn0)
        return sol.pos_ecef if sol.ok else None

    def ours_gps_broadcast(ep):
        keep = [i for i, s in enumerate(ep.sats) if s[0] == 'G']
        sol = spp.solve_epoch(ep.t_rx, [ep.sats[i] for i in keep], ep.pr[keep], broadcast,
                              iono=nav.iono)
        return sol.pos_ecef if sol.ok else None

    methods = {'ours: GPS L1 + Galileo E1 + BeiDou B1I, given satellite states': ours,
               'ours: GPS L1, broadcast ephemeris': ours_gps_broadcast,
               "Google's WLS in the file": lambda ep: ep.wls_ecef}
    if a.glp_python:
        for name, signals in (('gnss-lib-py solve_wls, all signals it loads', ()),
                              ('gnss-lib-py solve_wls, l1 + e1 + b1i', ('l1', 'e1', 'b1i')),
                              ('gnss-lib-py solve_wls, all signals, 1/sigma^2 weights',
                               ('--weighted',))):
            pos = glp_positions(a.glp_python, signals)
            methods[name] = lambda ep, pos=pos: pos.get(ep.utc_ms)
    for name, fn in methods.items():
        errs = [horizontal_error(x, truth, k) if x is not None else math.nan
                for ep, k in zip(epochs, k_truth) for x in [fn(ep)]]
        e = np.array(errs)
        rows[name] = {'horizontal_error_m': errs, 'median_m': float(np.nanmedian(e)),
                      'p95_m': float(np.nanpercentile(e, 95)),
                      'epochs_solved': int(np.isfinite(e).sum())}
        print(f'{name:62s} median {np.nanmedian(e):5.2f} m  p95 {np.nanpercentile(e, 95):5.2f} m'
              f'  ({int(np.isfinite(e).sum())} of {len(e)} epochs)')
    if not a.glp_python:
        print('gnss-lib-py not run (make bench-glp runs it in its own environment)')
    print(f'wrote {write("spp_gsdc", {"epochs": len(epochs), "methods": rows})}')


if __name__ == '__main__':
    main()
