"""What the engine says about its own health, for /diagnostics (node and replay alike).

`engine_status` returns (level, message, values): level 0 OK, 1 WARN, 2 ERROR as in
diagnostic_msgs/DiagnosticStatus; values are strings keyed by name.
"""

import math

import numpy as np

OK, WARN, ERROR = 0, 1, 2


def engine_status(engine, t, last_fix_time=None, input_counts=None, max_fix_age=5.0):
    """Alignment state, covariance health, update/reject counts and the age of the last fix."""
    c = engine.counters
    values = {'alignment': engine.status.name}
    level, message = OK, 'navigating'
    degraded = getattr(engine, 'degraded', None)
    if engine.kf is None and degraded is not None:
        # a fault dropped the solution: no output until the engine navigates again
        level, message = ERROR, (f'degraded: aligning again after {degraded[0]} '
                                 f'({engine.initializer.reason})')
    elif engine.kf is None:
        level, message = WARN, f'aligning: {engine.initializer.reason}'
    else:
        P = engine.kf.P
        idx = engine.idx
        sig = np.sqrt(np.abs(np.diag(P)))
        values['sigma_horizontal_m'] = f'{math.hypot(sig[idx.POS][0], sig[idx.POS][1]):.3f}'
        values['sigma_vertical_m'] = f'{sig[idx.POS][2]:.3f}'
        values['sigma_heading_deg'] = f'{math.degrees(sig[idx.ATT][2]):.3f}'
        try:
            health = engine.kf.check()
        except Exception as exc:         # a covariance with NaN: report, never raise here
            health = f'error: {exc}'
        values['covariance'] = health
        if health != 'ok':
            level, message = ERROR if health.startswith('error') else WARN, f'covariance {health}'
    age = None if last_fix_time is None else t - last_fix_time
    values['gnss_fix_age_s'] = 'never' if age is None else f'{age:.2f}'
    if engine.kf is not None and (age is None or age > max_fix_age) and level == OK:
        level, message = WARN, 'no recent GNSS fix (dead reckoning)'
    for key in sorted(c):
        values[key] = str(c[key])
    for key, n in sorted((input_counts or {}).items()):
        values[f'input_{key}'] = str(n)
    if engine.last_event:
        values['last_event'] = engine.last_event
    recoveries = getattr(engine, 'recoveries', ())
    if recoveries:
        # the watchdog's last step (`core.watchdog`): time, step, reason
        t_r, step, reason = recoveries[-1]
        values['last_recovery'] = f'{step} at {t_r:.3f} s: {reason}'
    sat_t = engine.imu_guard.saturated_t
    if sat_t is not None and t - sat_t < 1.0 and level == OK:
        level, message = WARN, 'IMU saturated (within the last second)'
    return level, message, values
