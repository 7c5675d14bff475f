"""
The replay's first stage: a bag's messages turned into core inputs, in recording order.

`read_events` reads the bag (rosbags), decodes each message (the hot topics straight from CDR,
`gnss_ins_fusion.msgs.cdr`; the rest through rosbags) and converts it (`msgs.imu_in`,
`gnss_in`, ...) into events, yielded in batches of ``(n_read, total, [event, ...])``:

    (IMU, t, gyro_frd, accel_frd, log_t)   an IMU sample [s, rad/s, m/s^2], its log time [s]
    (FIX, GnssPosition or GnssRaw)          a GNSS fix, or a raw observation epoch
    (MEAS, Measurement)                     GNSS velocity, wheel odometry, AHRS attitude
    (REJECT, reason)                        an input that could not be used, and why
    (INPUTS, {topic: count})                ending each batch: messages read per topic
    (TRUTH, Trajectory or None, positions)  last: the bag's ground truth (``topics.truth_*``):
                                            full (with an Odometry truth), and its positions
                                            (`TruthCollector.positions`, NavSatFix alone)

Ground truth is gathered here (`bag_eval.TruthCollector`) and sent once at the end: the
filter never needs it, and a third of a simulator bag is truth messages.

`HelperReader` runs the same generator in a forked helper process, so that reading and
decoding (and the writing of the replay's output bag) overlap with the filter on a second
core.
"""

import collections
import dataclasses
import os
import queue

from gnss_ins_fusion.core.aiding.gnss_raw import GnssRaw
from gnss_ins_fusion.drivers import bag_errors, interrupts
from gnss_ins_fusion.drivers.bag_eval import messages_of, open_bag, TruthCollector
from gnss_ins_fusion.msgs import cdr
from gnss_ins_fusion.msgs import gnss_in, imu_in, obs_cloud, stamps, wheel_in
from gnss_ins_fusion.msgs.input_guard import InputGuard
import numpy as np

IMU, FIX, MEAS, REJECT, INPUTS, TRUTH = range(6)
_BATCH = 1000          # events per batch (one queue transfer in the helper)
_MIN_BATCH = 100       # ... at least, in a small bag
_QUEUE_BATCHES = 16    # batches the helper may be ahead of the filter
_POLL = 0.5            # [s] the helper's and the filter's waits look at the other's life


MAX_STAMP_AHEAD = 1.0      # [s] as input.max_stamp_ahead's default


