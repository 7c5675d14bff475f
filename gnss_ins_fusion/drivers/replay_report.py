"""
What a replay says about its run: the state over time, /diagnostics in every state, the summary.

`RunLog` follows the engine every 0.1 s of IMU time: the time spent navigating and not
navigating (aligning or waiting), and the engine's /diagnostics status
(`msgs.health.engine_status`) at ``output.diagnostics_rate`` whatever the state, so that a
reader of the output bag sees the whole run (WARN "aligning: <reason>" before the start and
after a reset, as the node reports it).

`never_navigated` explains a run without a solution from the engine's own reason (the
initializer's ``reason``, ``degraded``, ``last_event``) with the parameter that usually helps;
`report_lines` and `summary_fields` give the end-of-run summary (topics used, messages read
per topic, outputs written, time navigating and aligning, measurements received while
aligning, resets, rejections per kind, the final health level) as text and as JSON;
`diagnostics_cdr` encodes one DiagnosticArray for the output bag.
"""

import math

from gnss_ins_fusion.core.nav import earth
from gnss_ins_fusion.msgs import node_state, stamps
from gnss_ins_fusion.msgs.health import engine_status, status_message, with_node_state
from gnss_ins_fusion.msgs.input_guard import AHEAD

TICK = 0.1                 # [s] of IMU time between looks at the engine's state
OUTPUT_GAP = 0.25          # [s] a longer time between the 0.1 s outputs is a gap (`Track`)
LEVELS = ('OK', 'WARN', 'ERROR')
_DROPPED = ('_rejected', '_invalid', '_from_future', '_too_late', '_before_start',
            '_dropped_queue_full')
# (words of the engine's reason, what usually helps): first match
_HINTS = (
    ('waiting for imu', 'no IMU sample was used: check topics.imu and the rejected inputs'),
    ('waiting for a gnss fix', 'no GNSS fix was used: set topics.fix (--fix-topic) to the '
     "bag's NavSatFix topic"),
    ('course too uncertain', 'set init.max_heading_sigma_deg or init.heading_deg'),
    ('heading unknown', 'set init.heading_deg (the vehicle did not move)'),
    ('speed above', 'set init.min_speed below the vehicle speed, or init.heading_deg'),
    ('fix too old', 'the fixes are stamped long before they arrive: check the GNSS and IMU '
     'clocks'),
    ('waiting for a velocity', 'set topics.vel (--vel-topic), or drive so that the fixes '
     'give a velocity'),
)


_KINDS = {'gnss_pos': 'GNSS fixes', 'gnss_vel': 'GNSS velocities', 'gnss_raw': 'raw GNSS epochs',
          'odom': 'wheel odometry messages', 'heading': 'AHRS headings',
          'attitude': 'AHRS attitudes'}


def _received(counts):
    """Return {kind: n} as text: '12 GNSS fixes, 12 GNSS velocities' ('' for none)."""
    return ', '.join(f'{n} {_KINDS.get(k, k)}' for k, n in sorted(counts.items()))


def diagnostics_cdr(ts, t, level, message, values):
    """Encode a DiagnosticArray with the engine's status as CDR bytes (rosbags; once a second)."""
    ty = ts.types
    sec, nsec = stamps.sec_to_stamp(t)
    header = ty['std_msgs/msg/Header'](
        stamp=ty['builtin_interfaces/msg/Time'](sec=sec, nanosec=nsec), frame_id='')
    st = status_message(ty['diagnostic_msgs/msg/DiagnosticStatus'],
                        ty['diagnostic_msgs/msg/KeyValue'], level, 'gnss_ins_fusion: engine',
                        message, values)
    msg = ty['diagnostic_msgs/msg/DiagnosticArray'](header=header, status=[st])
    return bytes(ts.serialize_cdr(msg, 'diagnostic_msgs/msg/DiagnosticArray'))


