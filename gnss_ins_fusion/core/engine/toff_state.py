"""
The IMU-GNSS time offset as a filter state (``states.time_offset``: the ``TOFF`` error state).

The offset left after the one in force (`time_offset.TimeOffset.applied`) is an EKF error
state observed by every GNSS position (H = the antenna velocity) and velocity (H = the
acceleration, `core.aiding.gnss`): it converges within seconds of speed changes and turns,
with an honest sigma.  It is carried over a reset (not over a correction's restart: the
offset in force moved, the state starts again).  The coarse search (`time_offset`) stays: it
catches offsets of seconds, beyond the state's linear model; its first correction is applied
whatever the state holds (a drive-off: the state, started after it, sees little of it), later
ones only what disagrees with the state (`TimeOffsetState.disagrees`).  car_time_offset with
the state: antenna 0.60 -> 0.31 m at 4 seeds (main 9e7f6a3 -> this), 0.34 m at 20 (NEES/3
1.0; without the state 0.39 m, 1.8; the constant-velocity baseline 0.27 m).

A correction of the offset in force while navigating (`move`, with or without the state)
moves the solution with the clock instead of a restart.

Seeded (``gnss.time_offset_seed_state``, the default without ``states.time_offset``): the
state is laid out but frozen (`FROZEN_VAR`, no random walk, `estimate` None: the effective R
carries the unknown offset, `toff_consider`) until the online estimate's first correction
(`move`, or before the start: its carry), which seeds it with that correction's variance,
correlated with the position and velocity; from then on it refines the residual (the
information: along-track v dtau in the fixes, a dtau in the velocities).  No offset found:
no change (frozen, the state changes nothing).  car_time_offset, 20 seeds: antenna 0.33 ->
0.263 m against the constant-velocity baseline's 0.267, NEES/3 0.6 (the first correction
from one solution, 1 s sooner, `time_offset.TimeOffset.solve`; seeded from two: 0.29 m).
"""

import math

from gnss_ins_fusion.core.nav import earth
from gnss_ins_fusion.core.nav.state import pad_covariance
from gnss_ins_fusion.core.nav.strapdown import PVA_VEL
import numpy as np

# [s^2] a frozen state's variance: positive definite P (a zero row failed the Cholesky test:
# counted covariance repairs), 0.1 ms: at 30 m/s 3 mm
FROZEN_VAR = 1e-4 ** 2


