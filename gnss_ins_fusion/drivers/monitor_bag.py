"""
`gnss-ins-fusion monitor`: the integrity monitor over a recorded bag, offline.

    gnss-ins-fusion monitor IN_BAG [--config YAML] [--tight --nav NAV] [--json OUT]

With an IMU in the bag, the engine runs over it and the monitor tests each GNSS epoch
against the engine's odometry, exactly as the `integrity_monitor` node does live
(`integrity_session.NodeScreen`; the engine gets the screened epochs).  Without one (a
GNSS-only log, e.g. a converted GSDC phone log), every raw epoch is tested by snapshot
RAIM and every fix by the jump test.  The summary counts the verdicts by mode and status
and the exclusions per satellite.
"""

import collections
import dataclasses

from gnss_ins_fusion.core.config import engine_config
from gnss_ins_fusion.core.engine import runner
from gnss_ins_fusion.core.engine.ins_engine import InsEngine
from gnss_ins_fusion.core.gnss.ephemeris import load_navigation
from gnss_ins_fusion.core.param_spec import MONITOR
from gnss_ins_fusion.core.params import validate
from gnss_ins_fusion.drivers import bag_input
from gnss_ins_fusion.drivers.replay import replay_topics
from gnss_ins_fusion.msgs import imu_in
from gnss_ins_fusion.msgs.integrity_session import MonitorSession, NodeScreen
import numpy as np


@dataclasses.dataclass
class MonitorSummary:
    """
    What the offline monitor found.

    ``verdicts`` [(t, MonitorResult)]; ``counters`` of the session; ``excluded_by_sat``;
    ``with_imu``: whether the INS prediction was available; ``rejected`` inputs.
    """

    verdicts: list
    counters: dict
    excluded_by_sat: dict
    with_imu: bool
    rejected: dict

    def as_dict(self):
        hpl = [r.hpl for _, r in self.verdicts if np.isfinite(r.hpl)]
        vpl = [r.vpl for _, r in self.verdicts if np.isfinite(r.vpl)]
        n = len(self.verdicts)
        return {'epochs': n, 'with_imu': self.with_imu, 'counters': self.counters,
                'excluded_by_sat': self.excluded_by_sat,
                'excluded_share_by_sat': {s: k / n for s, k in self.excluded_by_sat.items()},
                'excluded_epochs': [(round(t, 3), r.excluded) for t, r in self.verdicts
                                    if r.excluded],
                'tests': [(round(t, 3), r.mode, r.status, round(float(r.nis), 2),
                           round(float(r.threshold), 2), r.dof) for t, r in self.verdicts],
                'hpl_median_m': float(np.median(hpl)) if hpl else None,
                'vpl_median_m': float(np.median(vpl)) if vpl else None,
                'rejected': self.rejected}

    def lines(self):
        d = self.as_dict()
        out = [f'{d["epochs"]} GNSS epochs, '
               f"{'against the INS prediction' if self.with_imu else 'no IMU: snapshot RAIM'}"
               f'; verdicts {dict(sorted(self.counters.items()))}']
        for sat, k in sorted(self.excluded_by_sat.items(), key=lambda e: -e[1]):
            out.append(f'  excluded {sat}: {k} epochs ({100.0 * k / d["epochs"]:.1f}%)')
        if d['hpl_median_m'] is not None:
            out.append(f"  median HPL {d['hpl_median_m']:.2f} m, VPL {d['vpl_median_m']:.2f} m")
        return out


def monitor_bag(in_bag, params=None, nav_files=()):
    """
    Run the monitor over ``in_bag`` (module docstring); a `MonitorSummary`.

    ``params``: the registry's keys for ``monitor`` (engine, IMU mount, topics, default fix
    sigma, navigation file), checked; ``nav_files``: navigation files besides
    ``input.nav_file``.
    """
    p, _ = validate(params or {}, MONITOR)
    cfg = engine_config(p)
    topics = replay_topics({k: v for k, v in p.items() if k.startswith('topics.')})
    nav_files = [f for f in (p['input.nav_file'], *nav_files) if f]
    nav = load_navigation(*nav_files) if nav_files else (None, None)
    imu_t, gyro, accel, meas = [], [], [], []
    rejected = collections.Counter()
    for _, _, batch in bag_input.read_events(in_bag, topics, cfg,
                                             imu_in.imu_mount(p['input.imu_mount_rpy_deg']),
                                             tuple(p['input.default_fix_sigma_m']), nav=nav,
                                             require_imu=False):
        for ev in batch:
            if ev[0] == bag_input.IMU:
                imu_t.append(ev[1])
                gyro.append(ev[2])
                accel.append(ev[3])
            elif ev[0] in (bag_input.FIX, bag_input.MEAS):
                meas.append((ev[1].time, ev[1]))
            elif ev[0] == bag_input.REJECT:
                rejected[ev[1]] += 1
    if imu_t:
        hook = NodeScreen(cfg)
        runner.run(InsEngine(cfg), imu_t, gyro, accel, meas, screen=hook)
        session, verdicts = hook.session, hook.verdicts
    else:
        session, verdicts = MonitorSession(cfg), []
        for t, m in sorted(meas, key=lambda e: e[0]):
            if m.kind == 'gnss_raw':
                verdicts.append((t, session.check_observations(m)))
            elif m.kind == 'gnss_pos':
                verdicts.append((t, session.check_fix(m)))
    return MonitorSummary(verdicts, dict(session.counters), dict(session.excluded_by_sat),
                          bool(imu_t), dict(rejected))
