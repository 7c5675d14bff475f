"""
The correlated share of the GNSS fix errors, measured against the GNSS velocity alone.

Why not the filter's innovations: in a consistent filter they are white [Mehra 1970], but a
real IMU's own error model is never exact (vibration, mounting, scale factors), and its
unmodelled error is as slow as a fix's multipath: the innovations' autocorrelation (or the
fixes against the INS's open-loop track) cannot tell the two apart.  The GNSS velocity
(Doppler) does not see the slow position error, and it needs no IMU: the fixes' track
against the velocity's own integral is the fix error plus the velocity's integration noise,
whatever the INS does.

Open-loop track (ECEF, per segment of velocities without a gap): the trapezoid integral of
the antenna velocity with the cubic-Hermite end correction h^2 / 12 (a_0 - a_1) per interval
(accelerations from the velocities), at the fix times; the residual u_k = r_fix,k - I(t_k).
For a fix error e_white + b (b first-order Gauss-Markov, rho(L) = exp(-L / tau)), the
normalised semivariogram of u at lag L, per NED axis at the earlier fix,
    x(L) = (d^2 - V(L)) / (R_i + R_j),   d = u_j - u_i,   E x(L) = A + B (1 - rho(L))
with V(L) = sigma_v^2 h (L - h / 2) the trapezoid sum's variance (h the velocity interval),
A the white and B the Gauss-Markov share of the reported variance R (covariance matching
[Mehra 1972]; B is what the GPOS states carry, whether R is the marginal or the white one).
One short lag (one fix interval) and `LONG_LAGS` give, by least squares through the origin,
    B = sum_m g_m (x(L_m) - x(h_f)) / sum_m g_m^2,   g_m = rho(h_f) - rho(L_m).
Each x is a mean over the pairs of a block, each square clipped at `CLIP` (4 sigma), so that
a glitch that the gate let in moves little.  The estimate is the pair-weighted mean of the
estimates of `BLOCK`-second blocks, its standard error from their scatter (x `SE_INFLATE`)
and the slow error's own sampling, B sqrt(2 / nu) with nu = 3 T / tau independent samples of
it over the span T (the blocks share it); at least `MIN_BLOCKS` blocks.

The share in use (`share`): the prior ``fixcorr.state_share`` (sigma ``fixcorr.prior_sigma``)
combined with the estimate by their inverse variances; once the estimate's sigma is below
a third of the prior (the data tell the prior from 0) the estimate alone, 0 unless it is
`SIGNIFICANT` sigmas above 0 (a share of a few hundredths still costs a 5 Hz white fix's
filter most of its averaging); within [0, ``fixcorr.max_share``], changed by at most
`MAX_STEP` per evaluation:
white high-rate fixes bring it to 0 within a minute or two (the blocks' estimates agree to a
few hundredths), 1 Hz fixes with a slow error keep it.  Where the velocity cannot tell (none,
as on a robot with fixes alone, or so noisy that its integral over the longest lag is
noisier than the fixes: a velocity from fix differences) the share is 0: the fixes are taken
as reported, white.  The estimator is the receiver's, not the filter's: it is kept over
resets.

Cost: two deque appends per GNSS epoch; every ``fixcorr.interval`` a few vectorised passes
over the window; nothing per IMU sample.
"""

import collections
import math

from gnss_ins_fusion.core.nav import earth
import numpy as np

LONG_LAGS = (10.0, 20.0, 30.0, 45.0, 60.0)   # [s] lags of the window means
MEAN_WINDOW = 5.0                             # [s] the fixes averaged
BLOCK = 5.0                                   # [s] blocks for the standard error
MIN_BLOCKS = 4
SE_INFLATE = 1.5
CLIP = 16.0                                   # [-] largest normalised square (4 sigma)
MIN_T = 3.0                                   # standard errors for `found`
WHITE_BOUND = 0.05                            # a share ruled out below this: white
SIGNIFICANT = 2.0                             # standard errors a measured share needs
EVERY = 5.0                                   # [s] evaluated at least this often
MAX_STEP = 0.2                                # largest change of the share per evaluation


