"""
GNSS glitches through the product (issue 15, done-mean 2): replay and a plain fusion_node.

    python bench/glitch_product.py [--seed 0] [--scenario NAME ...] [--path replay|node ...]
                                   [--full] [--json PATH]

The scenarios `parked_glitches` and `drive_glitches` (`sim.scenario_set`: a 707 m spike, a
30 m spike after a 1 s IMU dropout, a 50 m step for 10 s, 15 s of (0, 0, 0) fixes with
status FIX) are written as bags logged at their arrival times (`drivers.scenario_bag`), in
the two slices of `SLICES` (or whole with ``--full``), and run

* through replay: ``gnss-ins-fusion replay BAG --out OUT --config YAML`` (the CLI, in this
  process), the YAML setting only ``imu.grade`` and ``gnss.lever_arm``;
* through a plain fusion_node over DDS (``test/dds/glitch_check.py`` in a private network
  namespace, ``unshare -n``): `play` publishes the bag with /clock, the node runs on sim
  time with only those two parameters, its odometry, fused fix and /diagnostics recorded.

The output's odometry and /diagnostics are checked by `scenario_bag.glitch_figures`: the
largest horizontal error of every output against the truth, per glitch window (and the 5 s
after it) the largest error, the longest output gap and whether /diagnostics was WARN or
ERROR (allowing a detection delay of `scenario_bag.DETECTION_DELAY` = 2 s).
"""

import argparse
import contextlib
import functools
import io
import json
import os
import pathlib
import random
import subprocess
import sys
import tempfile

from _common import ROOT, write
from gnss_ins_fusion.apps import cli
from gnss_ins_fusion.drivers import scenario_bag
from gnss_ins_fusion.sim import scenario_set
import yaml

SCENARIOS = ('parked_glitches', 'drive_glitches')
# true-time slices [s] holding the glitches: 20 s before the first, 15 s before the step
SLICES = ((20.0, 90.0), (95.0, 160.0))
NODE_CHECK = ROOT / 'test' / 'dds' / 'glitch_check.py'
TRUTH_RATE = 10.0       # [Hz] of the truth in the bags


def engine_params(sc):
    """Return the only configuration given: the IMU grade and the lever arm."""
    return {'imu.grade': sc.grade, 'gnss.lever_arm': [float(x) for x in sc.lever_arm]}


def write_bag(sc, path, window=None):
    """Write ``sc`` (or its ``window`` slice) to a bag at ``path``; the glitch windows."""
    scenario_bag.write_scenario_bag(path, sc, window, odom_rate=TRUTH_RATE)
    return scenario_bag.bag_glitch_windows(sc, window)


def via_replay(bag, sc, windows, workdir):
    """Replay ``bag`` through the CLI; returns (figures, {'code': exit code, 'lines'})."""
    workdir = pathlib.Path(workdir)
    config = workdir / 'params.yaml'
    nested = {}
    for key, value in engine_params(sc).items():
        group, name = key.split('.')
        nested.setdefault(group, {})[name] = value
    config.write_text(yaml.safe_dump({'/**': {'ros__parameters': nested}}))
    out = workdir / 'replay_out'
    said = io.StringIO()
    with contextlib.redirect_stdout(said):
        code = cli.main(['replay', str(bag), '--out', str(out), '--config', str(config),
                         '--quiet'])
    got = (scenario_bag.read_outputs(out) if out.exists()
           else scenario_bag.outputs([], [], []))
    return (scenario_bag.glitch_figures(got, scenario_bag.read_truth(bag), windows),
            {'code': code, 'lines': said.getvalue().splitlines()})


@functools.lru_cache(maxsize=None)
def netns_available():
    """Whether ``unshare -n`` gives this user a private network namespace."""
    try:
        return subprocess.run(['unshare', '-n', 'true'], capture_output=True).returncode == 0
    except OSError:
        return False


def via_node(bag, sc, windows, workdir, timeout=120.0):
    """
    Play ``bag`` into a fusion_node over DDS in a private network namespace.

    Returns (figures, the check script's RESULT dict).
    """
    got_json = pathlib.Path(workdir) / 'node_out.json'
    params = []
    for key, value in engine_params(sc).items():
        params += ['-p', f'{key}:={json.dumps(value)}']
    env = dict(os.environ, ROS_DOMAIN_ID=str(random.randint(1, 200)),
               ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST',
               PYTHONPATH=os.pathsep.join([str(ROOT), os.environ.get('PYTHONPATH', '')]))
    cmd = 'ip link set lo up && exec "$0" "$@"'
    proc = subprocess.run(['unshare', '-n', 'bash', '-c', cmd, sys.executable, str(NODE_CHECK),
                           str(bag), str(got_json), *params], capture_output=True, text=True,
                          timeout=timeout, env=env)
    lines = [ln for ln in proc.stdout.splitlines() if ln.startswith('RESULT ')]
    if proc.returncode or not lines:
        raise RuntimeError(f'glitch_check failed ({proc.returncode}):\n{proc.stdout}\n'
                           f'{proc.stderr[-3000:]}')
    got = json.loads(got_json.read_text())
    out = scenario_bag.outputs(got['odom'], got['fix'], got['diag'])
    return (scenario_bag.glitch_figures(out, scenario_bag.read_truth(bag), windows),
            json.loads(lines[-1][7:]))


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[1])
    ap.add_argument('--seed', type=int, default=0)
    ap.add_argument('--scenario', action='append', choices=SCENARIOS)
    ap.add_argument('--path', action='append', choices=('replay', 'node'))
    ap.add_argument('--full', action='store_true', help='the whole scenarios, not the slices')
    ap.add_argument('--json', default=None, help='also write the results here')
    a = ap.parse_args()
    paths = a.path or (['replay', 'node'] if netns_available() else ['replay'])
    rows = []
    for name in a.scenario or SCENARIOS:
        sc = scenario_set.build(name, a.seed)
        for window in [None] if a.full else SLICES:
            with tempfile.TemporaryDirectory() as tmp:
                bag = pathlib.Path(tmp) / 'in'
                windows = write_bag(sc, bag, window)
                for path in paths:
                    work = pathlib.Path(tmp) / path
                    work.mkdir()
                    fig, extra = (via_replay if path == 'replay' else via_node)(
                        bag, sc, windows, work)
                    print(f'{name} seed {a.seed} slice {window} via {path}:')
                    print('\n'.join(scenario_bag.figure_lines(fig)), flush=True)
                    rows.append({'scenario': name, 'seed': a.seed, 'window': window,
                                 'path': path, 'figures': fig, 'extra': extra})
    out = write('glitch_product', rows)
    if a.json:
        pathlib.Path(a.json).write_text(json.dumps(rows, indent=2, default=float))
    print(f'wrote {out}')
    return 0 if all(r['figures']['ok'] for r in rows) else 1


if __name__ == '__main__':
    sys.exit(main())
