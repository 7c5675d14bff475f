"""
Offline replay: a ROS 1 or ROS 2 bag through the engine, into a ROS 2 bag and metrics.

    gnss-ins-fusion replay IN_BAG --out OUT_BAG [--config YAML] [--json M.json] [--plot P.png]

Its parameters are the registry's keys for ``replay`` (`gnss_ins_fusion.core.params`): the
engine's, and the inputs, topics and outputs it shares with the fusion node (IMU mount,
default fix sigma, navigation file, topic names, frames, output rates, datum), so that the
node's YAML file gives the same solution offline.

Messages are taken in the bag's recording order (arrival order, so latency is replayed as it
happened), converted by the `gnss_ins_fusion.msgs` modules, and fed to the same `InsEngine` the
node uses.  Written: nav_msgs/Odometry (pose ENU about the datum, twist in the body frame,
full covariances), the fused position as NavSatFix, and diagnostic_msgs/DiagnosticArray at
``output.diagnostics_rate``, in every state of the engine (`replay_report.RunLog`).

The topics read are the configured ones, or, for a topic left at its default that the bag
does not have, the only topic of its type (`bag_topics`); each is said (``topic_lines``).  A
configured topic missing from the bag, or several candidates, is a ValueError (the CLI's exit
code 2).  When the bag holds ground truth (``topics.truth_fix``, a NavSatFix, alone or with
``topics.truth_odometry``, as the simulator writes them; or topics named like
``replay.truth_match``), the accuracy is evaluated against it: the full metrics with an
Odometry truth (from ``eval_start`` on), the horizontal and vertical position errors with
any (every 0.1 s from the start of navigation: the start-up counts).  A run that never
navigated says why (``never_navigated``; the CLI's exit code 3).
"""

import collections
import contextlib
import dataclasses
import math
import pathlib
import sys
import time

from gnss_ins_fusion.analysis import evaluation
from gnss_ins_fusion.core.config import engine_config
from gnss_ins_fusion.core.engine.clock_watch import CLOCK_JUMP, ClockWatch
from gnss_ins_fusion.core.engine.ins_engine import InsEngine
from gnss_ins_fusion.core.filter.bounded_record import BoundedRecord
from gnss_ins_fusion.core.gnss.ephemeris import load_navigation
from gnss_ins_fusion.core.param_spec import REPLAY
from gnss_ins_fusion.core.params import validate
from gnss_ins_fusion.drivers import (bag_input, bag_output, bag_topics, interrupts,
                                     replay_output, replay_report)
from gnss_ins_fusion.drivers.bag_eval import detect_outages, position_accuracy
from gnss_ins_fusion.drivers.replay_report import summary
from gnss_ins_fusion.msgs import imu_in
from gnss_ins_fusion.msgs.health import imu_clock_jump
from gnss_ins_fusion.msgs.input_guard import InputGuard
from gnss_ins_fusion.msgs.output_schedule import (FIX as FIX_OUT, ODOMETRY, OutputSchedule,
                                                  SAMPLE)
import numpy as np
from rosbags.typesys import get_typestore, Stores

_SAMPLE_INTERVAL = 0.1  # [s] the solution record and the distance travelled
_RECORD_ROWS = 8192     # solution rows kept for the report (BoundedRecord): 6 MB

__all__ = ['replay', 'replay_topics', 'ReplayResult', 'ReplayTopics', 'summary']


@dataclasses.dataclass
class ReplayTopics:
    """Input and output topic names of a bag (None: not used); build with `replay_topics`."""

    imu: str
    fix: str
    vel: str
    obs: str
    wheel_odom: str
    truth_fix: str
    truth_odom: str
    out_odom: str
    out_fix: str
    out_diag: str


