"""
The engine's timeline: measurements waiting for the IMU, checkpoints, late-measurement replay.

The engine logs every event it consumes, in order: IMU samples ``('imu', t, w, f,
stationary)`` and measurements ``('meas', t, meas)``.  At a fixed cadence
(``filter.cov_interval``) it takes a checkpoint: the whole filter state at the time of the
last processed sample, after everything due at that time, together with the number of logged
events it already contains.  A measurement that arrives late is inserted into the logged
stream at its stamp; the engine restores the last checkpoint before that stamp and consumes
the logged events again from there [Groves Sec. 3.3.4, re-propagation].  Replaying is
deterministic: the same events in the same order give the same result as on-time arrival.
During a replay only the one new measurement is counted and reported (`Timeline.reports`).
"""

import bisect
import collections

EPS_T = 1e-9            # [s] two stamps closer than this are the same instant
_LOG_CAP = 200_000      # events: a history longer than this is dropped (counted)
MAX_PENDING = 1000      # measurements waiting for the IMU to reach their stamp


def save_fields(part, names):
    """Return the fields ``names`` of ``part`` as a named record (a dict)."""
    return {name: getattr(part, name) for name in names}


def load_fields(part, saved):
    """Set the fields of a `save_fields` record back on ``part``."""
    for name, value in saved.items():
        setattr(part, name, value)


class Checkpoint:
    """Everything needed to restart propagation at one instant, by part."""

    __slots__ = ('t', 'nominal', 'propagator', 'constraints', 'health', 'cp_t', 'P', 'n_log')

    def __init__(self, t, nominal, propagator, constraints, health, cp_t, P, n_log):
        self.t, self.nominal, self.propagator = t, nominal, propagator
        self.constraints, self.health, self.cp_t = constraints, health, cp_t
        self.P, self.n_log = P, n_log


class Timeline:
    """Pending measurements, event log, checkpoints and replay (module docstring)."""

    __slots__ = ('log', 'checkpoints', 'replaying', 'replay_pos', 'report_meas', 'pending',
                 'seq', 'log_on', 'cp_due', 'cp_t', 'max_delay', 'cov_interval')

    def __init__(self, cfg):
        self.log = []
        self.checkpoints = collections.deque()
        self.replaying = False          # consuming history again: log nothing
        self.replay_pos = 0             # during a replay: events consumed so far
        self.report_meas = None         # during a replay: the one new measurement
        self.pending = []               # (time, seq, meas) not yet reached by the IMU
        self.seq = 0
        self.log_on = cfg.max_delay > 0.0          # history kept for late measurements
        self.cp_due = cfg.cov_interval - EPS_T     # checkpoint/covariance epoch interval
        self.cp_t = None                # time of the last checkpoint
        self.max_delay = cfg.max_delay
        self.cov_interval = cfg.cov_interval

    def reports(self, meas):
        """
        Tell whether what ``meas`` causes is counted and reported.

        Always, except during a replay of the history, where only the new measurement is.
        """
        return not self.replaying or meas is self.report_meas

    def clear(self):
        """Forget the history (a start or a reset)."""
        self.log = []
        self.checkpoints.clear()

    def log_event(self, event):
        """Log one consumed event (counted only, during a replay)."""
        if self.replaying:
            self.replay_pos += 1
        elif self.log_on:
            self.log.append(event)

    def queue(self, meas):
        """
        Keep ``meas`` until the IMU reaches its stamp.

        Return the measurement dropped when the queue is full (the one furthest in the future),
        else None.
        """
        self.seq += 1
        bisect.insort(self.pending, (meas.time, self.seq, meas), key=lambda e: (e[0], e[1]))
        if len(self.pending) > MAX_PENDING:
            return self.pending.pop()[2]
        return None

    def checkpoint(self, t, take):
        """
        Save a restart point at ``t`` and trim what is older than needed.

        ``take(n_log)`` builds the `Checkpoint`.  Return True when the history overflowed (then
        cleared, and started again from this point).
        """
        if not self.log_on:
            return False
        cps = self.checkpoints
        n_log = self.replay_pos if self.replaying else len(self.log)
        cps.append(take(n_log))
        if self.replaying:
            return False
        if len(self.log) > _LOG_CAP:
            self.clear()
            cps.append(take(0))
            return True
        horizon = t - self.max_delay - 2.0 * self.cov_interval
        if len(cps) > 2 and cps[1].t < horizon:
            while len(cps) > 2 and cps[1].t < horizon:
                cps.popleft()
            cut = cps[0].n_log
            if cut:
                del self.log[:cut]
                for cp in cps:
                    cp.n_log -= cut
        return False

    def restart_point(self, tm, t_now):
        """
        Return the last checkpoint strictly before ``tm``, or None.

        What is due at a checkpoint's own instant is inside it; None when there is none or ``tm``
        is too late.
        """
        for cp in reversed(self.checkpoints):
            if cp.t < tm - EPS_T:
                return cp if t_now - tm <= self.max_delay else None
        return None

    def replay(self, meas, cp, restore, add_imu, add_measurement):
        """
        Insert ``meas`` into the history at its stamp and consume the events again from ``cp``.

        ``restore(cp)`` puts the engine back there first.
        """
        tm = meas.time
        events = self.log[cp.n_log:]
        k = len(events)
        while k > 0 and events[k - 1][1] > tm + EPS_T:
            k -= 1
        events.insert(k, ('meas', tm, meas))
        self.log[cp.n_log:] = events
        while self.checkpoints and self.checkpoints[-1] is not cp:
            self.checkpoints.pop()
        restore(cp)
        pending, self.pending = self.pending, []
        self.replaying = True
        self.replay_pos = cp.n_log
        self.report_meas = meas
        try:
            for ev in events:
                if ev[0] == 'imu':
                    add_imu(ev[1], ev[2], ev[3], _stationary=ev[4])
                else:
                    add_measurement(ev[2])
        finally:
            self.replaying = False
            self.report_meas = None
        # measurements still in the future stay queued
        self.pending = sorted(self.pending + pending, key=lambda e: (e[0], e[1]))
