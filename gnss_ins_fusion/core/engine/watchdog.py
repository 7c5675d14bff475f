"""
Filter health: the engine's watchdog and its recovery steps (`Health`, a part of `InsEngine`).

Checks
* once a second (`WATCH_INTERVAL`, at a covariance epoch): the navigation state is finite and
  physical (speed at most ``filter.max_speed``, height in (-10 km, 1000 km), gyro bias below
  `MAX_GYRO_BIAS`, accelerometer bias below `MAX_ACCEL_BIAS`), the covariance diagonal is
  finite and each navigation sigma is inside `SIGMA_BOUNDS`;
* after every update: the covariance is symmetric and positive definite
  (`ErrorStateKalman.check`);
* the streak of consecutive rejected absolute fixes (position fixes, raw GNSS epochs), whose
  NIS was above the gate.

Recovery steps, mildest first; each is counted in ``counters``, described in ``last_event``
and listed in ``recoveries``; none of them stops the engine:
1. repair (``covariance_repairs``): a covariance that is not positive definite becomes the
   nearest one that is (eigenvalues clipped to a floor);
2. bound (``covariance_bounded``): a sigma above its bound is scaled back to half of it,
   row and column (D P D, which keeps P positive definite);
3. inflate (``watchdog_inflations``): when the mean NIS of the last ``filter.nis_window``
   absolute fixes (accepted or not) is above its chi-square bound (probability `P_INFLATE` of a
   false alarm for a consistent filter), S = H P H^T + R is too small.  With r = mean NIS / dof
   and s the mean share of R in S, scaling P by k = (r - s) / (1 - s) would make the NIS
   right.  When k <= `MAX_INFLATE`, the position, velocity and attitude covariance is scaled
   by k: the filter was overconfident.  When it is larger, P alone is an unlikely cause (the
   fixes are noisier than their covariance says, or the IMU noisier than ``imu.*``): it is
   counted and reported (``watchdog_nis_high``) and P is left alone (inflating it that much
   would make the solution follow the noise).  Either way the window starts again.
   (Inflating on rejections instead would let a GNSS fault in.)
4. position reset (``watchdog_position_resets``): after ``filter.reset_after_rejections``
   consecutive rejections, and only when the rejected fixes form a plausible cluster
   (`lockout.reset_verdict`: never one fix, never null island, fixes that agree with each
   other and either drift away as an INS velocity error would or stay on a jump the INS did
   not make for ``filter.reset_confirm_time``), the position is set to the latest fix (a
   raw epoch: its single-point solution), its covariance to the fix's, its
   cross-covariances to zero, and the velocity sigma widened to at least the position jump
   over the streak's duration; attitude and biases are kept [after PX4 EKF2's reset to GPS
   on sustained innovation failure].  Until then the reset is refused
   (``watchdog_position_reset_refused``, once per streak) and ``warning`` says so;
5. lock-out of a relative kind (GNSS velocity, NHC, ZUPT, odometry, AHRS; `lockout`):
   its states inflated (``<kind>_lockout_inflations``), then an alignment again;
6. align again (``resets``): a state that is not finite or not physical, a covariance with
   NaN, the rejections going on for ``filter.reset_after_rejections`` more fixes after a
   position reset, a kind still locked out after its inflation, an IMU gap beyond
   ``filter.imu_gap_reset``, a clock that went back.  The engine drops its solution and
   starts the initialization again: no output until it navigates, and ``degraded`` says why
   meanwhile.

Consistency: every new measurement's NIS goes into the windowed NIS/dof of its kind
(``nis_window``: {kind: (nis_per_dof, n_in_window)}), which drives the adaptive process
noise (`core.filter.adaptive`; its scale is ``q_scale``).  ``warning`` is a fixed reason
while the IMU clock is re-aligned, a walk was found, or the GNSS disagrees with the INS
(an absolute fix rejected, until one is accepted, a refused reset), None otherwise.
"""

import collections
import functools
import math

