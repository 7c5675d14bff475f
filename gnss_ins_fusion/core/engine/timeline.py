"""Short state/IMU history so that late measurements are applied at their own time.

`InsEngine` mixes this in.  The engine logs every event it consumes, in order: IMU samples
``('imu', t, w, f, stationary)`` and measurements ``('meas', t, meas)``.  At a fixed cadence
(``filter.cov_interval``) it takes a checkpoint: the whole filter state at the time of the
last processed sample, after everything due at that time, together with the number of logged
events it already contains.  A measurement that arrives late is inserted into the logged
stream at its stamp; the engine restores the last checkpoint before that stamp and consumes
the logged events again from there [Groves Sec. 3.3.4, re-propagation].  Replaying is
deterministic: the same events in the same order give the same result as on-time arrival.
"""

import collections

_EPS_T = 1e-9           # [s] two stamps closer than this are the same instant
_LOG_CAP = 200_000      # events: a history longer than this is dropped (counted)


class _Checkpoint:
    """Everything needed to restart propagation at one instant."""

    __slots__ = ('t', 'nav', 'P', 'n_log')

    def __init__(self, t, nav, P, n_log):
        self.t, self.nav, self.P, self.n_log = t, nav, P, n_log


class HistoryMixin:
    """Event log, checkpoints and replay (see the module docstring)."""

    def _init_history(self):
        self._log = []
        self._checkpoints = collections.deque()
        self._replaying = False             # consuming history again: log nothing
        self._replay_pos = 0                # during a replay: events consumed so far
        self._report_meas = None            # during a replay: the one new measurement

    def _clear_history(self):
        self._log = []
        self._checkpoints.clear()

    def _log_event(self, event):
        if self._replaying:
            self._replay_pos += 1
        elif self.cfg.max_delay > 0.0:
            self._log.append(event)

    def _checkpoint(self):
        """Save a restart point at the current time and trim what is older than needed."""
        if self.cfg.max_delay <= 0.0:
            return
        cps = self._checkpoints
        n_log = self._replay_pos if self._replaying else len(self._log)
        cps.append(_Checkpoint(self._t, self._snapshot(), self.kf.P.copy(), n_log))
        if self._replaying:
            return
        if len(self._log) > _LOG_CAP:
            self.counters['history_overflow'] += 1
            self._clear_history()
            cps.append(_Checkpoint(self._t, self._snapshot(), self.kf.P.copy(), 0))
            return
        horizon = self._t - self.cfg.max_delay - 2.0 * self.cfg.cov_interval
        if len(cps) > 2 and cps[1].t < horizon:
            while len(cps) > 2 and cps[1].t < horizon:
                cps.popleft()
            cut = cps[0].n_log
            if cut:
                del self._log[:cut]
                for cp in cps:
                    cp.n_log -= cut

    def _apply_late(self, meas):
        """Insert ``meas`` into the history at its stamp and re-run from the checkpoint."""
        tm = meas.time
        if tm < self._t_start:
            # stamped before navigation started (arrived during initialization)
            self.counters[f'{meas.kind}_before_start'] += 1
            return
        cp = None
        for c in reversed(self._checkpoints):
            # strictly before: what is due at the checkpoint's own instant is inside it
            if c.t < tm - _EPS_T:
                cp = c
                break
        if cp is None or self._t - tm > self.cfg.max_delay:
            self.counters[f'{meas.kind}_too_late'] += 1
            return
        self.counters['replays'] += 1
        events = self._log[cp.n_log:]
        k = len(events)
        while k > 0 and events[k - 1][1] > tm + _EPS_T:
            k -= 1
        events.insert(k, ('meas', tm, meas))
        self._log[cp.n_log:] = events
        while self._checkpoints and self._checkpoints[-1] is not cp:
            self._checkpoints.pop()
        self._restore(cp)
        pending, self._pending = self._pending, []
        self._replaying = True
        self._replay_pos = cp.n_log
        self._report_meas = meas
        try:
            for ev in events:
                if ev[0] == 'imu':
                    self.add_imu(ev[1], ev[2], ev[3], _stationary=ev[4])
                else:
                    self.add_measurement(ev[2])
        finally:
            self._replaying = False
            self._report_meas = None
        # measurements still in the future stay queued
        self._pending = sorted(self._pending + pending, key=lambda e: (e[0], e[1]))
