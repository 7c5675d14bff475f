"""The measurement update of `InsEngine`: the filter update, the closed-loop correction of
the navigation state, and the covariance check after it (`watchdog`).

`InsEngine` mixes this in; it runs at every measurement, not at the IMU rate.
"""

import math

import numpy as np

from gnss_ins_fusion.core.nav import earth, strapdown


class CorrectionMixin:
    """Update, injection and covariance check (see the module docstring)."""

    def _apply(self, meas):
        """Update the filter with ``meas`` at the current time and inject the correction."""
        self._flush_covariance()
        nav = self.nav_state()
        try:
            if self.idx.CLK is not None and hasattr(meas, 'common_code_offset'):
                nav = self._absorb_clock_jump(meas, nav)
            if self._monitor is not None and hasattr(meas, 'row_groups'):
                meas = self._screen(meas, nav)
                if meas is None:
                    return None
            z, H, R = meas.model(nav, self.idx)
        except (ValueError, FloatingPointError, np.linalg.LinAlgError) as exc:
            self.counters[f'{meas.kind}_model_error'] += 1
            self.last_event = f'{meas.kind}: model error: {exc}'
            return None
        if z.size == 0:
            # e.g. every satellite below the elevation mask: nothing to update with
            if not self._replaying or meas is self._report_meas:
                self.counters[f'{meas.kind}_empty'] += 1
            return None
        rec, dx = self.kf.update(meas.kind, meas.time, z, H, R, self.cfg.policy(meas.kind))
        if dx is not None:
            self._inject(nav, dx)
            self._check_covariance()
        # a replay re-applies logged measurements: only the new one is counted and reported
        new = not self._replaying or meas is self._report_meas
        if meas.absolute:
            # sustained rejection of absolute fixes: inflate, reset, align again (`watchdog`)
            self._absolute_result(meas, rec, nav, R)
        if new:
            self.counters[f'{meas.kind}_{"accepted" if rec.accepted else "rejected"}'] += 1
            self.records.append(rec)
            if self.on_innovation is not None:
                self.on_innovation(rec)
        return rec

    def _screen(self, meas, nav):
        """The integrity monitor's verdict on a raw epoch (`integrity_monitor`): the epoch
        without its excluded satellites, or None on an alert (no update).  The verdict is
        kept on the epoch, so that a replay of the history applies the same one."""
        res = getattr(meas, 'integrity', None)
        new = not self._replaying or meas is self._report_meas
        if res is None:
            res = self._monitor.check_raw(meas, nav, self.kf.P, self.idx)
            meas.integrity = res
        if new:
            self.last_integrity = res
            if self.on_integrity is not None:
                self.on_integrity(meas.time, res)
            self.counters[f'integrity_{res.status}'] += 1
            self.counters['integrity_satellites_excluded'] += len(res.excluded)
            if res.alert:
                self.counters['integrity_protection_alerts'] += 1
            if res.excluded:
                self.last_event = f'integrity: excluded {", ".join(res.excluded)}'
        return res.screened

    def _absorb_clock_jump(self, meas, nav):
        """A common offset of every pseudorange beyond ``tight.clock_jump_m`` (a receiver
        clock reset, or the first epoch after the start, when the clock state is still 0)
        goes into the clock bias state, whose variance then restarts from the offset's
        spread; the position never sees it.  Returns the navigation state to update."""
        limit = self.cfg.clock_jump_m
        offset, spread, n = meas.common_code_offset(nav, self.idx)
        if not limit or n == 0 or abs(offset) <= limit or spread > 0.1 * abs(offset):
            return nav
        k = self.idx.CLK.start
        # z = predicted - measured: the state's clock is ahead by the offset
        self._clock = (self._clock[0] - offset, self._clock[1])
        P = self.kf.P.copy()
        P[k, :] = 0.0
        P[:, k] = 0.0
        P[k, k] = max(spread, 10.0) ** 2 + 1e4
        self.kf.P = P
        new = not self._replaying or meas is self._report_meas
        what = 'clock_jumps' if self._clock_known else 'clock_starts'
        self._clock_known = True
        if new:
            self.counters[f'{meas.kind}_{what}'] += 1
            self.last_event = f'receiver clock {-offset:+.1f} m absorbed ({n} satellites)'
        return self.nav_state()

    def _inject(self, nav, dx):
        """Closed-loop correction x = x_est - dx, then the error state is reset to zero.

        The same rule as `state.correct` (test_engine checks they agree), written with floats
        for the engine's tuples because it runs at every update.
        """
        idx = self.idx
        lat, lon, h, vn, ve, vd, qw, qx, qy, qz = self._pva
        d = dx.tolist()
        p, v, a = idx.POS.start, idx.VEL.start, idx.ATT.start
        r_m, r_n = earth.radii(lat)
        # dN = (R_M+h) dlat, dE = (R_N+h) cos(lat) dlon, dD = -dh  [Groves eq. 2.119]
        lat1 = lat - d[p] / (r_m + h)
        lon1 = lon - d[p + 1] / ((r_n + h) * math.cos(lat))
        h1 = h + d[p + 2]
        dvn, dve, dvd = d[v], d[v + 1], d[v + 2]
        # mat_nb_true = exp([phi x]) mat_nb_est  ->  q = q(phi) * q_est
        bw, bx, by, bz = strapdown.rotvec_quat(d[a], d[a + 1], d[a + 2])
        q = (bw * qw - bx * qx - by * qy - bz * qz, bw * qx + bx * qw + by * qz - bz * qy,
             bw * qy - bx * qz + by * qw + bz * qx, bw * qz + bx * qy - by * qx + bz * qw)
        inv = 1.0 / math.sqrt(q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3])
        if q[0] < 0.0:
            inv = -inv
        self._pva = (lat1, lon1, h1, vn - dvn, ve - dve, vd - dvd,
                     q[0] * inv, q[1] * inv, q[2] * inv, q[3] * inv)
        vp = self._vel_prev
        self._vel_prev = (vp[0] - dvn, vp[1] - dve, vp[2] - dvd)

        def sub(x, sl):
            k = sl.start
            return (x[0] - d[k], x[1] - d[k + 1], x[2] - d[k + 2])
        self._bg = sub(self._bg, idx.BG)
        self._ba = sub(self._ba, idx.BA)
        if idx.SG is not None:
            self._sg = sub(self._sg, idx.SG)
            self._sa = sub(self._sa, idx.SA)
        if idx.LEVER is not None:
            self._lever = self._lever - dx[idx.LEVER]
        if idx.CLK is not None:
            self._clock = (self._clock[0] - d[idx.CLK.start],
                           self._clock[1] - d[idx.CLK.start + 1])
        if idx.ISB is not None:
            self._isb = self._isb - dx[idx.ISB]
