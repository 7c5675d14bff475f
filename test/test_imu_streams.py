"""
The IMU front end (`core.engine.imu_streams`): sorting buffer and stream arbitration.

Fast, no DDS: samples are numbered (w carries the sample's true index) so the tests can
tell which stream and which samples were passed on.
"""

import collections
import random

from gnss_ins_fusion.core.engine import imu_streams
from gnss_ins_fusion.core.engine.clock_watch import ClockWatch
from gnss_ins_fusion.core.engine.imu_streams import ImuStreams
import numpy as np
import pytest

DT = 0.01


class Sink:
    """Collect what `ImuStreams` passes on, rejects and reports."""

    def __init__(self, **kw):
        self.out, self.rejected, self.reports = [], collections.Counter(), []
        self.streams = ImuStreams(lambda t, w, f, x: self.out.append((t, w, f)),
                                  lambda why, detail: self.rejected.update([why]),
                                  lambda key, text: self.reports.append(key), **kw)

    def add(self, t, tag, frame='imu', received=None):
        self.streams.add(t, (tag, 0.0, 0.0), (0.0, 0.0, -9.8), frame, received)

    def times(self):
        return [s[0] for s in self.out]

    def tags(self):
        return [s[1][0] for s in self.out]

    def accounted(self):
        return len(self.out) + sum(self.rejected.values()) + self.streams.n_held()


def _increasing(times):
    return all(b > a for a, b in zip(times, times[1:]))


def test_in_order_passes_at_once_with_no_latency():
    s = Sink()
    for k in range(100):
        s.add(100.0 + k * DT, k)
        assert len(s.out) == k + 1          # nothing held
    assert not s.rejected and not s.reports


def test_out_of_order_within_the_window_is_reordered_after_the_first():
    s = Sink(window=0.05)
    rng = random.Random(3)
    order = list(range(400))
    # swap neighbours (up to 3 samples = 30 ms apart) from sample 100 on
    for k in range(100, 396, 4):
        j = k + rng.randint(1, 3)
        order[k], order[j] = order[j], order[k]
    for k in order:
        s.add(100.0 + k * DT, k)
    s.streams.flush()
    assert _increasing(s.times())
    # only the first sample out of order is lost; re-ordering reported once
    assert s.rejected == {imu_streams.OUT_OF_ORDER: 1}
    assert s.reports == [imu_streams.REORDERING]
    assert len(s.out) == 399 and s.accounted() == 400
    # a fixed latency of the window while sorting: 5 samples at 100 Hz held at most
    assert len(s.streams.buf) <= 6


def test_repeated_stamps_are_rejected_not_passed_twice():
    s = Sink()
    for k in range(50):
        s.add(100.0 + k * DT, k)
        if k % 10 == 0:
            s.add(100.0 + k * DT, k)
    assert s.rejected == {imu_streams.REPEATED: 5} and _increasing(s.times())


def test_a_second_publisher_behind_is_rejected_and_the_first_goes_on():
    s = Sink()
    for k in range(1000):
        s.add(100.0 + k * DT, k, received=100.0 + k * DT + 0.002)
        # the same sensor through another publisher, 1.5 s behind, same frame_id
        s.add(100.0 - 1.5 + k * DT, -k, received=100.0 + k * DT + 0.003)
    assert s.tags() == list(range(1000)) and s.streams.switches == 0
    assert s.rejected[imu_streams.OTHER_STREAM] > 800 and s.accounted() == 2000


def test_the_stream_on_the_receiving_clock_wins_when_the_other_came_first():
    s = Sink()
    for k in range(300):
        s.add(100.0 - 1.5 + k * DT, -k, received=100.0 + k * DT + 0.003)
        if k >= 20:
            s.add(100.0 + k * DT, k, received=100.0 + k * DT + 0.002)
    assert s.streams.switches == 1 and s.reports == [imu_streams.SWITCHED]
    # after one second of its stamps the real stream is used, and only it
    real = [tag for tag in s.tags() if tag > 0]
    assert real and real == list(range(real[0], 300))
    assert real[0] <= 20 + 100 + 10 and _increasing(s.times())
    assert s.accounted() == 300 + 280


