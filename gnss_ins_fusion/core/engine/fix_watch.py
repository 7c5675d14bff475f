"""
The watchdog's verdicts on absolute fixes: the windowed NIS test and the rejection streak.

`FixWatch` is a base of `watchdog.Health` (steps 3 and 4 of its recovery steps; it uses the
health's ``_recovery``, ``_inflate`` and ``check_covariance``).  Absolute fixes are position
fixes and raw GNSS epochs.

3. inflate (``watchdog_inflations``): when the mean NIS of the last ``filter.nis_window``
   absolute fixes (accepted or not) is above its chi-square bound (probability `P_INFLATE` of a
   false alarm for a consistent filter), S = H P H^T + R is too small.  With r = mean NIS / dof
   and s the mean share of R in S, scaling P by k = (r - s) / (1 - s) would make the NIS
   right.  When k <= `MAX_INFLATE`, the position, velocity and attitude covariance is scaled
   by k: the filter was overconfident.  When it is larger, P alone is an unlikely cause (the
   fixes are noisier than their covariance says, or the IMU noisier than ``imu.*``): it is
   counted and reported (``watchdog_nis_high``) and P is left alone (inflating it that much
   would make the solution follow the noise), except for a diverged heading: without NHC
   (``nhc.enable`` false, ``vehicle.kind: free``) the fixes alone hold the heading, and when
   the window's innovations share one offset (`coherence` at least `COHERENT`: an INS
   drifting away, not noisy fixes) while the heading claims a sigma below
   `DIVERGED_YAW_SIGMA` (an overconfident heading: a slow fix error, the Husky's, comes with
   an uncertain one), the heading sigma is widened (``watchdog_diverged``,
   `_widen_heading`) and /diagnostics WARN for `DIVERGED_HOLD`.  A slow divergence (a 0.5
   deg/s unmodelled gyro bias) never makes the streak of step 4: fixes pass the gate now and
   then as P grows (55b0bf9: 346 m off; now 0.5 m, `test_diverged_reset`).  With NHC the
   heading has its own observation, and widening it there cost the real car's fixes-only
   slices up to 2x (toffp03: 12.6 -> 26 m).  Either way the window starts again.
   (Inflating on rejections instead would let a GNSS fault in.)
4. position reset (``watchdog_position_resets``): after ``filter.reset_after_rejections``
   consecutive rejections, and only when the rejected fixes form a plausible cluster
   (`lockout.reset_verdict`: never one fix, never null island, fixes that agree with each
   other and either drift away as an INS velocity error would, or move away as a diverged
   INS makes them (accelerating: then the velocity moves onto their track too and the
   attitude sigma is widened), or stay on a jump the INS did not make for
   ``filter.reset_confirm_time``), the position is set to the latest fix (a
   raw epoch: its single-point solution), its covariance to the fix's, its
   cross-covariances to zero, and the velocity sigma widened to at least the position jump
   over the streak's duration; attitude and biases are kept [after PX4 EKF2's reset to GPS
   on sustained innovation failure].  Until then the reset is refused
   (``watchdog_position_reset_refused``, once per streak) and ``warning`` says so.
   One refusal is escalated: fixes that agree with each other but move unlike the INS for
   ``filter.reset_confirm_time`` while no GNSS velocity, ZUPT or odometry was accepted over
   the lock-out window (`SPEED_KINDS`): the INS velocity that nothing else observes is the
   wrong one (a start or a reset left it so: engine chaos seeds 653 and 1994, 223 and 25
   m/s on a parked IMU), and the engine aligns again (``watchdog_velocity_realigns``).  A
   parked INS whose ZUPT is accepted still refuses fixes dragged away from it.
"""

import functools
import math

from gnss_ins_fusion.core.engine import lockout
from gnss_ins_fusion.core.filter.distributions import chi2_isf
from gnss_ins_fusion.core.nav.strapdown import PVA_QUAT
import numpy as np

P_INFLATE = 1e-4           # false-alarm probability of the windowed NIS test
MAX_INFLATE = 10.0         # largest inflation factor (variance)
DIVERGED_ATT_SIGMA = 0.2   # [rad] least attitude sigma after a reset of a diverged INS
DIVERGED_BG_SIGMA = math.radians(1.0)   # [rad/s] least gyro bias sigma then (an unmodelled one)
COHERENT = 0.5             # least coherence of a window's innovations: the INS drifts away
DIVERGED_HOLD = 10.0       # [s] of WARN after the heading of a diverged INS is widened
# a heading surer than this that the fixes contradict has diverged; the Husky's SBAS fixes
# (NHC off) share slow offsets too (NIS / dof 2.3-4.7, coherence 0.8-1.0) while its heading
# sigma is 1.8-5.2 deg (widening there: 10 rejected, a 14 m step, 504 m for 488); the 0.5
# deg/s drive's 0.36 deg
DIVERGED_YAW_SIGMA = math.radians(1.0)
SPEED_KINDS = ('gnss_vel', 'zupt', 'odom')      # the kinds that observe the speed


