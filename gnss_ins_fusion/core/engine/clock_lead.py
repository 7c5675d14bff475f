"""
GNSS stamps that stay ahead of (or behind) the IMU clock: two clocks set apart, not a glitch.

The engine drops a GNSS measurement stamped more than ``filter.max_lead`` ahead of the IMU
(`InsEngine.add_measurement`).  When the IMU clock alone jumps back (a driver restarted on
another time base) every later fix is that far ahead and the engine would never navigate
again.  `FutureLead` watches the drops: once `RUN` position fixes in a row have come ahead
by leads that agree within `SPREAD` while the IMU clock advanced at least `MIN_SPAN` (so a
stopped IMU, whose lead grows with every fix, never qualifies), the offset in force
(`time_offset.TimeOffset.applied`) is moved by their median lead, counted
``gnss_clock_realigned`` and reported; the online estimate then refines what latency is left.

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


class FutureLead:
    """The run of GNSS position fixes stamped ahead of the IMU (module docstring)."""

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