def replay_topics(params=None):
    """
    Build the `ReplayTopics` of the ``topics.*`` and ``input.use_*`` parameters (checked).

    The outputs are the fusion node's topics (``gnss_ins/odometry``, ``gnss_ins/fix``,
    ``/diagnostics``) in the root namespace.
    """
    p, _ = validate(params or {}, REPLAY)
    topic = bag_topics.bag_topic
    return ReplayTopics(
        imu=topic(p['topics.imu']), fix=topic(p['topics.fix']),
        vel=topic(p['topics.vel']) if p['input.use_gnss_velocity'] else None,
        obs=topic(p['topics.observations']),
        wheel_odom=topic(p['topics.wheel_odom']) if p['input.use_wheel_odom'] else None,
        truth_fix=topic(p['topics.truth_fix']), truth_odom=topic(p['topics.truth_odometry']),
        out_odom='/gnss_ins/odometry', out_fix='/gnss_ins/fix', out_diag='/diagnostics')


@dataclasses.dataclass
class ReplayResult:
    """What a replay did: counters, the sampled solution, metrics (None without truth)."""

    counters: dict
    rejected_inputs: dict
    solution: dict
    metrics: object
    messages_read: int
    messages_written: dict
    elapsed_s: float
    imu_samples_per_second: float
    datum: tuple
    fixes: tuple = None          # (lat, lon, h) arrays of the fixes used [rad, rad, m]
    truth: object = None         # evaluation.Trajectory of the bag's ground truth, if any
    outages: tuple = ()          # GNSS outage windows detected in the fixes [s]
    distance_m: float = 0.0      # horizontal distance travelled, from 0.1 s outputs
    largest_step_m: float = None  # the largest horizontal step between 0.1 s outputs
    topics_used: dict = dataclasses.field(default_factory=dict)   # role: topic read
    topic_lines: list = dataclasses.field(default_factory=list)   # one line per role: why
    inputs: dict = dataclasses.field(default_factory=dict)        # messages read per topic
    time_navigating_s: float = 0.0
    time_aligning_s: float = 0.0  # not navigating: waiting or aligning [s of IMU time]
    time_heading_free_s: float = 0.0  # of time_aligning_s: heading-free output written [s]
    aligning_periods: int = 0     # stretches of not navigating (the first one included)
    received_while_aligning: dict = dataclasses.field(default_factory=dict)  # kind: n
    final_health: tuple = ('ERROR', 'not run')  # the /diagnostics level name and message
    never_navigated: str = None  # why there is no solution (None: it navigated)
    output_ended: str = ''       # why the output ended before the input ('' it did not)
    position_accuracy: dict = None  # `bag_eval.position_accuracy` + 'truth' (with truth)
    calibration: dict = None     # the engine's mounting and time-offset reports


@dataclasses.dataclass(slots=True)
class _Loop:
    """Where the replay's loop is: its looks at the engine, the datum, the IMU's log times."""

    tick_t: float           # [s] IMU time of the last look at the engine (`RunLog.tick`)
    next_tick: float        # [s] IMU time of the next look
    datum: tuple            # the output's (lat, lon, h) [rad, rad, m]; None: the first output's
    imu_read: float = None  # [s] bag log time of the last IMU sample read
    imu_used: float = None  # [s] bag log time of the last IMU sample the engine took


