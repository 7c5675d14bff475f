"""
The IMU-GNSS time offset: the configured correction and its online estimate.

Sign (``gnss.time_offset``): t_imu = t_gnss_stamp + offset, i.e. the offset is the IMU clock
minus the GNSS clock; an IMU clock 4.6 s ahead of the GNSS clock is offset = +4.6 s.  Every
GNSS measurement (kinds ``gnss_*``) is moved onto the IMU clock by the offset in force before
the engine uses it.

Online estimate (windowed course-yaw correlation)
    The GNSS course chi(t) = atan2(v_E, v_N) of a moving vehicle follows its heading, so
        chi(t_k) = psi(t_k + tau) + c + b (t_k - t_mean) + e_k
    with psi the heading integrated from the IMU's rate about the down direction (from the
    navigation attitude, or before navigation from the low-passed specific force: no
    solution is needed), c the unknown
    heading and mounting yaw, b the gyro bias about the vertical, and tau the offset left
    after the one in force (course samples at most every `MIN_COURSE_INTERVAL`).  For each
    candidate tau on a grid over +-``search`` (coarse, then fine around its minimum) the constant
    and the slope are removed by weighted least squares and the (capped: reversing, slip)
    residual cost J(tau) is evaluated; the minimum is refined by a parabola.  Its sigma is
    the Gauss-Newton one, sigma_tau^2 = s^2 / sum w_k r_k^2, with s^2 = J_min / (N - 3) and
    r_k the IMU yaw rate at t_k + tau with its constant and slope removed (the information
    comes from turns: a straight drive gives a large sigma).  ``quality`` is the smallest
    J(tau) at least 1 s away from the minimum divided by J_min (1: no distinct peak).

Applying it (``gnss.time_offset_estimate: apply``): when two successive solutions (5 s apart)
agree within 2 sigma and each has its sigma below ``gnss.time_offset_apply_sigma``, a quality
of at least `MIN_QUALITY`, `MIN_APPLY_SAMPLES` course samples and an estimate more than 4 sigma
and twice that sigma threshold (0.1 s by default) from zero, the offset in force moves by the
estimate (the course samples held are moved with it) and the estimate starts
again from the new offset; a navigating engine then starts again (`TimeOffset.take`).
``report`` only reports it; ``off`` neither estimates nor
reports.  With the lever-arm states (``states.lever_arm``) the estimate is only reported:
a forward antenna lever arm l_x turns the antenna's course by w_z l_x / u, which at a steady
speed u reads exactly as an offset l_x / u (the configured lever arm is taken out of the
course, see `TimeOffset._cost`).  An offset below 0.1 s is thus only reported by default:
at 10 m/s it is 1 m along the track, which the filter's velocity gate and robust weights
absorb, and a wrong application would cost more than it gains.

The filter state (``states.time_offset``, off by default: the ``TOFF`` error state)
    The offset left after the one in force is an EKF error state observed by every GNSS
    position (H = the antenna velocity) and velocity (H = the acceleration, `core.aiding.gnss`):
    it converges within seconds of speed changes and turns, with an honest sigma; it starts
    at 0 with ``gnss.time_offset_sigma`` and is carried over a reset (not a correction's).
    The coarse search stays (it catches offsets of seconds, beyond the state's linear model);
    with the state it applies only what disagrees with it (by 4 sigma of both and twice
    ``gnss.time_offset_apply_sigma``), and the report is the state's (source ``filter``).
"""

import math

from gnss_ins_fusion.core.nav import earth
import numpy as np

