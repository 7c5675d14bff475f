"""
What the engine says about its own health, for /diagnostics (node and replay alike).

`engine_status` returns (level, message, values): level 0 OK, 1 WARN, 2 ERROR as in
diagnostic_msgs/DiagnosticStatus; values are strings keyed by name.
"""

import math

from gnss_ins_fusion.core.engine.imu_guard import SAT_FAIL
import numpy as np

OK, WARN, ERROR = 0, 1, 2


def engine_status(engine, t, last_fix_time=None, input_counts=None, max_fix_age=5.0,
                  fix_age=None):
    """
    Alignment state, covariance health, update/reject counts and the age of the last fix.

    The age is ``fix_age`` [s] when given (the node: on its own clock), else ``t`` minus
    ``last_fix_time``; never negative (a clock that went back).
    """
    c = engine.counters
    values = {'alignment': engine.status.name}
    level, message = OK, 'navigating'
    degraded = getattr(engine, 'degraded', None)
    motion = getattr(engine.health, 'motion_fault', None)
    if engine.kf is None and motion is not None:
        # aligning again as a pedestrian (`watchdog.Health._not_ground`): the hint is the news
        level, message = WARN, f'{motion} ({engine.initializer.reason})'
    elif engine.kf is None and degraded is not None:
        # a fault dropped the solution: no output until the engine navigates again
        level, message = ERROR, (f'degraded: aligning again after {degraded[0]} '
                                 f'({engine.initializer.reason})')
    elif engine.kf is None:
        level, message = WARN, f'aligning: {engine.initializer.reason}'
    if engine.kf is None and getattr(engine, 'has_output', False):
        # heading-free output (`core.init.initializer`): position and velocity, no heading
        _sigma_values(values, engine.covariance(), engine.idx)
        if degraded is None and motion is None:
            message = engine.initializer.reason
    elif engine.kf is not None:
        _sigma_values(values, engine.kf.P, engine.idx)
        try:
            health = engine.kf.check()
        except Exception as exc:         # a covariance with NaN: report, never raise here
            health = f'error: {exc}'
        values['covariance'] = health
        if health != 'ok':
            level, message = ERROR if health.startswith('error') else WARN, f'covariance {health}'
    if fix_age is not None:
        age = max(0.0, fix_age)
    else:
        age = None if last_fix_time is None else max(0.0, t - last_fix_time)
    values['gnss_fix_age_s'] = 'never' if age is None else f'{age:.2f}'
    if engine.kf is not None and (age is None or age > max_fix_age) and level == OK:
        level, message = WARN, 'no recent GNSS fix (dead reckoning)'
    for part in ('mounting', 'time_offset', 'fix_correlation', 'odo_scale'):
        # IMU-to-vehicle mounting, IMU-GNSS time offset, correlated fix errors, odometry
        # scale (`core.engine.mounting`, `.time_offset`, `core.filter.whiteness`, `.odo_scale`)
        values.update(getattr(engine, part).values() if hasattr(engine, part) else {})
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
    warning = engine.health.warning
    if warning is not None and level == OK:
        # the GNSS disagrees with the INS (a refused reset, rejected fixes), or the adaptive
        # process noise is at its bound (`core.engine.watchdog.Health.warning`)
        level, message = WARN, warning
    fix_corr = getattr(engine, 'fix_correlation', None)
    if fix_corr is not None and engine.kf is not None and fix_corr.warning and level == OK:
        # fixes correlated in time while the filter takes them as white (`whiteness`)
        level, message = WARN, fix_corr.warning
    turn = engine.updater.turn.warning() if hasattr(engine, 'updater') else None
    if turn is not None and level == OK:
        # turning before the time offset is measured: the heading may be off (`toff_turn`)
        level, message = WARN, turn
    sat_t = engine.imu_guard.saturated_t
    if engine.imu_guard.sat_long and level < ERROR:
        level, message = ERROR, (f'IMU saturated for {SAT_FAIL:g} s or more: stuck at its '
                                 'rail or moved beyond its range; aligning again when it '
                                 'recovers')
    elif sat_t is not None and t - sat_t < 1.0 and level == OK:
        level, message = WARN, 'IMU saturated (within the last second)'
    return level, message, values


IMU_CLOCK_FAULT = 'IMU clock jumped against the receiving clock: stamps re-aligned'


