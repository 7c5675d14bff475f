"""
The integrity monitor's reports: a verdict's key/values, its one-line message, /diagnostics.

ROS-free (strings and ints); `integrity_node` publishes them as integrity/events and
/diagnostics.
"""

from gnss_ins_fusion.msgs.integrity_session import level_of, protection_levels_known


def _m(x):
    """Format a protection level [m]: to 0.1 m, or 3 digits past 1e6 (1e300: one word)."""
    return f'{x:.1f}' if abs(x) < 1e6 else f'{x:.3g}'


def verdict_values(t, res):
    """Return the key/values of a verdict for /diagnostics and integrity/events (strings)."""
    return {'stamp': f'{t:.3f}', 'mode': res.mode, 'status': res.status,
            'test_statistic': f'{res.nis:.2f}', 'threshold': f'{res.threshold:.2f}',
            'dof': str(res.dof), 'excluded': ' '.join(res.excluded) or '-',
            'hpl_m': f'{res.hpl:.2f}', 'vpl_m': f'{res.vpl:.2f}',
            'alert': str(bool(res.alert)),
            'ramp': ' '.join(f'{s}({w:.0f}s)' for s, (w, _, _) in res.ramp.items()) or '-',
            'jump_statistic': f'{res.jump[0]:.2f}' if res.jump else '-'}


def verdict_message(res):
    """One line a supervisor can act on."""
    if res.status == 'alert' and res.screened is None:
        return f'ALERT: integrity lost ({res.mode}: test failed, nothing usable)'
    if res.status == 'alert':
        return (f'ALERT: integrity lost ({res.mode}: GNSS and INS disagree epoch after epoch; '
                'this one passed on so that the filter can recover)')
    parts = []
    if res.excluded:
        parts.append(f"excluded {', '.join(res.excluded)}")
    if res.alert:
        parts.append(f'ALERT: protection levels {_m(res.hpl)}/{_m(res.vpl)} m above the '
                     'alert limits' if res.screened is not None else 'ALERT')
    if not parts and not protection_levels_known(res):
        return (f'protection levels unavailable ({res.mode}: tested without an INS '
                'prediction)')
    if not parts:
        return f'OK ({res.mode}): HPL {_m(res.hpl)} m, VPL {_m(res.vpl)} m'
    return '; '.join(parts)


def monitor_report(session, inputs, published, guard, waiting):
    """Return the monitor's /diagnostics (level, message, values) from its session state."""
    last = session.last
    values = {} if last is None else verdict_values(*last)
    for key in sorted(session.counters):
        values[f'epochs_{key}'] = str(session.counters[key])
    for sat, n in sorted(session.excluded_by_sat.items()):
        values[f'excluded_count {sat}'] = str(n)
    for key, n in sorted(inputs.items()):
        values[f'received {key}'] = str(n)
    for key, n in sorted(published.items()):
        values[f'published {key}'] = str(n)
    values.update(guard.diagnostics())
    values['waiting_epochs'] = str(waiting)
    values['datum_known'] = str(session.datum is not None)
    level = level_of(last[1]) if last is not None else 1
    message = verdict_message(last[1]) if last is not None else 'no GNSS epoch yet'
    return level, message, values