from gnss_ins_fusion.core.engine import lockout
from gnss_ins_fusion.core.filter.adaptive import QAdapter
from gnss_ins_fusion.core.filter.ekf import CovarianceError
from gnss_ins_fusion.core.nav.strapdown import PVA_HEIGHT, PVA_VEL
import numpy as np
from scipy.stats import chi2

# [m, m/s, rad, rad/s, m/s^2] largest sigma kept, per block (beyond: numbers, not estimates)
SIGMA_BOUNDS = {'POS': 1e5, 'VEL': 1e3, 'ATT': 1.0, 'BG': 0.1, 'BA': 1.0}
MAX_GYRO_BIAS = 0.2        # [rad/s] (11 deg/s) a larger estimate is not a bias
MAX_ACCEL_BIAS = 2.0       # [m/s^2] (0.2 g)
_HEIGHT = (-1e4, 1e6)      # [m] as `GnssPosition.check`
WATCH_INTERVAL = 1.0       # [s] of the periodic check
P_INFLATE = 1e-4           # false-alarm probability of the windowed NIS test
MAX_INFLATE = 10.0         # largest inflation factor (variance)
WARN_HOLD = 3.0            # [s] ``warning`` stays on this long after the last rejected fix


@functools.lru_cache(maxsize=64)
def _chi2_bound(dof):
    """Upper chi-square bound of a sum of NIS with ``dof`` degrees of freedom."""
    return float(chi2.isf(P_INFLATE, dof))


