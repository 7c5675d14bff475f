"""
The integrity monitor's core: one GNSS epoch tested against the INS prediction.

    mon = IntegrityMonitor(config.monitor_config({'integrity.p_fa': 1e-5}))   # core.config
    res = mon.check_raw(meas, nav, P, idx)      # MonitorResult; res.screened is the epoch to use
    res = mon.check_raw(meas, nav, P, idx, clock_known=False)   # prediction without a clock
    res = mon.check_snapshot(meas, idx)         # no prediction: snapshot RAIM
    res = mon.check_fix(fix, nav, P, idx)       # a NavSatFix (`GnssPosition`)

The innovations come from the filter's own measurement models (`GnssRaw.model`,
`GnssPosition.model`), so the monitor and the filter never disagree on what a measurement
predicts.  The common receiver clock is removed in one of two ways:
* inside the engine the clock is in the state and its uncertainty in S = H P H^T + R: the
  test uses what the filter knows of it (``clock_known``);
* from another node's odometry, which carries no clock, the clock bias, drift and
  inter-system biases are nuisance parameters eliminated by least squares
  (`integrity.information`): exact for any clock, at the cost of one dof per clock term.
One satellite's code and rate rows form one fault group.  The tests, exclusion and
protection levels are those of `integrity`; the windowed ramp test runs on each satellite's
code w-statistic.

Snapshot RAIM (``check_snapshot``): with no INS prediction (at start, after a reset, or when
the odometry stops), the epoch's single-point solution is the linearisation point and the
position, velocity and clocks are all nuisance parameters: the global test is the weighted
least-squares residual test [Brown 1992, "A baseline GPS RAIM scheme"] and the protection
levels are the same slope method with the least-squares gain.

A NavSatFix (``check_fix``) is one fault group of three rows: the 3-D test of the fix
against the prediction (chi-square, 3 dof) and a jump test of the step between consecutive
fixes against the step the INS predicts (or against ``max_speed`` without a prediction).
A failed fix is excluded whole.
"""

import dataclasses
import math

from gnss_ins_fusion.core.filter import gating
from gnss_ins_fusion.core.integrity import fault_detection as integrity
from gnss_ins_fusion.core.nav import earth
from gnss_ins_fusion.core.nav.state import NavState
import numpy as np
from scipy import linalg


@dataclasses.dataclass(frozen=True)
class MonitorConfig:
    """
    Settings of the integrity monitor.

    ``p_fa`` false-alarm probability per epoch; ``p_md`` missed-detection probability and
    ``integrity_risk`` (the fault-free share of the protection level) for the protection levels;
    ``max_exclusions`` per epoch; ``ramp_windows`` [s] and ``ramp_p_fa`` of the windowed test
    (empty: off) with ``ramp_correlation_time`` [s] and ``ramp_correlated_share`` of the normalised
    innovations (the windowed mean's variance, `integrity.RampDetector`); alert limits
    ``hal``/``val`` [m]; ``max_speed`` [m/s] bounds the step between two fixes when there is no INS
    prediction (the jump test); ``max_rejection_time`` [s] (0: no limit) see
    `IntegrityMonitor._streak`; ``slow_errors_absorbed``: the slowly varying error share as the
    filter leaves it (`IntegrityMonitor._absorbed`).
    """

    p_fa: float
    p_md: float
    integrity_risk: float
    max_exclusions: int
    ramp_windows: tuple
    ramp_p_fa: float
    ramp_correlation_time: float
    ramp_correlated_share: float
    hal: float
    val: float
    max_speed: float
    max_rejection_time: float
    slow_errors_absorbed: bool = True   # a model choice, not a parameter


@dataclasses.dataclass
class MonitorResult:
    """
    The verdict of the integrity monitor on one epoch.

    ``status``: 'ok', 'excluded', 'alert' (``screened`` None: rejected whole; else passed on
    regardless after rejections for too long) or 'unchecked' (snapshot RAIM without a solution:
    passed on untested); ``mode``: 'ins' (prediction with its clock), 'ins_clock_free' (clock
    eliminated), 'snapshot' (RAIM), 'fix' (a NavSatFix); ``excluded`` satellites (snapshot or ramp;
    'fix' for a fix); ``screened``: the epoch without them (None on alert); ``nis``, ``threshold``,
    ``dof`` of the final global test; ``hpl``, ``vpl`` [m] of the screened epoch and ``alert`` when
    they exceed the alert limits (or the epoch failed); ``ramp`` {sat: (window, statistic,
    threshold)}; ``jump`` (statistic, threshold) of a fix's jump test.
    """

    status: str
    excluded: list
    screened: object
    nis: float = math.nan
    threshold: float = math.nan
    dof: int = 0
    hpl: float = math.nan
    vpl: float = math.nan
    alert: bool = False
    ramp: dict = dataclasses.field(default_factory=dict)
    mode: str = 'ins'
    jump: tuple = None


