"""
Write the outputs of `gnss-ins-fusion allan`.

A table in datasheet units, a YAML snippet for config/fusion.yaml, the curves (CSV, JSON)
and a log-log plot per sensor.

Datasheet units: gyro angle random walk deg/sqrt(h), bias instability deg/h, rate random walk
deg/h/sqrt(h); accelerometer velocity random walk m/s/sqrt(h), bias instability mg (ug below
0.1 mg), rate random walk mg/sqrt(h).  The YAML takes, per sensor, the largest of the three
axes (the filter has one value per sensor; the largest keeps it honest on every axis), with
the Gauss-Markov process fitted by `core.allan_fit.fit_gauss_markov`, in the units of
config/fusion.yaml (deg/sqrt(h), m/s/sqrt(h), deg/h, mg, s).
"""

import json
import math

from gnss_ins_fusion.analysis.allan_fit import BI_FACTOR, gm_avar, GM_PEAK_TAU
from gnss_ins_fusion.analysis.evaluation import json_ready
from gnss_ins_fusion.core.nav import units
import numpy as np

SQRT_HOUR = 60.0
# SI -> datasheet factors: (random walk, bias instability, rate random walk), unit names
SCALES = {
    'gyro': ((1.0 / units.arw_to_si(1.0), 1.0 / units.deg_per_h_to_si(1.0),
              SQRT_HOUR / units.deg_per_h_to_si(1.0)),
             ('ARW', 'deg/sqrt(h)', 'deg/h', 'deg/h/sqrt(h)')),
    'accel': ((1.0 / units.vrw_to_si(1.0), 1.0 / units.mg_to_si(1.0),
               SQRT_HOUR / units.mg_to_si(1.0)),
              ('VRW', 'm/s/sqrt(h)', 'mg', 'mg/sqrt(h)')),
}
CONFIG_KEYS = {'gyro': ('arw', 'gyro_bias_instability', 'gyro_bias_corr_time'),
               'accel': ('vrw', 'accel_bias_instability', 'accel_bias_corr_time')}


def _fmt(value, rel=None):
    if not math.isfinite(value):
        return '-'
    text = f'{value:.4g}'
    if rel is not None and math.isfinite(rel):
        text += f' +-{100 * rel:.0f}%'
    return text


def _range(fit):
    lo, hi = fit.tau_range
    return '-' if not math.isfinite(lo) else f'{lo:.3g}-{hi:.3g}'


def bias_unit(name, values_mg):
    """(scale from mg, unit) for the accelerometer bias column: ug below 0.1 mg."""
    if name == 'accel' and all(v < 0.1 for v in values_mg if math.isfinite(v)):
        return 1e3, 'ug'
    return 1.0, SCALES[name][1][2]


def table(rep):
    """Return the report as text."""
    r = rep.result
    lines = [f'Allan deviation of {rep.source}',
             f'  {r.n_samples} samples at {rep.rate:.4g} Hz analysed ({r.duration:.0f} s, '
             f'{r.segments} segment(s)) of {rep.recorded:.0f} s recorded; tau '
             f'{r.tau[0]:.3g}-{r.tau[-1]:.3g} s; +-: 1-sigma error of the Allan deviation '
             f'behind each figure']
    for name, fits in rep.fits.items():
        (s_rw, s_bi, s_rrw), (rw, rw_unit, bi_unit, rrw_unit) = SCALES[name]
        bscale, bi_unit = bias_unit(name, [f.bias_instability.value * s_bi for f in fits])
        lines += ['', f'{name}:',
                  f'  {"axis":4} {rw + " [" + rw_unit + "]":>20} {"fit tau [s]":>13} '
                  f'{"bias instab. [" + bi_unit + "]":>22} {"fit tau [s]":>13} '
                  f'{"tau_min [s]":>11} {"RRW [" + rrw_unit + "]":>22} {"fit tau [s]":>13}']
        for axis, f in zip('xyz', fits):
            bi_rel = f.bias_instability.rel_error
            lines.append(
                f'  {axis:4} {_fmt(f.white.value * s_rw, f.white.rel_error):>20} '
                f'{_range(f.white):>13} '
                f'{_fmt(f.bias_instability.value * s_bi * bscale, bi_rel):>22} '
                f'{_range(f.bias_instability):>13} {_fmt(f.tau_min):>11} '
                f'{_fmt(f.rate_random_walk.value * s_rrw, f.rate_random_walk.rel_error):>22} '
                f'{_range(f.rate_random_walk):>13}')
    if rep.warnings:
        lines += [''] + [f'warning: {w}' for w in rep.warnings]
    return '\n'.join(lines) + '\n'


