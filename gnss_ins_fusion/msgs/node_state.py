"""
The fusion node's state on its own clock (wall or sim time), for the console and /diagnostics.

`node_state` names what the node is doing from the engine and the ages of its inputs, taken
on the node's clock (never the filter's: a filter whose IMU stopped has a frozen clock), as
(level, key, text): the key is one of the fixed texts below, the text says why, with values.

    waiting for IMU        WARN   no Imu message yet
    IMU stopped            ERROR  none for ``imu_timeout`` [s]: no output
    degraded               ERROR  the engine dropped its solution (a reset), aligning again
    waiting for GNSS       WARN   not navigating, no fix yet
    GNSS stopped           WARN   fixes came, none for ``gnss_timeout``: dead reckoning /
                                  no alignment
    aligning               WARN   the initializer's reason
    not a ground vehicle   WARN   aligning as a pedestrian after NHC failed on a walk
                                  (`core.engine.lockout.GaitCheck`): set vehicle.kind
    lost                   ERROR  navigating with a horizontal sigma above `LOST_SIGMA`: the
                                  output is no longer a position (long dead reckoning)
    heading not observable WARN   navigating with an engine status other than NAVIGATING
                                  (a heading-free mode) or a heading sigma above
                                  `HEADING_SIGMA_WARN`
    inconsistent           WARN   the windowed NIS of a measurement kind above its chi-square
                                  bound (`windowed_nis`); ERROR above `NIS_ERROR` x dof
    recovered              WARN   navigating again, for `RECOVERED_FOR` [s] after a reset
    navigating             OK

`StateLog` turns its changes into console lines: one per change, at most one per key every
``interval`` seconds (wall time), a reset always (with its reason).
"""

import math

from gnss_ins_fusion.core.engine.watchdog import Health
from gnss_ins_fusion.core.filter.distributions import chi2_isf
from gnss_ins_fusion.msgs.rate_limit import RateLimit

OK, WARN, ERROR = 0, 1, 2
HEADING_SIGMA_WARN = 10.0  # [deg] a larger heading sigma: heading not observable yet
LOST_SIGMA = 100.0         # [m] a larger horizontal sigma: lost
NIS_WINDOW = 20            # measurements per kind in the windowed NIS
NIS_HORIZON = 30.0         # [s] of filter time the window reaches back at most
NIS_MIN = 5                # measurements needed to judge a kind
P_NIS = 1e-3               # false-alarm probability of the windowed NIS test
NIS_ERROR = 10.0           # mean NIS / dof above this: ERROR
RECOVERED_FOR = 10.0       # [s] WARN 'recovered' after navigating again

# the watchdog's own windowed NIS per kind, when the engine has one (feature-detected once)
_HEALTH_NIS = 'nis_window' in dir(Health)


def windowed_nis(engine):
    """
    Return {kind: (mean NIS / dof, measurements)} over each kind's recent updates.

    The watchdog's (``health.nis_window``) when the engine keeps one, else from the engine's
    last innovation records: up to `NIS_WINDOW` per kind within `NIS_HORIZON` s, rejected
    ones included (the gate alone would hide how far off the filter is).
    """
    if _HEALTH_NIS:
        nis = engine.health.nis_window
        return dict(nis() if callable(nis) else nis)
    t = engine.time
    sums = {}
    for rec in reversed(engine.records):
        if t is not None and rec.time < t - NIS_HORIZON:
            break
        s = sums.setdefault(rec.kind, [0.0, 0, 0])
        if s[2] < NIS_WINDOW and rec.dof > 0 and math.isfinite(rec.nis):
            s[0] += rec.nis
            s[1] += rec.dof
            s[2] += 1
    return {k: (s[0] / s[1], s[2]) for k, s in sums.items() if s[1]}


def nis_verdict(nis):
    """Return (level, text) of a `windowed_nis` result: the worst kind, or (OK, '')."""
    level, text, worst = OK, '', 0.0
    for kind, (ratio, n) in sorted(nis.items()):
        if n < NIS_MIN or not math.isfinite(ratio):
            continue
        # the sum of the n NIS against its chi-square bound, taken with one degree of freedom
        # per measurement (the widest bound per dof: no false alarm from a 3-D kind)
        bound = chi2_isf(P_NIS, n) / n
        if ratio > bound and ratio > worst:
            worst = ratio
            level = ERROR if ratio > NIS_ERROR else WARN
            # (two decimals: the demo's 1 % over read "2.0 over 30 (bound 2.0)")
            text = (f'windowed NIS / dof of {kind} {ratio:.2f} over {n} (above its bound '
                    f'{bound:.2f}): the filter disagrees with its measurements')
    return level, text


