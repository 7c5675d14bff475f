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
3. inflate (``watchdog_inflations``; ``watchdog_nis_high`` when P alone cannot explain it):
   the mean NIS of the last ``filter.nis_window`` absolute fixes is above its chi-square
   bound (`fix_watch`);
4. position reset (``watchdog_position_resets``): after ``filter.reset_after_rejections``
   consecutive rejections that form a plausible cluster, the position is moved onto the
   latest fix (`fix_watch`); until then the reset is refused
   (``watchdog_position_reset_refused``, once per streak) and ``warning`` says so;
5. lock-out of a relative kind (GNSS velocity, NHC, ZUPT, odometry, AHRS; `lockout`):
   its states inflated (``<kind>_lockout_inflations``), then an alignment again;
6. align again (``resets``): a state that is not finite or not physical, a covariance with
   NaN, the rejections going on for ``filter.reset_after_rejections`` more fixes after a
   position reset, fixes moving unlike an INS velocity nothing else observes for
   ``filter.reset_confirm_time`` (`fix_watch`), a kind still locked out after its
   inflation, an IMU gap beyond
   ``filter.imu_gap_reset``, a clock that went back.  The engine drops its solution and
   starts the initialization again: no output until it navigates, and ``degraded`` says why
   meanwhile.

Consistency: every new measurement's NIS goes into the windowed NIS/dof of its kind
(``nis_window``: {kind: (nis_per_dof, n_in_window)}), which drives the adaptive process
noise (`core.filter.adaptive`; its scale is ``q_scale``).  ``warning`` is a fixed reason
while the IMU clock is re-aligned, a walk was found, the GNSS clock was realigned in the
last `clock_lead.REALIGNED_HOLD` s, or the GNSS disagrees with the INS (an absolute fix
rejected, until one is accepted, a refused reset), None otherwise.
"""

import collections
import math

from gnss_ins_fusion.core.engine import lockout
from gnss_ins_fusion.core.engine.fix_watch import FixWatch
from gnss_ins_fusion.core.filter.adaptive import QAdapter
from gnss_ins_fusion.core.filter.ekf import CovarianceError
from gnss_ins_fusion.core.nav.strapdown import PVA_HEIGHT, PVA_VEL
import numpy as np

# [m, m/s, rad, rad/s, m/s^2] largest sigma kept, per block (beyond: numbers, not estimates)
SIGMA_BOUNDS = {'POS': 1e5, 'VEL': 1e3, 'ATT': 1.0, 'BG': 0.1, 'BA': 1.0}
MAX_GYRO_BIAS = 0.2        # [rad/s] (11 deg/s) a larger estimate is not a bias
MAX_ACCEL_BIAS = 2.0       # [m/s^2] (0.2 g)
_HEIGHT = (-1e4, 1e6)      # [m] as `GnssPosition.check`
WATCH_INTERVAL = 1.0       # [s] of the periodic check
WARN_HOLD = 3.0            # [s] ``warning`` stays on this long after the last rejected fix


class Health(FixWatch):
    """
    State, covariance and rejection-streak checks; recovery steps (module docstring).

    The absolute fixes' verdicts are its base `fix_watch.FixWatch`.
    """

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
        realigned = self.eng.clock_gate.warning(self.eng.time)
        if realigned is not None:
            return realigned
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

    def _inflate(self, k, blocks=('POS', 'VEL', 'ATT')):
        """Scale the variances of ``blocks`` (`StateIndex` names) by ``k`` (D P D)."""
        kf, idx = self.eng.kf, self.eng.idx
        scale = np.ones(idx.dim)
        for name in blocks:
            scale[getattr(idx, name)] = math.sqrt(k)
        kf.P = kf.P * np.outer(scale, scale)
