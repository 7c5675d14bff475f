"""
`gnss-ins-fusion allan`: IMU noise identification from a static recording.

    gnss-ins-fusion allan BAG_OR_CSV [--topic /imu/data] [--out REPORT_DIR]

One pass over the recording feeds the Allan accumulator (`core.allan`) and the per-window
statistics (`core.static_detect`).  When some windows moved, the recording is not static: a
warning says so, and a second pass analyses only the static stretches, pooled (no cluster
spans motion).  A gap in the stamps (more than ``GAP_FACTOR`` sample intervals) ends a segment
the same way; a shorter step (a few lost messages) is bridged and its missing samples counted,
and stamp jitter is ignored: the clusters count samples, as the Allan variance of a uniformly
sampled sensor does (IEEE Std 952-1997, C.2), so a lost sample or a late stamp must not cut
an hour into pieces.  The fits (`core.allan_fit`) give ARW / VRW, bias instability and rate random
walk per axis, and the filter's Gauss-Markov parameters; `allan_report` writes them out.
"""

import dataclasses
import math

from gnss_ins_fusion.analysis import allan_fit
from gnss_ins_fusion.analysis.allan import AllanAccumulator
from gnss_ins_fusion.analysis.static_detect import find_static, MIN_STRETCH, WINDOW, WindowStats
from gnss_ins_fusion.drivers.allan_input import ImuSource, InputError
import numpy as np

GAP_FACTOR = 10.0            # a stamp step above this many nominal intervals is a gap
MIN_SAMPLES = 50
SENSORS = (('gyro', slice(0, 3)), ('accel', slice(3, 6)))
AXES = 'xyz'


@dataclasses.dataclass
class AllanReport:
    """
    Everything the report shows.

    result: `core.allan.AllanResult` (6 channels: gyro x y z [rad/s], accel x y z [m/s^2]);
    fits: {'gyro': [AxisFit x3], 'accel': [...]}; gauss_markov: {'gyro': [(sigma_b, T_b) x3],
    ...} in SI; rate [Hz]; recorded [s] (first to last stamp); static:
    `core.static_detect.StaticResult`; gaps: count; dropped: reasons; warnings: text.
    """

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
    missing: int = 0


def _runs(t, dt, last_t):
    """Slices of t with no gap, and whether the first one follows on from ``last_t``."""
    steps = np.diff(np.concatenate(([last_t], t))) if last_t > -math.inf else \
        np.concatenate(([math.inf], np.diff(t)))
    cuts = np.flatnonzero(steps[1:] > GAP_FACTOR * dt) + 1
    bounds = np.concatenate(([0], cuts, [len(t)]))
    runs = [slice(a, b) for a, b in zip(bounds[:-1], bounds[1:])]
    return runs, bool(steps[0] <= GAP_FACTOR * dt)


class _Feeder:
    """
    Feeds chunks to an accumulator (and window statistics), splitting at gaps.

    Samples missing inside a segment are counted from its span: round(span / dt) + 1 - samples
    (robust to stamp jitter, which a per-step test would count as losses).
    """

    def __init__(self, dt, stats=None):
        self.dt = dt
        self.acc = AllanAccumulator(dt)
        self.stats = stats
        self.last_t = -math.inf
        self.gaps = 0
        self._missing = 0
        self._seg_t0, self._seg_n = None, 0

    def _open_missing(self):
        """Count the samples missing so far in the segment being fed."""
        if not self._seg_n:
            return 0
        span = self.last_t - self._seg_t0
        return max(int(round(span / self.dt)) + 1 - self._seg_n, 0)

    def _close_segment(self):
        self._missing += self._open_missing()
        self._seg_t0, self._seg_n = None, 0

    @property
    def missing(self):
        """Count the samples missing inside the segments so far (bridged, not gaps)."""
        return self._missing + self._open_missing()

    def feed(self, t, x, new_segment=False):
        runs, follows = _runs(t, self.dt, self.last_t)
        for k, sl in enumerate(runs):
            if k > 0 or not follows or new_segment:
                if k > 0 or (self.last_t > -math.inf and not follows):
                    self.gaps += 1
                self._close_segment()
                self.acc.new_segment()
                if self.stats is not None:
                    self.stats.break_window()
            if self._seg_t0 is None:
                self._seg_t0 = float(t[sl][0])
            self._seg_n += sl.stop - sl.start
            self.acc.add(x[sl])
            if self.stats is not None:
                self.stats.add(t[sl], x[sl])
            self.last_t = float(t[sl][-1])


