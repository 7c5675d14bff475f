"""
Checks on input messages that need more than the message itself.

Also the one way rejections are counted and reported (the node and the replay share it; no
ROS imports).

Header rules, per topic (`InputGuard.header`):
* a nanosec outside [0, 1e9) is not a builtin_interfaces/Time at all: rejected as malformed
  (never read as a stamp seconds ahead, which would look like a clock jump);
* a stamp of exactly zero is a driver that did not fill the header: rejected;
* an implausible stamp is from a broken clock (a year-2100 stamp wrapped to 1963): rejected.
  That is a negative one; one before 2000-01-01 on a topic whose stamps were after it, or
  from 1980 (the GPS epoch) to 2000; one more than `FAR_AHEAD` (a day) after a receiving
  clock (the node's clock, a bag's log time) that is after 2000.  Stamps before 1980 on a
  topic never seen after 2000 are a zero-based clock (sim time from 0, the simulator's
  streams and bags from 1000 s, also on a node that runs on the wall clock): taken;
* a stamp more than ``max_ahead`` [s] after the time the message was received (the node's
  clock; in a bag, its log time) is from a wrong clock: rejected, unless the receiving
  clock is before 2000 and the stamp after it (no common time base to compare);
* the frame_id must be the one configured for the topic; when none is configured, the one
  in use (at first, the first one seen).  A different one (a second driver on the topic, a
  sensor in another frame) is rejected, because without tf the node cannot move it into the
  right one, until it has been the only frame_id on the topic for ``switch_time`` [s] of its
  own stamps: then it is the one in use (a driver renamed its frame, or a few stray messages
  came first), reported once (`frame_changes`).  A frame_id of None skips the check (the IMU:
  `core.engine.imu_streams` arbitrates its streams);
* with ``once`` (the GNSS fixes, velocities and observation tables, the wheel odometry: every
  topic but the IMU's, whose repeats `imu_streams` rejects), a stamp equal to the one of a
  message already passed on the topic (one of the last `RECENT`, adjacent or not) is the
  same measurement delivered again (a driver that republishes, a bag merged twice, a bridge
  that duplicates or re-sends late): rejected, never used as an independent measurement.
  When the clock goes back (a looping bag, a restarted sim clock: `BACK_SAMPLES` IMU stamps
  in a row more than `JUMP_BACK` behind the newest), the stamps remembered are forgotten:
  the same stamps come again as new measurements.

Every rejection is counted by (topic, reason) and warned about at most once every
``warn_interval`` seconds of wall time per (topic, reason).  The reason is a FIXED text (the
key of the count, of the warning and of the /diagnostics value); what was measured (how far
ahead, which frame_id) is the detail, in the warning's text and the /diagnostics value only.
At most `MAX_KEYS` keys are kept: further reasons are counted under '<topic>: other'.  A
message used with a repair (an unknown covariance replaced by the configured default) is
counted in ``repaired``.
"""

import collections
import datetime
import time

from gnss_ins_fusion.msgs.rate_limit import RateLimit

MAX_KEYS = 48                   # distinct rejection / repair keys kept (bounded /diagnostics)
AHEAD = 'stamp ahead of the receiving clock'
ZERO_STAMP = 'zero stamp (header not filled)'
OTHER_FRAME = 'frame_id not the one in use'
IMPLAUSIBLE = 'implausible stamp (before 2000, or a day ahead)'
MALFORMED = 'malformed stamp (nanosec not in [0, 1e9))'
DUPLICATE = 'duplicate stamp (the same as one already taken)'
# stamps remembered per topic for ``once``: a copy re-sent after newer messages (A, B, A) was
# used twice, through the late-measurement replay (red-team rt16 N5: 213 updates for 107
# fixes, NEES 0.97 -> 1.49); 64 is 6 s of 10 Hz fixes, past filter.max_delay's default
RECENT = 64
# [s], [samples]: IMU stamps this far behind the newest, this many in a row, are a clock that
# went back (the engine's filter.time_jump_reset default is 1 s); a second publisher whose
# samples interleave never makes such a run
JUMP_BACK = 1.0
BACK_SAMPLES = 10
UNDECODABLE = 'undecodable'
NSEC = 1_000_000_000            # nanoseconds a second: a nanosec is below it
EPOCH_2000 = 946684800.0        # [s] 2000-01-01T00:00:00Z, Unix time
EPOCH_1980 = 315964800.0        # [s] 1980-01-06T00:00:00Z, the GPS epoch, Unix time
FAR_AHEAD = 86400.0             # [s] a stamp this far after the receiving clock: implausible
WRONG_FRAME = 'frame_id not the configured one'