class Track:
    """
    Distance travelled and the largest step between successive 0.1 s outputs.

    Both are summed as they come (the solution record thins out on long bags; a jump must
    still show).  A step across a gap in the output (over `OUTPUT_GAP` s: the engine was not
    navigating) is travel, not a jump: it counts in the distance, not in the largest step.
    """

    def __init__(self):
        self.prev = None
        self.distance = 0.0
        self.largest = None

    def add(self, t, lat, lon, h):
        """Add the output at ``t`` [s] (``lat``, ``lon`` [rad], ``h`` [m])."""
        if self.prev is not None:
            d = earth.lla_to_ned(lat, lon, h, *self.prev[1:])
            step = math.hypot(float(d[0]), float(d[1]))
            self.distance += step
            if t - self.prev[0] <= OUTPUT_GAP:
                self.largest = step if self.largest is None else max(self.largest, step)
        self.prev = (t, lat, lon, h)


class RunLog:
    """The engine's state every `TICK` s and /diagnostics at its cadence (module docstring)."""

    def __init__(self, diag_interval=None, write=None, gnss_timeout=math.inf):
        self.diag_interval = diag_interval
        self.gnss_timeout = gnss_timeout   # [s] input.gnss_timeout (`replay_status`)
        self.write = write                 # write(t, level, message, values), or None
        self.navigating_s = 0.0
        self.aligning_s = 0.0
        self.heading_free_s = 0.0          # of aligning_s: with the heading-free output
        self.alignments = 0                # stretches of not navigating (the first included)
        self._last = None                  # (t, navigating) at the last tick
        self._next_diag = -math.inf

    def tick(self, engine, t, last_fix, inputs):
        """Look at the engine after the IMU sample at ``t``; returns the next tick time."""
        nav = engine.kf is not None
        last = self._last
        if last is not None and t >= last[0]:
            if last[1]:
                self.navigating_s += t - last[0]
            else:
                self.aligning_s += t - last[0]
                if last[2]:
                    self.heading_free_s += t - last[0]
        else:
            self._next_diag = -math.inf    # the first sample, or the clock went back
        if not nav and (last is None or last[1]):
            self.alignments += 1
        self._last = (t, nav, not nav and engine.has_output)
        if self.write is not None and t >= self._next_diag:
            self.write(t, *replay_status(engine, t, last_fix, inputs, self.gnss_timeout))
            self._next_diag = t + self.diag_interval
        return min(t + TICK, self._next_diag)

    @property
    def last_t(self):
        """Return the time of the last tick (None before the first)."""
        return None if self._last is None else self._last[0]


def _hint(reason):
    low = reason.lower()
    return next((h for words, h in _HINTS if words in low), None)


def _rejected_on(rejected_inputs, topic):
    """Return {'<topic>: <reason>': n} of the input checks' rejections on ``topic``."""
    return {k: n for k, n in (rejected_inputs or {}).items()
            if topic and k.startswith(f'{topic}: ')}


def never_navigated(engine, topics, received_while_aligning, rejected_inputs=None):
    """
    Return why the engine never navigated, one line: its reason and what usually helps.

    ``topics``: the `ReplayTopics` read; ``received_while_aligning``: {kind: n};
    ``rejected_inputs``: {'<topic>: <reason>': n} of the input checks (`msgs.input_guard`).
    """
    reason = engine.initializer.reason
    degraded = engine.degraded
    why = (f'aligning again after {degraded[0]} ({reason})' if degraded is not None
           else reason)
    hint = _hint(reason)
    dropped = {k: n for k, n in rejections(engine.counters).items()
               if k.startswith(('gnss_pos', 'gnss_vel', 'gnss_raw'))}
    fix_rejects = _rejected_on(rejected_inputs, topics.fix)
    imu_rejects = _rejected_on(rejected_inputs, topics.imu)
    if engine.cfg.gnss_mode == 'tight' and topics.obs is None:
        # tight mode reads no fixes: name its own topic (red-team rt16 N16)
        hint = ('the bag has no GNSS observation topic read (tight mode reads observation '
                'tables, sensor_msgs/PointCloud2, not NavSatFix): set topics.observations '
                '(--obs-topic)')
    elif topics.fix is None and topics.obs is None:
        hint = 'the bag has no GNSS fix topic read (no NavSatFix): set topics.fix (--fix-topic)'
    elif imu_rejects and engine.time is None:
        hint = ('every IMU sample failed the input checks (' + ', '.join(
            f'{k} {n}' for k, n in imu_rejects.items()) + '): check the IMU driver')
        if fix_rejects and not received_while_aligning.get('gnss_pos'):
            hint += ' and every fix too (' + ', '.join(
                f'{k} {n}' for k, n in fix_rejects.items()) + ')'
    elif fix_rejects and not received_while_aligning.get('gnss_pos'):
        # the topic is right: its messages failed the input checks
        hint = ('every fix failed the input checks (' + ', '.join(
            f'{k} {n}' for k, n in fix_rejects.items()) + '): check the GNSS driver')
    elif dropped:
        # the fixes came but the engine dropped them (stamps off the IMU clock): say so
        hint = ('the engine dropped the GNSS measurements (' + ', '.join(
            f'{k} {n}' for k, n in dropped.items()) + '): check gnss.time_offset and the '
            'GNSS and IMU clocks')
    if hint and AHEAD in hint:
        hint += (f"; {AHEAD}: the sensors stamp ahead of the bag's log time (a GPS-time "
                 'driver on a UTC recorder is 18 s ahead): set input.max_stamp_ahead above '
                 'the lead')
    got = _received(received_while_aligning)
    line = f'never navigated: {why}'
    if hint:
        line += f'; {hint}'
    line += f' (received while aligning: {got or "no GNSS measurement"}'
    if engine.last_event:
        line += f'; last event: {engine.last_event}'
    return line + ')'


