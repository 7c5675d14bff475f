"""`gnss-ins-fusion allan`: IMU noise identification from a static recording.

    gnss-ins-fusion allan BAG_OR_CSV [--topic /imu/data] [--out REPORT_DIR]

One pass over the recording feeds the Allan accumulator (`core.allan`) and the per-window
statistics (`core.static_detect`).  When some windows moved, the recording is not static: a
warning says so, and a second pass analyses only the static stretches, pooled (no cluster
spans motion).  A gap in the stamps (more than ``GAP_FACTOR`` sample intervals) ends a segment
the same way.  The fits (`core.allan_fit`) give ARW / VRW, bias instability and rate random
walk per axis, and the filter's Gauss-Markov parameters; `allan_report` writes them out.
"""

import dataclasses
import math

import numpy as np

from gnss_ins_fusion.allan_input import ImuSource, InputError
from gnss_ins_fusion.core import allan_fit
from gnss_ins_fusion.core.allan import AllanAccumulator
from gnss_ins_fusion.core.static_detect import MIN_STRETCH, WINDOW, WindowStats, find_static

GAP_FACTOR = 1.5             # a stamp step above this many nominal intervals is a gap
MIN_SAMPLES = 50
SENSORS = (('gyro', slice(0, 3)), ('accel', slice(3, 6)))
AXES = 'xyz'


@dataclasses.dataclass
class AllanReport:
    """Everything the report shows.  result: `core.allan.AllanResult` (6 channels: gyro x y z
    [rad/s], accel x y z [m/s^2]); fits: {'gyro': [AxisFit x3], 'accel': [...]};
    gauss_markov: {'gyro': [(sigma_b, T_b) x3], ...} in SI; rate [Hz]; recorded [s] (first to
    last stamp); static: `core.static_detect.StaticResult`; gaps: count; dropped: reasons;
    warnings: text."""

    source: str
    result: object
    fits: dict
    gauss_markov: dict
    rate: float
    recorded: float
    static: object
    gaps: int
    dropped: dict
    warnings: list


def _runs(t, dt, last_t):
    """Slices of t with no gap, and whether the first one follows on from ``last_t``."""
    cuts = np.flatnonzero(np.diff(t) > GAP_FACTOR * dt) + 1
    bounds = np.concatenate(([0], cuts, [len(t)]))
    follows = t[0] - last_t <= GAP_FACTOR * dt
    return [slice(a, b) for a, b in zip(bounds[:-1], bounds[1:])], bool(follows)


class _Feeder:
    """Feeds chunks to an accumulator (and window statistics), splitting at gaps."""

    def __init__(self, dt, stats=None):
        self.dt = dt
        self.acc = AllanAccumulator(dt)
        self.stats = stats
        self.last_t = -math.inf
        self.gaps = 0

    def feed(self, t, x):
        runs, follows = _runs(t, self.dt, self.last_t)
        for k, sl in enumerate(runs):
            if k > 0 or not follows:
                if k > 0 or self.last_t > -math.inf:
                    self.gaps += 1
                self.acc.new_segment()
                if self.stats is not None:
                    self.stats.break_window()
            self.acc.add(x[sl])
            if self.stats is not None:
                self.stats.add(t[sl], x[sl])
        self.last_t = t[-1]


def _nominal_dt(source):
    for t, _ in source.chunks():
        if len(t) >= 3:
            return float(np.median(np.diff(t[:10000])))
    raise InputError(f'{source.description}: fewer than 3 usable IMU samples')


def analyse(path, topic=None, window=WINDOW, **static_options):
    """`AllanReport` of the recording at ``path`` (bag or CSV)."""
    source = ImuSource(path, topic)
    chunks = source.chunks()
    first = None
    for t, x in chunks:
        first = (t, x)
        break
    if first is None:
        raise InputError(f'{source.description}: no usable IMU samples '
                         f'(dropped: {dict(source.dropped) or "none"})')
    diffs = np.diff(first[0][:10000])
    if not len(diffs):
        dt = _nominal_dt(source)
        chunks = source.chunks()
        first = next(chunks)
    else:
        dt = float(np.median(diffs))
    if not dt > 0.0:
        raise InputError(f'{source.description}: the stamps do not advance')
    stats = WindowStats(round(window / dt))
    feeder = _Feeder(dt, stats)
    t_first = float(first[0][0])
    feeder.feed(*first)
    for t, x in chunks:
        feeder.feed(t, x)
    recorded = feeder.last_t - t_first
    static = find_static(stats, **static_options)
    warnings = []
    result = feeder.acc.result()
    if static.moving.any():
        moving_s = float(static.moving.sum()) * window
        causes = ', '.join(f'{k} {v}' for k, v in static.reasons.items() if v)
        spans = ', '.join(f'{a - t_first:.0f}-{b - t_first:.0f} s' for a, b in static.stretches)
        warnings.append(
            f'not static: motion detected in {int(static.moving.sum())} of '
            f'{len(static.moving)} windows of {window:g} s (about {moving_s:.0f} s; windows by '
            f'cause: {causes}); analysing only the {len(static.stretches)} static stretches of '
            f'at least {static_options.get("min_stretch", MIN_STRETCH):g} s, '
            f'{static.static_time:.0f} s in all' + (f': {spans}' if spans else ''))
        if static.short:
            warnings.append(f'{len(static.short)} shorter static stretches left out '
                            f'({sum(b - a for a, b in static.short):.0f} s in all)')
        if not static.stretches:
            raise InputError(f'{source.description}: no static stretch of at least '
                             f'{static_options.get("min_stretch", MIN_STRETCH):g} s; '
                             + '; '.join(warnings))
        result = _static_pass(source, dt, static.stretches)
    if result.n_samples < MIN_SAMPLES:
        raise InputError(f'{source.description}: only {result.n_samples} samples to analyse')
    fits, gm = {}, {}
    for name, sl in SENSORS:
        fits[name] = [allan_fit.fit_axis(result.tau, result.adev[:, c], result.rel_error,
                                         result.duration)
                      for c in range(sl.start, sl.stop)]
        gm[name] = [allan_fit.gauss_markov(f) for f in fits[name]]
        for text in sorted({w for f in fits[name] for w in f.warnings}):
            axes = ''.join(a for a, f in zip(AXES, fits[name]) if text in f.warnings)
            warnings.append(f'{name} {axes}: {text}')
    if feeder.gaps:
        warnings.append(f'{feeder.gaps} gaps in the stamps (more than {GAP_FACTOR:g} sample '
                        f'intervals): no cluster spans one')
    if sum(source.dropped.values()):
        warnings.append('samples dropped: ' + ', '.join(
            f'{v} {k}' for k, v in source.dropped.items()))
    return AllanReport(source=source.description, result=result, fits=fits, gauss_markov=gm,
                       rate=1.0 / dt, recorded=recorded, static=static, gaps=feeder.gaps,
                       dropped=dict(source.dropped), warnings=warnings)


def _static_pass(source, dt, stretches):
    """Second pass: only the samples inside the static stretches, each its own segment."""
    starts = np.array([a for a, _ in stretches])
    ends = np.array([b for _, b in stretches])
    feeder = _Feeder(dt)
    for t, x in source.chunks():
        k = np.searchsorted(starts, t, side='right') - 1
        inside = (k >= 0) & (t <= ends[np.maximum(k, 0)])
        if not inside.any():
            continue
        # skipped samples leave a step of 2 intervals or more: the feeder starts a segment
        feeder.feed(t[inside], x[inside])
    return feeder.acc.result()
