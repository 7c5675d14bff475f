"""The accuracy table: `evaluation.Metrics` as aligned text rows (the CLI's and demo's)."""

import math

import numpy as np

_ROWS = [('n_epochs', 'Epochs evaluated', '-'),
         ('horiz_rmse_m', 'Horizontal position RMSE', 'm'),
         ('vert_rmse_m', 'Vertical position RMSE', 'm'),
         ('pos3d_rmse_m', '3-D position RMSE', 'm'),
         ('horiz_max_m', 'Horizontal error max', 'm'),
         ('vel_rmse_m_s', '3-D velocity RMSE', 'm/s'),
         ('roll_rmse_deg', 'Roll RMSE', 'deg'), ('pitch_rmse_deg', 'Pitch RMSE', 'deg'),
         ('heading_rmse_deg', 'Heading RMSE', 'deg'),
         ('outage_drift_max_m', 'Outage drift max', 'm'),
         ('outage_drift_median_m', 'Outage drift median', 'm'),
         ('nees_pos_mean', 'NEES pos mean (3 dof)', '-'),
         ('nees_pos_in_band', 'NEES pos in 95% band', 'frac'),
         ('nees_full_mean', 'NEES full mean (9 dof)', '-'),
         ('nees_full_in_band', 'NEES full in 95% band', 'frac')]


def _fmt(v):
    if isinstance(v, (int, np.integer)) and not isinstance(v, bool):
        return f'{v:10d}'
    if v is None or (isinstance(v, float) and math.isnan(v)):
        return '         -'
    return f'{v:10.3f}'


def format_table(metrics):
    """Fixed-width text table of a `Metrics` (or of an `aggregate` dict: mean/median/max)."""
    if isinstance(metrics, dict):
        lines = [f'{"Metric (" + str(metrics["n_runs"]) + " runs)":<28} {"mean":>10} '
                 f'{"median":>10} {"max":>10}  unit', '-' * 68]
        for key, label, unit in _ROWS:
            s = metrics['scalars'][key]
            lines.append(f'{label:<28} {_fmt(s["mean"])} {_fmt(s["median"])} '
                         f'{_fmt(s["max"])}  {unit}')
        for name, s in metrics['mc_nees'].items():
            lines.append(f'{"MC NEES " + name + " mean":<28} {_fmt(s["mean"])} band '
                         f'[{s["lo"]:.3g}, {s["hi"]:.3g}] in band {s["in_band"]:.3f}')
        return '\n'.join(lines)
    lines = [f'{"Metric":<28} {"value":>10}  unit', '-' * 46]
    for key, label, unit in _ROWS:
        lines.append(f'{label:<28} {_fmt(getattr(metrics, key))}  {unit}')
    if not math.isnan(metrics.nees_pos_lo):
        lines.append(f'{"NEES 95% band pos / full":<28} [{metrics.nees_pos_lo:.3g}, '
                     f'{metrics.nees_pos_hi:.3g}] / [{metrics.nees_full_lo:.3g}, '
                     f'{metrics.nees_full_hi:.3g}]')
    for i, d in enumerate(metrics.outage_drift_m):
        lines.append(f'{"Outage " + str(i) + " drift":<28} {_fmt(d)}  m')
    for kind, s in metrics.nis.items():
        lines.append(f'{"NIS " + kind:<28} {_fmt(s["nis_over_dof"])}  nis/dof '
                     f'(n={s["n"]}, >95%: {s["frac_above_95"]:.3f}, '
                     f'accepted {s["accepted_frac"]:.3f})')
    return '\n'.join(lines)