def test_stray_frames_first_do_not_lock_the_real_driver_out():
    s = Sink()
    for k in range(3):
        s.add(99.0 + k * DT, -1, frame='stray')
    for k in range(500):
        s.add(100.0 + k * DT, k, frame='imu_link')
    assert s.streams.active.frame == 'imu_link'
    # the real driver's held samples are passed on at the switch: none of them lost
    assert [tag for tag in s.tags() if tag >= 0] == list(range(500))
    assert imu_streams.FRAME_CHANGED in s.reports and _increasing(s.times())


def test_a_frame_id_change_mid_run_is_taken_after_one_second_without_loss():
    s = Sink()
    for k in range(1000):
        s.add(100.0 + k * DT, k, frame='imu_link' if k < 400 else 'imu_renamed')
        if k == 450:
            assert len(s.out) == 400         # held while undecided
    assert s.tags() == list(range(1000)) and s.streams.switches == 1
    assert s.reports == [imu_streams.SWITCHED, imu_streams.FRAME_CHANGED]
    assert not s.rejected


def test_ten_samples_back_once_are_dropped_and_the_stream_goes_on():
    s = Sink()
    for k in range(300):
        t = 100.0 + k * DT - (0.1 if 100 <= k < 110 else 0.0)
        s.add(t, k)
    assert s.accounted() == 300
    s.streams.flush()
    assert s.tags() == [k for k in range(300) if not 100 <= k < 110]
    assert s.streams.switches == 0 and _increasing(s.times())
    # repeats of stamps already used, not a re-ordering driver: nothing held from then on
    assert not s.streams.sorting and not s.reports


@pytest.mark.parametrize('back', [0.1, 0.3, 0.9])
def test_stamps_shifted_back_for_good_go_on_at_once_or_after_one_second(back):
    s = Sink()
    for k in range(400):
        s.add(100.0 + k * DT - (back if k >= 100 else 0.0), k)
    s.streams.flush()
    # the overlap (stamps already passed) is dropped; once the stamps catch up with the
    # last passed on, the stream goes on (no switch, nothing held)
    assert s.accounted() == 400 and _increasing(s.times())
    assert s.tags()[-1] == 399 and len(s.out) >= 400 - back / DT - 1
    assert s.streams.switches == 0


@pytest.mark.parametrize('jump', [-60.0, -6.0, 30.0])
def test_a_clock_that_jumps_and_stays_is_followed_with_every_sample(jump):
    s = Sink()
    for k in range(500):
        s.add(100.0 + k * DT + (jump if k >= 200 else 0.0), k)
    # all passed on, in arrival order: the engine sees the jump (and resets on it)
    assert s.tags() == list(range(500)) and s.streams.switches == 1


@pytest.mark.parametrize('gap', [0.6, 2.0, 20.0])
def test_a_gap_in_the_stream_in_use_is_passed_on_after_three_samples(gap):
    s = Sink()
    for k in range(300):
        s.add(100.0 + k * DT + (gap if k >= 100 else 0.0), k)
        if k == 101:
            assert len(s.out) == 100             # the first two after the gap held
    assert s.tags() == list(range(300)) and s.streams.switches == 1


def test_a_configured_frame_id_is_never_replaced():
    s = Sink(frame='imu_link')
    for k in range(300):
        s.add(100.0 + k * DT, k, frame='imu_link' if k < 100 else 'other')
    assert len(s.out) == 100 and s.rejected == {imu_streams.WRONG_FRAME: 200}


def test_many_streams_stay_bounded():
    s = Sink()
    rng = random.Random(1)
    for k in range(3000):
        s.add(100.0 + k * DT, k)
        s.add(rng.uniform(0.0, 1e6), -1, frame=rng.choice(['a', 'b', 'c', 'd', 'e']))
    assert len(s.streams.streams) <= imu_streams.MAX_STREAMS
    assert s.tags() == list(range(3000)) and s.accounted() == 6000


