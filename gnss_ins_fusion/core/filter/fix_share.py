"""
The correlated share of the GNSS fix errors, measured against the GNSS velocity alone.

Why not the filter's innovations: in a consistent filter they are white [Mehra 1970], but a
real IMU's own error model is never exact (vibration, mounting, scale factors), and its
unmodelled error is as slow as a fix's multipath: the innovations' autocorrelation (or the
fixes against the INS's open-loop track) cannot tell the two apart.  The GNSS velocity
(Doppler) does not see the slow position error, and it needs no IMU: the fixes' track
against the velocity's own integral is the fix error plus the velocity's integration noise,
whatever the INS does.

Residual (ECEF, per segment of velocities without a gap): u_k = r_fix,k - I(t_k), I the
trapezoid integral of the antenna velocity (linear between velocity samples), less the
segment's first residual, in NED at the fix and per axis in units of the fix's reported
sigma: z_k.  For a fix error e_white + b (b first-order Gauss-Markov, correlation time tau
= ``fixcorr.time_constant``), per axis
    z_k = b_k + w_k + e_k,   b_k = a b_k-1 + n_k,   a = exp(-dt / tau),   var b = B
    w_k = w_k-1 + m_k,   var m_k = q_w = (sigma_v^2 / R) h_v dt      (the integral's walk)
    var e_k = A
with A the white and B the Gauss-Markov share of the reported variance R (B is what the
GPOS states carry, whether R is the marginal or the white one; w starts diffuse: the
integration constant).  The decision between shares is the likelihood ratio [Neyman &
Pearson 1933; Schweppe 1965, the Gaussian likelihood from the Kalman filter's innovations]:
one two-state Kalman filter per axis and per share B_j of the grid `GRID`, run on the
fixes (on groups of them at a faster rate than 2 Hz: below),
    log L_j = sum_k -1/2 (ln S_jk + min(nu_jk^2 / S_jk, CLIP)),
forgotten over ``fixcorr.window`` (exp(-dt / window) per step; the clip bounds what a glitch
the gate let in can add).  A is measured from consecutive fixes, 1/2 E[(z_k - z_k-1)^2] =
A + B dt / tau + q_w / 2 (the middle term below 0.02 at 1 Hz), started at 1 (the reported R)
with the weight of `A_PRIOR_WEIGHT` fixes.  The posterior over the grid,
    p_j ~ pi_j L_j,   pi_0 = ``fixcorr.prior_white``,   pi_j>0 ~ N(B_j; prior, prior sigma)
(``fixcorr.state_share``, ``fixcorr.prior_sigma``), gives the estimate (its mean and sigma)
and the share in use, no hard verdict: a filter that takes a share s of fixes whose share
is B claims about 1 + `KAPPA` s for an error variance of 1 + KAPPA B (units of the white
variance it averages down; KAPPA = (1 + b) / (1 - b) of `whiteness.inflation`, about 8-16 at
1 Hz), so the share in use matches the posterior's geometric mean of the error variance,
    1 + KAPPA s = exp(sum_j p_j ln(1 + KAPPA B_j))      (B_j <= `WHITE_BOUND` taken as 0)
(NEES in log terms unbiased; below the posterior mean, as a white hypothesis that is still
likely costs the white fixes their averaging), within [0, ``fixcorr.max_share``], changed
by at most `MAX_STEP` per evaluation (every min(``fixcorr.interval``, `EVERY`) seconds).
Before any fix is processed it is the prior's.  `found`: the white shares (<= WHITE_BOUND)
below `P_FOUND` posterior; `shown_white`: above `P_WHITE`.
Where the velocity cannot tell (none, as on a robot with fixes alone, or so noisy that its
integral over a minute is noisier than the fixes: a velocity from fix differences) the
share is 0: the fixes are taken as reported, white.  The estimator is the receiver's, not
the filter's: it is kept over resets.

The filters step on groups of consecutive fixes: a group closes at the first fix
`FIX_SPACING` or more after the last group's end (every fix of a receiver at 2 Hz or slower:
the filters as above, bit for bit; at 10 Hz, five fixes).  A group enters as its mean z at
its mean time, with the white variance A / n of n fixes: b and w hardly move within half a
second, so the mean is what the n fixes tell about them (their scatter about it depends on
A alone, the same for every share: it leaves the posterior as it was), and the posterior
is that of the n fixes taken one by one (which, too, took them as independent; measured:
white 5 Hz fixes 0.0009 against 0.0007, 10 Hz fixes of share 0.31: 0.31 against 0.32), at
the cost of one step of the (len(GRID), 3) filters instead of n.  A, from the differences
of consecutive fixes, is measured on every fix.

Cost: per group a few numpy operations on (len(GRID), 3) arrays, per fix a few on triples;
per velocity two scalar triples; the posterior every evaluation; nothing per IMU sample.
"""

