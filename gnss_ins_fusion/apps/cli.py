"""
`gnss-ins-fusion`: the command-line entry point.

Subcommands: replay, play, simulate, evaluate, demo, convert, stack, monitor, allan.

    gnss-ins-fusion replay IN_BAG --out OUT_BAG [--config YAML] [--json M.json] [--plot P.png]
    gnss-ins-fusion play IN_BAG [--rate 1.0] [--topics ...]
    gnss-ins-fusion simulate --out BAG [--grade industrial] [--duration 600] [--seed 0]
    gnss-ins-fusion evaluate OUT_BAG --truth IN_BAG [--json M.json] [--plot P.png]
    gnss-ins-fusion demo [--out out/demo] [--duration 600] [--imu-rate 100] [--seed 0]
    gnss-ins-fusion convert rinex OBS NAV --out BAG [--topic /gnss/observations]
                            [--frame-id gnss_link] [--sat-states]
    gnss-ins-fusion convert gsdc device_gnss.csv --out BAG [--truth ground_truth.csv]
    gnss-ins-fusion stack [--params-file config/stack.yaml] [--processes 2] [--unscreened]
                          [--ros-args -p NODE:NAME:=VALUE ...]
    gnss-ins-fusion monitor IN_BAG [--config YAML] [--tight --nav NAV] [--json OUT]
    gnss-ins-fusion simulate --static --out BAG_OR_CSV [--grade G] [--duration S] [--rate HZ]
    gnss-ins-fusion allan BAG_OR_CSV [--topic /imu/data] [--out REPORT_DIR]

Errors in the input (a missing bag, a bad parameter, a configured topic the bag does not
have) print one clear line and exit 2.  A replay that never navigated (nothing written)
prints why and exits 3; one whose output ended before its input (the last IMU samples
unused) prints why and exits 4.  Ctrl-C is one line and exit code 130 (SIGTERM: 143); a
replay so stopped first finishes its output bag (`drivers.interrupts`, `replay_output`).
"""

import argparse
import json
import math
import os
import pathlib
import sys

from gnss_ins_fusion.apps.cli_params import (check_outputs as _check_outputs, load_params,
                                             params_from_args as _params,
                                             shortcut as _shortcut,
                                             tight_and_nav as _tight_and_nav)
from gnss_ins_fusion.apps.cli_replay import cmd_replay, EXIT_NEVER_NAVIGATED, EXIT_OUTPUT_ENDED
from gnss_ins_fusion.drivers.interrupts import Interrupted

# The entry point, and load_params re-exported for the callers that read a YAML as it does
# (and the replay's exit codes, `cli_replay`).
__all__ = ['EXIT_NEVER_NAVIGATED', 'EXIT_OUTPUT_ENDED', 'load_params', 'main']


def cmd_simulate(a):
    from gnss_ins_fusion.core.nav.imu_grades import preset
    from gnss_ins_fusion.sim import GnssConfig, car_drive, simulate_gnss, simulate_imu
    from gnss_ins_fusion.sim import RawGnssConfig, simulate_raw_gnss
    from gnss_ins_fusion.drivers.sim_bag import write_bag
    if a.raw_only and not a.raw:
        raise ValueError('--raw-only needs --raw NAV_FILE')
    if a.canyon and not a.raw:
        raise ValueError('--canyon needs --raw NAV_FILE')
    if a.raw and not pathlib.Path(a.raw).is_file():
        raise FileNotFoundError(f'no such navigation file: {a.raw}')
    if a.static:
        from gnss_ins_fusion.drivers.static_bag import write_static
        n = write_static(a.out, preset(a.grade), a.duration, a.rate, seed=a.seed,
                         bias_model=a.bias_model or 'flicker', storage=a.storage)
        print(f'wrote {a.out}: {n} static {a.grade} IMU samples at {a.rate:g} Hz '
              f'({a.bias_model or "flicker"} bias)')
        return 0
    truth = car_drive(duration=a.duration, rate=a.rate)
    imu = simulate_imu(truth, preset(a.grade), seed=a.seed,
                       bias_model=a.bias_model or 'gauss_markov')
    gnss = raw = None
    if not a.raw_only:
        outages = tuple(tuple(map(float, o.split(':'))) for o in a.outage)
        gnss = simulate_gnss(truth, GnssConfig(rate=a.gnss_rate, sigma_h=a.sigma_h,
                                               outages=outages), seed=a.seed + 1000)
    if a.raw:
        if any(n < 0 or n != int(n) for _, _, n in a.canyon):
            raise ValueError('--canyon T0 T1 N: N must be a whole number of satellites >= 0')
        windows = tuple((t0, t1, int(n)) for t0, t1, n in a.canyon)
        raw = simulate_raw_gnss(truth, RawGnssConfig(nav_file=a.raw, rate=a.gnss_rate,
                                                     windows=windows), seed=a.seed + 2000)
    counts = write_bag(a.out, truth, imu, gnss, storage=a.storage, raw=raw)
    print(f'wrote {a.out}: {counts}')
    if raw is not None:
        nv = raw.n_visible
        print(f'raw observations: {len(raw)} epochs, {nv.min() if len(nv) else 0}-'
              f'{nv.max() if len(nv) else 0} satellites per epoch ({a.raw})')
    return 0