def _watch(samples, gnss=lambda rx: rx, threshold=1.0):
    """Feed (stamp, receive time) samples, a fix stamped ``gnss(rx)`` every 100 of them."""
    out, jumps = [], []
    w = ClockWatch(lambda t, *_: out.append(t), jumps.append, threshold)
    for k, (t, rx) in enumerate(samples):
        if gnss is not None and k % 100 == 50:
            w.gnss(gnss(rx))
        w.add(t, None, None, rx)
    w.flush()
    return np.array(out), jumps


def test_clock_watch_realigns_an_imu_clock_that_jumps_alone():
    """A 3 s jump of the IMU stamps alone is re-aligned; with the GNSS, or a stall, not."""
    rx = np.arange(0.0, 10.0, 0.01)
    # the IMU clock 3 s back at 5 s, the receiving clock and the GNSS going on (a re-sync)
    t = np.where(rx >= 5.0, rx - 3.0, rx) + 100.0
    out, jumps = _watch(zip(t, rx), lambda x: x + 100.0)
    assert len(jumps) == 1 and jumps[0] == pytest.approx(-3.0)
    np.testing.assert_allclose(out, rx + 100.0, atol=1e-9)      # on the old clock throughout
    # ahead by 3 s, the same
    out, jumps = _watch(zip(np.where(rx >= 5.0, rx + 3.0, rx), rx))
    assert len(jumps) == 1 and jumps[0] == pytest.approx(3.0)
    np.testing.assert_allclose(out, rx, atol=1e-9)
    # the GNSS jumps with it (both sensors rebooted, the publisher's clock restarted, a
    # feeder faster than the receiving clock), or there is no GNSS: as they came
    back = np.where(rx >= 5.0, rx - 60.0, rx)
    for gnss in (lambda x: x - 60.0 if x >= 5.0 else x, None):
        out, jumps = _watch(zip(back, rx), gnss)
        assert not jumps and np.array_equal(out, back)
    # 2 s of the IMU lost to a feeder faster than the receiving clock (test_faults'
    # nan_burst): its stamps skip, the receive time barely moves, the GNSS is on the stamps
    fast = np.where(rx >= 5.0, rx + 2.0, rx)
    out, jumps = _watch(zip(fast, rx), lambda x: x + 2.0 if x >= 5.0 else x)
    assert not jumps and np.array_equal(out, fast)
    # a looping bag: stamps and receiving clock go back together: passed on as they came
    loop = np.where(rx >= 5.0, rx - 5.0, rx)
    out, jumps = _watch(zip(loop, loop))
    assert not jumps and np.array_equal(out, loop)
    # a dropout of 2 s (stamps and receive times both skip): not a clock jump
    keep = (rx < 4.0) | (rx >= 6.0)
    out, jumps = _watch(zip(rx[keep], rx[keep]))
    assert not jumps and np.array_equal(out, rx[keep])
    # the receiver stalls 3 s, then the samples come in a burst: not a clock jump
    late = np.where((rx >= 4.0) & (rx < 7.0), 7.0, rx)
    out, jumps = _watch(zip(rx, late))
    assert not jumps and np.array_equal(out, rx)
    # one corrupt stamp 3 s back: passed on as it came (the engine drops it), no jump
    bad = np.where(np.arange(len(rx)) == 500, rx - 3.0, rx)
    out, jumps = _watch(zip(bad, rx))
    assert not jumps and np.array_equal(out, bad)
    # a second publisher 1.5 s behind, and a flood of junk stamps, between the samples of
    # the stream: passed on as they came, the stream's own untouched, no jump
    rng = np.random.default_rng(1)
    mixed = []
    for x in rx:
        mixed += [(x, x), (x - 1.505, x), (x + 1.5 + 100.0 * rng.random(), x),
                  (5.0 * rng.random(), x)]
    out, jumps = _watch(mixed)
    assert not jumps and np.array_equal(np.sort(out), np.sort([m[0] for m in mixed]))
    own = out[np.isin(out, rx)]
    assert np.array_equal(own, rx)                  # the stream's own, in order
    # the flood ends on a junk stamp: the stream after it is not taken for a jump
    out, jumps = _watch(mixed[:2000] + [(x, x) for x in rx[500:]])
    assert not jumps
