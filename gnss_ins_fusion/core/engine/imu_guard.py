"""
The IMU checks: samples that do not simply follow the last one, gaps, saturated sensors.

`ImuGuard` is the part of `InsEngine` that decides on stamps out of order or jumping, on
gaps, and on saturated sensors.

Rules (each case counted in ``InsEngine.counters`` and described in ``last_event``):

* A stamp that does not increase is rejected (``imu_time_not_increasing``).
* A stamp more than ``filter.time_jump_reset`` back, or more than ``filter.max_imu_gap``
  ahead, of the last sample is held, not used: one corrupt stamp must not reset the engine
  nor stall it until the clock catches up.  The next sample decides.  When it follows the held
  one, the jump is real: a clock that went back (``imu_time_jumps``) resets the engine (a bag
  loop, a restarted simulation); a jump ahead is a gap, counted as one (``imu_gap``), not
  as a jump (the stamps alone cannot tell a dropout from a clock jumping ahead; a replay
  and the node tell them apart on the receiving clock, `clock_watch.ClockWatch`).  When it
  follows the old stream instead, the held sample was a corrupt stamp and is dropped
  (``imu_stamp_outliers``).
* An interval longer than ``filter.imu_gap_warn`` is a gap (``imu_gap``): up to
  ``filter.max_imu_gap`` it is integrated as usual; up to ``filter.imu_gap_reset`` it is
  bridged with the last rates held (``imu_gap_bridged``); beyond that the engine resets and
  aligns again, rather than extrapolate on stale data.  Such a reset keeps what the gap
  did not change: the IMU's own errors.  The bias (and scale-factor) estimates and their
  covariance block, grown by their process noise over the time to the next start, are the
  next start's (``imu_sensors_carried``; `keep_sensors`, `carry_sensors`), as the mounting
  and the time offset are.  A fresh start learnt them again from the preset's turn-on
  sigmas for minutes: car_logging_gap (a 20 s gap) had the accelerometer bias sigma back
  at 2 mg after the gap; with them kept, the antenna RMSE from 15 s after the gap on is
  0.234 m instead of 0.248 m (4 seeds; the constant-velocity baseline 0.278 m).  Neither
  the rates interpolated over an integrated gap nor the held rates of a bridged one know
  what the motion did in it, so every gap of dt (one rule for both paths) adds
  (`BRIDGE_ACCEL` dt)^2 to each velocity-error variance and (`BRIDGE_RATE` dt)^2 to each
  attitude-error variance (booked like the saturated samples'), beyond the normal per-step
  Q. Without it a 1 s dropout while driving (drive_glitches, 20 seeds) left the filter
  overconfident for 40 s: GNSS velocities rejected 10-40 times, position NEES/3 2.0 (up to
  34 in the 20 s after it), antenna RMSE 0.34 m; with it 1.0 and 0.24 m, the same from a
  twentieth to twice these figures (none: the held rates' error is small, but it had no room
  at all in P). A gap of 0.05-0.5 s, integrated, had none of it before: one 0.4 s NaN gap at
  15.5 m/s before braking (a real-car replay) cost 5 GNSS velocity rejections and a position
  reset.
* A sample beyond ``filter.imu_max_rate`` or ``filter.imu_max_accel`` is no IMU's: rejected
  as corrupt in `InsEngine.add_imu` (``imu_out_of_range``), as a non-finite one is.
* A sample at the sensor's range on any axis (``imu.gyro_range``, ``imu.accel_range``; when
  the range is unknown, a value repeated exactly above `RAIL_RATE` or `RAIL_ACCEL`) is
  saturated (``imu_saturated``).  The per-axis test is exact when the IMU axes are the body
  axes up to signs and order.  Samples at most `SAT_RUN_GAP` apart make one run.  A sample at
  the rail cannot tell a clipped peak (the motion beyond the rail for a few ms: a pothole)
  from a stuck sensor (the whole reading wrong); the run's length can (red team N3):

  - the first `SAT_CLIP` of a run is a clip: its samples are integrated (the rail is the
    best value of a peak beyond it; dropping a pothole's 16 g would lose more than the
    excess) and the error they can cause is booked at once (a covariance epoch at that
    sample): the whole reading over the run, (rail x run time)^2 to each velocity-error
    (accel) or attitude-error (gyro) variance, one error growing with the run, not
    independent per sample (range/2 per sample, independent, booked at the next epoch,
    was 28 m of horizontal sigma against 749 m of error with 1500 m/s^2 stuck on a car).
    With the range unknown the first sample at the rail is found only by its repeat: its
    interval is booked with the second's;
  - later samples of the run are never integrated: rejected like a non-finite one
    (``imu_saturated_rejected``, ``add_imu`` returns False, so the node and replay publish
    nothing for them), and the run's span is a gap: at the first sample below the rails it
    is bridged from the last sample below them (`gap`, ``imu_gap``: its covariance rule),
    or resets beyond ``filter.imu_gap_reset`` (a span shorter than ``filter.imu_gap_warn``
    is interpolated from the clip's last sample: an error of the clip's order).
    Rejected rather than integrated with a larger covariance: a stuck reading's error is
    no noise to book, it grows the position error with the square of the run's length and
    leaves the state itself wrong once the run ends;
  - a run lasting `SAT_FAIL` is a failed sensor: `sat_long` holds (/diagnostics ERROR,
    ``imu_saturation_failures``), its samples are never aligned on, and the first sample
    below the rails aligns the engine again (`SAT_RESET`): a sensor stuck that long may not
    come back with the same errors.

  sim120, accel x stuck at 1500 m/s^2 (156.9, a 16 g rail) from 50 to 52 s: before, the
  fused fix went 749 m (273 m) off at 28 m (8 m) of horizontal sigma, status FIX, horizontal
  RMSE 40.1 m (18.1 m); now nothing is published from 0.02 s into the run to its end, the
  largest error after it is 2.2 m at 1.8 m of sigma, the RMSE 0.88 m, the maximum 2.2 m
  (both; the clean run 0.82 and 1.72 m).
"""

