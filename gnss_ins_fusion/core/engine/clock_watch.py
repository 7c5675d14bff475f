"""
The IMU clock against the receiving clock and the GNSS: a jump of the IMU's alone re-aligned.

Used by the replay (against the bag's log time) and the node (against its clock), before
`imu_streams.ImuStreams`; `ClockWatch` says how.
"""

CLOCK_CONFIRM = 20      # samples that confirm a jump of the IMU clock
CLOCK_MAX_HOLD = 1.5    # [s] of stamps held at most for a fix to judge it (filter.max_lead 2)
# [s] the least jump of the IMU clock alone that is re-aligned (under filter.time_jump_reset:
# the red team's +-0.3 and 0.8 s jumps went to the GNSS time offset and ran on the wrong clock)
CLOCK_JUMP = 0.2


class ClockWatch:
    """
    The IMU clock against the receiving clock and the GNSS: a jump of it alone is re-aligned.

    A driver that re-syncs its clock moves every later stamp by the same amount while the
    receiving clock (the bag's log time, the node's clock) and the GNSS go on.  Taken as it
    is, the engine resets on a clock that went back, the GNSS is then re-aligned to the IMU
    (`clock_lead`) and the output runs on a clock seconds off with OK diagnostics.  Here a
    sample whose offset (stamp - receive time) moved by more than ``threshold`` from the
    reference (the last sample on the clock), the receive time having gone on by less than
    half of it (no stall of the receiver, whose catch-up burst keeps the stamps' steps),
    starts a candidate; the samples on its offset (within half the threshold) are held.
    The GNSS decides (`gnss`, every fix's stamp): a fix stamped nearer the IMU's clock
    before the jump than after it says the IMU clock jumped alone; once `CLOCK_CONFIRM`
    samples are held the stamps are corrected by the jump from the candidate's first sample
    on (``correction`` [s], added to every later stamp), ``report(jump)`` is called and the
    held samples are passed on corrected.  A fix that jumped with the IMU (both sensors
    rebooted, a publisher's clock restarted, a feeder faster than the receiving clock), no
    fix within `CLOCK_MAX_HOLD` of stamps, or a sample back at the reference end the
    candidate: the samples are passed on as they came (the engine's and `ImuStreams`' own
    rules), the new offset taken as the reference but for the last case.  A sample on
    neither clock is passed on as it came and moves nothing (a flood of junk stamps between
    the samples of the stream).  A clock that goes back with the receiving clock (a looping
    bag, a restarted simulation) keeps its offset: not a jump here.
    """

    __slots__ = ('emit', 'report', 'threshold', 'correction', 'prev', 'held', 'jump',
                 'gnss_says')

    def __init__(self, emit, report, threshold=1.0):
        self.emit, self.report, self.threshold = emit, report, float(threshold)
        self.correction = 0.0           # [s] added to the stamps (the jumps re-aligned)
        self.prev = None                # (offset, receive time) of the last sample
        self.held = []                  # (t, w, f, extra) of a candidate
        self.jump = 0.0                 # [s] the candidate's jump of the offset
        self.gnss_says = None           # the candidate's verdict: 'alone', or None

    def gnss(self, stamp):
        """
        Take a GNSS fix's stamp [s]: the judge of a candidate (the class docstring).

        Nearer the IMU's stamps before the jump than after it, by half the threshold: the
        IMU clock jumped alone; else the IMU is where the GNSS is (a reboot of both, a
        restarted clock, a feeder faster than the receiving clock, a dropout).
        """
        if not self.held or self.gnss_says is not None:
            return
        d = stamp - self.held[-1][0]
        if abs(d + self.jump) + 0.5 * self.threshold < abs(d):
            self.gnss_says = 'alone'
        else:
            self._adopt()

    def add(self, t, w, f, received, extra=None):
        """Take a sample at stamp ``t`` received at ``received`` [s] (None: unknown)."""
        if not received:
            self.emit(t + self.correction, w, f, extra)
            return
        offset = t + self.correction - received
        prev = self.prev
        if prev is None:
            self.prev = (offset, received)
            self.emit(t + self.correction, w, f, extra)
            return
        off = offset - prev[0]
        if self.held:
            if abs(off - self.jump) <= 0.5 * self.threshold:
                held = self.held
                held.append((t, w, f, extra))
                if self.gnss_says == 'alone' and len(held) >= CLOCK_CONFIRM:
                    self.correction -= self.jump
                    self.prev = (prev[0], received)
                    self.report(self.jump)
                    self._release()
                elif t - held[0][0] > CLOCK_MAX_HOLD:
                    self._adopt()               # no fix to tell: as they came
                return
            if abs(off) > self.threshold:
                # on neither clock (another publisher, a corrupt stamp): as it came
                self.emit(t + self.correction, w, f, extra)
                return
            self._release()             # back on the old clock: the held ones as they came
        elif abs(off) > self.threshold:
            if received - prev[1] < 0.5 * self.threshold:
                self.jump = off
                self.gnss_says = None
                self.held.append((t, w, f, extra))
                return
        # on the clock (or after a stall of the receiver, whose catch-up burst brings the
        # offset back a sample step at a time): the reference follows
        self.prev = (offset, received)
        self.emit(t + self.correction, w, f, extra)

    def flush(self):
        """Pass on a candidate's samples as they came (the input ended)."""
        self._release()

    def _adopt(self):
        """End a candidate that is no IMU clock fault: its offset is the reference now."""
        if self.held:
            self.prev = (self.prev[0] + self.jump, self.prev[1])
        self._release()

    def _release(self):
        held, self.held = self.held, []
        for t, w, f, extra in held:
            self.emit(t + self.correction, w, f, extra)
