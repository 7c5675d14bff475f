"""
Correlated GNSS position errors as filter states (``fixcorr.states``: the ``GPOS`` block).

A single-point fix is the antenna position plus a slow error (multipath, the atmosphere:
about 1 m over about 60 s) plus white noise.  A filter that takes every fix as white
averages the slow part as if it were independent from fix to fix, and its position
covariance shrinks far below its error (`core.filter.whiteness`).  Coloured measurement
noise is handled by state augmentation [Brown & Hwang, 4th ed., Sec. 8.2; Groves 2nd ed.,
Sec. 14.3 (GNSS position errors correlated over minutes)]: the slow part b (N, E, D) is a
first-order Gauss-Markov state per axis,

    db/dt = -b / tau + w,   E[w w^T] = 2 diag(sigma_b^2) / tau
    z = r_ant_pred + b_est - r_ant_meas,   H_GPOS = I (``GnssPosition.model``)
    R_white = (1 - s) R,   sigma_b^2 = s diag(R)

with tau = ``fixcorr.time_constant`` and s = ``fixcorr.state_share`` the share of the
reported (marginal) covariance R taken as correlated; the white rest is the update's R.  The
Gauss-Markov drive follows the latest modelled fix's R (`FixErrorStates.prepare`).  The error
convention is the state's: error = estimate - truth; the nominal estimate decays as
exp(-dt / tau) between covariance epochs (`decay`) and is corrected like every state.

When (``fixcorr.states``; ``never``: not laid out): ``adapt`` (the default) with the share
measured online from the fixes against the GNSS velocity (`core.filter.fix_share`): the
fixes see the states while that share is at least `MIN_ON` (from the start at the prior's
mean when the velocity can tell), white below it; when the share rises, its increment is
coupled with the position as a start is (`cap`: the position has followed the fixes, it
holds the slow part the lower share left out), when it falls the GPOS variance is capped
at the share's steady state, the white R as measured (`white_for`); ``always`` from the
start; ``detect``
lays the states out, but the fixes see them only once `FixCorrelation` has found them
correlated (a correlated share learned from the open-loop residuals' variogram, with a
marginal covariance; or the whiteness test failing, the Ljung-Box statistic above its bound
and a lag-1 autocorrelation above 0.1, with a white-only one); from then on (latched, over
resets too: the receiver's property).  Until then the block is held at its prior
(H_GPOS = 0, no coupling), and switching on couples it with the position as a start does
(the position has followed the fixes).  White fixes never switch it on, so their filter
keeps averaging them (with ``always``, a share of 0.2 of a white fix's R taken as slow
leaves the position NEES/3 at 0.1-0.3 on white simulated fixes).

Which fixes: those whose reported horizontal sigma is at least ``fixcorr.state_min_sigma``
(single-point, SBAS, DGNSS); an RTK fix (cm, nearly white) is taken as white with its R as
reported and H_GPOS = 0.  The share is kept on the fix (``fix_error_share``), so that a
replay of the history applies the same model.  With the states the R inflation of
``fixcorr.enable`` is not applied (it would count the correlated part twice), and the fixes'
NIS, against an honest S, drives the adaptive process noise as any measurement's.

Start and reset: a start from the fixes (heading-free filter, a reset) holds their slow
error, pos_err = b + e: the start adds sigma_b^2 to the position variance and the
cross-covariance -sigma_b^2 between the position and GPOS errors (the combination the fixes
see, pos_err + b_err = e, keeps the start's confidence; PD by the Schur complement).  The
estimate starts at 0.  In an outage the states decay to their prior (the fixes after it
carry a fresh slow error): no special handling.

Cost: nothing per IMU sample; a 3-element decay per covariance epoch and a few scalar
operations per fix.
"""

import math

from gnss_ins_fusion.core.nav.state import pad_covariance
import numpy as np


MIN_ON = 0.02       # [-] an adapted share below this: the fixes taken as white
CAP_SLACK = 1.1     # [-] a variance this far above its cap is brought to it (`cap`)
CAP_FLOOR = 1e-4    # [m^2] the cap of a share of 0