import math

from gnss_ins_fusion.core.engine.carry import Carry, set_block
from gnss_ins_fusion.core.engine.timeline import EPS_T
from gnss_ins_fusion.core.nav import units
import numpy as np

SAT_FAIL = 0.5         # [s] a saturated run this long: the IMU's samples are unusable
SAT_RUN_GAP = 0.05     # [s] saturated samples at most this far apart make one run
SAT_CLIP = 0.02        # [s] the start of a run integrated as a clip (a pothole's: a few ms)
SAT_RESET = 'IMU saturated for a long run: stuck at its rail, or moved beyond its range'
RAIL_RATE = 3.0        # [rad/s] a repeated rate above this is a rail (range unknown)
RAIL_ACCEL = 2.0 * units.G0   # [m/s^2] a repeated specific force above this is a rail
# what the held rates of a bridged gap miss, per second of gap (1 sigma): a car changes its
# acceleration by about 1 m/s^2 in a second, and its turn rate by 0.05 rad/s (3 deg/s; a
# turn at 15 deg/s builds up over 2-5 s); the same on every axis (isotropic, as the filter's
# noise)
BRIDGE_ACCEL = 1.0     # [m/s^2]
BRIDGE_RATE = 0.05     # [rad/s]
_AT_RANGE = 0.999      # a component at this share of the range is at the rail


def _rail(v, prev, rng, floor):
    """
    Return the rail value [same unit as v] a component of ``v`` sits at, else 0.0.

    A component sits at the rail when it is at the range ``rng`` or, for an unknown range, repeats
    ``prev`` exactly above ``floor``.
    """
    for k in range(3):
        a = abs(v[k])
        if rng is not None:
            if a >= _AT_RANGE * rng:
                return rng
        elif a >= floor and prev is not None and v[k] == prev[k]:
            return a
    return 0.0


