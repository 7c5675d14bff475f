"""
Checks on input messages that need more than the message itself.

Also the one way rejections are counted and reported (the node and the replay share it; no
ROS imports).

Header rules, per topic (`InputGuard.header`):
* a stamp of exactly zero is a driver that did not fill the header: rejected;
* a stamp more than ``max_ahead`` [s] after the time the message was received (the node's
  clock; in a bag, its log time) is from a wrong clock: rejected;
* the frame_id must be the one configured for the topic, or, when none is configured, the
  one its first message carried: a different one (a second driver on the topic, a sensor in
  another frame) is rejected, because without tf the node cannot move it into the right one.

Every rejection is counted by (topic, reason) and warned about at most once every
``warn_interval`` seconds of wall time per (topic, reason); a message used with a repair (an
unknown covariance replaced by the configured default) is counted in ``repaired``.
"""

import collections
import time


class InputGuard:
    """
    Per-topic header checks and rejection counting (see the module docstring).

    ``expected_frames``: {topic: frame_id}, '' or absent to take the first one seen;
    ``warn``: a callable taking one line (a logger's warning), or None for silence.
    """

    def __init__(self, expected_frames=None, max_ahead=1.0, warn=None, warn_interval=5.0):
        self.expected = {k: v for k, v in (expected_frames or {}).items() if v}
        self.max_ahead = float(max_ahead)
        self.warn = warn
        self.warn_interval = float(warn_interval)
        self.rejected = collections.Counter()        # 'topic: reason' -> count
        self.repaired = collections.Counter()
        self._frames = {}                              # topic -> frame_id (str or bytes)
        self._warn_next = {}

    def header(self, topic, sec, nanosec, frame_id, received=None):
        """
        '' when the header passes, else the reason (not yet counted: see `reject`).

        ``frame_id`` may be str or the UTF-8 bytes of one (the direct CDR path); ``received``
        [s]: the receiving clock's time, None or 0 when unknown (a sim clock not yet
        running).
        """
        if sec == 0 and nanosec == 0:
            return 'zero stamp (header not filled)'
        if received:
            ahead = sec + nanosec * 1e-9 - received
            if ahead > self.max_ahead:
                return f'stamp {ahead:.3f} s ahead of the receiving clock'
        want = self._frames.get(topic)
        if want is None:
            want = self.expected.get(topic)
            if want is None:
                want = frame_id
            elif isinstance(frame_id, bytes):
                want = want.encode()
            self._frames[topic] = want
        if frame_id != want:
            got = frame_id.decode(errors='replace') if isinstance(frame_id, bytes) else frame_id
            exp = want.decode(errors='replace') if isinstance(want, bytes) else want
            return f"frame_id '{got}', expected '{exp}'"
        return ''

    def message(self, topic, msg, received=None):
        """`header` on a message object's header; a rejection is counted (`reject`)."""
        st = msg.header.stamp
        why = self.header(topic, st.sec, st.nanosec, msg.header.frame_id, received)
        if why:
            self.reject(topic, why)
        return why

    def reject(self, topic, why):
        """Count a rejected message and warn, rate-limited per (topic, reason)."""
        key = f'{topic}: {why}'
        self.rejected[key] += 1
        self._say(key, f'rejected {key} ({self.rejected[key]} so far)')

    def repair(self, topic, what):
        """Count a message used after a documented repair, and warn (rate-limited)."""
        key = f'{topic}: {what}'
        self.repaired[key] += 1
        self._say(key, f'{key} ({self.repaired[key]} so far)')

    def _say(self, key, line):
        if self.warn is None:
            return
        now = time.monotonic()      # wall time: a sim clock may stop or jump back
        if now >= self._warn_next.get(key, -1e300):
            self._warn_next[key] = now + self.warn_interval
            self.warn(line)

    def diagnostics(self):
        """{key: count} of rejections and repairs, as /diagnostics values."""
        out = {f'rejected {k}': str(n) for k, n in self.rejected.items()}
        out.update({f'repaired {k}': str(n) for k, n in self.repaired.items()})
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