def replay(in_bag, out_bag=None, params=None, eval_start=60.0, progress=False, helper=None,
           nav_files=(), overwrite=False, report=None):
    """
    Replay ``in_bag`` through the engine (see the module docstring).

    Parameters
    ----------
    in_bag : path
        The input bag.
    out_bag : path, optional
        The new bag the outputs are written to (it must not exist, unless ``overwrite``),
        under a temporary name until it is finished (`replay_output`); None: no output bag.
    params : dict
        Parameters (dotted keys): the registry's keys for ``replay``, checked (a bad value
        is a ValueError naming key, unit and range); keys of other programs are checked and
        ignored.
    eval_start : float
        Seconds after navigation starts before errors count.
    progress : bool
        Print the progress to stderr, every tenth of the bag read.
    helper : bool or None
        Read and decode the bag in a helper process (`bag_input`); None: when there is a
        second core.
    nav_files : sequence of paths
        RINEX navigation files besides ``input.nav_file``, for ``gnss.mode`` tight when the
        observation tables carry no satellite states.
    overwrite : bool
        Replace an existing bag at ``out_bag`` (once the new one is finished); a bag that a
        replay marked incomplete is replaced without it (`replay_output`).
    report : callable, optional
        Called with the `ReplayResult` before the output bag takes its name (the metrics
        files): an error in it fails the replay, whose new bag is then removed.

    SIGINT or SIGTERM stop it between two batches of input: the output bag is finished as
    at the input's end, marked incomplete (none is kept when nothing was written), and
    `interrupts.Interrupted` is raised (`interrupts.StopSignals`).

    """
    p, _ = validate(params or {}, REPLAY)
    if not pathlib.Path(in_bag).exists():
        raise FileNotFoundError(f'no such bag: {in_bag}')
    # checked now (the input bag is never the output)
    temp = replay_output.TempOutput(out_bag, overwrite, in_bag) if out_bag else None
    try:
        with interrupts.StopSignals() as stop:
            res = _replay(in_bag, temp and temp.path, p, eval_start, progress, helper,
                          nav_files, stop)
        if report is not None:
            report(res)
    except interrupts.Interrupted as exc:
        # the bag so far, marked incomplete, or none; in the interruption's line
        told = temp.finish_interrupted(exc.written) if temp is not None else ''
        raise interrupts.Interrupted(exc.signum, exc.done, told) from None
    except BaseException:
        if temp is not None:
            temp.discard()
        raise
    if temp is not None:
        temp.commit()
    return res