class Health:
    """State, covariance and rejection-streak checks; recovery steps (module docstring)."""

    __slots__ = ('eng', 'cfg', 'degraded', 'recoveries', 'recovered_at', 'bound_ix', 'bound_var',
                 'max_speed2', 'watch_next', 'reject_streak', 'deferred_reset', 'adapter',
                 'tracker', 'fix_track', 't_disagree', 'clock_fault', 'gait', 'motion_fault')
    # restored from a checkpoint
    SAVED = ('reject_streak', 'fix_track')

    def __init__(self, eng):
        self.eng, self.cfg = eng, eng.cfg
        self.degraded = None            # (reason, time) from a reset until navigating again
        self.recoveries = collections.deque(maxlen=50)    # (time, step, reason)
        self.recovered_at = None        # [s] filter time of navigating again after a reset
        idx = eng.idx
        ix, b2 = [], []
        for name, bound in SIGMA_BOUNDS.items():
            sl = getattr(idx, name)
            ix += range(sl.start, sl.stop)
            b2 += [bound * bound] * (sl.stop - sl.start)
        self.bound_ix, self.bound_var = np.array(ix), np.array(b2)
        self.max_speed2 = self.cfg.max_speed ** 2
        self.watch_next = -math.inf
        # rejected fixes in a row, time of the first, ((nis, dof, R share), ...) window
        self.reject_streak = (0, None, ())
        self.deferred_reset = None      # a reset found inside an update, done after it
        self.adapter = QAdapter(self.cfg.adapt)
        self.tracker = lockout.RejectionTracker(self.cfg.lockout)
        # (last accepted (t, offset INS - fix) or None, rejected fixes of the streak
        # ((t, offset, variances, null island), ...), rejections at a position reset or
        # None, why the reset was refused or None)
        self.fix_track = (None, (), None, None)
        self.t_disagree = -math.inf     # time of the last rejected absolute fix
        # fixed reasons kept over resets (`clock_watch.ClockWatch`, `lockout.GaitCheck`)
        self.clock_fault, self.motion_fault, self.gait = None, None, lockout.GaitCheck()

    def reset(self):
        """
        Forget the streak and the schedule (a reset of the engine).

        The adaptive scale is kept (the IMU's vibration did not change), its window not.
        """
        self.reject_streak = (0, None, ())
        self.fix_track = (None, (), None, None)
        self.watch_next = -math.inf
        self.deferred_reset = None
        scale = self.adapter.scale
        self.adapter.reset()
        self.adapter.scale = scale
        self.tracker.reset()

    # ------------------------------------------------------------------ reported state
    @property
    def nis_window(self):
        """{kind: (windowed NIS / dof, measurements in the window)} (``adapt.window``)."""
        return self.adapter.window.summary()

    @property
    def q_scale(self):
        """Return the adaptive scale of the IMU white-noise densities (1: as configured)."""
        return self.adapter.scale

    @property
    def warning(self):
        """Return a fixed reason while the GNSS disagrees with the INS, else None (WARN)."""
        if self.eng.kf is None:
            return None
        if self.clock_fault or self.motion_fault:
            return self.clock_fault or self.motion_fault
        if self.fix_track[3] is not None:
            return 'GNSS position reset refused: ' + self.fix_track[3]
        t = self.eng.time
        if self.reject_streak[0] >= 1 or (t is not None and t - self.t_disagree < WARN_HOLD):
            # from the first rejected fix to the next accepted one, and WARN_HOLD after it,
            # so that a 1 Hz /diagnostics shows a one-epoch spike too (a gate's false alarm,
            # 1e-3 a fix, shows as a few seconds of WARN in a thousand fixes)
            return 'GNSS position disagrees with the INS'
        if self.adapter.at_bound:
            return 'process noise scale at its bound'
        return None

    def _recovery(self, step, reason, counter, new=None):
        """
        Count and report a step, once.

        Not again when a replay of the history repeats it, unless ``new``, the measurement that
        caused it, is the one being reported.
        """
        eng = self.eng
        if (not eng.timeline.replaying) if new is None else new:
            eng.counters[counter] += 1
            self.recoveries.append((eng.propagator.t, step, reason))
            eng.last_event = f'{step}: {reason}'

    # ------------------------------------------------------------------ checks
    def watch(self):
        """Check the state and the covariance periodically (module docstring)."""
        eng = self.eng
        t = eng.propagator.t
        if t < self.watch_next:
            return
        self.watch_next = t + WATCH_INTERVAL
        nom = eng.propagator.nominal
        p, bg, ba = nom.pva, nom.gyro_bias, nom.accel_bias
        x = sum(p) + sum(bg) + sum(ba)
        if x - x != 0.0:
            self.deferred_reset = 'navigation state not finite'
            return
        vn, ve, vd = p[PVA_VEL]
        height = p[PVA_HEIGHT]
        speed2 = vn * vn + ve * ve + vd * vd
        if speed2 > self.max_speed2 or not _HEIGHT[0] < height < _HEIGHT[1]:
            self.deferred_reset = (f'state not physical: speed {math.sqrt(speed2):.0f} m/s, '
                                   f'height {height:.0f} m')
            return
        if (bg[0] * bg[0] + bg[1] * bg[1] + bg[2] * bg[2] > MAX_GYRO_BIAS ** 2
                or ba[0] * ba[0] + ba[1] * ba[1] + ba[2] * ba[2] > MAX_ACCEL_BIAS ** 2):
            self.deferred_reset = 'bias estimate not physical'
            return
        d = eng.kf.P.diagonal()
        s = float(d.sum())
        if s - s != 0.0:
            self.deferred_reset = 'covariance not finite'
            return
        over = d[self.bound_ix] > self.bound_var
        if over.any():
            self._bound_covariance(over)

    def _bound_covariance(self, over):
        """Scale the rows and columns of sigmas above their bounds back onto them."""
        kf, idx = self.eng.kf, self.eng.idx
        ix = self.bound_ix[over]
        P = kf.P.copy()
        scale = np.ones(len(P))
        # onto half the bound: a sigma still growing is not bounded again at every epoch
        scale[ix] = 0.5 * np.sqrt(self.bound_var[over] / P[ix, ix])
        kf.P = P * np.outer(scale, scale)
        names = sorted({k for k, sl in (('POS', idx.POS), ('VEL', idx.VEL), ('ATT', idx.ATT),
                                        ('BG', idx.BG), ('BA', idx.BA)) for i in ix
                        if sl.start <= i < sl.stop})
        self._recovery('bound', f'{", ".join(names)} sigma above its bound',
                       'covariance_bounded')

    def check_covariance(self):
        """Symmetric positive definite after every update; repaired or reset otherwise."""
        try:
            status = self.eng.kf.check()
        except CovarianceError as exc:
            self.deferred_reset = f'covariance: {exc}'
            return
        if status != 'ok':
            self._recovery('repair', f'covariance {status}', 'covariance_repairs')

    # ------------------------------------------------------------------ every measurement
    def measurement_result(self, meas, rec, R):
        """
        Take in a new measurement's verdict: the NIS window, adaptation, lock-out.

        Called once per measurement (not again for a replay of the history).
        """
        eng = self.eng
        if self.adapter.add(rec):
            eng.propagator.set_q_scale(self.adapter.scale)
            eng.counters['adapt_scale_changes'] += 1
            if self.adapter.at_bound:
                eng.counters['adapt_at_bound'] += 1
        if not self.cfg.lockout.enable:
            return
        if meas.kind == 'nhc' and self.motion_fault is None and self.gait.feed(eng, rec):
            lockout.not_ground(eng)         # a walk (`lockout.GaitCheck`)
            return
        k = 2.0         # the P inflation its NIS asks for: needed only for a rejection
        if not rec.accepted and math.isfinite(rec.nis) and np.isfinite(rec.S).all():
            k = lockout.inflation_needed(rec.nis, rec.dof, float(R.trace() / rec.S.trace()))
        action = self.tracker.add(meas.kind, rec.time, rec.accepted, k)
        if action is None:
            return
        step, k = action
        kind = meas.kind
        if step == 'realign' and kind == 'gnss_vel' and eng.time_offset.suspected():
            step = 'model'          # a clock offset the estimate is about to apply
        if step == 'inflate':
            blocks = lockout.BLOCKS[kind]
            self._inflate(k, blocks)
            self._recovery('inflate', f'sustained {kind} rejection: {", ".join(blocks)} '
                           f'covariance x {k:.1f}', f'{kind}_lockout_inflations', True)
        elif step == 'model':
            what = ('an IMU-GNSS time offset is being estimated: its model is wrong'
                    if kind == 'gnss_vel' else
                    'GNSS is accepted: its model (mounting, slip, sigma) is wrong')
            self._recovery('lock-out reported', f'sustained {kind} rejection while {what}',
                           f'{kind}_lockout_model', True)
        else:
            eng.counters[f'{kind}_lockout_resets'] += 1
            self.deferred_reset = f'sustained {kind} rejection'

    # ------------------------------------------------------------------ rejection streaks
    def absolute_result(self, meas, rec, nav, R):
        """
        Count an absolute fix's verdict; take the step its NIS or its rejection streak calls for.

        The streak and the NIS window live in ``reject_streak`` (n, time of the first
        rejection, ((nis, dof, share of R in S), ...) of recent fixes): a checkpoint keeps
        them, so a replay of the history takes the same steps.
        """
        n, t0, window = self.reject_streak
        c = self.cfg
        new = self.eng.timeline.reports(meas)
        if c.nis_window and math.isfinite(rec.nis):
            # every tested fix, rejected ones too: the gate alone would hide how far off an
            # overconfident filter is (a GNSS fault needs a k beyond MAX_INFLATE: reported only)
            share = R.trace() / rec.S.trace()
            window = (window + ((rec.nis, len(rec.y), share),))[-c.nis_window:]
            if len(window) == c.nis_window:
                nis = sum(w[0] for w in window)
                dof = sum(w[1] for w in window)
                if nis > _chi2_bound(dof):
                    window = self._overconfident(meas, nis / dof, window, new)
        anchor, fixes, n_reset, refused = self.fix_track
        if rec.accepted:
            self.reject_streak = (0, None, window)
            y = rec.y if rec.y.shape == (3,) else (0.0, 0.0, 0.0)
            self.fix_track = ((meas.time, tuple(y)), (), None, None)
            return
        n, t0 = n + 1, meas.time if t0 is None else t0
        self.reject_streak = (n, t0, window)
        self.t_disagree = max(self.t_disagree, meas.time)
        what = f'{n} consecutive {meas.kind} rejections'
        limit = c.reset_after_rejections
        fix = meas.reset_fix()
        if fix is None:
            # no position to check or to reset to (a raw epoch without a single-point fix)
            if limit and n == limit:
                self._recovery('position reset skipped', 'no single-point solution',
                               'watchdog_position_reset_unavailable', new)
            elif limit and n >= 2 * limit and new:
                self.deferred_reset = what
            return
        # z = predicted - measured: the state's position error, lever arm included
        z, _, R_fix = fix.model(nav, self.eng.idx)
        fixes = (fixes + ((meas.time, tuple(z), tuple(R_fix.diagonal()),
                           lockout.is_null_island(fix.fix_lla())),))[-lockout.MAX_FIXES:]
        self.fix_track = (anchor, fixes, n_reset, refused)
        if not limit or n < limit:
            return
        if n_reset is not None:
            if n - n_reset >= limit and new:
                self.deferred_reset = what
            return
        v = self.eng.idx.VEL
        sigma_v = math.sqrt(float(self.eng.kf.P.diagonal()[v].mean()))
        ok, how = lockout.reset_verdict(anchor, fixes, limit, sigma_v, c.lockout.confirm_time)
        if ok:
            self._reset_position(meas, fix, z, R_fix, meas.time - t0, how == 'drift', new)
            self.fix_track = (anchor, fixes, n, None)
        elif refused is None:
            # reported (counter, last event, ``warning``), not a recovery step: nothing done
            self.fix_track = (anchor, fixes, None, how)
            if new:
                self.eng.counters['watchdog_position_reset_refused'] += 1
                self.eng.last_event = f'position reset refused: {what}: {how}'

    def _overconfident(self, meas, ratio, window, new):
        """
        Run step 3: inflate P, or report optimistic fixes; return the new (empty) window.

        See the module docstring.
        """
        share = min(sum(w[2] for w in window) / len(window), 1.0 - 1e-9)
        k = (ratio - share) / (1.0 - share)
        what = f'mean NIS / dof {ratio:.1f} over the last {len(window)} {meas.kind} fixes'
        if k <= MAX_INFLATE:
            k = max(k, 1.5)
            self._inflate(k)
            self._recovery('inflate', f'{what}: covariance x {k:.1f}', 'watchdog_inflations',
                           new)
        else:
            self._recovery('NIS high', f'{what}: S too small, {100 * share:.0f}% of it the '
                           f"fixes' own covariance; P would need x {k:.0f}: the fixes are "
                           'noisier than their covariance, or the IMU than imu.* says',
                           'watchdog_nis_high', new)
        return ()

    def _inflate(self, k, blocks=('POS', 'VEL', 'ATT')):
        """Scale the variances of ``blocks`` (`StateIndex` names) by ``k`` (D P D)."""
        kf, idx = self.eng.kf, self.eng.idx
        scale = np.ones(idx.dim)
        for name in blocks:
            scale[getattr(idx, name)] = math.sqrt(k)
        kf.P = kf.P * np.outer(scale, scale)

    def _reset_position(self, meas, fix, z, R, duration, drift, new):
        """
        Move the position onto ``fix`` (offset ``z``, covariance ``R``), see step 4.

        ``drift``: the INS drifted away (its velocity was wrong by about the jump over the
        streak: at least that sigma); otherwise the fixes jumped and the velocity is kept.
        """
        eng = self.eng
        idx = eng.idx
        dx = np.zeros(idx.dim)
        dx[idx.POS] = z
        eng.propagator.nominal.inject(dx, idx)
        P = eng.kf.P.copy()
        P[idx.POS, :] = 0.0
        P[:, idx.POS] = 0.0
        P[idx.POS, idx.POS] = R
        if getattr(meas, 'fix_error_share', None):
            eng.fix_error.after_position_reset(P)     # the fix's slow error (`fix_error`)
        if drift:
            v = idx.VEL.start
            need = (float(np.linalg.norm(z)) / max(duration, 1.0)) ** 2
            for k in range(3):
                P[v + k, v + k] = max(P[v + k, v + k], need)
        eng.kf.P = P
        self.check_covariance()
        self._recovery('position reset', f'{self.reject_streak[0]} consecutive '
                       f'{meas.kind} rejections: moved {np.linalg.norm(z):.1f} m to the fix',
                       'watchdog_position_resets', new)
