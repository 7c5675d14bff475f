"""
Issue 5: Monte Carlo of the integrity monitor, as the `integrity_monitor` node runs it.

    .venv/bin/python bench/integrity.py [--seeds 20] [--duration 600]

Every run goes through `sim.experiment_integrity.run_monitored`: each simulated epoch is
tested by `integrity_session.MonitorSession` (the node's logic without DDS) against the
prediction from the engine's own odometry (clock eliminated), and the engine fuses the
screened epochs.  Tight runs: industrial IMU, 1 Hz raw tables over the GPS constellation of
``brdc1190.21n``, the filter's atmosphere errors matched to the simulator's; the faulty
satellite is the third of the table at 120 s.  Default monitor settings unless stated
(``integrity.p_fa`` 1e-5, ramp windows 30 and 60 s).

1. Fault-free false alarms over ``--seeds`` x ``--duration`` s: the share of tight epochs
   whose global test fails at ``p_fa`` 1e-2 and 1e-3 with the ramp test off, and at the
   defaults; the share flagged by the windowed ramp test with its defaults; each against its
   configured probability, with Clopper-Pearson 95 % intervals.
2. Steps of 5-100 m, and of 8 sigma, on one satellite for 30 s from 120 s: detected in the
   first faulty epoch, and that satellite the one excluded; each step in sigma of that
   satellite's test at that epoch, and both rates over the trials of 8 sigma or more.
3. Ramps of 0.1-2 m/s from 120 s for 180 s: time to detect and horizontal error at
   detection, with and without the windowed test; the largest horizontal error during the
   ramp with the monitor and without it.
4. The largest horizontal error during the steps of 2 (120-155 s), against the same seed's
   fault-free run, with exclusion and without the monitor; and against a run with the
   faulty satellite simply left out (the geometry any exclusion leaves).
5. Two simultaneous steps (+30 m, -40 m) with ``integrity.max_exclusions`` 2.
6. NavSatFix jumps of 10-1000 m for 10 s (loose coupling, 5 Hz fixes): the jump's fixes
   failed (excluded, or passed on with an alert after ``max_rejection_time``) and
   held back, good fixes excluded after the jump, and how far the fused position moves from
   the same seed's jump-free run (with the monitor and without it).
7. Protection levels on the fault-free runs at the defaults: the share of epochs whose fused
   error exceeds the HPL (VPL), the median levels, and the Stanford plot
   bench/results/integrity_stanford.png; the same over the epochs of items 2, 3 and 5 whose
   solution still held a faulty satellite (integrity_stanford_faults.png).

Items 2, 4 and 5 use ``--seeds`` trials per fault, 3 and 6 half as many; about 16 min on
2 cores with the defaults.
"""
import argparse
import time

from _common import write
from integrity_report import (fault_free_report, fault_pl_report, jump_report, ramp_report,
                              step_report, two_report)
from integrity_stats import echo


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument('--seeds', type=int, default=20)
    ap.add_argument('--duration', type=float, default=600.0,
                    help='length of each fault-free run [s]')
    a = ap.parse_args()
    t_start = time.time()
    out = {'fault_free': fault_free_report(a, t_start)}
    out['steps'], clean = step_report(a, t_start)
    out['two_faults'] = two_report(a, t_start, clean)
    out['ramps'] = ramp_report(a, t_start, out['steps']['satellite'])
    out['fix_jumps'] = jump_report(a, t_start)
    out['protection_under_faults'] = fault_pl_report(
        [out['steps'].pop('_pl'), out['two_faults'].pop('_pl'), *out['ramps'].pop('_pl')],
        t_start)
    out['run_time_s'] = time.time() - t_start
    echo(t_start, f'wrote {write("integrity", out)}')


if __name__ == '__main__':
    main()