def heading_sigma_deg(engine):
    """Return the heading sigma [deg] of a navigating engine, else None."""
    if engine.kf is None:
        return None
    a = engine.idx.ATT.start + 2
    return math.degrees(math.sqrt(abs(float(engine.kf.P[a, a]))))


def node_state(engine, imu_age, fix_age, imu_timeout, gnss_timeout, since_recovery=None):
    """
    Return (level, key, text) of the node (module docstring).

    ``imu_age``, ``fix_age`` [s] on the node's clock since the last Imu / fix message (None:
    none yet); ``since_recovery`` [s] since navigating again after a reset (None: no reset).
    """
    if imu_age is None:
        return WARN, 'waiting for IMU', 'no Imu message yet'
    if imu_age > imu_timeout:
        return ERROR, 'IMU stopped', f'no Imu message for {imu_age:.1f} s: no output'
    gnss_stopped = fix_age is not None and fix_age > gnss_timeout
    if engine.kf is None:
        degraded = engine.degraded
        motion = getattr(engine.health, 'motion_fault', None)
        if motion is not None:
            return WARN, 'not a ground vehicle', f'{motion} ({engine.initializer.reason})'
        if degraded is not None:
            return ERROR, 'degraded', (f'aligning again after {degraded[0]} '
                                       f'({engine.initializer.reason})')
        if fix_age is None:
            return WARN, 'waiting for GNSS', 'no GNSS fix yet'
        if gnss_stopped:
            return WARN, 'GNSS stopped', f'no GNSS fix for {fix_age:.1f} s: cannot align'
        return WARN, 'aligning', engine.initializer.reason
    P, pos = engine.kf.P, engine.idx.POS.start
    sigma_h = math.sqrt(abs(float(P[pos, pos])) + abs(float(P[pos + 1, pos + 1])))
    if sigma_h > LOST_SIGMA:
        return ERROR, 'lost', (f'horizontal sigma {sigma_h:.0f} m' + (
            f', no GNSS fix for {fix_age:.1f} s' if gnss_stopped else ''))
    if gnss_stopped:
        return WARN, 'GNSS stopped', f'no GNSS fix for {fix_age:.1f} s: dead reckoning'
    status = engine.status.name
    sigma = heading_sigma_deg(engine)
    if status != 'NAVIGATING' or sigma > HEADING_SIGMA_WARN:
        return WARN, 'heading not observable', (f'{status.lower()}, heading sigma '
                                                f'{sigma:.1f} deg')
    level, text = nis_verdict(windowed_nis(engine))
    if level:
        return level, 'inconsistent', text
    if since_recovery is not None and since_recovery < RECOVERED_FOR:
        return WARN, 'recovered', f'navigating again {since_recovery:.1f} s after a reset'
    return OK, 'navigating', 'navigating'


class StateLog:
    """
    Console lines for the node's state changes (module docstring).

    ``info``, ``warn``: callables taking one line (a logger's info and warning).
    """

    def __init__(self, info, warn, interval=5.0):
        self.info, self.warn = info, warn
        self.key = None
        self.resets = 0
        self.degraded_for = None          # the reason of the last reset, until navigating
        self._limit = RateLimit(interval)
        self._suppressed = {}             # key -> changes not logged since

    def update(self, engine, state, now):
        """Log a reset, a recovery, a change of ``state`` (`node_state`); ``now``: node clock."""
        level, key, text = state
        resets = engine.counters.get('resets', 0)
        if resets != self.resets:
            self.resets = resets
            self.degraded_for = engine.degraded[0] if engine.degraded else engine.last_event
            self._say('reset', WARN, f'reset: {self.degraded_for}', force=True)
        if self.degraded_for is not None and engine.kf is not None:
            self._say('recovered', WARN, f'recovered: navigating again after '
                                         f'{self.degraded_for}', force=True)
            self.degraded_for = None
        if key != self.key:
            self.key = key
            self._say(key, level, f'{key}: {text}' if text != key else key)

    def _say(self, key, level, line, force=False):
        if not self._limit.allow(key, force):
            self._suppressed[key] = self._suppressed.get(key, 0) + 1
            return
        n = self._suppressed.pop(key, 0)
        if n:
            line += f' ({n} changes to this state not logged)'
        if level == OK:        # two call sites: rclpy's loggers fix a severity per site
            self.info(line)
        else:
            self.warn(line)


def worst(a, b):
    """Return the worse of two (level, message) pairs (the first on a tie)."""
    return b if b[0] > a[0] else a