def _replay(in_bag, out_bag, p, eval_start, progress, helper, nav_files, stop):
    """Replay into ``out_bag`` (a new path) with the checked parameters ``p``."""
    cfg = engine_config(p)
    choice = bag_topics.choose_bag_topics(in_bag, p)
    topics = dataclasses.replace(replay_topics(p), **choice.topics)
    for line in choice.warnings:
        print(f'warning: {line}', file=sys.stderr)
    if progress:
        for line in choice.lines:
            print(f'  replay: topic {line}', file=sys.stderr, flush=True)
    mat_flu_imu = imu_in.imu_mount(p['input.imu_mount_rpy_deg'])
    default_fix_sigma = tuple(p['input.default_fix_sigma_m'])
    nav_files = [f for f in (p['input.nav_file'], *nav_files) if f]
    fixed_datum = p['output.datum_lat_lon_h']
    engine = InsEngine(cfg)
    rejected = collections.Counter()
    inputs = {}
    # the solution for the accuracy report and the plot: every 0.1 s, in bounded memory
    sol = BoundedRecord({'lat': (), 'lon': (), 'h': (), 'vel_ned': (3,), 'quat_nb': (4,),
                         'P': (9, 9)}, capacity=_RECORD_ROWS, interval=0.1)
    track = replay_report.Track()   # distance and the largest step, every 0.1 s
    tr = tr_pos = None              # the bag's ground truth (full, positions), last event
    while_aligning = collections.Counter()   # GNSS (and other) measurements before a start
    fix_times = []
    fix_pos = ([], [], [])
    datum = None if fixed_datum is None else (
        math.radians(fixed_datum[0]), math.radians(fixed_datum[1]), fixed_datum[2])
    last_fix = None
    use_helper = bag_input.helper_useful() if helper is None else helper
    nav = load_navigation(*nav_files) if nav_files else (None, None)
    max_ahead = p['input.max_stamp_ahead']
    read_args = (in_bag, topics, cfg, mat_flu_imu, default_fix_sigma, nav, True, max_ahead)
    output = ((out_bag, topics, p['output.frame_id'], p['output.child_frame_id']) if out_bag
              else None)
    # the helper reads and decodes the bag, and writes the output bag (`bag_input`)
    reader = bag_input.HelperReader(read_args, {}, output) if use_helper else None
    writer = (bag_output.BagOutput(*output, sink=reader if reader is not None else None)
              if out_bag else None)
    ts = get_typestore(Stores.ROS2_JAZZY) if out_bag else None
    n_read, total, stopped = 0, 1, False
    t_wall = time.perf_counter()
    # odometry and diagnostics only into an output bag; the solution sample always
    interval = OutputSchedule.from_rate
    schedule = OutputSchedule(
        interval(p['output.publish_rate']) if writer is not None else None,
        interval(p['output.fix_rate']), _SAMPLE_INTERVAL)
    # the state every 0.1 s, and /diagnostics in every state (`replay_report`)
    run = replay_report.RunLog(1.0 / p['output.diagnostics_rate'], None if writer is None else
                               lambda t, *status: writer.diagnostics(
                                   t, replay_report.diagnostics_cdr(ts, t, *status)),
                               p['input.gnss_timeout'])
    tick = run.tick
    # bound once: called at every IMU sample
    add_imu, covariance, output_row = engine.add_imu, engine.covariance, engine.output_row
    after_sample = schedule.after_sample
    write_odometry = writer.odometry if writer is not None else None
    cov_interval = cfg.cov_interval
    next_progress = 0.1
    written = {}
    source = reader.events() if reader is not None else bag_input.read_events(*read_args)
    IMU, FIX, MEAS = bag_input.IMU, bag_input.FIX, bag_input.MEAS
    done = False
    state = _Loop(math.inf, -math.inf, datum)

    def use_imu(t, w, f, received=None):
        """One IMU sample (its stamp re-aligned by ``clock``): the engine, then the outputs."""
        why = imu_guard.ahead(t, received)      # ahead of the bag's log time, re-aligned
        if why:
            rejected[f'{topics.imu}: {why}'] += 1
            return
        if not add_imu(t, w, f):
            rejected[f'{topics.imu}: rejected by the engine'] += 1
            return
        state.imu_used = received
        if t >= state.next_tick or t < state.tick_t:    # every 0.1 s, or the clock went back
            state.tick_t, state.next_tick = t, tick(engine, t, last_fix, inputs)
        due = after_sample(engine, t)
        if not due:
            return
        _, pva, w_comp = output_row()    # PVA: lat, lon, h, v_ned, q_nb
        if writer is not None and writer.idx is None:
            state.datum = pva[0:3] if state.datum is None else state.datum
            writer.idx, writer.datum = engine.idx, state.datum
        elif state.datum is None:
            state.datum = pva[0:3]
        if due & ODOMETRY:
            P = covariance(cov_interval, copy=False)
            write_odometry(t, pva, w_comp, P)
            if due & FIX_OUT:
                pos = engine.idx.POS
                writer.navsatfix(t, pva[0], pva[1], pva[2], P[pos, pos])
        if due & SAMPLE:
            track.add(t, pva[0], pva[1], pva[2])
            if sol.due(t):
                P = covariance(cov_interval, copy=False)
                sol.add(t, lat=pva[0], lon=pva[1], h=pva[2], vel_ned=pva[3:6],
                        quat_nb=pva[6:10], P=P[:9, :9])

    # the IMU stamps against the bag's log time: a jump of the IMU clock alone is re-aligned,
    # then tested for a lead as the other inputs' stamps are (`bag_input`)
    imu_guard = InputGuard(max_ahead=max_ahead)
    clock = ClockWatch(use_imu, lambda jump: imu_clock_jump(engine, jump),
                       min(cfg.time_jump_reset, CLOCK_JUMP))
    add_sample = clock.add
    try:
        for n_read, total, events in source:
            if stop.signum is not None:     # SIGINT, SIGTERM: end as at the input's end
                stopped = True
                break
            if progress and n_read >= next_progress * total:
                next_progress = math.floor(10 * n_read / total) / 10 + 0.1
                print(f'  replay: {100 * n_read // total:3d}% ({n_read}/{total} messages)',
                      file=sys.stderr, flush=True)
            for ev in events:
                kind = ev[0]
                if kind == IMU:
                    state.imu_read = ev[4]
                    add_sample(ev[1], ev[2], ev[3], ev[4], ev[4])
                elif kind == FIX:
                    m = ev[1]
                    clock.gnss(m.time)              # the judge of an IMU clock jump
                    fix_times.append(m.time)
                    lla = m.fix_lla()                   # raw epochs have no position
                    if lla is not None:
                        for lst, v in zip(fix_pos, lla):
                            lst.append(v)
                    last_fix = m.time
                    if engine.kf is None:
                        while_aligning[m.kind] += 1
                    engine.add_measurement(m)
                elif kind == MEAS:
                    if engine.kf is None:
                        while_aligning[ev[1].kind] += 1
                    engine.add_measurement(ev[1])
                elif kind == bag_input.REJECT:
                    rejected[ev[1]] += 1
                elif kind == bag_input.INPUTS:
                    inputs = ev[1]
                elif kind == bag_input.TRUTH:
                    tr, tr_pos = ev[1], ev[2]
        clock.flush()
        datum = state.datum
        if run.last_t is not None and engine.time is not None and engine.time > run.last_t:
            run.tick(engine, engine.time, last_fix, inputs)    # the last stretch
        if writer is not None:
            written = writer.close(replay_output.marks(n_read, total, complete=not stopped))
        done = True
    finally:
        if not done and writer is not None:
            with contextlib.suppress(Exception):     # a failed replay: the bag is removed
                writer.abort()
        if reader is not None:
            reader.stop()
    if stopped:
        raise interrupts.Interrupted(stop.signum, n_read / total,
                                     written=written if writer is not None else None)
    elapsed = time.perf_counter() - t_wall
    solution = sol.arrays()
    outages = detect_outages(fix_times)
    metrics = None
    if tr is not None and len(solution['t']):
        est = evaluation.Trajectory(t=solution['t'], lat=solution['lat'], lon=solution['lon'],
                                    h=solution['h'], vel_ned=solution['vel_ned'],
                                    quat_nb=solution['quat_nb'])
        metrics = evaluation.evaluate(est, tr, P=solution['P'], outages=outages,
                                      t_start=float(solution['t'][0]) + eval_start)
    accuracy = None
    if tr_pos is not None:
        accuracy = {'truth': topics.truth_fix + (' (position only)' if tr is None else ''),
                    **position_accuracy(solution['t'], solution['lat'], solution['lon'],
                                        solution['h'], tr_pos)}
    navigated = len(solution['t']) > 0
    # the IMU samples at the end unused: the output ended before the input (`imu_unused`)
    unused = replay_report.imu_unused(state.imu_read, state.imu_used, cfg.max_imu_gap,
                                      rejected, topics.imu)
    return ReplayResult(
        counters=dict(engine.counters), rejected_inputs=dict(rejected), solution=solution,
        metrics=metrics, messages_read=n_read,
        messages_written=written, elapsed_s=elapsed,
        imu_samples_per_second=(inputs.get(topics.imu, 0) / elapsed if elapsed > 0
                                else float('nan')),
        datum=datum, fixes=tuple(np.array(v) for v in fix_pos), truth=tr, outages=outages,
        distance_m=track.distance, largest_step_m=track.largest,
        topics_used={k: v for k, v in choice.topics.items() if v}, topic_lines=choice.lines,
        inputs=dict(inputs), time_navigating_s=run.navigating_s,
        time_aligning_s=run.aligning_s, time_heading_free_s=run.heading_free_s,
        aligning_periods=run.alignments,
        received_while_aligning=dict(while_aligning),
        final_health=replay_report.final_status(engine, last_fix, inputs,
                                                p['input.gnss_timeout'], unused=unused),
        output_ended=unused,
        never_navigated=None if navigated else replay_report.never_navigated(
            engine, topics, while_aligning, rejected),
        position_accuracy=accuracy,
        calibration={'mounting': engine.mounting.summary(),
                     'time_offset': engine.time_offset.summary(),
                     'odom_scale': engine.odo_scale.summary()})
