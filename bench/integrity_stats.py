"""Statistics, log lines and Stanford plots of the integrity Monte Carlo (`integrity`)."""

import math
import time

from integrity_runs import MON
import numpy as np
from scipy import stats


def binomial_interval(k, n):
    """Clopper-Pearson 95 % interval of a binomial proportion k / n."""
    lo = stats.beta.ppf(0.025, k, n - k + 1) if k > 0 else 0.0
    hi = stats.beta.ppf(0.975, k + 1, n - k) if k < n else 1.0
    return float(lo), float(hi)


def rate_row(k, n, p):
    """Return a counted rate, its interval and both against the configured probability ``p``."""
    lo, hi = binomial_interval(k, n)
    return {'count': int(k), 'epochs': int(n), 'rate': k / n, 'interval_95': [lo, hi],
            'configured': p, 'ratio': k / n / p, 'ratio_interval_95': [lo / p, hi / p]}


def seed_interval(counts, totals):
    """
    Return the 95 % interval of the mean per-seed rate (Student t over the seeds).

    Alarms cluster in time (slowly varying errors), so epochs are not independent trials,
    seeds are.
    """
    r = np.asarray(counts) / np.asarray(totals)
    half = stats.t.ppf(0.975, len(r) - 1) * r.std(ddof=1) / math.sqrt(len(r))
    return [max(float(r.mean() - half), 0.0), float(r.mean() + half)]


def fmt_rate(r):
    lo, hi = r['interval_95']
    rlo, rhi = r['ratio_interval_95']
    return (f'{r["count"]} in {r["epochs"]}: {r["rate"]:.2e} [95 % {lo:.2e}, {hi:.2e}] = '
            f'{r["ratio"]:.2f} x [{rlo:.2f}, {rhi:.2f}] the configured {r["configured"]:g}')


def stanford_plot(pl, path,
                  title='Integrity monitor, fault-free tight runs (clock-free prediction)'):
    """
    Draw the Stanford plots of the horizontal and vertical rows of ``pl``.

    Error against protection level, 2-D histogram, log colour; ``pl`` rows (h_err, v_err,
    hpl, vpl).
    """
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt
    from matplotlib.colors import LogNorm

    fig, axes = plt.subplots(1, 2, figsize=(12, 5.5))
    edges = np.logspace(-2, 2.5, 91)
    for ax, err, lev, al, name in ((axes[0], pl[:, 0], pl[:, 2], MON.hal, 'horizontal'),
                                   (axes[1], pl[:, 1], pl[:, 3], MON.val, 'vertical')):
        *_, img = ax.hist2d(np.clip(err, edges[0], None), lev, bins=[edges, edges],
                            norm=LogNorm(), cmap='viridis')
        fig.colorbar(img, ax=ax, label='epochs')
        ax.set_xscale('log')
        ax.set_yscale('log')
        ax.set_xlim(edges[0], edges[-1])
        ax.set_ylim(edges[0], edges[-1])
        ax.plot(edges, edges, 'k-', lw=1)
        ax.axhline(al, color='r', lw=0.8)
        ax.axvline(al, color='r', lw=0.8)
        ax.text(0.015, 2.0 * al, 'unavailable (PL > AL)', fontsize=8)
        ax.text(0.015, 0.5 * al, 'normal operation', fontsize=8)
        ax.text(0.5, 0.02, 'misleading\n(error > PL)', fontsize=8)
        ax.text(1.2 * al, 0.02, 'hazardously\nmisleading\n(error > AL)', fontsize=8)
        n_over = int(np.sum(err > lev))
        ax.set_title(f'{name}: {len(err)} epochs, {n_over} with error > PL, AL {al:g} m')
        ax.set_xlabel(f'{name} error of the fused solution [m]')
        ax.set_ylabel(f'{"HPL" if name == "horizontal" else "VPL"} [m]')
    fig.suptitle(title)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)      # bench/results/ (not in git)
    fig.savefig(path, dpi=110)
    plt.close(fig)


def echo(t_start, text):
    print(f'[{time.time() - t_start:5.0f} s] {text}', flush=True)


def ratio_stats(err, ref):
    """Return the median and the worst of the ratios ``err`` / ``ref``."""
    r = np.asarray(err) / np.asarray(ref)
    return {'median': float(np.median(r)), 'worst': float(r.max())}


def error_ratios(rows, clean_err):
    """
    Return the largest errors of faulty runs against the fault-free ones and the left-out.

    ``rows`` the faulty runs (err with the monitor, err_none without it, err_drop with the
    satellites left out), ``clean_err`` the fault-free runs' errors, seed by seed.
    """
    err = [r['err'] for r in rows]
    return {'error_ratio': ratio_stats(err, clean_err),
            'error_ratio_no_monitor': ratio_stats([r['err_none'] for r in rows], clean_err),
            'error_ratio_vs_left_out': ratio_stats(err, [r['err_drop'] for r in rows])}


def interval_row(flags):
    k, n = int(sum(flags)), len(flags)
    return {'count': k, 'trials': n, 'rate': k / n, 'interval_95': list(binomial_interval(k, n))}


def exceedance(pl, e, lev):
    """
    Count the epochs of ``pl`` whose error (column ``e``) exceeds its level (``lev``).

    ``pl`` rows (h_err, v_err, hpl, vpl); returns count, share, 95 % interval, largest ratio.
    """
    n = len(pl)
    k = int(np.sum(pl[:, e] > pl[:, lev]))
    return {'exceedances': k, 'fraction': k / n, 'interval_95': list(binomial_interval(k, n)),
            'err_over_pl_max': float((pl[:, e] / pl[:, lev]).max())}