def imu_clock_jump(engine, jump):
    """
    Report a jump of the IMU clock that `clock_watch.ClockWatch` re-aligned.

    Counted (``imu_clock_jumps``), the last event gives the jump, and /diagnostics is WARN
    with a fixed message (`IMU_CLOCK_FAULT`) from then on: the output runs on the IMU's
    stamps corrected by the receiving clock, not on its own.
    """
    engine.counters['imu_clock_jumps'] += 1
    engine.last_event = (f'IMU clock jumped {jump:+.3f} s against the receiving clock: its '
                         'stamps re-aligned to it')
    engine.health.clock_fault = IMU_CLOCK_FAULT


def status_message(status_cls, key_value_cls, level, name, message, values):
    """
    Build a diagnostic_msgs/DiagnosticStatus of ``values`` (rclpy's or rosbags' classes).

    The level is a byte (rclpy, rosbags for Jazzy) or an int where the class says so.
    """
    byte = isinstance(getattr(status_cls, 'OK', b''), bytes)
    return status_cls(level=bytes([level]) if byte else level, name=name, message=message,
                      hardware_id='gnss_ins_fusion',
                      values=[key_value_cls(key=k, value=v) for k, v in values.items()])


def _sigma_values(values, P, idx):
    """Add the horizontal, vertical and heading 1-sigma of ``P`` to ``values`` (strings)."""
    sig = np.sqrt(np.abs(np.diag(P)))
    values['sigma_horizontal_m'] = f'{math.hypot(sig[idx.POS][0], sig[idx.POS][1]):.3f}'
    values['sigma_vertical_m'] = f'{sig[idx.POS][2]:.3f}'
    values['sigma_heading_deg'] = f'{math.degrees(sig[idx.ATT][2]):.3f}'


def with_node_state(level, message, values, state):
    """
    Return (level, message) with the node's ``state`` (level, key, text) on the engine's.

    The state's key goes to ``values['state']``; it sets the level and message when it is at
    least as bad as the engine's (`node_state.node_state`).
    """
    values['state'] = state[1]
    if state[0] >= level:
        return state[0], (state[1] if state[2] == state[1] else f'{state[1]}: {state[2]}')
    return level, message


class FusionReport:
    """
    The fusion node's /diagnostics key/values: the engine's status and what changed since.

    Since the last report: the input rates on the node's clock, the processing time per IMU
    sample, and the inputs rejected (a warning with the commonest reason).  The node's own
    state (`node_state.node_state`: inputs stopped, inconsistency, heading, a reset) sets the
    level and message when it is at least as bad as the engine's.
    """

    def __init__(self):
        self._prev = (None, {})
        self._rejected_prev = {}

    def __call__(self, engine, last_fix, inputs, now, guard, imu_stats, state=None,
                 ages=None, extra=None):
        """
        Return (level, message, values); ``imu_stats``: (samples, total [s], longest [s]).

        ``state``: (level, key, text) of the node; ``ages``: {input: age [s] on the node's
        clock, None before the first}; ``extra``: more values.
        """
        t = engine.time if engine.time is not None else 0.0
        ages = ages or {}
        level, message, values = engine_status(engine, t, last_fix, inputs,
                                               fix_age=ages.get('fix'))
        if state is not None:
            level, message = with_node_state(level, message, values, state)
        for key, age in sorted(ages.items()):
            if key != 'fix':
                values[f'{key}_age_s'] = 'never' if age is None else f'{max(age, 0.0):.2f}'
        values.update(extra or {})
        t_prev, n_prev = self._prev
        if t_prev is not None and now < t_prev:
            t_prev = None                  # the node's clock went back (sim time restarted)
        if t_prev is not None and now > t_prev:
            for key, n in sorted(inputs.items()):
                values[f'rate_{key}_hz'] = f'{(n - n_prev.get(key, 0)) / (now - t_prev):.1f}'
        self._prev = (now, dict(inputs))
        n, total, longest = imu_stats
        if n:
            values['imu_processing_mean_us'] = f'{1e6 * total / n:.0f}'
            values['imu_processing_max_ms'] = f'{1e3 * longest:.2f}'
        values.update(guard.diagnostics())
        total = sum(guard.rejected.values())
        fresh = {k: n - self._rejected_prev.get(k, 0) for k, n in guard.rejected.items()
                 if n > self._rejected_prev.get(k, 0)}
        self._rejected_prev = dict(guard.rejected)
        if fresh and level == OK:
            key = max(fresh, key=fresh.get)
            level, message = WARN, (f'inputs rejected: {sum(fresh.values())} since the last '
                                    f'report ({key}: {fresh[key]}); {total} in all')
        return level, message, values
