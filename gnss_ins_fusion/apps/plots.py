"""
Plots a person wants (tooling only: needs matplotlib, which the engine never imports).

`plot_run` draws the trajectory (against the truth and the GNSS fixes when known) and, in
time, the north, east, down and heading errors with the filter's +-3-sigma bounds; GNSS
outages are shaded red and GNSS faults orange.  Without truth the bounds alone are drawn;
without a solution (a run that never navigated) the fixes and the truth alone.
"""

import math

from gnss_ins_fusion.analysis import evaluation
from gnss_ins_fusion.core.nav import earth
import numpy as np

# (label, error column of evaluation.nav_errors = covariance index, unit scale, unit)
_PANELS = (('north error', 0, 1.0, 'm'), ('east error', 1, 1.0, 'm'),
           ('down error', 2, 1.0, 'm'), ('heading error', 8, 180.0 / math.pi, 'deg'))


def plot_run(path, est, truth=None, fixes=None, P=None, outages=(), faults=(),
             title='gnss_ins_fusion'):
    """
    Write a PNG.

    ``est``/``truth``: `evaluation.Trajectory`-like (t, lat, lon, h, vel_ned, quat_nb); ``fixes``:
    (lat, lon, h) arrays [rad, rad, m]; ``P``: (N, >=9, >=9) covariance at est.t in the POS, VEL,
    ATT order [m^2, (m/s)^2, rad^2].
    """
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt
    # the origin: the truth's start, else the estimate's, else the first fix
    n_est = len(est.t)
    if truth is not None and len(truth.t):
        lat0, lon0, h0 = truth.lat[0], truth.lon[0], truth.h[0]
    elif n_est:
        lat0, lon0, h0 = est.lat[0], est.lon[0], est.h[0]
    elif fixes is not None and len(fixes[0]):
        lat0, lon0, h0 = fixes[0][0], fixes[1][0], fixes[2][0]
    else:
        lat0 = lon0 = h0 = 0.0
    fig = plt.figure(figsize=(15, 8))
    grid = fig.add_gridspec(len(_PANELS), 2, width_ratios=(1.1, 1.0))
    ax = fig.add_subplot(grid[:, 0])
    if truth is not None:
        step = max(1, len(truth.t) // 5000)
        tr = earth.lla_to_enu(truth.lat[::step], truth.lon[::step], truth.h[::step],
                              lat0, lon0, h0)
        ax.plot(tr[:, 0], tr[:, 1], 'k-', lw=2, label='truth')
    if fixes is not None and len(fixes[0]):
        fx = earth.lla_to_enu(fixes[0], fixes[1], fixes[2], lat0, lon0, h0)
        ax.plot(fx[:, 0], fx[:, 1], '.', ms=3, color='tab:orange', label='GNSS fixes')
    if n_est:
        e = earth.lla_to_enu(est.lat, est.lon, est.h, lat0, lon0, h0).reshape(-1, 3)
        ax.plot(e[:, 0], e[:, 1], '.-' if n_est < 10 else '-', color='tab:blue', lw=1,
                label='gnss_ins_fusion')
    else:
        ax.text(0.5, 0.5, 'no navigation solution', transform=ax.transAxes, ha='center',
                color='tab:red')
    ax.set_xlabel('East [m]')
    ax.set_ylabel('North [m]')
    ax.axis('equal')
    if ax.get_legend_handles_labels()[0]:
        ax.legend()
    ax.set_title(f'{title}: trajectory (ENU about the start)')
    # time axis from the start of the run (bag stamps are often Unix times)
    t0 = float(est.t[0]) if n_est else 0.0
    err, t_err = None, est.t
    if truth is not None and n_est and len(truth.t):
        inside = (est.t >= truth.t[0]) & (est.t <= truth.t[-1])
        if inside.any():
            e_in = evaluation.Trajectory.of(est).select(inside)
            err = evaluation.nav_errors(e_in, evaluation.interpolate_truth(truth, e_in.t))
            t_err = e_in.t
    for row, (label, k, scale, unit) in enumerate(_PANELS):
        a = fig.add_subplot(grid[row, 1])
        if err is not None:
            a.plot(t_err - t0, err[:, k] * scale, color='tab:blue', lw=1, label=label)
        if P is not None and n_est:
            s3 = 3.0 * np.sqrt(np.abs(np.asarray(P)[:, k, k])) * scale
            a.plot(est.t - t0, s3, 'k--', lw=0.8, label='+-3 sigma (filter)')
            a.plot(est.t - t0, -s3, 'k--', lw=0.8)
            lim = np.nanpercentile(s3, 99) * 1.5 if s3.size else 1.0
            if err is not None and err.size:
                lim = max(lim, 1.2 * np.nanmax(np.abs(err[:, k] * scale)))
            a.set_ylim(-lim, lim)
        for i, (w0, w1) in enumerate(outages):
            a.axvspan(w0 - t0, w1 - t0, color='tab:red', alpha=0.15,
                      label='GNSS outage' if i == 0 else None)
        for i, (w0, w1) in enumerate(faults):
            a.axvspan(w0 - t0, w1 - t0, color='tab:orange', alpha=0.3,
                      label='GNSS fault' if i == 0 else None)
        a.set_ylabel(f'{label} [{unit}]')
        if row == 0:
            if a.get_legend_handles_labels()[0]:
                a.legend(loc='upper right', fontsize=8, ncol=2)
            a.set_title('errors against the truth' if err is not None
                        else 'filter uncertainty (no ground truth)' if n_est
                        else 'no navigation solution')
        if row == len(_PANELS) - 1:
            a.set_xlabel(f'time since start [s] (start stamp {t0:.1f} s)')
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)
    return path


def plot_replay(result, path):
    """Plot a `replay.ReplayResult`."""
    s = result.solution
    est = evaluation.Trajectory(t=s['t'], lat=s['lat'], lon=s['lon'], h=s['h'],
                                vel_ned=s['vel_ned'], quat_nb=s['quat_nb'])
    fixes = result.fixes if result.fixes and len(result.fixes[0]) else None
    return plot_run(path, est, truth=result.truth, fixes=fixes, P=s['P'],
                    outages=result.outages, title='replay')