class TimeOffsetState:
    """The TOFF state of an engine: its start, its carry over a reset, its estimate."""

    __slots__ = ('engine', 'sigma0', 'carry', 'seeded', 'frozen')

    def __init__(self, cfg, engine=None):
        self.engine = engine        # the `InsEngine` whose TOFF state is read, or None
        self.sigma0 = float(getattr(cfg, 'time_offset_sigma', 0.2))
        self.carry = None           # (TOFF [s], variance [s^2]) over a reset; False: restart
        # ``gnss.time_offset_seed_state``: frozen (`FROZEN_VAR`, no random walk) until a correction
        self.seeded = bool(getattr(cfg, 'time_offset_seeded', False))
        self.frozen = False

    def estimate(self):
        """Give the TOFF estimate and sigma [s] as a pair while navigating, else None."""
        eng = self.engine
        if eng is None or eng.kf is None or eng.idx.TOFF is None or self.frozen:
            return None
        k = eng.idx.TOFF.start
        return (float(eng.propagator.nominal.time_offset),
                math.sqrt(max(float(eng.kf.P[k, k]), 0.0)))

    def disagrees(self, tau, sigma, apply_sigma):
        """Return True when the coarse estimate ``tau`` is one the TOFF state has not found."""
        st = self.estimate()
        return st is None or abs(tau - st[0]) > max(4.0 * math.hypot(sigma, st[1]),
                                                    2.0 * apply_sigma)

    def keep(self):
        """Carry the TOFF estimate and variance over a reset (not over a correction's)."""
        state = self.estimate()
        if self.carry is False:
            self.carry = None
        elif state is not None:
            self.carry = (state[0], state[1] ** 2)

    def start(self, nav, P0, idx, f_b=None):
        """
        Set the TOFF state for a start: the navigation state and P0 (no TOFF: unchanged).

        The estimate and variance carried over a reset, else 0 and ``gnss.time_offset_sigma``
        squared.  A start from GNSS on its clock is the state at t + tau: its position and
        velocity errors are -v dtau and -a dtau (a from the latest specific force ``f_b``,
        FRD), which P0 gets (without them a start in a steady acceleration, where an offset
        and a velocity error read the same, holds a wrong offset confidently); a carried
        estimate moves the start back to t.  A P0 without the TOFF row (the last block) is
        extended; one with its TOFF variance set is taken as it is.
        """
        if idx.TOFF is None:
            return nav, P0
        k = idx.TOFF.start
        P0 = pad_covariance(np.array(P0, dtype=float), idx.dim)
        self._freeze(self.seeded and not self.carry and not P0[k, k] > 0.0)
        if P0[k, k] > 0.0:
            return nav, P0
        if self.frozen:
            self.carry = None
            nav = nav.copy()
            nav.time_offset = 0.0
            P0[k, k] = FROZEN_VAR
            return nav, P0
        tau, var = self.carry if self.carry else (0.0, self.sigma0 ** 2)
        self.carry = None
        nav = nav.copy()
        vel = np.asarray(nav.vel_ned, dtype=float)
        acc = np.zeros(3)
        if f_b is not None:
            acc = nav.mat_nb @ (np.asarray(f_b, dtype=float) - nav.accel_bias)
            acc[2] += earth.gravity(nav.lat, nav.h)
        if tau:
            # p(t) = p(t + tau) - (v(t + tau) - a tau / 2) tau
            r_m, r_n = earth.radii(nav.lat)
            d_ned = -(vel - 0.5 * tau * acc) * tau
            nav.lat += d_ned[0] / (r_m + nav.h)
            nav.lon += d_ned[1] / ((r_n + nav.h) * math.cos(nav.lat))
            nav.h -= d_ned[2]
            nav.vel_ned = vel - acc * tau
        nav.time_offset = tau
        # x_err = J dtau, J = (-v, -a, 1) on (POS, VEL, TOFF): P0 += J var J^T
        j = np.zeros(idx.dim)
        j[idx.POS], j[idx.VEL], j[k] = -vel, -acc, 1.0
        P0 += var * np.outer(j, j)
        return nav, P0

    def move(self, delta, var, acc, seed=True):
        """
        Move the navigating solution onto the offset in force moved by ``delta`` [s].

        The fixes used so far held the antenna at t + r (r = delta - s, s the TOFF state's
        estimate, 0 without the state): at low frequencies, where the fixes dominate, the
        solution followed them, and is the state at t + r.  To first order in r it moves
        back by p(t) = p(t + r) - (v - a r / 2) r and v(t) = v(t + r) - a r (``acc``: the
        NED acceleration over the last second, `TimeOffset.acceleration`; a single sample's
        specific force carries the vibration), and the correction's own variance ``var`` [s^2]
        enters P along J = (v, a) on (POS, VEL) [the same first-order model as `start`].
        With the state, it starts again at 0 with the correction's variance, correlated with
        the position and velocity as a start's is (J = (v, a, -1): the residual the state is
        to find is what the correction missed; its start sigma, uncorrelated, let it wander
        0.2 s where 0.03 s was known).  A frozen state (seeded mode) is seeded so only with
        ``seed`` (a correction in the first seconds of navigation, `TimeOffset._fresh`), else
        stays frozen: after tens of seconds on the wrong clock the attitude and the biases hold
        what the offset did, which P does not correlate with it (simulated 1 Hz drive, 0.3 s,
        seeded at 54 s: 0.265-0.29 s at a sigma of 0.01 s for 200 s).  The engine's
        covariance is first propagated to now; the caller forgets the history.
        """
        eng = self.engine
        eng.flush_covariance()
        self._freeze(self.frozen and not seed)     # a frozen state is seeded here, or stays
        nom, idx, kf = eng.propagator.nominal, eng.idx, eng.kf
        r = float(delta)
        P = kf.P.copy()
        if idx.TOFF is not None:
            k = idx.TOFF.start
            r -= nom.time_offset
            nom.time_offset = 0.0
            P[k, :] = 0.0
            P[:, k] = 0.0
        lat, lon, h, vn, ve, vd, qw, qx, qy, qz = nom.pva
        an, ae, ad = (float(x) for x in acc)
        r_m, r_n = earth.radii(lat)
        dn, de, dd = ((vn - 0.5 * an * r) * r, (ve - 0.5 * ae * r) * r,
                      (vd - 0.5 * ad * r) * r)
        nom.pva = (lat - dn / (r_m + h), lon - de / ((r_n + h) * math.cos(lat)), h + dd,
                   vn - an * r, ve - ae * r, vd - ad * r, qw, qx, qy, qz)
        dv = (an * r, ae * r, ad * r)
        nom.vel_prev = tuple(x - y for x, y in zip(nom.vel_prev, dv))
        nom.vel_lp = tuple(x - y for x, y in zip(nom.vel_lp, dv))
        j = np.zeros(idx.dim)
        j[idx.POS] = nom.pva[PVA_VEL]
        j[idx.VEL] = (an, ae, ad)
        if idx.TOFF is not None:
            j[idx.TOFF.start] = 0.0 if self.frozen else -1.0
            P[idx.TOFF.start, idx.TOFF.start] = FROZEN_VAR if self.frozen else 0.0
        kf.P = P + float(var) * np.outer(j, j)
        self.carry = None           # the state is valid: a later reset carries it

    def _freeze(self, frozen):
        """Freeze the TOFF state (no random walk, `estimate` None) or let it go."""
        self.frozen = bool(frozen)
        eng = self.engine
        if eng is not None and eng.idx.TOFF is not None:
            k = eng.idx.TOFF.start
            eng.propagator.gqg[k, k] = 0.0 if self.frozen else eng.cfg.noise.time_offset_psd
