"""Plots a person wants (tooling only: needs matplotlib, which the engine never imports).

`plot_run` draws the trajectory (against the truth and the GNSS fixes when known) and the
horizontal error with the filter's 3-sigma bound, GNSS outages shaded.
"""

import numpy as np

from gnss_ins_fusion.core import earth


def plot_run(path, est, truth=None, fixes=None, metrics=None, P=None, outages=(),
             title='gnss_ins_fusion'):
    """Write a PNG.  ``est``/``truth``: objects with t, lat, lon, h arrays; ``fixes``:
    (lat, lon, h) arrays [rad, rad, m]; ``P``: (N, >=2, >=2) covariance at est.t."""
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt
    ref = truth if truth is not None else est
    lat0, lon0, h0 = ref.lat[0], ref.lon[0], ref.h[0]
    e = earth.lla_to_enu(est.lat, est.lon, est.h, lat0, lon0, h0)
    fig, ax = plt.subplots(1, 2, figsize=(13, 5.5))
    if truth is not None:
        step = max(1, len(truth.t) // 5000)
        tr = earth.lla_to_enu(truth.lat[::step], truth.lon[::step], truth.h[::step],
                              lat0, lon0, h0)
        ax[0].plot(tr[:, 0], tr[:, 1], 'k-', lw=2, label='truth')
    if fixes is not None and len(fixes[0]):
        fx = earth.lla_to_enu(fixes[0], fixes[1], fixes[2], lat0, lon0, h0)
        ax[0].plot(fx[:, 0], fx[:, 1], '.', ms=3, color='tab:orange', label='GNSS fixes')
    ax[0].plot(e[:, 0], e[:, 1], '-', color='tab:blue', lw=1, label='gnss_ins_fusion')
    ax[0].set_xlabel('East [m]')
    ax[0].set_ylabel('North [m]')
    ax[0].axis('equal')
    ax[0].legend()
    ax[0].set_title(f'{title}: trajectory (ENU about the start)')
    # time axis from the start of the run (bag stamps are often Unix times)
    t0 = float(est.t[0]) if len(est.t) else 0.0
    if metrics is not None and 'horiz_err_m' in metrics.series:
        t = metrics.series['t']
        ax[1].plot(t - t0, metrics.series['horiz_err_m'], color='tab:blue',
                   label='horizontal error')
        if P is not None:
            k = np.clip(np.searchsorted(est.t, t), 0, len(est.t) - 1)
            ax[1].plot(t - t0, 3.0 * np.sqrt(P[k, 0, 0] + P[k, 1, 1]), 'k--', lw=1,
                       label='3-sigma (filter)')
        ax[1].set_title('Horizontal position error')
    elif P is not None:
        ax[1].plot(est.t - t0, 3.0 * np.sqrt(P[:, 0, 0] + P[:, 1, 1]), 'k-', lw=1,
                   label='3-sigma horizontal (filter)')
        ax[1].set_title('Filter uncertainty (no ground truth)')
    for i, (a, b) in enumerate(outages):
        ax[1].axvspan(a - t0, b - t0, color='tab:red', alpha=0.15,
                      label='GNSS outage' if i == 0 else None)
    ax[1].set_xlabel(f'time since start [s] (start stamp {t0:.1f} s)')
    ax[1].set_ylabel('[m]')
    ax[1].legend()
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def plot_replay(result, path):
    """Plot a `replay.ReplayResult`."""
    from types import SimpleNamespace
    s = result.solution
    est = SimpleNamespace(t=s['t'], lat=s['lat'], lon=s['lon'], h=s['h'])
    fixes = result.fixes if result.fixes and len(result.fixes[0]) else None
    return plot_run(path, est, truth=result.truth, fixes=fixes, metrics=result.metrics,
                    P=s['P'], outages=result.outages, title='replay')
