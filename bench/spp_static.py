"""
Issue 4, Done 2: static single-point positioning on a real RINEX 2.10 station file.

    python bench/spp_static.py

GSI station 0759 (Japan), 2005-04-02, 30 s, GPS C/A code (C1) with the day's broadcast file
``07590920.05n``, every epoch of ``../shared/data/rinex/07590920.05o`` against the header's
APPROX POSITION XYZ.  Reported: median, 95th percentile and largest 3-D error, the horizontal
and vertical medians, with and without the ionosphere and troposphere models.  (The file
holds the first hour of the day, 120 epochs, though its README describes 24 h.)
"""

import time

from _common import ROOT, write
from gnss_ins_fusion.core.gnss import spp
from gnss_ins_fusion.core.gnss.ephemeris import EphemerisStore
from gnss_ins_fusion.core.gnss.rinex_nav import read_nav
from gnss_ins_fusion.core.gnss.rinex_obs import read_obs
from gnss_ins_fusion.core.nav import earth
import numpy as np

DATA = ROOT.parent / 'shared' / 'data' / 'rinex'


def main():
    t0 = time.perf_counter()
    header, epochs = read_obs(DATA / '07590920.05o')
    nav = read_nav(DATA / '07590920.05n')
    t_read = time.perf_counter() - t0
    source = spp.BroadcastSource(EphemerisStore(nav))
    ref = header.approx_position_ecef
    lat, lon, _ = earth.ecef_to_lla(ref)
    out = {'epochs': len(epochs), 'read_s': t_read}
    for name, cfg in (('models', spp.SppConfig()),
                      ('no_iono_no_tropo', spp.SppConfig(use_iono=False, use_tropo=False))):
        t0 = time.perf_counter()
        d, fails, x0 = [], 0, None
        for ep in epochs:
            sol = spp.solve_epoch(ep.t_gpst, ep.sats, ep.obs['C1C'], source, iono=nav.iono,
                                  x0=x0, config=cfg)
            if not sol.ok:
                fails += 1
                continue
            x0 = sol.pos_ecef
            d.append(earth.mat_en(lat, lon).T @ (sol.pos_ecef - ref))
        el = time.perf_counter() - t0
        d = np.array(d)
        e3 = np.linalg.norm(d, axis=1)
        out[name] = {'solved': len(d), 'failed': fails, 'median_3d_m': float(np.median(e3)),
                     'p95_3d_m': float(np.percentile(e3, 95)), 'max_3d_m': float(e3.max()),
                     'median_horizontal_m': float(np.median(np.hypot(d[:, 0], d[:, 1]))),
                     'median_down_m': float(np.median(d[:, 2])), 'solve_s': el}
        r = out[name]
        print(f'{name:17s}: {r["solved"]} of {len(epochs)} epochs; 3-D error median '
              f'{r["median_3d_m"]:.2f} m, p95 {r["p95_3d_m"]:.2f} m, max {r["max_3d_m"]:.2f} m;'
              f' horizontal median {r["median_horizontal_m"]:.2f} m, down median '
              f'{r["median_down_m"]:+.2f} m; {el:.2f} s')
    print(f'wrote {write("spp_static", out)}')


if __name__ == '__main__':
    main()
