"""
IMU streams on one topic: a small sorting buffer and the choice of the one stream to use.

Several publishers on the IMU topic (a second driver, a bag played alongside, a few stray
messages), a driver that renames its frame, stamps slightly out of order, a clock that
restarts: `ImuStreams` sits before `InsEngine.add_imu` and passes on, in stamp order, the
samples of ONE stream (``emit(t, w, f, extra)``, ``extra`` what came with the sample).  It
never looks at a wall clock: what it decides depends on the stamps (and the receive times
given), so a replay decides as the node did.

Streams
    A sample continues a stream when it carries the stream's frame_id and its stamp is at
    most ``window`` before and at most ``max_gap`` after the stream's latest stamp; else it
    starts a new one (at most `MAX_STREAMS` are followed; the longest silent is dropped).
The stream in use
    The first stream seen.  Another one takes over when
    * the stream in use has been silent while the other advanced ``switch_time`` [s] of its
      own stamps: a renamed frame_id, a clock that went back or ahead and stays there (a
      looping bag, a restarted simulation), a driver that starts after a few stray messages;
    * the other has the frame_id in use and starts after the gap that ends the stream in use
      (more than ``max_gap`` after its last stamp), and goes on for `CONFIRM` samples with
      none of the stream in use in between: the same driver after a gap (the engine bridges
      the gap or resets, as for any gap);
    * or both run and the other's stamps track the receiving clock better: its offset
      (stamp - receive time) larger by more than `CLOCK_MARGIN` and not ahead of the clock
      (by at most `CLOCK_AHEAD`), for ``switch_time`` of its stamps.  A second publisher
      1.5 s behind never wins; had it come first, the real one takes over.
    Meanwhile another stream's samples are held (its last ``switch_time`` + ``window``); on
    a switch they are passed on after the last stamp passed on, or all of them when the new
    stream is more than ``jump_reset`` behind (a clock that went back: the engine resets on
    that jump).  Each switch is reported (``report(key, text)``).
Sorting
    The stream in use is passed on at once while its stamps increase.  The first sample out
    of order (by at most ``window``, and between two passed on: a sample whose stamp repeats
    one already passed on, within a quarter of the sample interval, is only rejected) is
    rejected and from then on the stream is held for ``window`` of stamps and passed on
    sorted: a fixed latency of the window, paid only by a driver that re-orders.  A repeated
    stamp is rejected.

Every sample is passed on, held (`n_held`), or rejected (``reject(reason, detail)``, the
reason one of the fixed texts below, what was measured in ``detail``).
"""

import bisect
import collections
import operator

from gnss_ins_fusion.core.engine.timeline import EPS_T

MAX_STREAMS = 4         # streams followed at once
CLOCK_MARGIN = 0.5      # [s] a better offset to the receiving clock by more than this wins
CLOCK_AHEAD = 0.25      # [s] an offset above this is not a better one (stamps ahead)
CONFIRM = 3             # samples that confirm a stream going on after a gap
_HOUSEKEEPING = 255     # streams silent for about this many samples in are dropped
_RECENT = 64            # stamps passed on kept, to tell a re-ordered sample from a repeat

OTHER_STREAM = 'sample of another stream'
BEFORE_IN_USE = 'stamp before the stream in use'
OUT_OF_ORDER = 'out of order (re-ordering from now on)'
PAST = 'stamp of a sample already used'
TOO_LATE = 'out of order beyond the re-ordering window'
REPEATED = 'repeated stamp'
WRONG_FRAME = 'frame_id not the configured one'
SWITCHED = 'IMU stream switched'
RESUMED = 'IMU stream resumed after a gap'
FRAME_CHANGED = 'IMU frame_id changed'
REORDERING = 'IMU stamps out of order: re-ordering'

_T = operator.itemgetter(0)


def _text(frame):
    return frame.decode(errors='replace') if isinstance(frame, bytes) else str(frame)


class _Stream:
    """One stream: its frame_id, latest stamp, clock offset and held samples."""

    __slots__ = ('frame', 't_last', 'offset', 'held', 'run_seq', 'run_from', 'run_n',
                 'better_from', 'seen')

    def __init__(self, frame, t, seen):
        self.frame, self.t_last, self.offset = frame, t, None
        self.held = collections.deque()
        self.run_seq = -1               # samples in use when its silent run started
        self.run_from = t               # stamp its run (the stream in use silent) began
        self.run_n = 0                  # its samples in that run
        self.better_from = None         # stamp from which its clock offset was better
        self.seen = seen                # samples in when it last had one