@functools.lru_cache(maxsize=64)
def _chi2_bound(dof):
    """Upper chi-square bound of a sum of NIS with ``dof`` degrees of freedom."""
    return chi2_isf(P_INFLATE, dof)


def _whitened(rec):
    """Return a fix's horizontal innovation over its predicted sigma (N, E), else (0, 0)."""
    if rec.y.shape != (3,):
        return (0.0, 0.0)       # a raw epoch: pseudoranges, no position innovation
    y0, y1, _ = rec.y.tolist()
    S = rec.S
    return (y0 / math.sqrt(S[0, 0]), y1 / math.sqrt(S[1, 1]))


def _trace(a):
    """Return ``a.trace()``: a 3 x 3's as floats (numpy adds fewer than eight in order)."""
    if a.shape == (3, 3):
        d0, d1, d2 = a.diagonal().tolist()
        return d0 + d1 + d2
    return float(a.trace())


def coherence(window):
    """
    Return how much of a window's horizontal innovations is one common offset, in [0, 1].

    c = sum over N, E of (sum_i w_i)^2 / (n sum_i |w_i|^2), w the innovations over their
    predicted sigma: about 1 / n for white innovations (fixes noisier than they claim, whatever
    their scale), 1 for an offset every fix shares (an INS drifting away from them).
    """
    w = np.array([e[3] for e in window], dtype=float)
    total = float((w * w).sum())
    if not total > 0.0:
        return 0.0
    return float((w.sum(axis=0) ** 2).sum()) / (len(w) * total)