import collections
import math

from gnss_ins_fusion.core.nav import earth
import numpy as np

GRID = (0.0, 0.025, 0.05, 0.1, 0.15, 0.2, 0.25, 0.3, 0.4, 0.5)   # [-] the shares B tested
CLIP = 9.0                    # [-] largest normalised squared innovation counted (3 sigma)
CLIP_DIFF = 32.0              # [-] largest squared difference of two (4 sigma of it)
BIG = 1e4                     # [-] the integration constant's start variance (diffuse)
A_PRIOR_WEIGHT = 10.0         # [fixes] weight of A = 1 (the reported R) in A's mean
A_BOUNDS = (0.2, 3.0)         # [-] the white share's range
GAP = 2.5                     # a velocity interval this many times the usual one: a gap
INFORMATIVE_LAG = 60.0        # [s] the velocity's integral over this must beat a fix
WHITE_BOUND = 0.05            # [-] shares at most this: white
P_FOUND = 0.01                # posterior of the white shares below this: `found`
P_WHITE = 0.95                # above this: `shown_white`
KAPPA = 8.0                   # [-] the factor of a share a filter cannot average
EVERY = 5.0                   # [s] evaluated at least this often
FIX_SPACING = 0.45            # [s] the filters' step: a group of fixes spans at least this
MAX_STEP = 0.2                # largest change of the share per evaluation


def _column_means(rows, k):
    """
    Return the means of the columns k, k+1, k+2 of ``rows`` (tuples), as a float tuple.

    np.mean(rows, axis=0) bit for bit without building the array: numpy sums along the outer
    axis one row after the other, as this loop does (not `sum`, compensated from Python 3.12).
    """
    s0 = s1 = s2 = 0.0
    for row in rows:
        s0 += row[k]
        s1 += row[k + 1]
        s2 += row[k + 2]
    n = len(rows)
    return s0 / n, s1 / n, s2 / n


