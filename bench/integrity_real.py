"""
Issue 5, Done 7 and a real-data check: the integrity monitor on recorded data.

    python bench/integrity_real.py

* GSDC 2022 (../shared/data/gsdc2022/device_gnss.csv, a phone, 6 epochs, no IMU) converted
  to a bag of observation tables (`convert gsdc`), then `monitor_bag` (snapshot RAIM: no
  IMU) with GPS, Galileo and BeiDou, at the default integrity.p_fa and at 1e-2: the test
  statistics, which satellites are excluded and how often, and the epoch's single-point
  error against the ground truth with every satellite and without the excluded ones.
* The Husky bag (../shared/data/rosbag1/test1.bag, NavSatFix + IMU): the engine with
  config/husky_test1.yaml and the monitor on its odometry, as `gnss-ins-fusion monitor`
  runs it.
"""

import tempfile

from _common import ROOT, write
from gnss_ins_fusion.apps.cli import load_params
from gnss_ins_fusion.core.aiding.gnss_raw import GnssRaw
from gnss_ins_fusion.core.config import engine_config
from gnss_ins_fusion.core.gnss.gsdc import read_ground_truth
from gnss_ins_fusion.core.nav import earth
from gnss_ins_fusion.drivers.convert import convert_gsdc, gsdc_tables
from gnss_ins_fusion.drivers.monitor_bag import monitor_bag
import numpy as np

DATA = ROOT.parent / 'shared' / 'data'


def _spp_errors(verdicts, settings):
    """
    Return the single-point solution's errors per GSDC epoch, with and without exclusions.

    Per GSDC epoch, the horizontal and vertical error [m] of the single-point solution
    with every satellite and with the monitor's exclusions left out, against the ground
    truth.
    """
    truth = read_ground_truth(DATA / 'gsdc2022' / 'ground_truth.csv')
    out = []
    for (stamp, table), (_, res) in zip(gsdc_tables(DATA / 'gsdc2022' / 'device_gnss.csv'),
                                        verdicts):
        meas = GnssRaw.from_table(stamp[0] + stamp[1] * 1e-9, table, settings=settings)
        k = int(np.argmin(np.abs(truth['t_gpst'] - meas.t_gpst)))
        ref = earth.lla_to_ecef(truth['lat'][k], truth['lon'][k], truth['h'][k])
        mat_en = earth.mat_en(truth['lat'][k], truth['lon'][k])
        row = {'excluded': res.excluded}
        for name, m in (('all', meas), ('screened', meas.without(res.excluded))):
            d = mat_en.T @ (m.spp_solution().pos_ecef - ref)           # NED
            row[f'{name}_horizontal_m'] = float(np.hypot(d[0], d[1]))
            row[f'{name}_vertical_m'] = float(abs(d[2]))
        out.append(row)
    return out


def main():
    out = {}
    with tempfile.TemporaryDirectory() as tmp:
        bag = f'{tmp}/gsdc'
        print(convert_gsdc(str(DATA / 'gsdc2022' / 'device_gnss.csv'), bag).line())
        for p_fa in (1e-5, 1e-2):
            params = {'gnss.mode': 'tight', 'tight.systems': 'GEC', 'integrity.p_fa': p_fa}
            res = monitor_bag(bag, params)
            errors = _spp_errors(res.verdicts, engine_config(params).raw)
            print(f'GSDC, p_fa {p_fa:g}:')
            print('\n'.join(res.lines()))
            for (t, r), e in zip(res.verdicts, errors):
                print(f'  t {t:.0f}: {r.mode} {r.status}, statistic {r.nis:.1f} against '
                      f'{r.threshold:.1f} ({r.dof} dof), excluded {r.excluded or "-"}, '
                      f'HPL {r.hpl:.1f} m, VPL {r.vpl:.1f} m; SPP error horizontal/vertical '
                      f'{e["all_horizontal_m"]:.2f}/{e["all_vertical_m"]:.2f} m with every '
                      f'satellite, {e["screened_horizontal_m"]:.2f}/'
                      f'{e["screened_vertical_m"]:.2f} m screened')
            out[f'gsdc_p_fa_{p_fa:g}'] = dict(res.as_dict(), spp_errors=errors)
    husky = DATA / 'rosbag1' / 'test1.bag'
    params = load_params(ROOT / 'config' / 'husky_test1.yaml')
    res = monitor_bag(husky, params)          # the mount and topics from the YAML file
    print("Husky (NavSatFix, against the engine's odometry):")
    print('\n'.join(res.lines()))
    out['husky'] = res.as_dict()
    print(f'wrote {write("integrity_real", out)}')


if __name__ == '__main__':
    main()