def config_values(rep):
    """{config key: (value, comment)} for the YAML, in config/fusion.yaml units."""
    out = {}
    for name, fits in rep.fits.items():
        (s_rw, s_bi, _), _ = SCALES[name]
        k_rw, k_bi, k_tau = CONFIG_KEYS[name]
        _, unit_rw, unit_bi, _ = SCALES[name][1]
        rw = [f.white.value * s_rw for f in fits]
        sig = [g[0] * s_bi for g in rep.gauss_markov[name]]
        tau = [g[1] for g in rep.gauss_markov[name]]
        short = any('too short for the bias' in w for f in fits for w in f.warnings)
        per_axis = ', '.join(f'{a} {v:.4g}' for a, v in zip('xyz', rw))
        if all(math.isfinite(v) for v in rw):
            out[f'imu.{k_rw}'] = (max(rw), f'[{unit_rw}] largest axis ({per_axis})')
        if all(math.isfinite(v) for v in sig):
            i = int(np.argmax(sig))
            per_axis = ', '.join(f'{a} {v:.4g}' for a, v in zip('xyz', sig))
            out[f'imu.{k_bi}'] = (
                sig[i], f'[{unit_bi}] Gauss-Markov sigma fitted with white noise to the '
                f'curve (core/allan_fit.py); largest axis ({per_axis})'
                + ('; an upper bound: recording too short' if short else ''))
            out[f'imu.{k_tau}'] = (
                tau[i], f'[s] its correlation time (at least the longest tau analysed / '
                f'{GM_PEAK_TAU})' + ('; a lower bound: no turnover in the recording'
                                     if fits[i].gm_at_bound else ''))
    return out


def yaml_snippet(rep, command):
    lines = [f'# IMU noise from `{command}`',
             f'# {rep.result.duration:.0f} s of static data at {rep.rate:.4g} Hz. Drop into',
             '# config/fusion.yaml (or pass as --config / --params-file). Conversions:',
             '# core/allan_fit.py; the turn-on biases and scale factors stay those of imu.grade',
             '# (one static run cannot measure them).',
             '/**:', '  ros__parameters:', '    imu:']
    values = config_values(rep)
    for key, (value, comment) in values.items():
        lines.append(f'      {key.split(".", 1)[1]}: {value:.4g}  # {comment}')
    for name, keys in CONFIG_KEYS.items():
        missing = [k for k in keys if f'imu.{k}' not in values]
        if missing:
            lines.append(f'      # {", ".join(missing)}: not determined from this recording '
                         "(see the warnings); imu.grade's values stay")
    for w in rep.warnings:
        lines.append(f'# warning: {w}')
    return '\n'.join(lines) + '\n'


def summary(rep):
    """
    Return a JSON-able dict of the curves and figures.

    adev in SI (rad/s, m/s^2), the figures in the datasheet units of `SCALES` (deg/sqrt(h),
    deg/h, deg/h/sqrt(h); m/s/sqrt(h), mg, mg/sqrt(h)), gm_corr_time and tau in s.
    """
    r = rep.result
    out = {'source': rep.source, 'rate_hz': rep.rate, 'samples': r.n_samples,
           'analysed_s': r.duration, 'recorded_s': rep.recorded, 'segments': r.segments,
           'gaps': rep.gaps, 'dropped': rep.dropped, 'warnings': rep.warnings,
           'static_stretches': rep.static.stretches,
           'moving_windows': int(rep.static.moving.sum()),
           'tau': r.tau.tolist(), 'rel_error': r.rel_error.tolist(),
           'config': {k: v for k, (v, _) in config_values(rep).items()}}
    for name, fits in rep.fits.items():
        (s_rw, s_bi, s_rrw), _ = SCALES[name]
        out[name] = []
        for c, (f, gm) in enumerate(zip(fits, rep.gauss_markov[name])):
            col = c + (0 if name == 'gyro' else 3)
            out[name].append({
                'adev': r.adev[:, col].tolist(),
                'random_walk': f.white.value * s_rw, 'random_walk_rel': f.white.rel_error,
                'random_walk_tau': list(f.white.tau_range),
                'bias_instability': f.bias_instability.value * s_bi,
                'bias_instability_rel': f.bias_instability.rel_error,
                'bias_instability_tau': list(f.bias_instability.tau_range),
                'tau_min': f.tau_min,
                'rate_random_walk': f.rate_random_walk.value * s_rrw,
                'rate_random_walk_rel': f.rate_random_walk.rel_error,
                'gm_sigma': gm[0] * s_bi, 'gm_corr_time': gm[1], 'warnings': f.warnings})
    return out


