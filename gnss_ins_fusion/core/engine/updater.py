"""
The measurement update (`Updater`, a part of `InsEngine`): one linearisation per measurement.

For every measurement the engine linearises once (`Measurement.linearize`) and shares the
result: the receiver clock-jump check reads its code innovations, the integrity monitor
tests them, and the filter update uses them (with the rows of any excluded satellite left
out).  The correction is then injected into the nominal state and the covariance checked
(`watchdog`).  It runs at every measurement, not at the IMU rate.
"""

import dataclasses
import math

from gnss_ins_fusion.core.engine.toff_turn import TurnTiming
import numpy as np


class Updater:
    """Update, clock jump, integrity screening and injection (module docstring)."""

    __slots__ = ('eng', 'monitor', 'turn')

    def __init__(self, eng, monitor):
        self.eng = eng
        self.monitor = monitor          # `IntegrityMonitor` or None
        self.turn = TurnTiming(eng)     # a velocity in a turn, the offset unmeasured

    def apply(self, meas):
        """Update the filter with ``meas`` at the current time and inject the correction."""
        eng = self.eng
        reports = eng.timeline.reports(meas)
        gpos = meas.kind == 'gnss_pos' and eng.idx.GPOS is not None
        if gpos:
            if reports and eng.fix_error.detects(eng.fix_correlation):
                # correlated fixes (`fix_error`): their slow part into the states from now
                eng.flush_covariance()
                eng.kf.P = eng.fix_error.activate(eng.kf.P)
                eng.counters['gnss_pos_error_states_on'] += 1
                eng.last_event = 'GNSS position errors correlated: their slow part in the states'
            eng.fix_error.prepare(meas)     # the fix's slow error as states (`fix_error`)
        eng.flush_covariance()
        if gpos:
            eng.kf.P, dx = eng.fix_error.cap(eng.kf.P, eng.propagator.nominal.fix_error, meas)
            if dx is not None:
                eng.propagator.nominal.inject(dx, eng.idx)   # the share fell (`fix_error`)
        nav = eng.nav_state()
        try:
            lin = meas.linearize(nav, eng.idx)
            if eng.idx.CLK is not None and lin.n_code:
                nav = self._absorb_clock_jump(meas, nav, lin, reports)
            if self.monitor is not None and lin.groups is not None:
                lin = self._screen(meas, nav, lin, reports)
                if lin is None:
                    return None
        except (ValueError, FloatingPointError, np.linalg.LinAlgError) as exc:
            eng.counters[f'{meas.kind}_model_error'] += 1
            eng.last_event = f'{meas.kind}: model error: {exc}'
            return None
        if lin.z.size == 0:
            # e.g. every satellite below the elevation mask: nothing to update with
            if reports:
                eng.counters[f'{meas.kind}_empty'] += 1
            return None
        eng.time_offset.inflate(meas, nav, lin)     # an uncertain IMU-GNSS offset's share
        self.turn.inflate(meas, nav, lin)           # ... in a turn, before it is measured
        R = lin.R
        if meas.kind == 'gnss_pos':
            # correlated fix errors: the effective R (`core.filter.whiteness`)
            R = eng.fix_correlation.effective_r(meas, lin.H, eng.kf.P, lin.R)
        rec, dx = eng.kf.update(meas.kind, meas.time, lin.z, lin.H, R,
                                eng.cfg.policy(meas.kind))
        if reports and meas.kind == 'gnss_pos':
            c = eng.counters
            eng.fix_correlation.add(rec, lin.R, dx, eng.idx.POS,
                                    c['resets'] + c['watchdog_position_resets'])
        if reports and rec.accepted:
            eng.fix_error.observe(meas)     # the share's estimator (`core.filter.fix_share`)
        if dx is not None:
            eng.propagator.nominal.inject(dx, eng.idx)
            eng.health.check_covariance()
        if meas.absolute:
            # sustained rejection of absolute fixes: inflate, reset, align again (`watchdog`)
            eng.health.absolute_result(meas, rec, nav, R)
        if reports:
            # NIS window, adaptive Q, lock-out of its kind (`watchdog`): once per measurement;
            # a fix whose R is inflated for correlated errors says nothing about Q (its NIS
            # is against a discounted R, not the innovation's spread): no NIS to adapt on
            eng.health.measurement_result(meas, rec if R is lin.R else dataclasses.replace(
                rec, nis=math.nan), R)
            # a replay re-applies logged measurements: only the new one is counted
            eng.counters[f"{meas.kind}_{'accepted' if rec.accepted else 'rejected'}"] += 1
            if rec.accepted and rec.reason:
                eng.counters[f'{meas.kind}_downweighted'] += 1
            eng.records.append(rec)
            if eng.on_innovation is not None:
                eng.on_innovation(rec)
            if meas.kind == 'gnss_vel':
                # a mounting yaw in the wrong quadrant (`mount_yaw`)
                eng.mounting.check_yaw(meas, nav)
        return rec

    def _screen(self, meas, nav, lin, reports):
        """
        Return the integrity monitor's verdict on a raw epoch (`integrity.monitor`).

        Returns the linearisation without the excluded satellites' rows, or None on an
        alert (no update).  The verdict is kept on the epoch, so that a replay of the
        history applies the same one.
        """
        eng = self.eng
        res = meas.integrity
        if res is None:
            res = self.monitor.check_linearized(meas, lin, eng.kf.P, eng.idx)
            meas.integrity = res
        if reports:
            eng.last_integrity = res
            if eng.on_integrity is not None:
                eng.on_integrity(meas.time, res)
            eng.counters[f'integrity_{res.status}'] += 1
            eng.counters['integrity_satellites_excluded'] += len(res.excluded)
            if res.alert:
                eng.counters['integrity_protection_alerts'] += 1
            if res.excluded:
                eng.last_event = f'integrity: excluded {", ".join(res.excluded)}'
        if res.screened is None:
            return None
        return lin.without(res.excluded) if res.excluded else lin

    def _absorb_clock_jump(self, meas, nav, lin, reports):
        """
        Absorb a receiver clock jump into the clock state; return the state to update.

        A common offset of every pseudorange beyond ``tight.clock_jump_m`` (a receiver clock
        reset, or the first epoch after the start, when the clock state is still 0) goes
        into the clock bias state, whose variance then restarts from the offset's spread;
        the position never sees it.  The code innovations of ``lin`` move by the same
        offset (z is linear in the clock bias, with H = 1 there).  At the first epoch the
        rates' common offset goes into the drift the same way (a free-running oscillator's
        drift can be far beyond the start sigma of 100 m/s: 3000 m/s was rejected epoch
        after epoch, then reset).
        """
        eng = self.eng
        limit = eng.cfg.clock_jump_m
        offset, spread, n = lin.code_offset()
        if not limit or n == 0 or abs(offset) <= limit or spread > 0.1 * abs(offset):
            return nav
        k = eng.idx.CLK.start
        nom = eng.propagator.nominal
        # z = predicted - measured: the state's clock is ahead by the offset
        nom.clock = (nom.clock[0] - offset, nom.clock[1])
        lin.shift_code(-offset)
        P = eng.kf.P.copy()
        P[k, :] = 0.0
        P[:, k] = 0.0
        P[k, k] = max(spread, 10.0) ** 2 + 1e4
        if not nom.clock_known and lin.z.size > lin.n_code:
            z_rate = lin.z[lin.n_code:]
            drift = float(np.median(z_rate))
            nom.clock = (nom.clock[0], nom.clock[1] - drift)
            lin.z = lin.z.copy()
            lin.z[lin.n_code:] -= drift
            P[k + 1, :] = 0.0
            P[:, k + 1] = 0.0
            P[k + 1, k + 1] = max(float(np.median(np.abs(z_rate - drift))), 1.0) ** 2 + 1e2
        eng.kf.P = P
        what = 'clock_jumps' if nom.clock_known else 'clock_starts'
        nom.clock_known = True
        if reports:
            eng.counters[f'{meas.kind}_{what}'] += 1
            eng.last_event = f'receiver clock {-offset:+.1f} m absorbed ({n} satellites)'
        return eng.nav_state()