def _dropped_text(source):
    text = ', '.join(f'{v} {k}' for k, v in source.dropped.items() if v) or 'none'
    if source.dropped.get('zero stamp') or source.dropped.get('stamp not after the last one'):
        text += '; are the header stamps set by the driver?'
    return text


def sample_interval(t):
    """
    Return the nominal sample interval of stamps t [s].

    It is the mean of the steps within half an interval of their median (lost samples and
    outliers left out; the window is symmetric, so symmetric jitter does not bias it).
    """
    steps = np.diff(t)
    dt0 = float(np.median(steps))
    near = steps[np.abs(steps - dt0) <= 0.5 * dt0]
    return float(near.mean()) if len(near) else dt0


def _nominal_dt(source):
    for t, _ in source.chunks():
        if len(t) >= 3:
            return sample_interval(t)
    raise InputError(f'{source.description}: fewer than 3 usable IMU samples (dropped: '
                     f'{_dropped_text(source)})')


def analyse(path, topic=None, window=WINDOW, **static_options):
    """`AllanReport` of the recording at ``path`` (bag or CSV)."""
    source = ImuSource(path, topic)
    chunks = source.chunks()
    first = next(chunks, None)
    if first is None:
        raise InputError(f'{source.description}: no usable IMU samples (dropped: '
                         f'{_dropped_text(source)})')
    if len(first[0]) < 3:
        dt = _nominal_dt(source)
        chunks = source.chunks()
        first = next(chunks)
    else:
        dt = sample_interval(first[0])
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
    if feeder.missing:
        warnings.append(f'{feeder.missing} samples missing in steps up to {GAP_FACTOR:g} '
                        f'intervals, bridged: the clusters count samples')
    if sum(source.dropped.values()):
        warnings.append('samples dropped: ' + ', '.join(
            f'{v} {k}' for k, v in source.dropped.items() if v)
            + (f' (the first bad CSV row is line {source.first_bad_line})'
               if getattr(source, 'first_bad_line', None) else ''))
    return AllanReport(source=source.description, result=result, fits=fits, gauss_markov=gm,
                       rate=1.0 / dt, recorded=recorded, static=static, gaps=feeder.gaps,
                       dropped={k: v for k, v in source.dropped.items() if v},
                       warnings=warnings, missing=feeder.missing)


def _static_pass(source, dt, stretches):
    """Second pass: only the samples inside the static stretches, each its own segment."""
    starts = np.array([a for a, _ in stretches])
    ends = np.array([b for _, b in stretches])
    feeder = _Feeder(dt)
    last_stretch = -1
    for t, x in source.chunks():
        k = np.searchsorted(starts, t, side='right') - 1
        inside = (k >= 0) & (t <= ends[np.maximum(k, 0)])
        if not inside.any():
            continue
        # one segment per stretch: split where the stretch (or the run of inside samples)
        # changes, whatever the stamps say
        idx = np.flatnonzero(inside)
        cuts = np.flatnonzero((np.diff(idx) > 1) | (np.diff(k[idx]) != 0)) + 1
        for part in np.split(idx, cuts):
            starts_new = part[0] > 0 and not inside[part[0] - 1] or \
                k[part[0]] != last_stretch
            feeder.feed(t[part], x[part], new_segment=starts_new)
            last_stretch = k[part[-1]]
    return feeder.acc.result()
