"""
A scenario of `sim.scenario_set` as a ROS 2 bag, logged as a live system would have logged it.

    sc = scenario_set.build('parked_glitches', seed=0)
    write_scenario_bag('bag', sc, window=(20.0, 95.0))     # {topic: messages}
    windows = bag_glitch_windows(sc, window=(20.0, 95.0))  # ((t0, t1, label), ...) bag time

Topics and messages are `sim_bag`'s (/imu/data, /gnss/fix, /gnss/vel, /ground_truth/odometry,
/ground_truth/fix; the replay finds the truth by its default topics).  Clocks: every log time
is an ARRIVAL time on the IMU's clock (the recording machine's), so that a replay in log
order and `play` deliver the data as the scenario defines it:

* IMU samples: header stamp and log time ``imu.t`` (true time + ``clock_offset``; the
  scenario has no IMU latency), in the IMU's mounted frame as recorded, dropouts left out;
  covariances the spec's white noise (not the vibration);
* GNSS fixes and velocities: header stamp the measurement time on the GNSS clock (true
  time), log time its arrival on the IMU clock, ``arrival_t + clock_offset`` (as
  `Scenario.measurements`); every fix has status FIX, null-island fixes too, and the
  covariance the receiver claims (the nominal one, faults not reflected); an epoch without
  a velocity (fix differences) has none;
* the truth (the vehicle's reference point, where the IMU sits): stamped and logged at
  ``t + clock_offset``, on the clock of the fused outputs, so that an accuracy computed
  from header stamps compares like with like.

``window`` (t0, t1) [s, true time] writes a slice: the IMU samples, GNSS epochs and truth
inside it; `bag_glitch_windows` clips the scenario's glitch windows to it and gives them in
bag time (``time_offset + clock_offset + t``: the stamps of the fused outputs).  Every time
in the bag has ``time_offset`` (default 1000 s) added.

A run read back: `read_outputs` (odometry, fused NavSatFix and /diagnostics of an output
bag, or `outputs` of what a DDS recorder got), `read_truth` (the scenario bag's truth
positions), and `glitch_figures`, issue 15's done-mean 2 on them: the odometry (its ENU
datum found from the fused fixes at the same stamps) against the truth over the run and in
each glitch window, and the /diagnostics levels there (a detection delay allowed).
"""

import dataclasses
import math
import types

from gnss_ins_fusion.core.nav import earth
from gnss_ins_fusion.drivers import bag_eval, sim_bag
from gnss_ins_fusion.msgs import stamps
import numpy as np

MAX_ERROR_M = 5.0       # [m] the done-mean: the fused position never further from the truth
DETECTION_DELAY = 2.0   # [s] allowed before /diagnostics says WARN or ERROR in a glitch
GLITCH_TAIL = 5.0       # [s] after a glitch window still counted as its aftermath
MAX_OUTPUT_GAP = 1.0    # [s] longest gap between outputs in a glitch window and its tail


def _rows(data, keep):
    """Return a copy of the dataclass ``data`` with its per-row arrays cut to ``keep``."""
    n = len(keep)
    cut = {f.name: getattr(data, f.name)[keep] for f in dataclasses.fields(data)
           if isinstance(getattr(data, f.name), np.ndarray)
           and getattr(data, f.name).shape[:1] == (n,)}
    return dataclasses.replace(data, **cut)


def _inside(t, window):
    t = np.asarray(t, dtype=float)
    if window is None:
        return np.ones(len(t), dtype=bool)
    return (t >= window[0]) & (t < window[1])


def scenario_records(sc, window=None, time_offset=sim_bag.DEFAULT_TIME_OFFSET,
                     odom_rate=50.0):
    """
    Return the bag records [(log time ns, topic, CDR bytes)] of scenario ``sc``.

    See the module docstring; ``odom_rate`` [Hz]: the truth's rate (None: every sample).
    """
    rec = sc.imu
    on = _inside(rec.t_true, window)
    imu = types.SimpleNamespace(t=rec.t[on], gyro=rec.gyro[on], accel=rec.accel[on],
                                spec=rec.imu.spec, dt=rec.imu.dt)
    gnss = _rows(sc.gnss, _inside(sc.gnss.t, window))
    # logged at the arrival on the IMU clock; the header keeps the GNSS measurement time
    gnss = dataclasses.replace(gnss, arrival_t=gnss.arrival_t + sc.clock_offset)
    truth = _rows(sc.truth, _inside(sc.truth.t, window))
    if len(truth.t) < 2 or not len(imu.t):
        raise ValueError(f'window {window} holds no data of {sc.name} '
                         f'({sc.truth.t[0]:.1f}-{sc.truth.t[-1]:.1f} s)')
    return sim_bag.sim_records(imu, gnss, truth, time_offset, odom_rate=odom_rate,
                               truth_offset=time_offset + sc.clock_offset)


