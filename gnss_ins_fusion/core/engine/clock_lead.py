"""
GNSS stamps that stay ahead of (or behind) the IMU clock: two clocks set apart, not a glitch.

`ClockGate` screens every measurement's stamp against the IMU clock: one stamped more than
``filter.max_lead`` ahead of the IMU is dropped (``<kind>_from_future``). When the IMU clock
alone jumps back (a driver restarted on another time base) every later fix is that far ahead
and the engine would never navigate again. `LeadRun` watches the drops: once `RUN` position
fixes in a row have come ahead by leads that agree within `SPREAD` while the IMU clock
advanced at least `MIN_SPAN` (so a stopped IMU, whose lead grows with every fix, never
qualifies), the offset in force (`time_offset.TimeOffset.applied`) is moved by their median
lead, counted ``gnss_clock_realigned`` and reported (/diagnostics WARN for `REALIGNED_HOLD`:
fixes stamped 30 s old for 2 s, a receiver flushing its buffer, realign it too, and the
good fixes after them are then dropped until they realign it back); the online estimate
then refines what latency is left.

Fixes that stay as far behind (stamped more than ``filter.max_lead`` before the IMU time at
their arrival) are a clock offset too, not a latency: no receiver delivers its fixes seconds
late, and a navigating engine could not use them (``filter.max_delay``).  The same run moves
the offset in force by their median lag: the rover of issue 15, IMU clock 4.6 s ahead, 1 Hz
fixes whose velocity (from fix differences, 4 m/s sigma at 0.35 m/s) tells the online
estimate nothing, gets 4.59 s within its first 6 fixes (the receiver's own latency, here
none, stays in it).  The fix that completes the run is moved with it, and so is what the
initializer holds from the fixes before it (`Initializer.shift_gnss_clock`: the
heading-free filter's time, the track's fixes, the course epochs), which would otherwise
pair fixes with the IMU's samples of 4.6 s before (the rover's track heading).
"""

RUN = 5            # position fixes ahead in a row
SPREAD = 0.5       # [s] their leads agree within this
MIN_SPAN = 1.0     # [s] the IMU clock advanced at least this over the run
MAX_RUN = 100      # fixes kept at most
REALIGNED_HOLD = 10.0   # [s] of IMU time /diagnostics WARN after a realignment
REALIGNED = 'GNSS clock realigned against the IMU clock'   # its fixed WARN reason


class LeadRun:
    """The run of GNSS position fixes stamped ahead of or behind the IMU (module docstring)."""

    __slots__ = ('leads', 'spread')

    def __init__(self):
        self.leads = []         # (IMU time, lead [s]) of the run
        self.spread = None      # [s] max - min of the leads of the latest realignment

    def clear(self):
        """End the run: a GNSS measurement was on time."""
        self.leads.clear()

    def add(self, t_imu, lead):
        """Add a fix ``lead`` s ahead (< 0: behind) at IMU time ``t_imu``: the shift or None."""
        leads = self.leads
        leads.append((float(t_imu), float(lead)))
        # the shortest run of the latest fixes that is RUN long and spans MIN_SPAN
        while len(leads) > RUN and leads[-1][0] - leads[1][0] >= MIN_SPAN:
            del leads[0]
        del leads[:-MAX_RUN]                 # a stopped IMU: its clock never spans MIN_SPAN
        if len(leads) < RUN:
            return None
        values = sorted(x[1] for x in leads)
        if values[-1] - values[0] > SPREAD or leads[-1][0] - leads[0][0] < MIN_SPAN:
            return None
        leads.clear()
        self.spread = values[-1] - values[0]
        return values[len(values) // 2]


class ClockGate:
    """A measurement's stamp against the IMU clock, for `InsEngine.add_measurement`."""

    __slots__ = ('engine', 'run', 't_realigned')

    def __init__(self, engine):
        self.engine = engine
        self.run = LeadRun()
        self.t_realigned = None     # IMU time of the latest realignment

    def warning(self, t):
        """Return `REALIGNED` for `REALIGNED_HOLD` s after a realignment, else None."""
        tr = self.t_realigned
        return REALIGNED if tr is not None and 0.0 <= t - tr < REALIGNED_HOLD else None

    def screen(self, meas):
        """
        Return (why, counter suffix) for a measurement to drop, or ('', '') to take it.

        Invalid (`Measurement.check`) or stamped more than ``filter.max_lead`` ahead of the
        IMU: dropped.  A GNSS fix as far ahead or behind joins the run that realigns the
        GNSS clock (`realign`); one behind is then moved onto the new clock and taken; a GNSS
        measurement on time ends the run.
        """
        why = meas.check()
        if why:
            return why, 'invalid'
        eng = self.engine
        t_now = eng.propagator.t
        gnss = meas.kind.startswith('gnss')
        if t_now is not None:
            lead, max_lead = meas.time - t_now, eng.cfg.max_lead
            if lead > max_lead:
                why = f'stamped {lead:.3f} s ahead of the IMU'
                if meas.kind == 'gnss_pos' and self.realign(t_now, lead):
                    why = f'{why}; the GNSS clock is realigned from the next one'
                return why, 'from_future'
            if gnss and lead < -max_lead:
                if meas.kind == 'gnss_pos' and self.realign(t_now, lead):
                    # as far behind: a clock, not a latency; this fix moves with the others
                    eng.time_offset.correct(meas)
                return '', ''
        if gnss:
            self.run.clear()
        return '', ''

    def realign(self, t_now, lead):
        """Move the GNSS time offset once the run says the fixes stay ahead or behind."""
        shift = self.run.add(t_now, lead)
        if shift is None:
            return False
        eng = self.engine
        eng.time_offset.realign(-shift, 0.5 * self.run.spread)
        if eng.kf is None:                     # the fixes held move onto the new clock
            eng.initializer.shift_gnss_clock(-shift)
        eng.counters['gnss_clock_realigned'] += 1
        self.t_realigned = t_now
        side = 'ahead of' if shift > 0.0 else 'behind'
        eng.last_event = f'GNSS clock realigned: fixes {abs(shift):.3f} s {side} the IMU'
        return True