def cmd_allan(a):
    from gnss_ins_fusion.apps import allan_report, allan_tool
    from gnss_ins_fusion.drivers.allan_input import InputError
    try:
        rep = allan_tool.analyse(a.recording, a.topic, window=a.window,
                                 min_stretch=a.min_stretch,
                                 gyro_mean_tol=math.radians(a.gyro_mean_tol),
                                 accel_step_tol=a.accel_step_tol, std_factor=a.std_factor)
    except InputError as e:
        print(f'error: {e}', file=sys.stderr)
        return 2
    command = 'gnss-ins-fusion allan ' + ' '.join(sys.argv[2:])
    print(allan_report.table(rep), end='')
    print()
    print(allan_report.yaml_snippet(rep, command), end='')
    for w in rep.warnings:
        print(f'warning: {w}', file=sys.stderr)
    if a.out:
        written = allan_report.write_all(a.out, rep, command)
        print(f'wrote {", ".join(written)} to {a.out}')
        if not any(w.endswith('.png') for w in written):
            print('warning: no plots: matplotlib is not installed', file=sys.stderr)
    return 0


def cmd_evaluate(a):
    from gnss_ins_fusion.drivers.bag_eval import evaluate_bags
    from gnss_ins_fusion.analysis import evaluation, metrics_table
    _check_outputs(a)
    ev = evaluate_bags(a.out_bag, a.truth, fix_topic=a.fix_topic, eval_start=a.eval_start)
    print(f'{len(ev.estimate.trajectory.t)} fused epochs; GNSS outages {list(ev.outages)}')
    print('--- all epochs')
    print(metrics_table.format_table(ev.metrics))
    print('--- outside the GNSS outages')
    print(metrics_table.format_table(ev.metrics_outside_outages))
    if a.json:
        doc = {'all': ev.metrics.to_dict(), 'outside_outages': ev.metrics_outside_outages
               .to_dict(), 'outages': ev.outages}
        pathlib.Path(a.json).write_text(json.dumps(doc, indent=2, default=evaluation.json_value))
        print(f'wrote {a.json}')
    if a.plot:
        from gnss_ins_fusion.apps.plots import plot_run
        plot_run(a.plot, ev.estimate.trajectory, truth=ev.truth, fixes=ev.fixes,
                 P=ev.estimate.P, outages=ev.outages, title='evaluate')
        print(f'wrote {a.plot}')
    return 0


def cmd_play(a):
    from gnss_ins_fusion.ros.play import play_command
    try:
        counts = play_command(a.in_bag, rate=a.rate, topics=a.topics or None)
    except KeyboardInterrupt:
        return 0
    print(f'published {counts}')
    return 0


def cmd_convert(a):
    from gnss_ins_fusion.drivers import convert
    if a.source == 'rinex':
        s = convert.convert_rinex(a.obs, a.nav, a.out, topic=a.topic, frame_id=a.frame_id,
                                  sat_states=a.sat_states)
    else:
        s = convert.convert_gsdc(a.device_gnss, a.out, truth=a.truth, topic=a.topic,
                                 frame_id=a.frame_id)
    print(s.line())
    return 0