class Reason(str):
    """A fixed rejection reason (a str: the key) with what was measured (``detail``)."""

    def __new__(cls, reason, detail=''):
        obj = super().__new__(cls, reason)
        obj.detail = detail
        return obj


def _date(t):
    """Return the UTC date of Unix time ``t`` [s] as text (any value, for a message)."""
    try:
        return datetime.datetime.fromtimestamp(t, datetime.timezone.utc).strftime('%Y-%m-%d')
    except (OverflowError, OSError, ValueError):
        return 'out of range'


def _text(frame_id):
    return frame_id.decode(errors='replace') if isinstance(frame_id, bytes) else frame_id


class InputGuard:
    """
    Per-topic header checks and rejection counting (see the module docstring).

    ``expected_frames``: {topic: frame_id}, '' or absent to take the one in use;
    ``warn``: a callable taking one line (a logger's warning), or None for silence;
    ``switch_time`` [s]: how long another frame_id must be the only one on a topic to be
    taken (module docstring).
    """

    def __init__(self, expected_frames=None, max_ahead=1.0, warn=None, warn_interval=5.0,
                 switch_time=1.0):
        self.expected = {k: v for k, v in (expected_frames or {}).items() if v}
        self.max_ahead = float(max_ahead)
        self.warn = warn
        self._limit = RateLimit(warn_interval)
        self.switch_time = float(switch_time)
        self.rejected = collections.Counter()        # 'topic: reason' -> count
        self.repaired = collections.Counter()
        self.details = {}                              # key -> the last detail
        self.frame_changes = collections.Counter()     # topic -> frame_id changes taken
        self._frames = {}                # topic -> [frame_id in use, its last stamp]
        self._candidate = {}             # topic -> [other frame_id, stamp it has been alone from]
        self._real_clock = set()         # topics with a stamp after 2000 seen
        self._recent = {}                # topic -> (set, deque) of the last RECENT stamps passed
        self._newest = {}                # topic (not ``once``) -> [newest stamp, run behind]

    def ahead(self, t, received):
        """
        '' unless stamp ``t`` [s] is more than ``max_ahead`` ahead of ``received`` [s].

        The IMU's stamps are tested here after the IMU clock watch (`ClockWatch`), not in
        `header`: a clock that jumped ahead alone is re-aligned first, not rejected.
        """
        # a receiving clock before 2000 against calendar stamps (an RTC-less recorder before
        # NTP, a sim clock from 0, drivers stamping from GNSS time): no common time base to
        # compare (red-team F15: 56 years 'ahead', past the largest max_stamp_ahead)
        if received and not received < EPOCH_2000 <= t:
            ahead = t - received
            if ahead > self.max_ahead:
                return Reason(AHEAD, f'{ahead:.3f} s ahead')
        return ''

    def header(self, topic, sec, nanosec, frame_id, received=None, clock=None, once=False):
        """
        '' when the header passes, else the reason (not yet counted: see `reject`).

        ``frame_id`` may be str or the UTF-8 bytes of one (the direct CDR path); ``received``
        [s]: the receiving clock's time, None or 0 when unknown (a sim clock not yet
        running); ``clock`` [s]: that time for the plausibility test alone (the IMU, whose
        lead is tested later: `ahead`), else ``received``; ``once``: a repeat of a recent
        stamp passed on ``topic`` is rejected (module docstring).
        """
        if not 0 <= nanosec < NSEC:
            return Reason(MALFORMED, f'nanosec {nanosec}')
        if sec == 0 and nanosec == 0:
            return Reason(ZERO_STAMP)
        t = sec + nanosec * 1e-9
        ref = received if clock is None else clock
        if t < EPOCH_2000:
            if t < 0.0 or t >= EPOCH_1980 or topic in self._real_clock:
                return Reason(IMPLAUSIBLE, f'{t:.0f} s Unix time, {_date(t)}')
        elif ref and ref >= EPOCH_2000 and t > ref + FAR_AHEAD:
            return Reason(IMPLAUSIBLE, f'{t:.0f} s Unix time, {_date(t)}')
        elif topic not in self._real_clock:
            self._real_clock.add(topic)
        why = self.ahead(t, received)
        if why:
            return why
        why = self._frame(topic, t, frame_id)
        if why:
            return why
        if not once:
            self._watch_clock(topic, t)
            return ''
        stamp = (sec, nanosec)
        seen = self._recent.get(topic)
        if seen is None:
            seen = self._recent[topic] = (set(), collections.deque())
        if stamp in seen[0]:
            return Reason(DUPLICATE, f'{t:.9f} s')
        seen[0].add(stamp)
        seen[1].append(stamp)
        if len(seen[1]) > RECENT:
            seen[0].discard(seen[1].popleft())
        return ''

    def _watch_clock(self, topic, t):
        """Forget the stamps remembered when ``topic``'s clock went back (module docstring)."""
        newest = self._newest.get(topic)
        if newest is None or t >= newest[0]:
            self._newest[topic] = [t, 0]
        elif t < newest[0] - JUMP_BACK:
            newest[1] += 1
            if newest[1] >= BACK_SAMPLES:
                self._recent.clear()
                self._newest[topic] = [t, 0]
        else:
            newest[1] = 0

    def _frame(self, topic, t, frame_id):
        """'' when ``frame_id`` is the one in use on ``topic`` (module docstring), else why."""
        if frame_id is None:
            return ''
        use = self._frames.get(topic)
        if use is None:
            want = self.expected.get(topic)
            if want is None:
                want = frame_id
            elif isinstance(frame_id, bytes):
                want = want.encode()
            use = self._frames[topic] = [want, t]
        if frame_id == use[0]:
            use[1] = t
            self._candidate.pop(topic, None)
            return ''
        if topic in self.expected:
            return Reason(WRONG_FRAME, f"'{_text(frame_id)}', configured "
                                       f"'{_text(use[0])}'")
        cand = self._candidate.get(topic)
        if cand is None or cand[0] != frame_id or t < cand[1]:
            cand = self._candidate[topic] = [frame_id, t]
        if t - cand[1] >= self.switch_time:
            # the only frame_id on the topic for switch_time: the one in use from now on
            old = use[0]
            self._frames[topic] = [frame_id, t]
            del self._candidate[topic]
            self.frame_changes[topic] += 1
            self._say(f'{topic}: frame_id changed', f'{topic}: frame_id changed from '
                      f"'{_text(old)}' to '{_text(frame_id)}' (the only one for "
                      f'{self.switch_time:.1f} s)', force=True)
            return ''
        return Reason(OTHER_FRAME, f"'{_text(frame_id)}', in use '{_text(use[0])}'")

    def message(self, topic, msg, received=None):
        """
        `header` on a message object's header, ``once``; a rejection is counted (`reject`).

        (The nodes' inputs other than the IMU.)
        """
        st = msg.header.stamp
        why = self.header(topic, st.sec, st.nanosec, msg.header.frame_id, received, once=True)
        if why:
            self.reject(topic, why)
        return why

    def reject(self, topic, why, detail=None):
        """
        Count a rejected message and warn, rate-limited per (topic, reason).

        ``why``: the fixed reason (a `Reason` carries its detail); ``detail``: what was
        measured, for the text only.
        """
        key, detail = self._key(self.rejected, topic, why, detail)
        n = self.rejected[key] = self.rejected[key] + 1
        self._say(key, f'rejected {key}{detail} ({n} so far)')

    def repair(self, topic, what, detail=None):
        """Count a message used after a documented repair, and warn (rate-limited)."""
        key, detail = self._key(self.repaired, topic, what, detail)
        n = self.repaired[key] = self.repaired[key] + 1
        self._say(key, f'{key}{detail} ({n} so far)')

    def _key(self, counts, topic, why, detail):
        """Return the count key of (topic, why) and the detail text (': ...' or '')."""
        if detail is None:
            detail = why.detail if isinstance(why, Reason) else ''
        key = f'{topic}: {why}'
        if key not in counts and len(self.rejected) + len(self.repaired) >= MAX_KEYS:
            # a caller with a reason that varies: bounded all the same
            key, detail = f'{topic}: other', f'{why}{" " + detail if detail else ""}'
        if detail:
            self.details[key] = detail
            return key, f': {detail}'
        return key, ''

    def note(self, key, line, force=False):
        """Warn ``line`` about an event of fixed ``key`` (rate-limited per key, unless forced)."""
        self._say(key, line, force)

    def _say(self, key, line, force=False):
        if self.warn is None:
            return
        if self._limit.allow(key, force):
            self.warn(line)

    def diagnostics(self):
        """
        {key: value} of rejections and repairs, as /diagnostics values.

        The value is the count, and the last detail in brackets.
        """
        out = {}
        for prefix, counts in (('rejected', self.rejected), ('repaired', self.repaired)):
            for k, n in counts.items():
                d = self.details.get(k)
                out[f'{prefix} {k}'] = f'{n} (last: {d})' if d else str(n)
        for topic, n in self.frame_changes.items():
            out[f'frame_id changes {topic}'] = f'{n} (in use: {_text(self._frames[topic][0])})'
        return out


def receiving_clock(node):
    """
    Return a function giving the receiving time [s] for the stamp check.

    It is the node's clock with use_sim_time (the sim clock), else the wall clock (much
    cheaper per message).
    """
    if node.get_parameter('use_sim_time').value:
        clock = node.get_clock()
        return lambda: clock.now().nanoseconds * 1e-9
    return time.time