class IntegrityMonitor:
    """Fault detection and exclusion on GNSS epochs (see the module docstring)."""

    def __init__(self, config):
        self.cfg = config
        self.ramp = (integrity.RampDetector(config.ramp_windows, config.ramp_p_fa,
                                            config.ramp_correlation_time,
                                            config.ramp_correlated_share)
                     if config.ramp_windows else None)
        self._last_fix = None        # (t, r_ecef fix, R_ned, r_ecef predicted or None)
        self._rejected_since = {'fix': None, 'raw': None}   # first of the epochs rejected
        #                                                     whole since the last one used

    # ------------------------------------------------------------------ raw epochs
    def check_raw(self, meas, nav, P, idx, clock_known=True):
        """
        Test ``meas`` (`GnssRaw`) against the prediction ``nav`` with covariance ``P``.

        ``clock_known`` False eliminates the clock states instead (module docstring).
        """
        return self.check_linearized(meas, meas.linearize(nav, idx), P, idx, clock_known)

    def check_linearized(self, meas, lin, P, idx, clock_known=True):
        """`check_raw` on the epoch's `Linearization` ``lin`` (the one the filter uses)."""
        # this epoch's own noise (not the filter's correlation-inflated weighting)
        z, H, R = lin.z, lin.H, lin.R_epoch
        if z.size == 0:
            return MonitorResult('ok', [], meas, mode=_mode(clock_known))
        cols = [] if clock_known else _columns(idx, 'CLK', 'ISB')
        R = self._absorbed(R, H, idx, lin.slow_variance)
        G = H[:, cols] if cols else None
        if cols:
            H = H.copy()
            H[:, cols] = 0.0
        S = H @ P @ H.T + R
        return self._test(meas, lin.groups, z, H, S, G, P, idx, _mode(clock_known), ramp=True)

    def _absorbed(self, R, H, idx, slow):
        """
        R with its slowly varying share as the filter leaves it in the innovations.

        An error that changes slowly against the filter's GNSS time constant (the
        atmosphere models' errors) is followed by the estimate: the position and clock take
        up their least-squares share of it, and what reaches the innovations is the residual
        (I - A) e, A = G (G^T R^-1 G)^-1 G^T R^-1 with G the position and clock columns
        [the least-squares residual covariance, Teunissen sec. 2.5].  Counting it whole
        makes the test conservative (on the simulator, 0.4x the configured false-alarm
        rate).  ``slow_errors_absorbed`` False keeps R as it is.
        """
        if not self.cfg.slow_errors_absorbed or slow is None or not np.any(slow > 0.0):
            return R
        G = H[:, _columns(idx, 'POS', 'CLK', 'ISB')]
        G = G[:, np.abs(G).sum(axis=0) > 0.0]
        r_inv = 1.0 / np.diag(R)
        normal = G.T @ (G * r_inv[:, None])
        A = G @ np.linalg.pinv(normal, hermitian=True) @ (G.T * r_inv[None, :])
        M = np.eye(len(R)) - A
        return R - np.diag(slow) + (M * slow[None, :]) @ M.T

    def check_snapshot(self, meas, idx):
        """
        Test ``meas`` by snapshot RAIM, with no prediction (module docstring).

        An 'alert' without a solution when the epoch has too few satellites for one.
        """
        sol = meas.spp_solution()
        if not sol.ok:
            # too few satellites for a solution, let alone a test: passed on, unchecked,
            # with no protection (a tightly coupled filter still uses them)
            return MonitorResult('unchecked', [], meas, hpl=math.inf, vpl=math.inf,
                                 alert=True, mode='snapshot')
        lat, lon, h = earth.ecef_to_lla(sol.pos_ecef)
        mat_en = earth.mat_en(lat, lon)
        vel = (mat_en.T @ sol.vel_ecef if sol.vel_ecef is not None
               and np.isfinite(sol.vel_ecef).all() else np.zeros(3))
        nav = NavState(t=meas.time, lat=float(lat), lon=float(lon), h=float(h), vel_ned=vel,
                       quat_nb=np.array([1.0, 0.0, 0.0, 0.0]),
                       clock_bias=float(next(iter(sol.clock_m.values()))),
                       clock_drift=float(sol.clock_drift_m_s)
                       if math.isfinite(sol.clock_drift_m_s) else 0.0,
                       isb=np.zeros(idx.ISB.stop - idx.ISB.start if idx.ISB else 0))
        at_antenna = meas.without([])
        at_antenna.lever_arm = np.zeros(3)      # the solution is the antenna's
        lin = at_antenna.linearize(nav, idx)
        z, H, R = lin.z, lin.H, lin.R_epoch
        cols = _columns(idx, 'POS', 'VEL', 'CLK', 'ISB')
        G = H[:, cols]
        P = np.zeros((idx.dim, idx.dim))
        return self._test(at_antenna, lin.groups, z, np.zeros_like(H), R, G, P, idx,
                          'snapshot', ramp=False, original=meas)

    def _test(self, meas, groups, z, H, S, G, P, idx, mode, ramp, original=None):
        c = self.cfg
        fde = integrity.detect_exclude(z, S, groups, c.p_fa, c.max_exclusions, G)
        flagged = {}
        if ramp and self.ramp is not None:
            flagged = self._ramp_test(meas.time, z, S, G, groups, fde)
        excluded = list(fde.excluded)
        if flagged:
            # the windowed test's satellites out as well, and the rest tested again
            out = set(flagged) | set(excluded)
            keep = [j for sat, rows in groups.items() if sat not in out for j in rows]
            z, H, S = z[keep], H[keep], S[np.ix_(keep, keep)]
            G = None if G is None else G[keep]
            groups = _renumber({s: r for s, r in groups.items() if s not in out}, keep)
            fde = integrity.detect_exclude(z, S, groups, c.p_fa,
                                           max(c.max_exclusions - len(excluded), 0), G)
            excluded = sorted(flagged) + excluded + list(fde.excluded)
        src = original if original is not None else meas
        if fde.status == 'alert':
            return self._streak('raw', MonitorResult(
                'alert', excluded, None, fde.nis, fde.threshold, fde.dof, ramp=flagged,
                alert=True, mode=mode), src)
        keep = list(fde.kept)
        Sk = S[np.ix_(keep, keep)]
        Gk = None if G is None else G[keep]
        pos = idx.POS
        if mode == 'snapshot':
            # least-squares estimate of the nuisance (position first): (G^T W0 G)^+ G^T W0
            w0, _ = integrity.information(Sk)
            normal_inv = np.linalg.pinv(Gk.T @ w0 @ Gk, hermitian=True)
            k_pos = (normal_inv @ Gk.T @ w0)[:3]
            cov_pos = normal_inv[:3, :3]
        else:
            # x = P H^T W y (the clock, when eliminated, takes its least-squares value)
            W, _ = integrity.information(Sk, Gk)
            K = P @ H[keep].T @ W
            k_pos = K[pos]
            cov_pos = (P - K @ H[keep] @ P)[pos, pos]
        kept_groups = _renumber({s: r for s, r in groups.items() if s not in excluded}, keep)
        hpl, vpl = integrity.protection_level(Sk, k_pos, kept_groups, c.p_fa, c.p_md,
                                              c.integrity_risk, cov_pos, Gk)
        self._rejected_since['raw'] = None
        status = 'excluded' if excluded else 'ok'
        return MonitorResult(status, excluded, src.without(excluded) if excluded else src,
                             fde.nis, fde.threshold, fde.dof, hpl, vpl,
                             alert=hpl > c.hal or vpl > c.val, ramp=flagged, mode=mode)

    def _ramp_test(self, t, z, S, G, groups, fde):
        """
        Run the windowed test on the normalised code innovations of the satellites kept.

        Those the snapshot test kept, with its exclusions out, so that one faulty satellite does
        not bias the others' windows; an excluded satellite's windows start again.
        """
        keep = list(fde.kept)
        w = np.full(len(z), np.nan)
        w[keep] = integrity.w_test(z[keep], S[np.ix_(keep, keep)],
                                   None if G is None else G[keep])
        for sat in fde.excluded:
            self.ramp.reset(sat)
        flagged = self.ramp.update(t, {sat: w[rows[0]] for sat, rows in groups.items()
                                       if sat not in fde.excluded and np.isfinite(w[rows[0]])})
        for sat in flagged:
            # a flagged satellite starts its windows again once it is out
            self.ramp.reset(sat)
        return flagged

    # ------------------------------------------------------------------ NavSatFix
    def check_fix(self, fix, nav=None, P=None, idx=None):
        """
        Test a fix (`GnssPosition`): the 3-D test against the prediction and the jump test.

        The prediction is ``nav``, ``P``, ``idx`` (None: the jump test alone); the jump test is in
        the module docstring.
        """
        c = self.cfg
        thr = integrity.chi2_threshold(3, c.p_fa)
        r_fix = earth.lla_to_ecef(fix.lat, fix.lon, fix.h)
        mat_en = earth.mat_en(fix.lat, fix.lon)                 # ECEF <- NED
        r_pred = None
        nis, hpl, vpl = math.nan, math.nan, math.nan
        failed = False
        if nav is not None:
            z, H, R = fix.model(nav, idx)
            S = H @ P @ H.T + R
            nis = gating.nis(z, S)
            failed = nis > thr
            # K = P H^T S^-1 by a Cholesky solve of S K^T = H P
            K = linalg.cho_solve(linalg.cho_factor(S, lower=True), H @ P).T
            hpl, vpl = integrity.protection_level(
                S, K[idx.POS], {'fix': [0, 1, 2]}, c.p_fa, c.p_md, c.integrity_risk,
                (P - K @ H @ P)[idx.POS, idx.POS])
            # the antenna the INS predicts: measured + z (z = predicted - measured, NED)
            r_pred = r_fix + mat_en @ z
        jump = None
        last = self._last_fix
        if last is not None and fix.time > last[0]:
            dt = fix.time - last[0]
            d = mat_en.T @ (r_fix - last[1])
            R2 = fix.cov_ned + last[2]
            if r_pred is not None and last[3] is not None:
                # the step the INS made between the two epochs explains the fixes' step
                d = d - mat_en.T @ (r_pred - last[3])
                Q = np.diag(np.diag(P[idx.VEL, idx.VEL])) * dt * dt
                jstat = gating.nis(d, R2 + Q)
            else:
                # no prediction: a step longer than max_speed dt (plus the noise) is a jump
                excess = max(0.0, float(np.linalg.norm(d)) - c.max_speed * dt)
                sig2 = float(np.linalg.eigvalsh(R2).max())
                jstat = excess * excess / sig2
            jump = (jstat, thr)
            failed = failed or jstat > thr
        res = MonitorResult('excluded' if failed else 'ok', ['fix'] if failed else [],
                            None if failed else fix, nis, thr, 3, hpl, vpl,
                            alert=failed or hpl > c.hal or vpl > c.val, mode='fix',
                            jump=jump)
        res = self._streak('fix', res, fix)
        if res.status == 'ok':
            # the jump test's reference: the last fix that passed (not one passed on with
            # an alert, which would let the fixes after it through)
            self._last_fix = (fix.time, r_fix, fix.cov_ned, r_pred)
        return res

    def _streak(self, kind, res, meas):
        """
        Pass an epoch on with an alert after too long a run of rejections.

        When every epoch of ``kind`` has been rejected whole for ``max_rejection_time`` [s], the
        next one is passed on with an alert: when GNSS disagrees with the INS that long, the
        prediction is the likelier fault (a wrong mounting, a diverged filter), and withholding
        GNSS would only make it worse.
        """
        limit = self.cfg.max_rejection_time
        if res.screened is not None or not limit:
            self._rejected_since[kind] = None
            return res
        since = self._rejected_since[kind]
        if since is None or meas.time < since:
            self._rejected_since[kind] = meas.time
            return res
        if meas.time - since < limit:
            return res
        self._rejected_since[kind] = None
        return dataclasses.replace(res, status='alert', excluded=[], screened=meas,
                                   alert=True)

    def reset(self):
        """Forget the history (ramp windows, last fix): after a filter reset."""
        if self.ramp is not None:
            self.ramp.reset()
        self._last_fix = None
        self._rejected_since = {'fix': None, 'raw': None}


def _mode(clock_known):
    return 'ins' if clock_known else 'ins_clock_free'


def _columns(idx, *names):
    """State columns of the blocks ``names`` that this layout has."""
    out = []
    for name in names:
        sl = getattr(idx, name)
        if sl is not None:
            out.extend(range(sl.start, sl.stop))
    return out


def _renumber(groups, keep):
    """Row indices of ``groups`` mapped into the subset ``keep`` (rows not kept dropped)."""
    pos = {k: i for i, k in enumerate(keep)}
    return {s: [pos[r] for r in rows if r in pos] for s, rows in groups.items()}