def write_scenario_bag(path, sc, window=None, *, storage='sqlite3',
                       time_offset=sim_bag.DEFAULT_TIME_OFFSET, odom_rate=50.0, version=9):
    """
    Write scenario ``sc`` (a `scenario_set.Scenario`) to a new bag at ``path``.

    ``window``: (t0, t1) [s, true time] to write a slice (None: all of it); ``storage``
    'sqlite3' or 'mcap'; ``time_offset`` [s] added to every time; ``odom_rate`` [Hz] of the
    truth.  Returns the messages written per topic.
    """
    return sim_bag.write_records(path, scenario_records(sc, window, time_offset, odom_rate),
                                 sim_bag.TOPIC_TYPES, storage, version)


def bag_glitch_windows(sc, window=None, time_offset=sim_bag.DEFAULT_TIME_OFFSET):
    """
    Return the scenario's glitch windows inside ``window``, in bag time.

    ((t0, t1, label), ...) [s] on the fused outputs' clock (``time_offset + clock_offset +
    t``), each clipped to ``window`` (true time); windows outside it are left out.
    """
    lo, hi = (-np.inf, np.inf) if window is None else window
    shift = time_offset + sc.clock_offset
    return tuple((max(a, lo) + shift, min(b, hi) + shift, label)
                 for a, b, label in sc.glitches if b > lo and a < hi)


# ------------------------------------------------------------------ reading a run back
LEVEL_NAMES = {0: 'OK', 1: 'WARN', 2: 'ERROR', 3: 'STALE'}


def diag_level(value):
    """Return DiagnosticStatus.level as an int (rclpy gives bytes, rosbags an int)."""
    return int.from_bytes(value, 'little') if isinstance(value, (bytes, bytearray)) \
        else int(value)


def read_outputs(out_bag, odom_topic=bag_eval.OUT_ODOM, fix_topic=bag_eval.OUT_FIX,
                 diag_topic='/diagnostics'):
    """
    Read a run's outputs from a bag (`replay`'s, or a recording of the fusion node).

    Returns {'odom': (N, 4) header stamp [s], ENU x, y, z [m]; 'fix': (M, 4) stamp,
    lat, lon [rad], h [m] of the fused NavSatFix; 'diag': [(stamp, level, message)] of the
    first status of each DiagnosticArray}, each in stamp order.
    """
    odom, fix, diag = [], [], []
    with bag_eval.open_bag(out_bag) as reader:
        wanted = (odom_topic, fix_topic, diag_topic)
        conns = [c for c in reader.connections if c.topic in wanted]
        for conn, _, raw in bag_eval.messages_of(reader, conns):
            msg = reader.deserialize(raw, conn.msgtype)
            t = stamps.stamp_to_sec(msg.header.stamp)
            if conn.topic == odom_topic:
                p = msg.pose.pose.position
                odom.append((t, p.x, p.y, p.z))
            elif conn.topic == fix_topic:
                fix.append((t, math.radians(msg.latitude), math.radians(msg.longitude),
                            msg.altitude))
            elif msg.status:
                st = msg.status[0]
                diag.append((t, diag_level(st.level), st.message))
    return outputs(odom, fix, diag)


def outputs(odom, fix, diag):
    """Bundle recorded outputs as `read_outputs` returns them (lists of tuples in)."""
    def table(rows):
        a = np.asarray(rows, dtype=float).reshape(-1, 4)
        return a[np.argsort(a[:, 0], kind='stable')]
    return {'odom': table(odom), 'fix': table(fix),
            'diag': sorted((float(t), int(lv), str(m)) for t, lv, m in diag)}


def read_truth(in_bag, topic=sim_bag.TOPIC_TRUTH_FIX):
    """Return the truth positions of a scenario bag, {'t', 'lat', 'lon', 'h'} (header stamps)."""
    truth = bag_eval.TruthCollector()
    with bag_eval.open_bag(in_bag) as reader:
        conns = [c for c in reader.connections if c.topic == topic]
        for conn, _, raw in bag_eval.messages_of(reader, conns):
            truth.add_fix(reader.deserialize(raw, conn.msgtype))
    pos = truth.positions()
    if pos is None:
        raise ValueError(f'{in_bag}: no truth positions on {topic}')
    return pos


def odometry_datum(odom, fix):
    """
    Return the ENU datum (lat, lon [rad], h [m]) of the odometry and its mismatch [m].

    From the fused NavSatFix published at the odometry's stamps: the datum D solves
    enu(fix_0; D) = odom_0 for the first pair (fixed point: D moves by the residual, in
    its own ENU frame); the mismatch is the largest horizontal residual over all pairs.
    """
    o_by_t = {round(r[0], 6): r[1:] for r in odom}
    pairs = [(f[1:], o_by_t[round(f[0], 6)]) for f in fix if round(f[0], 6) in o_by_t]
    if not pairs:
        raise ValueError('no fused fix at an odometry stamp: the datum is unknown')
    (lat, lon, h), p = pairs[0]
    datum = (lat, lon, h)
    for _ in range(5):
        res = earth.lla_to_enu(lat, lon, h, *datum) - np.asarray(p)
        datum = tuple(float(x) for x in earth.enu_to_lla(res, *datum))
    f = np.array([q[0] for q in pairs])
    o = np.array([q[1] for q in pairs])
    res = earth.lla_to_enu(f[:, 0], f[:, 1], f[:, 2], *datum) - o
    return datum, float(np.max(np.hypot(res[:, 0], res[:, 1])))