def config_file(name, module=__file__):
    """
    Return a file of config/: the source tree's, else the installed share/gnss_ins_fusion/.

    Installed means the prefix this module is installed under (a colcon install space,
    ``install/gnss_ins_fusion/lib/python3.X/site-packages/...``, or a venv), then the
    packages of the ament index (AMENT_PREFIX_PATH, as a sourced workspace sets it), then
    sys.prefix; the first that has the file (else the first installed place, for the
    error message).
    """
    module = pathlib.Path(module).resolve()
    places = [module.parents[2] / 'config']             # a source tree (or pip -e)
    share = pathlib.Path('share') / 'gnss_ins_fusion' / 'config'
    if module.parents[4].name == 'lib':                 # PREFIX/lib/python3.X/site-packages
        places.append(module.parents[5] / share)
    for prefix in os.environ.get('AMENT_PREFIX_PATH', '').split(os.pathsep):
        if prefix and (pathlib.Path(prefix) / 'share' / 'ament_index' / 'resource_index'
                       / 'packages' / 'gnss_ins_fusion').exists():
            places.append(pathlib.Path(prefix) / share)
    places.append(pathlib.Path(sys.prefix) / share)
    for place in places:
        if (place / name).exists():
            return place / name
    return places[1] / name


def cmd_monitor(a):
    from gnss_ins_fusion.analysis import evaluation
    from gnss_ins_fusion.drivers.monitor_bag import monitor_bag
    _check_outputs(a)
    res = monitor_bag(a.in_bag, _params(a, ('fusion_node', 'integrity_monitor')),
                      nav_files=(a.nav or [])[1:])
    print('\n'.join(res.lines()))
    if a.json:
        pathlib.Path(a.json).write_text(json.dumps(res.as_dict(), indent=2,
                                                   default=evaluation.json_value))
        print(f'wrote {a.json}')
    return 0


def cmd_stack(a):
    from gnss_ins_fusion.ros import stack
    run = stack.run_two_processes if a.processes == 2 else stack.run_one_process
    return run(a.params_file, screened=not a.unscreened, ros_args=a.ros_args)