class ImuStreams:
    """Sorting buffer and stream arbitration for one IMU topic (module docstring)."""

    __slots__ = ('emit', 'reject', 'report', 'window', 'switch_time', 'max_gap',
                 'jump_reset', 'frame', 'active', 'streams', 'sorting', 'buf', 't_out',
                 'seq', 'n_in', 'switches', 'recent')

    def __init__(self, emit, reject, report, window=0.05, switch_time=1.0, max_gap=0.5,
                 jump_reset=1.0, frame=None):
        self.emit, self.reject, self.report = emit, reject, report
        self.window, self.switch_time = float(window), float(switch_time)
        self.max_gap, self.jump_reset = float(max_gap), float(jump_reset)
        self.frame = frame or None      # the configured frame_id (None: any)
        self.active = None              # the _Stream in use
        self.streams = []
        self.sorting = False            # the stream in use re-orders: hold for the window
        self.buf = []                   # (t, w, f, extra) held for sorting, by stamp
        self.t_out = -float('inf')      # last stamp passed on
        self.seq = 0                    # samples of the stream in use
        self.n_in = 0                   # samples in
        self.switches = 0
        self.recent = collections.deque(maxlen=_RECENT)     # stamps passed on, the latest

    def n_held(self):
        """Return how many samples are held (sorting, or waiting in another stream)."""
        return len(self.buf) + sum(len(s.held) for s in self.streams)

    def add(self, t, w, f, frame, received=None, extra=None):
        """
        Take one sample (rates, specific force) of ``frame`` at stamp ``t`` [s].

        ``received`` [s]: the receiving clock's time (None or 0: unknown); ``extra`` is passed
        on with the sample (the node: its orientation, for AHRS aiding).
        """
        self.n_in += 1
        a = self.active
        if (a is not None and frame == a.frame and a.t_last - self.window <= t
                and t <= a.t_last + self.max_gap):
            # the stream in use goes on
            self.seq += 1
            if received:
                a.offset = t - received
            if t > a.t_last:
                a.t_last = t
            if not self.seq & _HOUSEKEEPING and len(self.streams) > 1:
                self._housekeeping()
            if not self.sorting and t > self.t_out + EPS_T:
                self.t_out = t
                self.recent.append(t)
                self.emit(t, w, f, extra)
            else:
                self._sorted(t, w, f, extra)
            return
        if self.frame is not None and frame != self.frame:
            self.reject(WRONG_FRAME, f"'{_text(frame)}', configured '{_text(self.frame)}'")
            return
        if a is None:
            self.active = _Stream(frame, t, self.n_in)
            self.streams.append(self.active)
            self.seq += 1
            if received:
                self.active.offset = t - received
            self._sorted(t, w, f, extra)
            return
        self._other(t, w, f, frame, received, extra)

    def flush(self):
        """Pass on every sample held for sorting (the input stopped)."""
        buf, self.buf = self.buf, []
        for s in buf:
            self._out(s)

    def _out(self, s):
        self.t_out = s[0]
        self.recent.append(s[0])
        self.emit(*s)

    # ------------------------------------------------------------------ sorting
    def _sorted(self, t, w, f, extra):
        """Take a sample of the stream in use, out of order or while sorting."""
        if t > self.t_out - EPS_T and t <= self.t_out + EPS_T:
            return self.reject(REPEATED, f'{t:.6f} s')
        if not self.sorting:
            if t > self.t_out:
                self.t_out = t
                self.recent.append(t)
                return self.emit(t, w, f, extra)
            if self._repeats_past(t):
                return self.reject(PAST, f'{self.t_out - t:.3f} s back')
            self.sorting = True
            self.report(REORDERING, f'IMU stamps out of order ({self.t_out - t:.3f} s back): '
                        f'held {self.window:.3f} s from now on to re-order them')
            return self.reject(OUT_OF_ORDER, f'{self.t_out - t:.3f} s back')
        if t < self.t_out:
            return self.reject(TOO_LATE, f'{self.t_out - t:.3f} s before the last passed on')
        buf = self.buf
        i = bisect.bisect_left(buf, t, key=_T)
        if ((i < len(buf) and buf[i][0] - t <= EPS_T)
                or (i > 0 and t - buf[i - 1][0] <= EPS_T)):
            return self.reject(REPEATED, f'{t:.6f} s')
        buf.insert(i, (t, w, f, extra))
        limit = self.active.t_last - self.window
        while buf and buf[0][0] <= limit:
            self._out(buf.pop(0))

    def _repeats_past(self, t):
        """Tell whether ``t`` is within a quarter interval of a stamp passed on recently."""
        r = self.recent
        if len(r) < 2 or t < r[0]:
            return len(r) >= 2
        quarter = 0.25 * (r[-1] - r[0]) / (len(r) - 1)
        return min(abs(t - x) for x in r) < quarter

    # ------------------------------------------------------------------ other streams
    def _other(self, t, w, f, frame, received, extra):
        """Take a sample that does not continue the stream in use."""
        a, window = self.active, self.window
        s = None
        for st in self.streams:
            if (st is not a and st.frame == frame and st.t_last - window <= t
                    and t <= st.t_last + self.max_gap):
                s = st
                break
        if s is None:
            s = _Stream(frame, t, self.n_in)
            if len(self.streams) >= MAX_STREAMS:
                self._drop(min((st for st in self.streams if st is not a),
                               key=operator.attrgetter('seen')))
            self.streams.append(s)
        s.seen = self.n_in
        if t > s.t_last:
            s.t_last = t
        if received:
            s.offset = t - received
        if s.run_seq != self.seq or t < s.run_from:
            # the stream in use had samples since: the silent run starts again
            s.run_seq, s.run_from, s.run_n = self.seq, t, 0
        s.run_n += 1
        held = s.held
        held.append((t, w, f, extra))
        horizon = t - self.switch_time - window
        while held[0][0] < horizon:
            self._rejected(held.popleft(), s)
        if s.run_n >= CONFIRM and s.frame == a.frame and s.run_from > a.t_last + self.max_gap:
            return self._switch(s, f'the stream in use going on after a gap of '
                                   f'{s.run_from - a.t_last:.3f} s', RESUMED)
        if t - s.run_from >= self.switch_time:
            return self._switch(s, f'the stream in use silent for {self.switch_time:.1f} s '
                                   'of its stamps')
        if (s.offset is not None and a.offset is not None and s.offset <= CLOCK_AHEAD
                and s.offset - a.offset > CLOCK_MARGIN):
            if s.better_from is None or t < s.better_from:
                s.better_from = t
            if t - s.better_from >= self.switch_time:
                return self._switch(s, f'its stamps {s.offset - a.offset:.3f} s closer to '
                                       'the receiving clock')
        else:
            s.better_from = None

    def _rejected(self, sample, s):
        a = self.active
        self.reject(OTHER_STREAM, f"'{_text(s.frame)}' at {sample[0]:.3f} s, in use "
                                  f"'{_text(a.frame)}' at {a.t_last:.3f} s")

    def _drop(self, s):
        """Stop following ``s``: its held samples are rejected."""
        while s.held:
            self._rejected(s.held.popleft(), s)
        self.streams.remove(s)

    def _housekeeping(self):
        """Drop the streams silent for the last ~`_HOUSEKEEPING` samples in."""
        for s in [st for st in self.streams if st is not self.active
                  and self.n_in - st.seen > _HOUSEKEEPING]:
            self._drop(s)

    def _switch(self, s, why, key=SWITCHED):
        """Use ``s`` from now on; pass on its held samples (module docstring)."""
        old = self.active
        self.flush()
        self.sorting = False
        held = sorted(s.held, key=_T)
        s.held = collections.deque()
        s.better_from = None
        self.active = s
        self.switches += 1
        old.run_seq, old.run_from, old.run_n, old.better_from = -1, old.t_last, 0, None
        back = self.t_out - held[0][0]
        self.report(key, f"{key} to '{_text(s.frame)}' at {held[0][0]:.3f} s ({why}; "
                         f'stamps {-back:+.3f} s from the last used, '
                         f"'{_text(old.frame)}' at {self.t_out:.3f} s)")
        if s.frame != old.frame:
            self.report(FRAME_CHANGED, f"IMU frame_id changed from '{_text(old.frame)}' to "
                                       f"'{_text(s.frame)}'")
        self.recent.clear()
        if back >= self.jump_reset:
            self.t_out = -float('inf')      # the clock went back: all of it (engine resets)
        for sample in held:
            self.seq += 1
            if sample[0] > self.t_out + EPS_T:
                self._out(sample)
            else:
                self.reject(BEFORE_IN_USE, f'{self.t_out - sample[0]:.3f} s before')
