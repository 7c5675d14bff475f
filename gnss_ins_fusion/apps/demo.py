"""
The demo: a simulated drive through the real `fusion_node` over DDS, against the truth.

    gnss-ins-fusion demo [--out out/demo] [--duration 600] [--imu-rate 100] [--seed 0]

1. Simulates a car drive (industrial MEMS IMU, 1 Hz GNSS position and velocity with 1.5 m
   horizontal noise) with one 60 s GNSS outage (from 50 % of the drive) and one GNSS fault
   (a 40 m north step for 5 s, from 30 %), and writes it with the ground truth as a ROS 2 bag
   (``sim_bag/``).
2. Plays that bag's /imu/data, /gnss/fix and /gnss/vel onto DDS, paced by the node (the IMU
   topic is best-effort, so the player waits for the node instead of outrunning its queue).
   The fusion node is the real one (`fusion_node.FusionNode`, run by `ros.demo_run`), in
   this process but reached over DDS; its /gnss_ins/odometry, /gnss_ins/fix and
   /diagnostics are recorded into ``fusion_bag/`` as received.
3. Evaluates the recorded bag against the truth (`bag_eval`), over all epochs and outside the
   outage, and writes ``metrics.json`` and ``trajectory.png``.

Discovery is limited to this machine (ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST unless set) so
that the simulated sensors never reach a robot on the network.
"""

import argparse
import json
import os
import pathlib
import shutil
import sys
import time

from gnss_ins_fusion.ros.demo_run import INPUTS, run_node

CAR_PARAMS = {'imu.grade': 'industrial', 'states.scale_factors': True, 'nhc.enable': True,
              'zupt.enable': True, 'output.publish_rate': 10.0}
FAULT_OFFSET_NED = (40.0, 0.0, 0.0)      # [m] the GNSS step fault


def simulate(bag, duration, imu_rate, seed, grade='industrial'):
    """Write the demo drive to ``bag``; returns (outage, fault window, messages per topic)."""
    from gnss_ins_fusion.core.nav.imu_grades import preset
    from gnss_ins_fusion.sim import GnssConfig, car_drive, simulate_gnss, simulate_imu
    from gnss_ins_fusion.drivers.sim_bag import write_bag
    truth = car_drive(duration=duration, rate=imu_rate)
    imu = simulate_imu(truth, preset(grade), seed=seed)
    outage = (0.5 * duration, 0.5 * duration + 60.0)
    fault = (0.3 * duration, 0.3 * duration + 5.0)
    cfg = GnssConfig(rate=1.0, sigma_h=1.5, sigma_v=3.0, sigma_vel=0.1, outages=(outage,),
                     steps=((*fault, FAULT_OFFSET_NED),))
    gnss = simulate_gnss(truth, cfg, seed=seed + 1000)
    counts = write_bag(str(bag), truth, imu, gnss)
    return outage, fault, counts


def main(argv=None):
    ap = argparse.ArgumentParser(prog='gnss-ins-fusion demo',
                                 description=__doc__.splitlines()[0])
    ap.add_argument('--out', default='out/demo', help='output folder (replaced)')
    ap.add_argument('--duration', type=float, default=600.0, help='drive length [s]')
    ap.add_argument('--imu-rate', type=float, default=100.0, help='IMU rate [Hz]')
    ap.add_argument('--seed', type=int, default=0)
    a = ap.parse_args(argv)
    if a.duration < 150.0:
        ap.error('--duration must be at least 150 s (convergence, fault and outage)')
    os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
    from gnss_ins_fusion.drivers.bag_eval import evaluate_bags
    from gnss_ins_fusion.analysis import metrics_table
    out = pathlib.Path(a.out)
    sim_bag, fusion_bag = out / 'sim_bag', out / 'fusion_bag'
    for p in (sim_bag, fusion_bag):
        if p.exists():
            shutil.rmtree(p)
    out.mkdir(parents=True, exist_ok=True)
    t0 = time.perf_counter()
    try:
        outage, fault, counts = simulate(sim_bag, a.duration, a.imu_rate, a.seed)
    except KeyboardInterrupt:
        print('gnss_ins_fusion demo: interrupted while simulating; nothing kept',
              file=sys.stderr)
        shutil.rmtree(sim_bag, ignore_errors=True)
        return 130
    print(f'gnss_ins_fusion demo: simulated a {a.duration:.0f} s car drive, industrial IMU at '
          f'{a.imu_rate:.0f} Hz, 1 Hz GNSS (1.5 m); GNSS outage {outage[0]:.0f}-{outage[1]:.0f}'
          f' s, GNSS fault (40 m step) {fault[0]:.0f}-{fault[1]:.0f} s; seed {a.seed}')
    print(f'wrote {sim_bag} {counts}')
    try:
        run = run_node(sim_bag, fusion_bag, CAR_PARAMS)
    except KeyboardInterrupt:          # Ctrl-C or SIGTERM (`run_node`): one line, the bag kept
        print(f'gnss_ins_fusion demo: interrupted; {fusion_bag} holds the outputs recorded so '
              'far (a readable bag), nothing evaluated', file=sys.stderr)
        return 130
    n_pub, n_got = run['published'].get(INPUTS[0], 0), run['received_by_node'].get('imu', 0)
    print(f'fusion_node over DDS: {n_pub} IMU messages published, {n_got} received '
          f'({n_pub - n_got} lost), {run["elapsed_s"]:.1f} s')
    print(f'engine counters: {run["counters"]}')
    if run['rejected_inputs']:
        print(f'rejected inputs: {run["rejected_inputs"]}')
    print(f'recorded {fusion_bag} {run["recorded"]}')
    ev = evaluate_bags(fusion_bag, sim_bag)
    print('--- accuracy against the truth, all epochs (the GNSS outage included)')
    print(metrics_table.format_table(ev.metrics))
    print('--- outside the GNSS outage (and the 30 s after it)')
    print(metrics_table.format_table(ev.metrics_outside_outages))
    doc = {'all': ev.metrics.to_dict(), 'outside_outage': ev.metrics_outside_outages.to_dict(),
           'outages': ev.outages, 'fault': fault, 'node': run}
    (out / 'metrics.json').write_text(json.dumps(doc, indent=2, default=str))
    png = _plot(ev, fault, out / 'trajectory.png')
    print(f'wrote {out / "metrics.json"}'
          + (f' and {png}' if png else ' (no matplotlib: no plot)'))
    print(f'demo finished in {time.perf_counter() - t0:.0f} s')
    return 0 if n_got == n_pub else 1


def _plot(ev, fault, path):
    import importlib.util
    if importlib.util.find_spec('matplotlib') is None:      # tooling only: optional
        return None
    from gnss_ins_fusion.apps.plots import plot_run
    offset = float(ev.truth.t[0])          # sim time 0 is the first truth stamp
    return plot_run(path, ev.estimate.trajectory, truth=ev.truth, fixes=ev.fixes,
                    P=ev.estimate.P, outages=ev.outages,
                    faults=((fault[0] + offset, fault[1] + offset),),
                    title='demo (fusion_node over DDS)')


if __name__ == '__main__':
    sys.exit(main())