def replay_status(engine, t, last_fix, inputs, gnss_timeout):
    """
    Return (level, message, values): the engine's status and the node's state on it.

    As the node reports it (`msgs.health.FusionReport`), on the bag's clock: the IMU drives
    the replay (its age is 0), the fix age is ``t`` minus the last fix; 'lost',
    'inconsistent', 'heading not observable' and 'recovered' as in `node_state`.
    """
    level, message, values = engine_status(engine, t, last_fix, inputs)
    state = node_state.node_state(
        engine, 0.0, None if last_fix is None else max(0.0, t - last_fix), math.inf,
        gnss_timeout, engine.since_recovery(t))
    level, message = with_node_state(level, message, values, state)
    return level, message, values


def imu_unused(last_read, last_used, max_gap, rejected, imu_topic):
    """
    Return why the IMU samples at the end of the input went unused, or '' (`final_status`).

    ``last_read``, ``last_used``: the bag log times [s] of the last IMU sample read and of the
    last one the engine took.  Longer than ``max_gap`` apart (``filter.max_imu_gap``): the
    output ended before the input did (stamps rejected, a clock that jumped ahead), which
    the state at the engine's last sample does not show.
    """
    if last_read is None or last_used is None or last_read - last_used <= max_gap:
        return ''
    why = [(n, k) for k, n in rejected.items() if k.startswith(f'{imu_topic}: ')]
    top = max(why)[1][len(imu_topic) + 2:] if why else 'not taken'
    return (f'the IMU samples of the last {last_read - last_used:.1f} s of the input were not '
            f'used ({top}): the output ended before the input')


def final_status(engine, last_fix, inputs, gnss_timeout=math.inf, unused=''):
    """
    Return the /diagnostics (level name, message) at the end of the run (`replay_status`).

    Judged at the last common time of the IMU and the GNSS (the last fix, when the IMU went
    on after it): a bag that ends its GNSS topic before its IMU topic is not a GNSS that
    stopped.  When the IMU went on longer than ``gnss_timeout``, the message says so.
    ``unused`` (`imu_unused`): the IMU samples at the end went unused: ERROR, that reason.
    """
    if engine.time is None:
        return 'ERROR', 'no IMU sample used'
    if unused:
        return 'ERROR', unused
    t = engine.time
    if last_fix is not None and last_fix < t:
        t = last_fix
    level, message, _ = replay_status(engine, t, last_fix, inputs, gnss_timeout)
    if engine.time - t > gnss_timeout:
        message += (f' (at the last GNSS fix; the IMU went on {engine.time - t:.1f} s after '
                    'it, to the end of the input)')
    return LEVELS[level], message


def rejections(counters):
    """Return the engine's rejected or dropped measurements, {counter: n} (none: empty)."""
    return {k: n for k, n in sorted(counters.items()) if k.endswith(_DROPPED) and n}