def main(argv=None):
    ap = argparse.ArgumentParser(prog='gnss-ins-fusion', description=__doc__.splitlines()[0])
    sub = ap.add_subparsers(dest='cmd', required=True)
    r = sub.add_parser('replay', help='replay a ROS 1/2 bag through the engine')
    r.add_argument('in_bag')
    r.add_argument('--out', help='output ROS 2 bag (must not exist, unless an interrupted '
                   'replay left it, marked incomplete; written as OUT.partial until '
                   'finished, also on Ctrl-C or SIGTERM)')
    r.add_argument('--overwrite', action='store_true',
                   help='replace an existing output bag (once the new one is finished)')
    r.add_argument('--config', help="parameter YAML (config/fusion.yaml format, the nodes' "
                   '--params-file: its /** and fusion_node sections)')
    r.add_argument('--json', help='write the metrics JSON here')
    r.add_argument('--plot', help='write a PNG plot here (needs matplotlib)')
    _shortcut(r, '--imu-topic', 'sensor_msgs/Imu topic', metavar='TOPIC')
    _shortcut(r, '--fix-topic', 'sensor_msgs/NavSatFix topic', metavar='TOPIC')
    _shortcut(r, '--vel-topic', 'GNSS velocity topic', metavar='TOPIC')
    _shortcut(r, '--odom-topic', 'wheel odometry (nav_msgs/Odometry) topic; also sets '
              'input.use_wheel_odom', metavar='TOPIC')
    _tight_and_nav(r)
    _shortcut(r, '--obs-topic', 'GNSS observation tables (sensor_msgs/PointCloud2)',
              metavar='TOPIC')
    _shortcut(r, '--imu-mount-rpy', 'IMU orientation in the body frame (FLU) [deg]',
              type=float, nargs=3, metavar=('R', 'P', 'Y'))
    _shortcut(r, '--output-interval', 'odometry output interval [s], 0 = every IMU sample '
              '(to output.publish_rate = 1/S)', type=float, metavar='S')
    r.add_argument('--quiet', action='store_true', help='no progress lines')
    r.add_argument('--single-process', action='store_true',
                   help='read the bag in this process (default: a helper process on a '
                   'second core, when there is one)')
    r.set_defaults(fn=cmd_replay)
    p = sub.add_parser('play', help='publish a bag onto DDS with /clock (live replay)')
    p.add_argument('in_bag')
    p.add_argument('--rate', type=float, default=1.0, help='playback speed factor')
    p.add_argument('--topics', nargs='*', help='only these topics')
    p.set_defaults(fn=cmd_play)
    s = sub.add_parser('simulate', help='write a simulated drive with ground truth as a bag')
    s.add_argument('--out', required=True)
    s.add_argument('--grade', default='industrial')
    s.add_argument('--duration', type=float, default=600.0)
    s.add_argument('--rate', type=float, default=200.0)
    s.add_argument('--gnss-rate', type=float, default=1.0)
    s.add_argument('--sigma-h', type=float, default=1.5)
    s.add_argument('--outage', action='append', default=[], metavar='T0:T1')
    s.add_argument('--seed', type=int, default=0)
    s.add_argument('--storage', choices=('sqlite3', 'mcap'), default='sqlite3')
    s.add_argument('--raw', metavar='NAV_FILE',
                   help='also simulate raw GNSS observations (pseudorange, pseudorange rate) '
                   'of the constellation in this RINEX navigation file, at --gnss-rate, on '
                   '/gnss/observations (sensor_msgs/PointCloud2)')
    s.add_argument('--raw-only', action='store_true',
                   help='with --raw: leave out /gnss/fix and /gnss/vel (a tight-only bag)')
    s.add_argument('--canyon', nargs=3, action='append', default=[], type=float,
                   metavar=('T0', 'T1', 'N'),
                   help='with --raw: keep only the N highest satellites for sim time '
                   'T0 <= t < T1 [s] (repeatable)')
    s.add_argument('--static', action='store_true',
                   help='a static IMU recording only (for `allan`), streamed; --out X.csv '
                   'writes a CSV instead of a bag')
    s.add_argument('--bias-model', choices=('gauss_markov', 'flicker'),
                   help="in-run bias: the filter's Gauss-Markov model, or flicker noise with "
                   "the datasheet's Allan floor of 0.664 x bias instability (default: "
                   'flicker with --static, gauss_markov otherwise)')
    s.set_defaults(fn=cmd_simulate)
    al = sub.add_parser('allan', help='IMU noise from a static recording: Allan deviation, '
                        'datasheet table, filter parameters')
    al.add_argument('recording', help='ROS 1 / ROS 2 bag, or CSV (header t,gx,gy,gz,ax,ay,az '
                    '[s, rad/s, m/s^2])')
    al.add_argument('--topic', help='sensor_msgs/Imu topic (default: the only one)')
    al.add_argument('--out', help='report directory: report.txt, fusion_imu.yaml, allan.csv, '
                    'allan.json, allan_gyro.png, allan_accel.png')
    al.add_argument('--window', type=float, default=1.0,
                    help='[s] motion-detection window')
    al.add_argument('--min-stretch', type=float, default=5.0,
                    help='[s] shortest static stretch analysed when the recording moves')
    al.add_argument('--gyro-mean-tol', type=float, default=0.2,
                    help='[deg/s] a window whose mean rate is further than this from the '
                    'median is turning')
    al.add_argument('--accel-step-tol', type=float, default=0.1,
                    help='[m/s^2] a change of mean acceleration between windows above this is '
                    'motion')
    al.add_argument('--std-factor', type=float, default=3.0,
                    help='[-] a window noisier than this many times the quiet level is moving')
    al.set_defaults(fn=cmd_allan)
    e = sub.add_parser('evaluate', help='accuracy of a recorded output bag against the truth')
    e.add_argument('out_bag', help='bag with /gnss_ins/fix and /gnss_ins/odometry')
    e.add_argument('--truth', required=True, help='bag with /ground_truth/* and the fixes')
    e.add_argument('--fix-topic', default='/gnss/fix', help='GNSS fixes (outage windows)')
    e.add_argument('--eval-start', type=float, default=60.0,
                   help='seconds after the first output before errors count')
    e.add_argument('--json')
    e.add_argument('--plot')
    e.set_defaults(fn=cmd_evaluate)
    c = sub.add_parser('convert', help='GNSS logs to a bag of observation tables (PointCloud2)')
    csub = c.add_subparsers(dest='source', required=True)
    cr = csub.add_parser('rinex', help='RINEX 2/3 observation + navigation files')
    cr.add_argument('obs', help='RINEX observation file')
    cr.add_argument('nav', help='RINEX navigation file (for --sat-states)')
    cr.add_argument('--sat-states', action='store_true',
                    help='fill the satellite fields from the broadcast ephemeris')
    cg = csub.add_parser('gsdc', help='Google Smartphone Decimeter Challenge device_gnss.csv')
    cg.add_argument('device_gnss')
    cg.add_argument('--truth', help='ground_truth.csv (default: the one beside the input)')
    for q in (cr, cg):
        q.add_argument('--out', required=True, help='output ROS 2 bag (must not exist)')
        q.add_argument('--topic', default='/gnss/observations')
        q.add_argument('--frame-id', default='gnss_link', help='the antenna frame')
        q.set_defaults(fn=cmd_convert)
    m = sub.add_parser('monitor', help='the integrity monitor over a bag, offline')
    m.add_argument('in_bag')
    m.add_argument('--config', help='parameter YAML (config/fusion.yaml or stack.yaml: its '
                   '/**, fusion_node and integrity_monitor sections)')
    _tight_and_nav(m)
    _shortcut(m, '--systems', 'GNSS systems in tight mode, e.g. GE')
    _shortcut(m, '--imu-topic', 'sensor_msgs/Imu topic', metavar='TOPIC')
    _shortcut(m, '--fix-topic', 'sensor_msgs/NavSatFix topic', metavar='TOPIC')
    _shortcut(m, '--obs-topic', 'GNSS observation tables', metavar='TOPIC')
    _shortcut(m, '--imu-mount-rpy', 'IMU orientation in the body frame (FLU) [deg]',
              type=float, nargs=3, metavar=('R', 'P', 'Y'))
    m.add_argument('--json', help='write the summary JSON here')
    m.set_defaults(fn=cmd_monitor)
    k = sub.add_parser('stack', help='fusion_node and integrity_monitor wired together, one '
                       'parameter file (config/stack.yaml)')
    k.add_argument('--params-file', default=str(config_file('stack.yaml')),
                   help='ROS 2 parameter file with fusion_node, integrity_monitor and /** '
                   'sections')
    k.add_argument('--processes', type=int, choices=(1, 2), default=1,
                   help='both nodes in this process (1) or one process each (2)')
    k.add_argument('--unscreened', action='store_true',
                   help='the fusion node reads the drivers directly; the monitor only reports')
    k.set_defaults(fn=cmd_stack, ros_args=[])
    k.epilog = ('--ros-args ... after the options goes to both nodes, after the file (e.g. '
                '-p fusion_node:imu.grade:=tactical)')
    sub.add_parser('demo', help='the simulated demo drive through fusion_node over DDS',
                   add_help=False)
    argv = sys.argv[1:] if argv is None else list(argv)
    ros_args = []
    if argv[:1] == ['stack'] and '--ros-args' in argv:
        # everything from --ros-args on is for the nodes (argparse would take -p for itself)
        k = argv.index('--ros-args')
        argv, ros_args = argv[:k], argv[k + 1:]
        if {'--help', '-h'} & set(ros_args):     # help, wherever it is asked for
            argv.append('--help')
    if argv[:1] == ['demo']:                 # the demo parses its own options
        from gnss_ins_fusion.apps import demo
        return demo.main(argv[1:])
    a = ap.parse_args(argv)
    if ros_args:
        a.ros_args = ros_args
    try:
        return a.fn(a)
    except (OSError, ValueError) as exc:     # a missing, existing or unwritable file, bad data
        print(f'gnss-ins-fusion {a.cmd}: error: {error_text(exc)}', file=sys.stderr)
        return 2
    except Interrupted as exc:               # the replay's output finished, then the exit
        print(f'gnss-ins-fusion {a.cmd}: {exc}', file=sys.stderr)
        return exc.exit_code
    except KeyboardInterrupt:                # Ctrl-C anywhere else: one line, no traceback
        print(f'gnss-ins-fusion {a.cmd}: interrupted by SIGINT', file=sys.stderr)
        return 130


def error_text(exc):
    """Return an error's text in plain words: no ``[Errno N]``, no quoted file name repr."""
    if isinstance(exc, OSError) and exc.strerror and exc.filename is not None:
        names = ' -> '.join(str(f) for f in (exc.filename, exc.filename2) if f is not None)
        return f'{exc.strerror}: {names}'
    return str(exc)


if __name__ == '__main__':
    sys.exit(main())