class FixWatch:
    """Absolute fixes: the windowed NIS test and the rejection streak (module docstring)."""

    __slots__ = ()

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
            share = _trace(R) / _trace(rec.S)
            window = (window + ((rec.nis, len(rec.y), share, _whitened(rec)),))[-c.nis_window:]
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
        ok, how = lockout.reset_verdict(anchor, fixes, limit, sigma_v, c.lockout.confirm_time,
                                        t0)
        if ok:
            rate = (lockout.diverged(anchor, fixes, lockout.max_drift(sigma_v))
                    if how == 'diverged' else None)
            self._reset_position(meas, fix, z, R_fix, meas.time - t0, how != 'confirmed', new,
                                 rate)
            self.fix_track = (anchor, fixes, n, None)
        elif how == lockout.MOVE_UNLIKE and self._velocity_unobserved(meas.time, t0):
            # the fixes agreed with each other for the confirmation time while the INS, whose
            # velocity nothing else observes, moved away from them: its velocity is what is
            # wrong (a start or reset left it so); a position reset would keep it
            self._recovery('align again', 'fixes agree with each other, not with the INS '
                           'velocity, which no other aiding observes',
                           'watchdog_velocity_realigns', new)
            self.deferred_reset = 'GNSS position: INS velocity contradicted by the fixes'
        elif refused is None:
            # reported (counter, last event, ``warning``), not a recovery step: nothing done
            self.fix_track = (anchor, fixes, None, how)
            if new:
                self.eng.counters['watchdog_position_reset_refused'] += 1
                self.eng.last_event = f'position reset refused: {what}: {how}'

    def _velocity_unobserved(self, t, t0):
        """
        Tell whether the streak from ``t0`` lasted the confirmation time unobserved in speed.

        No GNSS velocity, ZUPT or wheel odometry accepted over the lock-out window (NHC sees
        no forward speed): nothing but the INS holds the velocity the fixes contradict.
        """
        c = self.cfg
        return (c.lockout.enable and t - t0 >= c.lockout.confirm_time
                and not self.tracker.accepted_within(SPEED_KINDS, t))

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
        elif (not self.eng.cfg.nhc_enable and (coh := coherence(window)) >= COHERENT
              and self._heading_var() < DIVERGED_YAW_SIGMA ** 2):
            self._widen_heading()
            # /diagnostics WARN ('GNSS position disagrees with the INS', `Health.warning`)
            # while the widened heading settles
            self.t_disagree = max(self.t_disagree, meas.time + DIVERGED_HOLD)
            self._recovery('INS diverged', f'{what}, one offset shared by them (coherence '
                           f'{coh:.2f}): heading covariance widened',
                           'watchdog_diverged', new)
        else:
            self._recovery('NIS high', f'{what}: S too small, {100 * share:.0f}% of it the '
                           f"fixes' own covariance; P would need x {k:.0f}: the fixes are "
                           'noisier than their covariance, the IMU than imu.* says, or the '
                           'INS has diverged from them (the position reset follows fixes that '
                           'agree with each other)',
                           'watchdog_nis_high', new)
        return ()

    def _heading_var(self):
        """Return the variance [rad^2] of the heading (the down attitude error)."""
        yaw = self.eng.idx.ATT.start + 2
        return float(self.eng.kf.P[yaw, yaw])

    def _widen_heading(self, P=None, bias=False):
        """
        Widen the heading sigma (with ``bias``, the gyro bias about down too); return P.

        Onto `DIVERGED_ATT_SIGMA` and `DIVERGED_BG_SIGMA`: an INS whose heading ran away
        from the fixes (an unmodelled gyro bias) must be free to follow them.  Roll and
        pitch, which gravity holds, are left alone.  The bias variance is raised along the
        body's down axis d (the third row of mat_nb, from the quaternion): P_bg += max(0,
        s^2 - d^T P_bg d) d d^T, only at the reset of a diverged INS (`lockout.diverged`, a
        strict test): on the windowed NIS it also fired on the real car's correlated fixes
        (drive_0708, 1 Hz, fixes only, NHC on), where the loose bias made 17 m RMSE 170 m.
        On ``P`` (a copy being built) or the filter's.
        """
        eng = self.eng
        idx = eng.idx
        own = P is None
        if own:
            P = eng.kf.P.copy()
        yaw = idx.ATT.start + 2
        P[yaw, yaw] = max(P[yaw, yaw], DIVERGED_ATT_SIGMA ** 2)
        if bias:
            qw, qx, qy, qz = eng.propagator.nominal.pva[PVA_QUAT]
            d = np.array([2.0 * (qx * qz - qw * qy), 2.0 * (qy * qz + qw * qx),
                          qw * qw - qx * qx - qy * qy + qz * qz])
            d /= np.linalg.norm(d)
            bg = idx.BG
            more = DIVERGED_BG_SIGMA ** 2 - float(d @ P[bg, bg] @ d)
            if more > 0.0:
                P[bg, bg] += more * np.outer(d, d)
        if own:
            eng.kf.P = P
        return P

    def _reset_position(self, meas, fix, z, R, duration, drift, new, rate=None):
        """
        Move the position onto ``fix`` (offset ``z``, covariance ``R``), see step 4.

        ``drift``: the INS drifted away (its velocity was wrong by about the jump over the
        streak: at least that sigma); otherwise the fixes jumped and the velocity is kept.
        ``rate`` (3,) [m/s]: the INS diverged (`lockout.diverged`): the velocity moves onto
        the fixes' own track too (by the offset's rate), with a variance of at least rate^2,
        and the attitude sigma is widened to at least `DIVERGED_ATT_SIGMA` and the gyro
        bias about down to `DIVERGED_BG_SIGMA` (`_widen_heading`): their error made the INS
        accelerate away, and the fixes must be free to correct them (without the bias, a
        5 deg/s one took 6-7 resets).
        """
        eng = self.eng
        idx = eng.idx
        dx = np.zeros(idx.dim)
        dx[idx.POS] = z
        if rate is not None:
            dx[idx.VEL] = rate
        eng.propagator.nominal.inject(dx, idx)
        P = eng.kf.P.copy()
        P[idx.POS, :] = 0.0
        P[:, idx.POS] = 0.0
        P[idx.POS, idx.POS] = R
        if getattr(meas, 'fix_error_share', None):
            eng.fix_error.after_position_reset(P)     # the fix's slow error (`fix_error`)
        if drift:
            v, a = idx.VEL.start, idx.ATT.start
            need = (float(np.linalg.norm(z)) / max(duration, 1.0)) ** 2
            for k in range(3):
                P[v + k, v + k] = max(P[v + k, v + k], need)
                if rate is not None:
                    P[v + k, v + k] = max(P[v + k, v + k], float(rate[k]) ** 2)
                    P[a + k, a + k] = max(P[a + k, a + k], DIVERGED_ATT_SIGMA ** 2)
            if rate is not None:
                self._widen_heading(P, bias=True)
        eng.kf.P = P
        self.check_covariance()
        self._recovery('position reset', f'{self.reject_streak[0]} consecutive '
                       f'{meas.kind} rejections: moved {np.linalg.norm(z):.1f} m to the fix',
                       'watchdog_position_resets', new)