STORE_RATE = 50.0          # [Hz] IMU heading samples kept
MIN_SPEED = 0.5            # [m/s] course samples only above this speed
MAX_COURSE_SIGMA = math.radians(5.0)
MODEL_SIGMA = math.radians(1.0)    # course-to-heading model error (slip, vibration)
CAP = math.radians(20.0)           # residuals capped here in J (reversing, skids)
COARSE_STEP = 0.25         # [s] the grid over +-search
GRID_STEP = 0.05           # [s] the fine grid around the coarse minimum
MIN_COURSE_INTERVAL = 0.5  # [s] course samples kept at most at 2 Hz (the cost of a solution)
MIN_SAMPLES = 20
MIN_QUALITY = 2.0
MIN_APPLY_SAMPLES = 40
SOLVE_EVERY = 5.0          # [s] of GNSS time between two solutions
LOWPASS_TAU = 1.0          # [s] low-pass of the specific force for the down direction


def _wrap(a):
    return (a + math.pi) % (2.0 * math.pi) - math.pi


class TimeOffset:
    """The offset in force and its online estimate (see the module docstring)."""

    def __init__(self, cfg, engine=None):
        self.engine = engine        # the `InsEngine` whose TOFF state is read, or None
        self.sigma0 = float(getattr(cfg, 'time_offset_sigma', 0.2))
        self.carry = None           # (TOFF [s], variance [s^2]) over a reset; False: restart
        self.applied = float(cfg.time_offset)
        # an antenna lever arm being estimated reads as an offset l_x / u: only reported
        self.mode = ('report' if cfg.lever_arm_states and cfg.time_offset_estimate == 'apply'
                     else cfg.time_offset_estimate)
        self.window = float(cfg.time_offset_window)
        self.search = float(cfg.time_offset_search)
        self.apply_sigma = float(cfg.time_offset_apply_sigma)
        n = int((self.window + 2.0 * self.search + 10.0) * STORE_RATE)
        self.hist_t = np.full(n, np.nan)
        self.hist_psi = np.zeros(n)
        self.n_hist = 0
        self.psi = 0.0
        self.t_last = None
        self.t_store = -math.inf
        self.down = None            # low-passed specific force, FRD [m/s^2]
        self.course = []            # (t on the IMU clock with the applied offset, chi, sigma)
        self.t_solve = -math.inf
        self.estimate = None        # (residual tau [s], sigma [s], quality, samples)
        self.n_applied = 0
        self.speed = 0.0            # latest GNSS horizontal speed [m/s]
        self.lever_x = float(cfg.lever_arm[0])   # antenna forward of the IMU [m]

    # ------------------------------------------------------------------ inputs
    def correct(self, meas):
        """Move a GNSS measurement onto the IMU clock (once: a replayed one is not moved)."""
        done = getattr(meas, 'time_offset_applied', 0.0)
        if done != self.applied:
            meas.time += self.applied - done
            meas.time_offset_applied = self.applied

    def take(self, meas):
        """
        Move a GNSS measurement onto the IMU clock and take its course into the estimate.

        Returns True when the estimate moved the offset in force (the engine then starts
        again: its solution was built on fixes that far off in time, or without those it
        dropped as too late; keeping it cost more than the few seconds of a new start, in
        simulation 0.40 m against 0.31 m of RMSE after a 0.3 s correction).
        """
        self.correct(meas)
        before = self.applied
        self.add_gnss(meas)
        return self.applied != before

    def move(self, delta):
        """Move the offset in force by ``delta`` [s] and start the estimate again."""
        self.applied, self.carry = self.applied + float(delta), False
        self.course, self.estimate, self.t_solve = [], None, -math.inf

    def add_imu(self, t, w, f, pva=None):
        """
        Integrate the rate about the down direction (per IMU sample: scalar code).

        ``pva`` (the navigation solution laid out by `strapdown.PVA_QUAT`, when there is
        one) gives the down direction from its attitude;
        without it the low-passed specific force does, less the centripetal acceleration
        of a forward speed (the latest GNSS speed): left in, its tilt, lagging the turn, read
        as a delay of some 0.05 s.
        """
        if self.mode == 'off':
            return
        d, t_last = self.down, self.t_last
        if t_last is not None and t < t_last:
            # the clock went back: the history no longer matches the stamps
            self.n_hist, self.t_store, self.course = 0, -math.inf, []
        if d is None or t_last is None or not 0.0 < t - t_last < 0.5:
            # the first sample, or a gap: the heading series restarts (its constant is free)
            self.down = [f[0], f[1], f[2]]
            self.t_last = t
            return
        dt = t - t_last
        self.t_last = t
        a = dt / (LOWPASS_TAU + dt)
        u = self.speed
        wx, wy, wz = w
        # f - w x (u, 0, 0): the specific force of gravity alone
        d[0] += a * (f[0] - d[0])
        d[1] += a * (f[1] - wz * u - d[1])
        d[2] += a * (f[2] + wy * u - d[2])
        if pva is not None:
            # the third row of mat_nb: the down axis in the body frame
            _, _, _, _, _, _, qw, qx, qy, qz = pva
            self.psi += (2.0 * (qx * qz - qw * qy) * wx + 2.0 * (qy * qz + qw * qx) * wy
                         + (qw * qw - qx * qx - qy * qy + qz * qz) * wz) * dt
        else:
            n = math.sqrt(d[0] * d[0] + d[1] * d[1] + d[2] * d[2])
            if n > 1.0:
                # the specific force points up: the rate about down is -w . f / |f|
                self.psi -= (w[0] * d[0] + w[1] * d[1] + w[2] * d[2]) / n * dt
        if t >= self.t_store:
            self.t_store = t + 1.0 / STORE_RATE - 1e-9
            k = self.n_hist % self.hist_t.size
            self.hist_t[k] = t
            self.hist_psi[k] = self.psi
            self.n_hist += 1

    def add_gnss(self, meas):
        """Take the course of a GNSS velocity (stamp already corrected); maybe solve."""
        if self.mode == 'off':
            return
        vel = getattr(meas, 'vel_ned', None)
        if vel is None or meas.check():
            return          # no velocity, or one the engine drops (counted there)
        vn, ve = float(vel[0]), float(vel[1])
        sp2 = vn * vn + ve * ve
        self.speed = math.sqrt(sp2) if sp2 < 1e4 else 0.0
        if not sp2 > MIN_SPEED ** 2:
            return
        cov = meas.cov_ned
        c_nn, c_ee, c_ne = float(cov[0, 0]), float(cov[1, 1]), float(cov[0, 1])
        var = (ve * ve * c_nn + vn * vn * c_ee - 2.0 * vn * ve * c_ne) / (sp2 * sp2)
        if not var < MAX_COURSE_SIGMA ** 2 or (
                self.course and meas.time - self.course[-1][0] < MIN_COURSE_INTERVAL):
            return      # too uncertain, too soon, or taken already (replayed after a start)
        lever = getattr(meas, 'lever_arm', None)
        lever_x = self.lever_x if lever is None else float(lever[0])
        # the antenna's course leads the heading by (w_z l_x) / u in a turn: kept per sample
        self.course.append((meas.time, math.atan2(ve, vn), var, lever_x / math.sqrt(sp2)))
        t0 = meas.time - self.window
        while self.course and self.course[0][0] < t0:
            self.course.pop(0)
        if meas.time >= self.t_solve:
            self.t_solve = meas.time + SOLVE_EVERY
            self.solve()

    # ------------------------------------------------------------------ estimate
    def _history(self):
        """Return the stored IMU heading series, oldest first, as (t, psi)."""
        n = min(self.n_hist, self.hist_t.size)
        k = self.n_hist % self.hist_t.size
        idx = np.arange(k - n, k) % self.hist_t.size
        return self.hist_t[idx], self.hist_psi[idx]

    def solve(self):
        """Estimate the residual offset from the course window; apply it when confident."""
        if len(self.course) < MIN_SAMPLES or self.n_hist < 2:
            return None
        ht, hp = self._history()
        c = np.array(self.course)
        # the course samples every candidate finds inside the IMU history (the newest ones
        # wait until the IMU is ``search`` past them)
        c = c[(c[:, 0] >= ht[0] + self.search) & (c[:, 0] <= ht[-1] - self.search)]
        if len(c) < MIN_SAMPLES:
            return None
        tk, chi = c[:, 0], c[:, 1]
        w = 1.0 / (c[:, 2] + MODEL_SIGMA ** 2)
        rate_t, rate = ht[1:], np.diff(hp) / np.diff(ht)
        basis = self._fit_basis(tk, w)      # the same for every fit of this solution
        args = (tk, chi, w, c[:, 3], ht, hp, rate_t, rate, basis)
        # coarse grid, then a fine one around its minimum, then a parabola
        coarse = np.arange(-self.search, self.search + 0.5 * COARSE_STEP, COARSE_STEP)
        cost_coarse = self._cost(coarse, *args)
        t0 = coarse[int(np.argmin(cost_coarse))]
        taus = t0 + np.arange(-6, 7) * GRID_STEP
        cost = self._cost(taus, *args)
        j = int(np.argmin(cost))
        tau = float(taus[j])
        if 0 < j < len(taus) - 1:
            c0, c1, c2 = cost[j - 1], cost[j], cost[j + 1]
            den = c0 - 2.0 * c1 + c2
            if den > 0.0:
                tau += 0.5 * GRID_STEP * (c0 - c2) / den
        j_min = float(self._cost(np.array([tau]), *args)[0])
        far = np.abs(coarse - tau) >= 1.0
        quality = float(cost_coarse[far].min() / max(j_min, 1e-12)) if far.any() else 1.0
        # Gauss-Newton sigma: the yaw rate at the samples, constant and slope removed
        rate_k = np.interp(tk + tau, rate_t, rate)
        r = rate_k - self._fit(rate_k[None, :], basis)[0]
        n = len(tk)
        s2 = j_min / max(n - 3, 1)
        info = float(np.sum(w * r * r))
        sigma = math.sqrt(s2 / info) if info > 0.0 else math.inf
        previous, self.estimate = self.estimate, (float(tau), sigma, quality, n)
        if (self.mode == 'apply' and self._confident(self.estimate)
                and previous is not None and self._confident(previous)
                and abs(previous[0] - tau) < 2.0 * sigma and self._state_disagrees(tau, sigma)):
            self.applied = float(self.applied + tau)
            self.n_applied += 1
            self.carry = False      # the state starts again from the new offset in force
            self.course = [(t + tau, x, v, k) for t, x, v, k in self.course]
            self.t_solve = self.course[-1][0] + SOLVE_EVERY
            self.estimate = (0.0, sigma, quality, n)
        return self.estimate

    def suspected(self):
        """Return True when the estimate finds an offset not yet applied (over 3 sigma, 0.05 s)."""
        e = self.estimate
        if self.mode != 'apply' or e is None:
            return False
        state = self.state()
        tau, sigma = (e[0], e[1]) if state is None else (e[0] - state[0],
                                                         math.hypot(e[1], state[1]))
        return abs(tau) > max(3.0 * sigma, 0.05)

    # ------------------------------------------------------------------ the filter state
    def state(self):
        """Give the TOFF estimate and sigma [s] as a pair while navigating, else None."""
        eng = self.engine
        if eng is None or eng.kf is None or eng.idx.TOFF is None:
            return None
        k = eng.idx.TOFF.start
        return (float(eng.propagator.nominal.time_offset),
                math.sqrt(max(float(eng.kf.P[k, k]), 0.0)))

    def _state_disagrees(self, tau, sigma):
        """Return True when the coarse estimate ``tau`` is one the TOFF state has not found."""
        st = self.state()
        return st is None or abs(tau - st[0]) > max(4.0 * math.hypot(sigma, st[1]),
                                                    2.0 * self.apply_sigma)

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
        P0 = np.array(P0, dtype=float)
        if P0.shape[0] == k:
            big = np.zeros((idx.dim, idx.dim))
            big[:k, :k] = P0
            P0 = big
        if P0[k, k] > 0.0:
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
            r_m, r_n = earth.radii(nav.lat)
            d_ned = -(vel + 0.5 * tau * acc) * tau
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

    def keep(self):
        """Carry the TOFF estimate and variance over a reset (not over a correction's)."""
        state = self.state()
        if self.carry is False:
            self.carry = None
        elif state is not None:
            self.carry = (state[0], state[1] ** 2)

    def _confident(self, estimate):
        """Return True for an estimate to apply (see the module docstring)."""
        tau, sigma, quality, n = estimate
        return (sigma < self.apply_sigma and quality >= MIN_QUALITY and n >= MIN_APPLY_SAMPLES
                and abs(tau) > max(4.0 * sigma, 2.0 * self.apply_sigma))

    @staticmethod
    def _fit_basis(tk, w):
        """Return (A, A w, A^T W A) of the fit c + b (t - mean) at ``tk``, weights ``w``."""
        x = tk - np.average(tk, weights=w)
        a = np.stack([np.ones_like(x), x], axis=1)
        aw = a * w[:, None]
        return a, aw, a.T @ aw

    @staticmethod
    def _fit(y, basis):
        """Weighted least-squares fit of c + b (t - mean) to each row of y; the fitted rows."""
        a, aw, normal = basis
        coef = np.linalg.solve(normal, aw.T @ y.T)     # (2, rows)
        return (a @ coef).T

    def _cost(self, taus, tk, chi, w, lever_u, ht, hp, rate_t, rate, basis):
        """
        Return J(tau) for each candidate (the capped weighted residual after the fit).

        The IMU heading is moved to the antenna's course by the lever-arm term
        w_z l_x / u (``lever_u`` = l_x / u per sample); ``basis``: `_fit_basis` (tk, w).
        """
        t_imu = tk[None, :] + taus[:, None]
        psi = np.interp(t_imu, ht, hp) + np.interp(t_imu, rate_t, rate) * lever_u[None, :]
        d = chi[None, :] - psi
        # remove a circular mean first so that the wrap does not split the residuals
        mean = np.angle(np.mean(np.exp(1j * d), axis=1))
        d = (d - mean[:, None] + np.pi) % (2.0 * np.pi) - np.pi
        res = d - self._fit(d, basis)
        res = np.minimum(np.abs(res), CAP)
        return np.sum(w[None, :] * res * res, axis=1)

    # ------------------------------------------------------------------ output
    def report(self):
        """
        Return (offset estimate [s], sigma [s], source).

        The estimate is the offset in force plus the residual one; source is 'estimated'
        (an online estimate exists), 'configured' (``gnss.time_offset`` only, sigma NaN),
        'applied' (the online estimate moved the offset in force) or 'filter' (navigating
        with the TOFF state: the offset in force plus the state's estimate, its sigma).
        """
        state = self.state()
        if state is not None:
            return self.applied + state[0], state[1], 'applied' if self.n_applied else 'filter'
        if self.estimate is None or not math.isfinite(self.estimate[1]):
            return self.applied, math.nan, 'applied' if self.n_applied else 'configured'
        tau, sigma = self.estimate[0], self.estimate[1]
        return self.applied + tau, sigma, 'applied' if self.n_applied else 'estimated'

    def summary(self):
        """Return the report as a JSON-ready dict (the replay report), NaN as None."""
        est, sigma, source = self.report()
        q = None if self.estimate is None else self.estimate[2]
        return {'estimate_s': est, 'sigma_s': None if math.isnan(sigma) else sigma,
                'source': source, 'in_force_s': self.applied, 'peak_quality': q,
                'corrections': self.n_applied, 'filter_state': self.state() is not None}

    def values(self):
        """Return the report for /diagnostics: strings by key."""
        est, sigma, source = self.report()
        return {'gnss_time_offset_s': f'{est:.3f}',
                'gnss_time_offset_sigma_s': 'unknown' if math.isnan(sigma) else f'{sigma:.3f}',
                'gnss_time_offset_source': source,
                'gnss_time_offset_in_force_s': f'{self.applied:.3f}'}