class ImuGuard:
    """Irregular stamps, gaps and saturation (see the module docstring)."""

    __slots__ = ('eng', 'cfg', 'jump_held', 'jump_taken', 'gap_warn', 'max_gap',
                 'saturated_t', 'sat_var', 'rail_w2', 'rail_f2', 'carried', 'sat_run',
                 'sat_long', 'sat_open', 'run_excess', 'good', 'rejecting', 'rejected')

    def __init__(self, eng):
        c = self.cfg = eng.cfg
        self.eng = eng
        self.jump_held = None           # (t, w, f) of a sample off the stream, undecided
        self.jump_taken = None          # stamp of a held sample being used after all
        self.gap_warn = c.imu_gap_warn
        self.max_gap = c.max_imu_gap
        self.saturated_t = None         # time of the last saturated sample
        self.sat_run = None             # time of the first sample of the saturated run
        self.sat_long = False           # the run lasted SAT_FAIL: unusable until it ends
        self.sat_var = [0.0, 0.0]       # variance to add: velocity [m^2/s^2], attitude [rad^2]
        self.sat_open = False           # a run rejects samples, or failed: ends below the rails
        self.rejecting = False          # the run's samples are rejected (beyond SAT_CLIP)
        self.run_excess = [0.0, 0.0]    # the run's booked error: [m/s], [rad] (one error)
        self.good = None                # (w, f) of the last sample below the rails
        self.rejected = None            # (t, w, f) of the last rejected: the repeat test's
        # below these norms (squared) no component can be at its rail
        self.rail_w2 = (_AT_RANGE * (c.gyro_range or RAIL_RATE)) ** 2
        self.rail_f2 = (_AT_RANGE * (c.accel_range or RAIL_ACCEL)) ** 2
        self.carried = Carry()          # the IMU's errors kept over a gap reset (`carry`)

    def irregular_sample(self, t, w, f):
        """
        Handle, for `add_imu`, a sample that does not follow the last one in time.

        Return True or False when that decides it (used or held / rejected, counted), None to go on
        as usual.
        """
        eng = self.eng
        prop, counters, replaying = eng.propagator, eng.counters, eng.timeline.replaying
        if (self.rejecting and self.jump_held is None
                and self.rejected[0] + EPS_T < t <= self.rejected[0] + self.max_gap):
            # the stream goes on from the run's rejected samples: no jump (they are its
            # last stamps), its span a gap for `gap` once a sample is taken again
            return None
        held, self.jump_held = self.jump_held, None
        last = prop.last
        if held is not None:
            if held[0] + EPS_T < t <= held[0] + self.max_gap:
                # the stream goes on from the held sample: the jump was real; back, the
                # clock jumped (``imu_time_jumps``); ahead, a gap (``imu_gap``, `gap`)
                if held[0] < last[0]:
                    counters['imu_time_jumps'] += 1
                self._use_held(held)
                last = prop.last
            else:
                counters['imu_stamp_outliers'] += 1
                eng.last_event = (f'IMU stamp {held[0]:.3f} s dropped: off the stream at '
                                  f'{last[0]:.3f} s')
                if last[0] + EPS_T < t <= last[0] + self.max_gap:
                    return None          # the old stream goes on
        if (last is not None and not replaying and t != self.jump_taken
                and (t < last[0] - self.cfg.time_jump_reset or t > last[0] + self.max_gap)):
            # off the stream by more than a late or lost sample explains: the next decides
            self.jump_held = (t, w, f)
            return True
        if last is not None and t <= last[0] + EPS_T:
            if prop.last_held and abs(t - last[0]) <= EPS_T:
                # the real sample at the start time replaces the held rates
                prop.last, prop.last_held = (t, w, f), False
                if not replaying:
                    counters['imu'] += 1
                return True
            counters['imu_time_not_increasing'] += 1
            return False
        if eng.kf is not None and last is None:
            # first sample after initialize() without one: never go back before the start
            if t < prop.t - EPS_T:
                counters['imu_time_not_increasing'] += 1
                return False
            prop.last, prop.last_held = (prop.t, w, f), t > prop.t + EPS_T
            if not prop.last_held:
                counters['imu'] += 1
                return True
        return None

    def _use_held(self, held):
        """
        Use a held sample once the next one confirmed it.

        After a reset for a clock that went back, or as the end of a gap.
        """
        eng = self.eng
        t, w, f = held
        if t < eng.propagator.last[0]:
            eng.reset(f'time jumped back by {eng.propagator.last[0] - t:.3f} s')
            eng.propagator.last = None
        self.jump_taken = t
        eng.add_imu(t, w, f)
        self.jump_taken = None

    def gap(self, dt, w, f):
        """
        Return the rates to end an interval of ``dt`` > ``filter.imu_gap_warn`` with.

        The last ones, held, bridge it; None after scheduling a reset (module docstring).
        """
        eng = self.eng
        new = not eng.timeline.replaying
        if new:
            eng.counters['imu_gap'] += 1
        if dt > self.cfg.imu_gap_reset:
            eng.health.deferred_reset = f'IMU gap of {dt:.3f} s'
            if new:
                self.keep_sensors()
            return None
        prop = eng.propagator
        prop.last = self._from_good(prop.last)
        # the motion that the rates over the gap (interpolated, or held) miss, the same rule
        # for both (module docstring), also in a replay of the history
        self.sat_var[0] += (BRIDGE_ACCEL * dt) ** 2
        self.sat_var[1] += (BRIDGE_RATE * dt) ** 2
        if dt <= self.max_gap:
            if new:
                eng.last_event = f'IMU gap of {dt:.3f} s integrated'
            return w, f
        # bridged with the last rates held (and counted): better than a frozen state
        if new:
            eng.counters['imu_gap_bridged'] += 1
            eng.last_event = f'IMU gap of {dt:.3f} s bridged'
        last = eng.propagator.last
        return last[1], last[2]

    def _sensor_index(self):
        """Return the error-state indices of the IMU's own errors (biases, scale factors)."""
        idx = self.eng.idx
        return [k for sl in (idx.BG, idx.BA, idx.SG, idx.SA) if sl is not None
                for k in range(sl.start, sl.stop)]

    def keep_sensors(self):
        """
        Keep the IMU's error estimates and their covariance for the next start (a gap reset).

        Nothing while not navigating.
        """
        eng = self.eng
        if eng.kf is None:
            return
        nominal, prop = eng.propagator.nominal, eng.propagator
        ix = self._sensor_index()
        self.carried.keep((nominal.gyro_bias, nominal.accel_bias, nominal.gyro_scale,
                           nominal.accel_scale), eng.kf.P[np.ix_(ix, ix)].copy(),
                          prop.t, prop.gqg.diagonal()[ix].copy())

    def carry_sensors(self, nav, P0):
        """
        Return (nav, P0) with the IMU's errors kept over a gap reset, if any (a start).

        Their covariance grows by its process noise from the gap to ``nav.t``.  A start whose
        gyro bias is known better (a static alignment's) keeps its own for that block.
        """
        carried = self.carried.take(nav.t)
        if carried is None:
            return nav, P0
        values, p_new = carried
        idx = self.eng.idx
        ix = self._sensor_index()
        P0 = np.array(P0, dtype=float)
        nav = nav.copy()
        n_bg = idx.BG.stop - idx.BG.start
        if np.trace(P0[idx.BG, idx.BG]) < np.trace(p_new[:n_bg, :n_bg]):
            p_new[:n_bg, n_bg:] = p_new[n_bg:, :n_bg] = 0.0
            p_new[:n_bg, :n_bg] = P0[idx.BG, idx.BG]
            values = (nav.gyro_bias,) + values[1:]
        set_block(P0, ix, p_new)        # independent of the new start's PVA
        nav.gyro_bias, nav.accel_bias = (np.array(v, dtype=float) for v in values[:2])
        if idx.SG is not None:
            nav.gyro_scale, nav.accel_scale = (np.array(v, dtype=float) for v in values[2:])
        self.eng.counters['imu_sensors_carried'] += 1
        return nav, P0

    def below_rails(self, sample):
        """Tell whether a (t, rate, force) sample's norms are both below the rails' norms."""
        w, f = sample[1], sample[2]
        return (w[0] * w[0] + w[1] * w[1] + w[2] * w[2] < self.rail_w2
                and f[0] * f[0] + f[1] * f[1] + f[2] * f[2] < self.rail_f2)

    def check_saturation(self, t, w, f):
        """
        Judge a sample whose norms reach the rails' (module docstring).

        Return None when no component is at a rail, True for a clip's sample (integrated, its
        error booked), False for a sample to reject (deep in a run: not integrated).
        """
        eng = self.eng
        last = eng.propagator.last
        if last is not None and not eng.timeline.replaying and self.below_rails(last):
            self.good = (last[1], last[2])    # the rates a rejected run's gap is bridged with
        cfg = self.cfg
        prev = self.rejected if self.rejecting else last   # the sample received before
        rate = _rail(w, prev[1] if prev else None, cfg.gyro_range, RAIL_RATE)
        accel = _rail(f, prev[2] if prev else None, cfg.accel_range, RAIL_ACCEL)
        if not (rate or accel):
            if self.sat_open:
                self.end_run()
            return None
        eng.counters['imu_saturated'] += 1
        dt = 0.0 if last is None else max(t - last[0], 0.0)
        n_rate = n_accel = 1.0
        if self.saturated_t is None or not 0.0 <= t - self.saturated_t <= SAT_RUN_GAP:
            self.sat_run = t
            self.run_excess = [0.0, 0.0]
            # a rail found by its repeat: the sample before was at it too (module docstring)
            n_rate = 1.0 if cfg.gyro_range is not None else 2.0
            n_accel = 1.0 if cfg.accel_range is not None else 2.0
        self.saturated_t = t
        if not self.sat_long and t - self.sat_run >= SAT_FAIL:
            self.sat_long = self.sat_open = True
            eng.counters['imu_saturation_failures'] += 1
        eng.last_event = ('IMU saturated: ' + ', '.join(
            s for s, on in ((f'rate at {math.degrees(rate):.0f} deg/s', rate),
                            (f'specific force at {accel:.1f} m/s^2', accel)) if on))
        if t - self.sat_run >= SAT_CLIP and not eng.timeline.replaying:
            self.rejecting = self.sat_open = True
            eng.counters['imu_saturated_rejected'] += 1
            self.rejected = (t, w, f)
            return False
        # the whole reading may be wrong (stuck): one error over the run, booked at once
        ex = self.run_excess
        v, a = ex[0] + n_accel * accel * dt, ex[1] + n_rate * rate * dt
        self.sat_var[0] += v * v - ex[0] * ex[0]
        self.sat_var[1] += a * a - ex[1] * ex[1]
        ex[0], ex[1] = v, a
        return True

    def _from_good(self, last):
        """
        Return the gap's first sample: ``last``, or with the rates below the rails before it.

        A gap that starts at the rails' norms (a rejected run's clip) is bridged from the last
        sample below them: its rates are no motion to hold.  On the logged samples alone, so
        that a replay of the history bridges it the same way.
        """
        if self.good is None or self.below_rails(last):
            return last
        return (last[0], self.good[0], self.good[1])

    def end_run(self):
        """
        End a run that rejected samples or failed, at its first sample below the rails.

        After a failed run the engine aligns again (module docstring).
        """
        self.sat_open = self.rejecting = False
        if self.sat_long:
            self.sat_long = False
            if self.eng.kf is not None:     # (aligning: it took none of the run's samples)
                self.eng.health.deferred_reset = SAT_RESET

    def book_saturation(self, kf, idx):
        """Add the saturated samples' variance to the covariance (at a covariance epoch)."""
        sv = self.sat_var
        if not (sv[0] or sv[1]) or kf is None:
            return
        P = kf.P.copy()                # kf.P is replaced, never changed in place
        for k in range(3):
            P[idx.VEL.start + k, idx.VEL.start + k] += sv[0]
            P[idx.ATT.start + k, idx.ATT.start + k] += sv[1]
        kf.P = P
        self.sat_var = [0.0, 0.0]