def _mat_ne_all(lat, lon):
    """Return (n, 3, 3) rotations ECEF -> NED (C_e^n) at each (lat, lon) [Groves eq. 2.150]."""
    sl, cl, so, co = np.sin(lat), np.cos(lat), np.sin(lon), np.cos(lon)
    z = np.zeros_like(lat)
    return np.stack([np.stack([-sl * co, -sl * so, cl], -1),
                     np.stack([-so, co, z], -1),
                     np.stack([-cl * co, -cl * so, -sl], -1)], -2)


def _segments(t, max_gap):
    """Return segment numbers of the sorted times ``t``: a new one after a gap > max_gap."""
    return np.concatenate([[0], np.cumsum(np.diff(t) > max_gap)])


def velocity_track(tv, v, t_at):
    """
    Return (I (n, 3), ok (n,) bool, segment (n,)): the velocity's integral at ``t_at``.

    ``tv`` (m,) sorted, ``v`` (m, 3) ECEF; the trapezoid with the Hermite correction (module
    docstring), per segment; ``ok`` False outside the velocity's segments.
    """
    n = t_at.size
    if tv.size < 2:
        return np.zeros((n, 3)), np.zeros(n, dtype=bool), np.zeros(n, dtype=int)
    h = np.diff(tv)
    seg = _segments(tv, max(2.5 * float(np.median(h)), 1e-6))
    acc = np.zeros_like(v)
    for s in np.unique(seg):
        m = seg == s
        if m.sum() >= 3:
            acc[m] = np.gradient(v[m], tv[m], axis=0)
    same = seg[1:] == seg[:-1]
    step = (0.5 * h[:, None] * (v[1:] + v[:-1])
            + h[:, None] ** 2 / 12.0 * (acc[:-1] - acc[1:])) * same[:, None]
    cum = np.vstack([np.zeros(3), np.cumsum(step, axis=0)])
    j = np.clip(np.searchsorted(tv, t_at), 1, tv.size - 1)
    lo = j - 1
    ok = (tv[lo] <= t_at) & (t_at <= tv[j]) & (seg[lo] == seg[j])
    w = np.where(ok, (t_at - tv[lo]) / np.maximum(tv[j] - tv[lo], 1e-9), 0.0)
    track = cum[lo] + w[:, None] * (cum[j] - cum[lo])
    return track, ok, seg[j]