def write_csv(path, rep):
    r = rep.result
    head = 'tau_s,' + ','.join(f'{s}_{a}' for s in ('gyro', 'accel') for a in 'xyz') + \
        ',rel_error,clusters'
    data = np.column_stack((r.tau, r.adev, r.rel_error, r.clusters))
    np.savetxt(path, data, delimiter=',', header=head, comments='', fmt='%.9g')


def plot(path, rep, name):
    """
    Plot the log-log Allan deviation of one sensor, in datasheet units (deg/h or mg).

    With error bars, the fitted asymptotes and the filter's Gauss-Markov + white-noise model.
    """
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt
    r = rep.result
    (_, s_bi, _), (_, _, unit, _) = SCALES[name]
    fig, ax = plt.subplots(figsize=(9, 6))
    first = 0 if name == 'gyro' else 3
    for c, (axis, f, gm, color) in enumerate(zip('xyz', rep.fits[name], rep.gauss_markov[name],
                                                 ('C0', 'C1', 'C2'))):
        y = r.adev[:, first + c] * s_bi
        ok = np.isfinite(r.rel_error)
        ax.errorbar(r.tau[ok], y[ok], yerr=y[ok] * np.minimum(r.rel_error[ok], 0.99),
                    fmt='o-', ms=3, color=color, lw=1, elinewidth=0.6, label=f'{axis}')
        t = r.tau
        if f.white.found:
            ax.plot(t, f.white.value / np.sqrt(t) * s_bi, ':', color=color, lw=1)
        if f.bias_instability.found:
            ax.axhline(BI_FACTOR * f.bias_instability.value * s_bi, color=color, ls='--',
                       lw=0.8)
        if f.rate_random_walk.found:
            ax.plot(t, f.rate_random_walk.value * np.sqrt(t / 3.0) * s_bi, '-.', color=color,
                    lw=1)
        if math.isfinite(gm[0]) and f.white.found:
            model = np.sqrt(f.white.value ** 2 / t + gm_avar(t, gm[0], gm[1]))
            ax.plot(t, model * s_bi, '-', color=color, lw=2, alpha=0.35)
    ax.set_xscale('log')
    ax.set_yscale('log')
    ax.grid(True, which='both', alpha=0.3)
    ax.set_xlabel('cluster time tau [s]')
    ax.set_ylabel(f'Allan deviation [{unit}]')
    ax.set_title(f'{name}: {rep.source}\n'
                 'dotted: slope -1/2 (random walk); dashed: 0.664 B floor; dash-dot: +1/2 '
                 "(rate random walk);\nwide: the filter's white + Gauss-Markov model",
                 fontsize=8)
    ax.legend()
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def write_all(out_dir, rep, command):
    """Write report.txt, fusion_imu.yaml, allan.csv, allan.json and the two plots."""
    import pathlib
    out = pathlib.Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    (out / 'report.txt').write_text(table(rep))
    (out / 'fusion_imu.yaml').write_text(yaml_snippet(rep, command))
    write_csv(out / 'allan.csv', rep)
    (out / 'allan.json').write_text(json.dumps(json_ready(summary(rep)), indent=1))
    written = ['report.txt', 'fusion_imu.yaml', 'allan.csv', 'allan.json']
    try:
        for name in ('gyro', 'accel'):
            plot(out / f'allan_{name}.png', rep, name)
            written.append(f'allan_{name}.png')
    except ImportError:
        pass                 # matplotlib is tooling only; the caller says so
    return written