def horizontal_errors(odom, fix, truth):
    """
    Horizontal error [m] of each odometry output against the truth, and the datum mismatch.

    The truth (`read_truth`) is taken to the odometry's ENU frame (`odometry_datum`) and
    interpolated linearly at its stamps; outputs outside the truth's span are NaN.
    """
    if not len(odom):
        return np.zeros(0), math.nan
    datum, mismatch = odometry_datum(odom, fix)
    ref = earth.lla_to_enu(truth['lat'], truth['lon'], truth['h'], *datum)
    t = odom[:, 0]
    err = np.hypot(odom[:, 1] - np.interp(t, truth['t'], ref[:, 0]),
                   odom[:, 2] - np.interp(t, truth['t'], ref[:, 1]))
    err[(t < truth['t'][0]) | (t > truth['t'][-1])] = np.nan
    return err, mismatch


def glitch_figures(out, truth, windows, delay=DETECTION_DELAY, tail=GLITCH_TAIL,
                   limit=MAX_ERROR_M):
    """
    Check a run against issue 15's done-mean 2; returns a JSON-able dict of figures.

    ``out``: `read_outputs`; ``truth``: `read_truth`; ``windows``: `bag_glitch_windows`.
    Over the run (every odometry output): the largest horizontal error.  Per window
    (t0, t1): the largest error and the longest gap between outputs in [t0, t1 + tail]
    (clipped to the truth's end); the /diagnostics levels stamped in [t0, t1 + delay].  A
    window passes (``ok``) when the error stays within ``limit`` [m], the output has no gap
    over `MAX_OUTPUT_GAP` s, at least one level in [t0, t1 + delay] is WARN or ERROR and every
    level stamped in [t0 + delay, t1) is (``delay``: the detection delay allowed).  The run
    passes when it has output, every window passes and its largest error is within ``limit``.
    """
    odom = out['odom']
    err, mismatch = horizontal_errors(odom, out['fix'], truth)
    t = odom[:, 0]
    end = float(truth['t'][-1])
    run_max = float(np.nanmax(err)) if np.isfinite(err).any() else math.inf
    rows = []
    for t0, t1, label in windows:
        on = (t >= t0) & (t <= min(t1 + tail, end))
        stamps_on = np.concatenate([[t0], t[on], [min(t1 + tail, end)]])
        e = err[on]
        levels = [(d[0], d[1]) for d in out['diag'] if t0 <= d[0] <= t1 + delay]
        bad = [lv in (1, 2) for _, lv in levels]
        held = all(lv in (1, 2) for td, lv in levels if t0 + delay <= td < t1)
        row = {'label': label, 't0': t0, 't1': t1,
               'max_error_m': float(np.nanmax(e)) if np.isfinite(e).any() else math.inf,
               'max_output_gap_s': float(np.max(np.diff(stamps_on))),
               'levels': [LEVEL_NAMES.get(lv, str(lv)) for _, lv in levels],
               'warned': bool(any(bad)) and held}
        row['ok'] = (row['max_error_m'] <= limit and row['max_output_gap_s'] <= MAX_OUTPUT_GAP
                     and row['warned'])
        rows.append(row)
    return {'n_odom': int(len(odom)), 'first_output': float(t[0]) if len(t) else None,
            'max_error_m': run_max, 'datum_mismatch_m': mismatch, 'windows': rows,
            'ok': bool(len(odom)) and run_max <= limit and all(r['ok'] for r in rows)}


def figure_lines(fig):
    """Return the figures of `glitch_figures` as text lines (one per window)."""
    lines = [f"run: {fig['n_odom']} outputs, max horizontal error {fig['max_error_m']:.2f} m"]
    for r in fig['windows']:
        levels = ','.join(sorted(set(r['levels']))) or '-'
        why = [name for name, bad in (
            ('error', not r['max_error_m'] <= MAX_ERROR_M),
            ('gap', r['max_output_gap_s'] > MAX_OUTPUT_GAP),
            ('diagnostics', not r['warned'])) if bad]
        lines.append(f"  {r['label']:<34} max {r['max_error_m']:9.2f} m  gap "
                     f"{r['max_output_gap_s']:5.2f} s  levels {levels:<14} "
                     f"{'FAIL: ' + ', '.join(why) if why else 'ok'}")
    return lines