def summary_fields(result):
    """Return the run summary of a `replay.ReplayResult` as JSON-ready fields."""
    return {
        'topics': dict(result.topics_used), 'topic_notes': list(result.topic_lines),
        'messages_read_per_topic': dict(result.inputs),
        'time_navigating_s': result.time_navigating_s,
        'time_aligning_s': result.time_aligning_s,
        'time_heading_free_s': result.time_heading_free_s,
        'aligning_periods': result.aligning_periods,
        'received_while_aligning': dict(result.received_while_aligning),
        'resets': result.counters.get('resets', 0),
        'rejections': rejections(result.counters),
        'final_health': {'level': result.final_health[0], 'message': result.final_health[1]},
        'never_navigated': result.never_navigated,
        'position_accuracy': result.position_accuracy,
    }


def report_lines(result):
    """Return the end-of-run summary of a `replay.ReplayResult` as text lines (not the why)."""
    lines = [f'topic {line}' for line in result.topic_lines]
    lines.append('messages read: ' + (', '.join(
        f'{t} {n}' for t, n in sorted(result.inputs.items())) or 'none'))
    written = result.messages_written
    lines.append('wrote: ' + (', '.join(f'{t} {n}' for t, n in sorted(written.items()))
                              if written else 'nothing'))
    got = _received(result.received_while_aligning)
    lines.append(f'navigating {result.time_navigating_s:.1f} s, not navigating (aligning or '
                 f'waiting) {result.time_aligning_s:.1f} s in {result.aligning_periods} '
                 f'period(s), of which {result.time_heading_free_s:.1f} s with the '
                 f'heading-free output (position and velocity, heading not yet observable); '
                 f'received while aligning: {got or "nothing"}')
    rej = rejections(result.counters)
    lines.append(f'resets {result.counters.get("resets", 0)}; measurements rejected or '
                 'dropped: ' + (', '.join(f'{k} {n}' for k, n in rej.items()) or 'none'))
    lines.append(f'final health: {result.final_health[0]} ({result.final_health[1]})')
    acc = result.position_accuracy
    if acc is not None:
        if acc['n_epochs']:
            lines.append(
                f'position against the truth ({acc["truth"]}, {acc["n_epochs"]} epochs): '
                f'horizontal RMSE {acc["horizontal_rmse_m"]:.3f} m, max '
                f'{acc["horizontal_max_m"]:.3f} m, p95 {acc["horizontal_p95_m"]:.3f} m; '
                f'vertical RMSE {acc["vertical_rmse_m"]:.3f} m, max {acc["vertical_max_m"]:.3f}'
                f' m, p95 {acc["vertical_p95_m"]:.3f} m')
        else:
            lines.append(f'position against the truth ({acc["truth"]}): '
                         + not_evaluated(acc))
    return lines


def not_evaluated(acc):
    """Say why a truth gave no epoch to compare: the time spans of both, or no output."""
    a, b = acc['truth_span_s']
    if 'estimate_span_s' not in acc:
        return f'no epoch to compare: no output (the truth spans {a:.1f}-{b:.1f} s)'
    c, d = acc['estimate_span_s']
    gap = c - b if c > b else a - d
    return (f'no epoch to compare: the truth spans {a:.1f}-{b:.1f} s, the output '
            f'{c:.1f}-{d:.1f} s ({gap:.0f} s apart: on different clocks?), nothing evaluated')


def summary(result):
    """
    Return the JSON document: the metrics (issue keys included), counters and throughput.

    With the run summary of `replay_report.summary_fields` (topics used, messages per topic,
    time navigating and aligning, resets, rejections, final health, position accuracy).
    """
    out = {**summary_fields(result),
           'imu_samples_per_second': result.imu_samples_per_second,
           'elapsed_s': result.elapsed_s, 'messages_read': result.messages_read,
           'messages_written': result.messages_written, 'counters': result.counters,
           'rejected_inputs': result.rejected_inputs}
    out.update(result.calibration or {})
    if result.largest_step_m is not None:
        out['distance_travelled_m'] = result.distance_m
        out['largest_output_step_m'] = result.largest_step_m
    m = result.metrics
    if m is not None:
        md = m.to_dict()
        out.update(md)
        out['horizontal_rmse_m'] = md['horiz_rmse_m']
        out['vertical_rmse_m'] = md['vert_rmse_m']
        out['outage_max_horizontal_drift_m'] = md['outage_drift_max_m']
        out['nees_mean'] = md['nees_full_mean']
    return out