class FixShare:
    """The Gauss-Markov share of the fix errors from fixes and velocities (module docstring)."""

    __slots__ = ('tau', 'window', 'interval', 'prior', 'prior_sigma', 'max_share', 'grid',
                 'log_prior', 'fixes', 'vels', 'pending', 't_eval', 'estimate', 'se',
                 'p_white', 'share', 'informative', 'informative_first', 'c_en', 'hv',
                 'v_seg', 'kf', 'kf_seg', 'kf_t', 'z_last', 'u_ref', 'log_l', 'a_sum',
                 'a_n', 'n_used', 'white', 'use', 'log_kappa', 'fix_t', 'group', 't_group')

    def __init__(self, tau, window, interval, prior, prior_sigma, max_share, prior_white=0.5):
        self.tau, self.window, self.interval = float(tau), float(window), float(interval)
        self.prior, self.prior_sigma = float(prior), float(prior_sigma)
        self.max_share = float(max_share)
        grid = [b for b in GRID if b <= self.max_share]
        self.grid = np.array(grid)
        slab = np.exp(-0.5 * ((self.grid - self.prior) / self.prior_sigma) ** 2)
        slab[0] = 0.0
        pw = min(max(float(prior_white), 1e-6), 1.0 - 1e-6)
        pi = (1.0 - pw) * slab / max(float(slab.sum()), 1e-300)
        pi[0] = pw if slab.sum() > 0.0 else 1.0
        self.log_prior = np.log(np.maximum(pi, 1e-300))
        self.log_kappa = np.log1p(KAPPA * np.where(self.grid > WHITE_BOUND, self.grid, 0.0))
        self.fixes = collections.deque()   # (t, var N, E, D) for `_informative`
        self.vels = collections.deque()    # (t, vx, vy, vz, Ix, Iy, Iz ECEF, var N, E, D, seg)
        self.pending = collections.deque()  # fixes waiting for a velocity after them
        self.t_eval = -math.inf
        self.hv = None                     # [s] the usual velocity interval
        self.v_seg = 0                     # velocity segment number
        # the filters per share and axis: b, w, P_bb, P_bw, P_ww (`_kf_step`)
        self.kf = np.zeros((5, self.grid.size, 3))
        self.kf_seg, self.kf_t, self.z_last, self.u_ref = None, None, None, None
        self.fix_t, self.t_group = None, None   # [s] the last fix's, the last group's end
        self.group = None                  # the fixes since: [sum of z, sum of t, count]
        self.log_l = np.zeros(self.grid.size)
        self.a_sum, self.a_n, self.n_used = [0.0, 0.0, 0.0], 0.0, 0   # A per axis
        self.estimate, self.se, self.p_white = math.nan, math.inf, math.nan
        self.white, self.use = math.nan, math.nan
        self.informative = None            # None: no velocity seen yet
        self.share = 0.0
        self.informative_first = True      # the prior at once when the velocity can tell
        self.c_en = None                   # the latest fix's C_n^e (`earth.mat_en`)

    @staticmethod
    def from_config(cfg):
        """Build from a `whiteness.FixCorrelationConfig`."""
        return FixShare(cfg.time_constant, cfg.window, cfg.interval, cfg.state_share,
                        cfg.prior_sigma, cfg.max_share, cfg.prior_white)

    @property
    def prior_mean(self):
        """Return the prior's mean share."""
        pi = np.exp(self.log_prior)
        return float(pi @ self.grid / pi.sum())

    @property
    def prior_use(self):
        """Return the share used before any fix is processed (`_evaluate`'s, the prior's)."""
        pi = np.exp(self.log_prior)
        return float(np.expm1(pi @ self.log_kappa / pi.sum()) / KAPPA)

    def add(self, meas):
        """Take a GNSS fix or velocity (kinds gnss_pos, gnss_vel) that the filter accepted."""
        t = float(meas.time)
        if meas.kind == 'gnss_pos':
            if self.fixes and t <= self.fixes[-1][0]:
                return
            var = tuple(meas.cov_ned.diagonal().tolist())
            self.fixes.append((t,) + var)
            self.c_en = earth.mat_en(meas.lat, meas.lon)
            self.pending.append((t, earth.lla_to_ecef_scalar(meas.lat, meas.lon, meas.h),
                                 self.c_en, var))
        elif meas.kind == 'gnss_vel' and self.c_en is not None:
            if self.vels and t <= self.vels[-1][0]:
                return
            self._add_velocity(t, self.c_en @ meas.vel_ned, meas.cov_ned)
            if self.informative is None:
                self.informative = self._informative()
                self._combine()
        else:
            return
        self._process()
        # (with no velocity yet, the fixes waiting for one too: those before it go unused)
        for buf in (self.fixes, self.vels) if self.vels else (self.fixes, self.pending):
            while len(buf) > 2 and buf[0][0] <= t - self.window:
                buf.popleft()
        if (t - self.t_eval >= min(self.interval, EVERY) and len(self.fixes) > 10
                and len(self.vels) > 10):
            self.t_eval = t
            self.informative = self._informative()
            self._evaluate()
            self._combine()

    def _add_velocity(self, t, v, c):
        """Append a velocity (ECEF) with the integral at its time; a gap starts a segment."""
        v0, v1, v2 = v.tolist()
        integral = (0.0, 0.0, 0.0)
        if self.vels:
            last = self.vels[-1]
            h = t - last[0]
            if self.hv is None or h <= GAP * self.hv:
                self.hv = h if self.hv is None else 0.9 * self.hv + 0.1 * h
                # (per axis, unrolled: the same operations)
                hh = 0.5 * h
                integral = (last[4] + hh * (last[1] + v0), last[5] + hh * (last[2] + v1),
                            last[6] + hh * (last[3] + v2))
            else:
                self.v_seg += 1
        self.vels.append((t, v0, v1, v2) + integral + tuple(c.diagonal().tolist())
                         + (self.v_seg,))

    def _track(self, t):
        """Return (integral (3,), segment, velocity variances) at ``t``, or None (no pair)."""
        vels = self.vels
        for i in range(len(vels) - 1, 0, -1):
            lo = vels[i - 1]
            if lo[0] <= t:
                hi = vels[i]
                if hi[0] < t or lo[10] != hi[10]:
                    return None
                s = t - lo[0]
                h = hi[0] - lo[0]
                # the trapezoid to t of the velocity linear between the two samples (per
                # axis, unrolled)
                hs = 0.5 * s
                a0, a1, a2 = lo[1], lo[2], lo[3]
                integral = (lo[4] + hs * (a0 + (a0 + (hi[1] - a0) * s / h)),
                            lo[5] + hs * (a1 + (a1 + (hi[2] - a1) * s / h)),
                            lo[6] + hs * (a2 + (a2 + (hi[3] - a2) * s / h)))
                return integral, lo[10], hi[7:10]
        return None

    def _process(self):
        """Run the filters on each pending fix whose time the velocities cover."""
        while self.pending:
            t = self.pending[0][0]
            if not self.vels or self.vels[-1][0] < t:
                return
            t, r, c_en, var = self.pending.popleft()
            got = self._track(t)
            if got is not None:
                self._kf_step(t, r, c_en, var, *got)

    def _kf_step(self, t, r, c_en, var, integral, seg, var_v):
        """
        One fix: its residual, the white share's sums, and its group (`_filter`).

        Per fix in Python floats (the same operations as on arrays, elementwise: the same
        values), but for the rotation into NED.
        """
        u = (r[0] - integral[0], r[1] - integral[1], r[2] - integral[2])
        sd0, sd1, sd2 = (math.sqrt(max(var[0], 1e-12)), math.sqrt(max(var[1], 1e-12)),
                         math.sqrt(max(var[2], 1e-12)))
        first = seg != self.kf_seg
        if first:
            # a new segment: the integration constant unknown, the slow error at its prior
            b, w, pbb, pbw, pww = self.kf
            self.kf_seg, self.u_ref = seg, u
            b[:] = w[:] = pbw[:] = 0.0
            pbb[:] = self.grid[:, None]
            pww[:] = BIG
            self.kf_t, self.fix_t, self.z_last, self.group = t, t, None, None
        ref = self.u_ref
        z0, z1, z2 = (c_en.T @ np.array((u[0] - ref[0], u[1] - ref[1], u[2] - ref[2]))).tolist()
        z0, z1, z2 = z0 / sd0, z1 / sd1, z2 / sd2
        z = [z0, z1, z2]
        # the integral's walk per second and over the time since the last fix
        hv = self.hv or 1.0
        q_rate = [var_v[0] / (sd0 * sd0) * hv, var_v[1] / (sd1 * sd1) * hv,
                  var_v[2] / (sd2 * sd2) * hv]
        dt = t - self.fix_t
        # the white share from consecutive fixes (module docstring)
        z_last = self.z_last
        if z_last is not None:
            lam = math.exp(-dt / self.window)
            a0, a1, a2 = self.a_sum
            d0, d1, d2 = z0 - z_last[0], z1 - z_last[1], z2 - z_last[2]
            # (per axis, unrolled: the same operations)
            self.a_sum = [lam * a0 + 0.5 * (min(d0 * d0, CLIP_DIFF) - q_rate[0] * dt),
                          lam * a1 + 0.5 * (min(d1 * d1, CLIP_DIFF) - q_rate[1] * dt),
                          lam * a2 + 0.5 * (min(d2 * d2, CLIP_DIFF) - q_rate[2] * dt)]
            self.a_n = lam * self.a_n + 1.0
        self.fix_t, self.z_last = t, z
        if self.group is None:
            self.group = [[0.0, 0.0, 0.0], 0.0, 0]      # sum of z, sum of t, fixes
        group = self.group
        g = group[0]
        group[0] = [g[0] + z0, g[1] + z1, g[2] + z2]
        group[1] += t
        group[2] += 1
        if first or t - self.t_group >= FIX_SPACING:
            self.group, self.t_group = None, t
            self._filter(group, q_rate, first)

    def _filter(self, group, q_rate, first):
        """
        Run the filters of every share on a group of fixes (module docstring), vectorised.

        The group's mean residual at its mean time, its white variance A / n (n fixes);
        a group of one is the fix itself.
        """
        n = group[2]
        z, t = np.array(group[0]) / n, group[1] / n
        b, w, pbb, pbw, pww = self.kf
        dt = t - self.kf_t
        q_w = np.array(q_rate) * dt
        # predict: b decays to its prior B, w walks
        a = math.exp(-dt / self.tau)
        b *= a
        pbb *= a * a
        pbb += self.grid[:, None] * (1.0 - a * a)
        pbw *= a
        pww += q_w
        # np.clip and np.mean of the three in floats (the same operations: numpy sums fewer
        # than eight in order)
        lo, hi = A_BOUNDS
        den = A_PRIOR_WEIGHT + self.a_n
        w0, w1, w2 = (min(max((A_PRIOR_WEIGHT + a) / den, lo), hi) for a in self.a_sum)
        self.white = (w0 + w1 + w2) / 3.0
        white = np.array((w0, w1, w2))
        # update with z = b + w + e
        s = pbb + 2.0 * pbw + pww + white / n
        nu = z - b - w
        k_b, k_w = (pbb + pbw) / s, (pbw + pww) / s
        b += k_b * nu
        w += k_w * nu
        pbb -= k_b * k_b * s
        pbw -= k_b * k_w * s
        pww -= k_w * k_w * s
        if not first:
            self.log_l *= math.exp(-dt / self.window)
            self.log_l -= 0.5 * np.add.reduce(np.log(s) + np.minimum(nu * nu / s, CLIP), 1)
            self.n_used += n
        self.kf_t = t

    def _informative(self):
        """Tell whether the velocity's integral over `INFORMATIVE_LAG` is quieter than a fix."""
        if not self.fixes or not self.vels:
            return False
        hv = self.hv or 1.0
        var_v = np.array(_column_means(self.vels, 7))
        var_f = np.array(_column_means(self.fixes, 1))
        lag = INFORMATIVE_LAG
        v_rel = float(np.mean(var_v * hv * (lag - 0.5 * hv) / (2.0 * var_f)))
        return v_rel < 1.0 - math.exp(-lag / self.tau)

    def _evaluate(self):
        """Set the posterior's mean, sigma and white mass from the likelihoods."""
        if not self.n_used:
            return
        lp = self.log_prior + self.log_l
        p = np.exp(lp - lp.max())
        p /= p.sum()
        self.estimate = float(p @ self.grid)
        self.se = math.sqrt(max(float(p @ (self.grid - self.estimate) ** 2), 0.0))
        self.p_white = float(p[self.grid <= WHITE_BOUND].sum())
        # the share to use: the one whose claimed variance matches the posterior's
        # geometric mean of the error variance, (1 + KAPPA s) = exp E[ln(1 + KAPPA B)]
        # (the shares at most WHITE_BOUND taken as white)
        self.use = float(np.expm1(p @ self.log_kappa) / KAPPA)

    def _combine(self):
        """Set the share in use: `_evaluate`'s (the prior's before any fix), bounded, slewed."""
        if not self.informative:
            self.share = 0.0
            return
        if self.informative_first:
            self.share, self.informative_first = self.prior_use, False
        s = self.use if math.isfinite(self.estimate) else self.prior_use
        s = min(max(s, 0.0), self.max_share)
        # at most MAX_STEP per evaluation
        self.share = min(max(s, self.share - MAX_STEP), self.share + MAX_STEP)

    @property
    def found(self):
        """Tell whether the fixes are shown correlated (white shares below `P_FOUND`)."""
        return bool(self.informative and self.n_used and self.p_white < P_FOUND)

    @property
    def shown_white(self):
        """Tell whether the fixes are shown white (white shares above `P_WHITE`)."""
        return bool(self.informative and self.n_used and self.p_white > P_WHITE)

    def values(self):
        """Return the /diagnostics entries of the estimate (fixed keys)."""
        if not self.informative:
            return {'gnss_pos_gm_share': 'not measured (no usable GNSS velocity)'}
        est = ('prior only' if not self.n_used else
               f'{self.estimate:.3f} +- {self.se:.3f}, white with probability '
               f'{self.p_white:.2f}, over {self.n_used} fixes')
        return {'gnss_pos_gm_share': est, 'gnss_pos_gm_share_used': f'{self.share:.3f}'}