class FixShare:
    """The Gauss-Markov share of the fix errors from fixes and velocities (module docstring)."""

    __slots__ = ('tau', 'window', 'interval', 'prior', 'prior_sigma', 'max_share', 'fixes',
                 'vels', 't_eval', 'estimate', 'se', 'white', 'share', 'informative',
                 'n_blocks', 'lat_lon', 'informative_first')

    def __init__(self, tau, window, interval, prior, prior_sigma, max_share):
        self.tau, self.window, self.interval = float(tau), float(window), float(interval)
        self.prior, self.prior_sigma = float(prior), float(prior_sigma)
        self.max_share = float(max_share)
        self.fixes = collections.deque()   # (t, x, y, z ECEF, lat, lon, var N, E, D)
        self.vels = collections.deque()    # (t, vx, vy, vz ECEF, var N, E, D)
        self.t_eval = -math.inf
        self.estimate, self.se, self.white = math.nan, math.inf, math.nan
        self.n_blocks = 0
        self.informative = None            # None: no velocity seen yet
        self.share = 0.0
        self.informative_first = True      # the prior at once when the velocity can tell
        self.lat_lon = None                # the latest fix's (lat, lon) [rad]

    @staticmethod
    def from_config(cfg):
        """Build from a `whiteness.FixCorrelationConfig`."""
        return FixShare(cfg.time_constant, cfg.window, cfg.interval, cfg.state_share,
                        cfg.prior_sigma, cfg.max_share)

    def add(self, meas):
        """Take a GNSS fix or velocity (kinds gnss_pos, gnss_vel) that the filter accepted."""
        t = float(meas.time)
        if meas.kind == 'gnss_pos':
            if self.fixes and t <= self.fixes[-1][0]:
                return
            r = earth.lla_to_ecef_scalar(meas.lat, meas.lon, meas.h)
            c = meas.cov_ned
            self.fixes.append((t, r[0], r[1], r[2], meas.lat, meas.lon,
                               float(c[0, 0]), float(c[1, 1]), float(c[2, 2])))
            self.lat_lon = (meas.lat, meas.lon)
        elif meas.kind == 'gnss_vel' and self.lat_lon is not None:
            if self.vels and t <= self.vels[-1][0]:
                return
            v = earth.mat_en(*self.lat_lon) @ meas.vel_ned
            c = meas.cov_ned
            self.vels.append((t, float(v[0]), float(v[1]), float(v[2]),
                              float(c[0, 0]), float(c[1, 1]), float(c[2, 2])))
            if self.informative is None:
                self.informative = self._informative()
                self._combine()
        else:
            return
        for buf in (self.fixes, self.vels):
            while buf and buf[0][0] <= t - self.window:
                buf.popleft()
        if (t - self.t_eval >= min(self.interval, EVERY) and len(self.fixes) > 10
                and len(self.vels) > 10):
            self.t_eval = t
            self.informative = self._informative()
            self._evaluate()
            self._combine()

    def _intervals(self):
        """Return the median fix and velocity intervals [s] (1 s until there are two)."""
        hf = (float(np.median(np.diff([f[0] for f in self.fixes])))
              if len(self.fixes) > 1 else 1.0)
        hv = (float(np.median(np.diff([v[0] for v in self.vels])))
              if len(self.vels) > 1 else 1.0)
        return hf, hv

    def _informative(self):
        """Tell whether the velocity's integral over the longest lag is quieter than a fix."""
        if not self.fixes or not self.vels:
            return False
        _, hv = self._intervals()
        var_v = np.mean([v[4:7] for v in self.vels], axis=0)
        var_f = np.mean([f[6:9] for f in self.fixes], axis=0)
        lag = LONG_LAGS[-1]
        v_rel = float(np.mean(var_v * hv * (lag - 0.5 * hv) / (2.0 * var_f)))
        return v_rel < 1.0 - math.exp(-lag / self.tau)

    def _evaluate(self):
        """Estimate B over the window by blocks, its sigma from their scatter (module doc)."""
        f, v = np.array(self.fixes), np.array(self.vels)
        hf, hv = self._intervals()
        track, ok, seg = velocity_track(v[:, 0], v[:, 1:4], f[:, 0])
        if ok.sum() < 10:
            return
        # the residual in NED at the latest fix (the turn over the window is below 1e-3)
        c_ne = _mat_ne_all(f[-1:, 4], f[-1:, 5])[0]
        t, seg, var = f[ok, 0], seg[ok], f[ok, 6:9]
        z = ((f[ok, 1:4] - track[ok]) @ c_ne.T) / np.sqrt(var)
        var_v = np.mean(v[:, 4:7], axis=0) / np.mean(var, axis=0)   # per unit fix variance
        # the white share from consecutive fixes: x = A + B h / tau + V(h) / 2
        near = (np.diff(t) <= 1.5 * hf) & (seg[1:] == seg[:-1])
        if near.sum() < 10:
            return
        dz = np.minimum(np.diff(z, axis=0)[near] ** 2, CLIP)
        white = float(np.mean(0.5 * dz - 0.5 * var_v * hv * (np.diff(t)[near, None] - 0.5 * hv)))
        # window means: the white part averaged down, the slow part kept
        nb = np.floor((t - t[0]) / MEAN_WINDOW).astype(int) + 1000000 * seg
        keys, first, count = np.unique(nb, return_index=True, return_counts=True)
        full = count >= 0.6 * MEAN_WINDOW / hf
        sums = np.zeros((keys.size, 3))
        np.add.at(sums, np.searchsorted(keys, nb), z)
        means = sums / count[:, None]
        t_b = np.array([t[i:i + c].mean() for i, c in zip(first, count)])
        b_blk = np.floor((t_b - t[0]) / BLOCK).astype(int)
        rows = {}
        for lag in LONG_LAGS:
            g = (1.0 - MEAN_WINDOW / (3.0 * self.tau)) - math.exp(-lag / self.tau)
            step = int(round(lag / MEAN_WINDOW))
            j = np.searchsorted(keys, keys + step)
            j = np.minimum(j, keys.size - 1)
            good = full & full[j] & (keys[j] == keys + step)
            for i in np.flatnonzero(good):
                d2 = np.minimum((means[j[i]] - means[i]) ** 2, CLIP)
                noise = white * (1.0 / count[i] + 1.0 / count[j[i]])
                x = 0.5 * d2 - 0.5 * noise - 0.5 * var_v * hv * (lag - MEAN_WINDOW / 3.0)
                acc = rows.setdefault(b_blk[i], [0.0, 0.0])
                acc[0] += float(np.sum(g * x))
                acc[1] += 3.0 * g * g
        est, wts = [], []
        for num, den in rows.values():
            if den > 0.0:
                est.append(num / den)
                wts.append(den)
        self.white = white
        self.n_blocks = len(est)
        if not est:
            return
        est, wts = np.asarray(est), np.asarray(wts)
        self.estimate = float(np.sum(wts * est) / np.sum(wts))
        if est.size >= MIN_BLOCKS:
            # the weighted mean's standard error from the blocks' scatter
            var_e = float(np.sum(wts ** 2 * (est - self.estimate) ** 2)) / np.sum(wts) ** 2
            # plus the slow error's own sampling: about 3 span / tau independent samples
            nu = 3.0 * max(t[-1] - t[0], self.tau) / self.tau
            self.se = math.sqrt(SE_INFLATE ** 2 * var_e * est.size / (est.size - 1)
                                + 2.0 * max(self.estimate, 0.0) ** 2 / nu)
        else:
            self.se = math.inf

    def _combine(self):
        """Set the share in use: prior and estimate by their inverse variances (module doc)."""
        if not self.informative:
            self.share = 0.0
            return
        if self.informative_first:
            self.share, self.informative_first = self.prior, False
        w0 = 1.0 / self.prior_sigma ** 2
        if not (math.isfinite(self.se) and math.isfinite(self.estimate)):
            s = self.prior
        elif self.se < self.prior / MIN_T:
            # the data tell the prior from 0: theirs, 0 unless significant (SIGNIFICANT se)
            s = self.estimate if self.estimate > SIGNIFICANT * self.se else 0.0
        else:
            w = 1.0 / self.se ** 2
            s = (w0 * self.prior + w * self.estimate) / (w0 + w)
        s = min(max(s, 0.0), self.max_share)
        # slowly adapted: at most MAX_STEP per evaluation
        self.share = min(max(s, self.share - MAX_STEP), self.share + MAX_STEP)

    @property
    def found(self):
        """Tell whether the fixes are shown correlated (the estimate MIN_T se above 0)."""
        return bool(self.informative and math.isfinite(self.se)
                    and self.estimate > MIN_T * self.se)

    @property
    def shown_white(self):
        """Tell whether the estimate rules a share out (SIGNIFICANT se above it below 0.05)."""
        return bool(self.informative and math.isfinite(self.se)
                    and self.estimate + SIGNIFICANT * self.se < WHITE_BOUND)

    def values(self):
        """Return the /diagnostics entries of the estimate (fixed keys)."""
        if not self.informative:
            return {'gnss_pos_gm_share': 'not measured (no usable GNSS velocity)'}
        est = ('prior only' if not math.isfinite(self.se) else
               f'{self.estimate:.3f} +- {self.se:.3f} over {self.n_blocks} blocks')
        return {'gnss_pos_gm_share': est, 'gnss_pos_gm_share_used': f'{self.share:.3f}'}