def read_events(in_bag, topics, cfg, mat_flu_imu=None, default_fix_sigma=(5.0, 10.0),
                nav=(None, None), require_imu=True, max_stamp_ahead=MAX_STAMP_AHEAD):
    """
    Yield (n_read, total, events) batches of ``in_bag`` (see the module docstring).

    ``topics``: a `replay.ReplayTopics`; ``cfg``: the `EngineConfig` (lever arm, AHRS and
    odometry settings, ``gnss_mode``: loose reads ``topics.fix``, tight the observation
    table ``topics.obs``); ``mat_flu_imu``: IMU mounting rotation, body FLU <- IMU (None:
    aligned); ``nav``: (EphemerisStore, Klobuchar) for tables without satellite states
    (`ephemeris.load_navigation`); ``require_imu`` False reads a bag without an IMU topic.
    Headers are checked as the node checks them (`input_guard`), against the bag's log time
    with ``max_stamp_ahead`` [s].
    """
    lever = tuple(cfg.lever_arm)
    mount = None if mat_flu_imu is None else tuple(
        map(tuple, np.asarray(mat_flu_imu, dtype=float)))
    inputs = collections.Counter()
    truth = TruthCollector()
    guard = InputGuard(max_ahead=max_stamp_ahead)
    # a bag damaged while it is read (an apsw error, rosbags'): one line (`bag_errors`)
    with bag_errors.reading(in_bag), open_bag(in_bag) as reader:
        tight = cfg.gnss_mode == 'tight'
        wanted = {v for k, v in dataclasses.asdict(topics).items()
                  if v and not k.startswith('out_') and k != ('fix' if tight else 'obs')}
        conns = [c for c in reader.connections if c.topic in wanted]
        if require_imu and not any(c.topic == topics.imu for c in conns):
            raise ValueError(f'{in_bag}: no IMU topic {topics.imu!r}; topics in the bag: '
                             f'{sorted({c.topic for c in reader.connections})}')
        total = sum(c.msgcount for c in conns) or 1
        # batches of 2 % of a small bag: the progress lines (a tenth each) stay regular
        batch = min(_BATCH, max(_MIN_BATCH, total // 50))
        decoders = {}
        if reader.is2:         # ROS 2 CDR bytes of the hot topics are read directly
            decoders = {topics.imu: cdr.decode_imu, topics.truth_fix: cdr.decode_navsatfix,
                        topics.truth_odom: cdr.decode_odometry_pose_twist}
        out = []
        n_read = 0
        truth_topics = (topics.truth_fix, topics.truth_odom)
        for conn, log_ns, raw in messages_of(reader, conns):     # none for none
            n_read += 1
            topic = conn.topic
            decode = decoders.get(topic)
            fast = decode(raw) if decode is not None else None
            msg = None
            if not fast:
                try:
                    msg = reader.deserialize(raw, conn.msgtype)
                except Exception as exc:           # a corrupt message: count it, go on
                    out.append((REJECT, f'{topic}: undecodable ({type(exc).__name__})'))
                    continue
            inputs[topic] += 1
            if topic not in truth_topics:
                # malformed and zero stamps, stamps ahead of the bag's log time (the IMU's
                # lead: after the replay's IMU clock watch, `InputGuard.ahead`), a changed
                # frame_id, a repeated stamp (`once`: not the IMU's, `imu_streams` judges it)
                log_t = log_ns * 1e-9
                imu = topic == topics.imu
                received, once = (None, False) if imu else (log_t, True)
                if fast:
                    why = guard.header(topic, fast[0], fast[1], cdr.header_frame_id(raw),
                                       received, clock=log_t, once=once)
                else:
                    st = msg.header.stamp
                    why = guard.header(topic, st.sec, st.nanosec, msg.header.frame_id,
                                       received, clock=log_t, once=once)
                if why:
                    out.append((REJECT, f'{topic}: {why}'))
                    continue
            if topic == topics.imu:
                _imu_events(out, topic, fast, msg, mount, cfg, log_ns * 1e-9)
            elif topic == topics.fix:
                m, why = gnss_in.navsatfix_measurement(msg, lever, default_fix_sigma)
                if why:
                    out.append((REJECT, f'{topic}: {why}' + (' (used)' if m else '')))
                if m is not None:
                    out.append((FIX, m))
            elif topic == topics.obs:
                table, why = obs_cloud.obs_table_from_pointcloud2(msg)
                if table is None or len(table) == 0:
                    out.append((REJECT, f'{topic}: {why or "empty table (no satellite)"}'))
                else:
                    out.append((FIX, GnssRaw.from_table(
                        stamps.stamp_to_sec(msg.header.stamp), table, *nav, settings=cfg.raw,
                        lever_arm=cfg.lever_arm)))
            elif topic in (topics.vel, topics.wheel_odom):
                m, why = (gnss_in.twist_velocity(msg, lever) if topic == topics.vel
                          else wheel_in.odometry_speed(msg, cfg))
                out.append((MEAS, m) if m is not None else (REJECT, f'{topic}: {why}'))
            elif topic == topics.truth_fix:
                if fast:
                    truth.add_fix_values(fast[0] + fast[1] * 1e-9, *fast[3:])
                else:
                    truth.add_fix(msg)
            elif topic == topics.truth_odom:
                if fast:
                    truth.add_odometry_values(fast[0] + fast[1] * 1e-9, *fast[2:])
                else:
                    truth.add_odometry(msg)
            if len(out) >= batch:
                out.append((INPUTS, dict(inputs)))
                yield n_read, total, out
                out = []
        out.append((INPUTS, dict(inputs)))
        out.append((TRUTH, truth.trajectory(), truth.positions()))
        yield n_read, total, out


def _imu_events(out, topic, fast, msg, mount, cfg, log_t):
    s, why, o = imu_in.imu_inputs(fast, msg, mount)
    if s is None:
        out.append((REJECT, f'{topic}: {why}'))
        return
    if cfg.ahrs_enable:
        meas, why = imu_in.ahrs_measurement(s[0], o[0:4], o[4:13], mount, cfg)
        out.append((MEAS, meas) if meas is not None
                   else (REJECT, f'{topic} orientation: {why}'))
    out.append((IMU, *s, log_t))


class HelperReader:
    """
    `read_events` in a forked helper process; batches arrive through a bounded queue.

    With ``output`` = (path, topics, frame_id, child_frame_id) the helper also writes the
    replay's output bag: `put` sends it a `bag_output.BagOutput` batch (the sink interface),
    which it converts, encodes and writes between its reads, so that this work overlaps with
    the filter too.  An error in the helper is raised here as ValueError with its message,
    and so is the helper's death.  `close` may come before the input's end (an interrupted
    replay): the helper stops reading and finishes the bag.  The helper never outlives this
    process (`interrupts.watch_parent`).

        reader = HelperReader(args, kwargs, output)
        try:
            for n_read, total, events in reader.events(): ...
            counts = reader.close()        # when writing: waits for the bag
        finally:
            reader.stop()
    """

    def __init__(self, args, kwargs, output=None):
        import multiprocessing
        ctx = multiprocessing.get_context('fork')
        self._in = ctx.Queue(maxsize=_QUEUE_BATCHES)
        # unbounded: the filter never waits on its output while the helper waits on input
        self._out = ctx.Queue() if output is not None else None
        self._stop = ctx.Event()
        self._proc = ctx.Process(target=_helper, args=(
            os.getpid(), self._in, self._out, self._stop, output, args, kwargs), daemon=True)
        self._proc.start()
        self.pid = self._proc.pid
        # this process only reads the input queue: without its copy of the pipe's write end,
        # the helper's death (even in the middle of a batch) is an end of file here, not a
        # read that waits forever
        self._in._writer.close()

    def _get(self):
        while True:
            try:
                item = self._in.get(timeout=_POLL)
                break
            except queue.Empty:
                if self._proc.is_alive():
                    continue
            except (EOFError, OSError):
                pass
            self._proc.join()
            raise ValueError(f'the reader process of the replay ended (exit code '
                             f'{self._proc.exitcode})') from None
        if isinstance(item, str):
            raise ValueError(item)
        return item

    def events(self):
        """Yield the (n_read, total, events) batches, as `read_events` yields them."""
        while True:
            item = self._get()
            if item is None:
                return
            yield item

    def put(self, batch):
        self._out.put(batch)

    def close(self, custom_data=None):
        """After the last batch was put: close the output bag, wait; the counts per topic."""
        self._stop.set()                    # an early close: the helper stops reading
        self._out.put({'custom_data': custom_data})     # the end of the batches
        while True:
            item = self._get()
            if isinstance(item, dict):      # after the batches not taken, if any
                return item['written']

    def stop(self):
        """End the helper: at once, unless it has ended or is about to (after `close`)."""
        self._proc.join(timeout=_POLL if self._stop.is_set() else 0)
        if self._proc.is_alive():
            self._proc.kill()
            self._proc.join()
        if self._out is not None:
            # the output batches the helper did not take are dropped (after a complete
            # `close` there are none): a helper that failed (its writer raised, the disk is
            # full) reads no more, and the interpreter's exit would wait for ever on this
            # queue's feeder thread, blocked on the full pipe
            self._out.cancel_join_thread()


def _put(q, item, parent_pid):
    """Put ``item`` on the bounded queue ``q``; end this helper if its parent is gone."""
    while True:
        try:
            q.put(item, timeout=_POLL)
            return
        except queue.Full:
            if interrupts.parent_gone(parent_pid):
                os._exit(1)


def _take(q, parent_pid):
    while True:
        try:
            return q.get(timeout=_POLL)
        except queue.Empty:
            if interrupts.parent_gone(parent_pid):
                os._exit(1)


def _helper(parent_pid, in_queue, out_queue, stop, output, args, kwargs):
    interrupts.watch_parent(parent_pid)
    try:
        writer = None
        closed = None           # the parent's last batch came: {'custom_data': ...}
        if output is not None:
            from gnss_ins_fusion.drivers.bag_output import BatchWriter
            writer = BatchWriter(*output)
        for batch in read_events(*args, **kwargs):
            if stop.is_set():
                break
            _put(in_queue, batch, parent_pid)
            while writer is not None and not closed:
                try:
                    item = out_queue.get_nowait()
                except queue.Empty:
                    break
                if isinstance(item, dict):
                    closed = item
                else:
                    writer.put(item)
            if closed:
                break
        _put(in_queue, None, parent_pid)
        if writer is not None:
            while not closed:
                item = _take(out_queue, parent_pid)
                if isinstance(item, dict):
                    closed = item
                else:
                    writer.put(item)
            _put(in_queue, {'written': writer.close(closed['custom_data'])}, parent_pid)
    except Exception as exc:             # reported by the consumer, never lost
        _put(in_queue, str(exc) if isinstance(exc, (ValueError, OSError))
             else f'{type(exc).__name__}: {exc}', parent_pid)


def helper_useful():
    """Whether a helper process can run on another core here."""
    try:
        return len(os.sched_getaffinity(0)) > 1
    except AttributeError:
        return (os.cpu_count() or 1) > 1