class FixErrorStates:
    """The GPOS states of an engine: which fixes see them, their drive, their start."""

    __slots__ = ('idx', 'mode', 'fixed_share', 'min_var', 'tau', 'var', 'gqg', 'active',
                 'estimator', 'applied')

    def __init__(self, cfg, idx, tau, gqg, estimator=None):
        """
        ``cfg`` a `FixCorrelationConfig`, ``gqg`` the propagator's G Qc G^T (in place).

        ``estimator`` the `core.filter.fix_share.FixShare` whose share ``adapt`` uses.
        """
        self.idx = idx
        self.mode = cfg.states
        self.fixed_share = float(cfg.state_share)
        self.estimator = estimator
        self.min_var = float(cfg.state_min_sigma) ** 2
        self.tau = float(tau)
        self.var = None             # (3,) sigma_b^2 of the drive in force [m^2]
        self.applied = 0.0          # the share of the last fix that saw the states (`cap`)
        self.gqg = gqg
        # the fixes may see the states (``always``, ``adapt``: the share decides, from the
        # start, so that a replay of the history needs no switch-on; ``detect``: once on)
        self.active = idx.GPOS is not None and (
            cfg.states == 'adapt' or (cfg.states == 'always' and self.fixed_share > 0))

    @property
    def share(self):
        """Return the share of the reported variance in force (``adapt``: the estimator's)."""
        if self.mode == 'adapt':
            return self.estimator.share if self.estimator is not None else 0.0
        return self.fixed_share

    @share.setter
    def share(self, value):
        """Set the fixed value of ``always`` and ``detect``."""
        self.fixed_share = float(value)

    def share_for(self, R):
        """Return the correlated share for a fix of covariance ``R`` (0: taken as white)."""
        share = self.share
        if not self.active or share < MIN_ON:
            return 0.0
        return share if self._single_point(R) else 0.0

    def _single_point(self, R):
        """Tell whether a fix of covariance ``R`` is one with a slow error (not RTK)."""
        return 0.5 * (R[0, 0] + R[1, 1]) >= self.min_var

    def observe(self, meas):
        """Give an accepted GNSS fix or velocity to the share's estimator (``adapt``)."""
        if self.estimator is not None and meas.kind in ('gnss_pos', 'gnss_vel'):
            self.estimator.add(meas)

    def start_measurement(self, meas):
        """Observe a fix or velocity the initializer takes; prepare a fix (`prepare`)."""
        self.observe(meas)
        if meas.kind == 'gnss_pos' and self.idx.GPOS is not None:
            self.prepare(meas)

    def prepare(self, meas):
        """
        Set ``meas.fix_error_share`` (kept: a replay reuses it) and the drive from its R.

        Called before the fix is linearised (`core.engine.updater`) and for the fixes the
        initializer takes (the start's variance).  The drive follows the share in force
        (``adapt``: 0 when the fixes are white, and the states decay to 0).
        """
        share = getattr(meas, 'fix_error_share', None)
        if share is None:
            share = meas.fix_error_share = self.share_for(meas.cov_ned)
            if share and self.mode == 'adapt':
                # the white part as measured (`fix_share`), at least what the share leaves
                meas.fix_error_white = self.white_for(share)
        if self.idx.GPOS is not None and self._single_point(meas.cov_ned):
            # (at least CAP_FLOOR: a state of zero variance is not positive definite)
            c, share_now, held = meas.cov_ned.diagonal().tolist(), self.share, self.var
            var = [max(share_now * c[k], CAP_FLOOR) for k in range(3)]
            # np.allclose(var, held, rtol=0.05, atol=1e-4) in floats (once per fix)
            if held is None or any(abs(a - b) > 1e-4 + 0.05 * abs(b)
                                   for a, b in zip(var, held.tolist())):
                self.var = var = np.array(var)
                g = self.idx.GPOS.start
                for k in range(3):
                    # 2 sigma^2 / tau  [Brown & Hwang eq. 2.8.1, first-order GM]
                    self.gqg[g + k, g + k] = 2.0 * var[k] / self.tau
        return share

    def cap(self, P, b_est, meas):
        """
        Return (P, dx or None): the slow error's variance follows the share (``adapt``).

        A rise of the share since the last fix (kept on the fix as ``fix_error_rise``) is
        coupled with the position (`_raise`).  A Gauss-Markov state's variance never
        exceeds its steady state sigma_b^2 = s R; when
        the adapted share s falls (white fixes), each axis above it is brought to it by a
        pseudo-measurement b = 0 with the variance r = c p / (p - c) (p the variance, c the
        cap; a scalar update: the position, correlated with b, regains the confidence the
        share had taken).  A function of P and the share kept on the fix: a replay repeats
        it.  ``b_est`` the nominal estimate (N, E, D) [m]; dx to inject (error = estimate
        - truth, z = b_est - 0).
        """
        if self.mode != 'adapt' or not self.active or not self._single_point(meas.cov_ned):
            return P, None
        g = self.idx.GPOS.start
        share = float(meas.fix_error_share or 0.0)
        rise = getattr(meas, 'fix_error_rise', None)
        if rise is None:
            # kept on the fix: a replay of the history raises the same
            rise = meas.fix_error_rise = max(share - self.applied, 0.0)
            self.applied = share
        if rise > 0.0:
            return self._raise(P, rise, meas.cov_ned), None
        dx = None
        # (the diagonals as floats: the common case, every axis within its cap, in floats)
        cov, var = meas.cov_ned.diagonal().tolist(), P.diagonal()[g:g + 3].tolist()
        for k in range(3):
            c = max(share * cov[k], CAP_FLOOR)
            p = var[k] if dx is None else float(P[g + k, g + k])
            if p <= CAP_SLACK * c:
                continue
            r = c * p / (p - c)
            col = P[:, g + k].copy()
            gain = col / (p + r)
            if dx is None:
                dx = np.zeros(P.shape[0])
            dx += gain * (b_est[k] - dx[g + k])
            P = P - gain[:, None] * col      # (np.outer's own product)
            P = 0.5 * (P + P.T)
        return P, dx

    def _raise(self, P, rise, R):
        """
        Return P with the slow error's variance raised by ``rise`` R (the share rose).

        The position has followed the fixes, so it holds the part of their slow error that
        the lower share had not carried: per axis P_bb += d, P_pos += d, P_pos,b -= d
        (d = rise R_kk; `activate`'s coupling for the increment; a positive semidefinite
        addition, the combination the fixes see, pos_err + b_err, keeps its confidence).
        """
        P = np.array(P, dtype=float)
        g, p = self.idx.GPOS.start, self.idx.POS.start
        for k in range(3):
            d = rise * float(R[k, k])
            P[g + k, g + k] += d
            P[p + k, p + k] += d
            P[p + k, g + k] -= d
            P[g + k, p + k] -= d
        return P

    def white_for(self, share):
        """
        Return the white part's share w of a fix's R (``adapt``): max(1 - s, A) within 1.

        A the white share the estimator measures: a covariance of the white part alone
        (A = 1) keeps it whole, the marginal one (A = 1 - s) gives 1 - s, one too large
        (A < 1 - s) is not shrunk below 1 - s.
        """
        white = self.estimator.white if self.estimator is not None else math.nan
        if not math.isfinite(white):
            return 1.0 - share
        return min(max(1.0 - share, white), 1.0)

    def detects(self, fix_correlation):
        """Tell whether ``detect`` switches the states on now (``adapt``: on from the start)."""
        if self.active or self.idx.GPOS is None:
            return False
        return (self.mode == 'detect' and self.share > 0.0
                and fix_correlation.found_correlated)

    def activate(self, P):
        """
        Switch the states on (latched) and return P with the coupling of `start`.

        The position has followed the fixes, so it holds their slow error: P_pos += P_bb,
        P_pos,b = -P_bb (P_bb held at its prior while no fix saw the states).
        """
        self.active = True
        P = np.array(P, dtype=float)
        if self.var is not None:
            g = self.idx.GPOS.start
            for k in range(3):
                # an adapted share switched on: at least the drive's steady state
                P[g + k, g + k] = max(P[g + k, g + k], self.var[k])
        return self._couple(P)

    def start(self, P0, pos_var=None):
        """
        Return P0 with the GPOS block of a start from the fixes (module docstring).

        ``sigma_b^2`` is that of the latest single-point fix, else the share of the start's
        own position variance ``pos_var`` (3,) (the fixes' covariance, at least); coupled
        with the position while the fixes see the states, else held at its prior.  A P0
        whose GPOS variances are set is returned as it is.
        """
        idx = self.idx
        if idx.GPOS is None:
            return P0
        g = idx.GPOS.start
        # the share the start's GPOS variance carries (`cap` raises from it)
        self.applied = self.share if self.active and self.share >= MIN_ON else 0.0
        P0 = pad_covariance(np.array(P0, dtype=float), idx.dim)
        if P0[g, g] > 0.0:
            return P0
        if not self.share > 0.0:
            for k in range(3):
                P0[g + k, g + k] = CAP_FLOOR    # held, uncoupled: no zero variance
            return P0
        if self.var is not None:
            var = self.var
        else:
            pv = np.diag(P0)[idx.POS] if pos_var is None else np.asarray(pos_var, dtype=float)
            var = self.share * np.maximum(pv, self.min_var)
        for k in range(3):
            P0[g + k, g + k] = var[k]
        return self._couple(P0) if self.active else P0

    def _couple(self, P):
        """P_pos += P_bb, P_pos,b = -P_bb (in place; module docstring)."""
        g, p = self.idx.GPOS.start, self.idx.POS.start
        for k in range(3):
            v = P[g + k, g + k]
            P[p + k, p + k] += v
            P[p + k, g + k] = P[g + k, p + k] = -v
        return P

    def decay(self, nominal, dt):
        """Move the nominal estimate over ``dt`` [s]: b = b exp(-dt / tau) (no drive)."""
        b = nominal.fix_error
        if dt > 0.0 and (b[0] or b[1] or b[2]):
            a = math.exp(-dt / self.tau)
            nominal.fix_error = (b[0] * a, b[1] * a, b[2] * a)

    def after_position_reset(self, P):
        """
        Restore the position-GPOS coupling after a position reset onto a fix (in place).

        The position is the fix less the estimate: pos_err = e - b_err, hence
        P_pos += P_bb and P_pos,b = -P_bb (the reset zeroed the position's cross terms).
        """
        if self.idx.GPOS is None:
            return P
        return self._couple(P)
