"""
The search of the IMU-GNSS time offset over its candidates (`time_offset.TimeOffset.solve`).

Online estimate (windowed course-yaw and speed-acceleration correlation)
    The GNSS course chi(t) = atan2(v_E, v_N) of a moving vehicle follows its heading, and its
    speed u(t) follows the integral U of the forward specific force, so
        chi(t_k) = psi(t_k + tau) + c + b (t_k - t_mean) + e_k
        u(t_k)   = s U(t_k + tau) + c' + b' (t_k - t_mean) + e'_k
    with psi the heading integrated from the IMU's rate about the down direction (from the
    navigation attitude, or before navigation from the low-passed specific force: no
    solution is needed), c the unknown heading and mounting yaw, b the gyro bias about the
    vertical, s (about 1: the cosine of a mounting angle) and b' (an accelerometer bias, a
    mounting pitch's share of gravity) free, and tau the offset left after the one in force.
    The course needs a speed (samples at most every `time_offset.MIN_COURSE_INTERVAL`, over
    ``gnss.time_offset_window``); the speed needs none (`time_offset.SPEED_WINDOW`, short: U
    drifts on hills; below `SLOW` sigma the velocity along the nearest faster sample's
    direction, not the biased norm): a drive-off from rest gives the offset seconds after it.
    For each candidate tau on a grid over +-``half`` (coarse, then fine around its minimum) the
    free terms are removed by weighted least squares and the (capped: reversing, slip) residual
    cost J(tau) is evaluated on the samples every candidate finds in the IMU history (the
    newest wait until the IMU is ``half`` past them: `time_offset` searches
    +-`time_offset.SHORT_SEARCH` first, at once, and +-``gnss.time_offset_search`` for offsets
    of seconds); the minimum is refined by a parabola, the fine grid on the samples its own
    candidates find (the newest wait only |tau| + the grid + `RATE_SPAN`).  In the speed's fit
    the scale s is +-1 +- `SCALE_SIGMA` (a prior; the sign of the free fit at tau = 0).  Its
    sigma is the Gauss-Newton one,
    sigma_tau^2 = s^2 / sum w_k r_k^2, with s^2 = J_min / (N - 6) and r_k the IMU yaw rate
    (course) and s times the forward acceleration (speed) at t_k + tau with the free terms
    removed, both as differences over +-`RATE_SPAN` (vibration is no information; the
    information comes from turns and speed changes: a steady straight drive gives a large
    sigma).
    ``quality`` is the smallest coarse J(tau) at least min(1 s, half / 2) away from the
    minimum divided by J_min (1: no distinct peak, or a minimum at the edge).
"""

import math

import numpy as np

MODEL_SIGMA = math.radians(1.0)    # course-to-heading model error (slip, vibration)
CAP = math.radians(20.0)           # residuals capped here in J (reversing, skids)
SPEED_MODEL_SIGMA = 0.05   # [m/s] speed-to-integrated-force model error (vibration, slope)
SPEED_CAP = 1.0            # [m/s] speed residuals capped here (skids, hills)
SLOW = 4.0                 # speeds below this many sigma: the velocity along the track
EDGE = 0.5                 # [s] more margin for the fine grid around the coarse minimum
RATE_SPAN = 0.25           # [s] rates in the sigma as differences over +-this
COARSE_STEP = 0.25         # [s] the grid over +-search
GRID_STEP = 0.05           # [s] the fine grid around the coarse minimum
MIN_SAMPLES = 20
FINE_STEPS = 6             # the fine grid: +-this many GRID_STEPs
# the speed's scale s: 1 +- this (the cosine of a mounting pitch up to some 14 deg, the
# accelerometer's scale factor).  Free, it traded against tau while a drive-off's constant
# acceleration was all there was (car_time_offset, 8 seeds, 3 s after the drive-off: +0.048
# s bias, 0.054 s RMS; with the prior +0.018, 0.031)
SCALE_SIGMA = 0.03


def _lsq_residual(y, a, w, prior=None):
    """
    Weighted least squares per row: y - a beta, beta = argmin sum w (y - a beta)^2.

    y, w (R, N); a (R, N, P).  Rows with too little weight get a small ridge.  ``prior``
    (column, mean, weight): that coefficient also pays weight (beta - mean)^2 (returned as
    the third value, per row; 0 without).
    """
    aw = a * w[:, :, None]
    ata = np.einsum('rki,rkj->rij', aw, a) + _RIDGE[a.shape[2]]
    aty = np.einsum('rki,rk->ri', aw, y)
    if prior is not None:
        col, mean, weight = prior
        ata[:, col, col] += weight
        aty[:, col] += weight * mean
    beta = np.linalg.solve(ata, aty[:, :, None])[:, :, 0]
    penalty = 0.0 if prior is None else prior[2] * (beta[:, prior[0]] - prior[1]) ** 2
    return y - np.einsum('rki,ri->rk', a, beta), beta, penalty


def grid_minimum(cost_of, half, n_fine, coarse_step=COARSE_STEP, grid_step=GRID_STEP):
    """
    Return (tau, J_min, information, quality) of a cost over offsets in +-``half`` [s].

    ``cost_of(taus, info=False)``: J per candidate (with ``info``, also the Gauss-Newton
    information at the single one).  A coarse grid, a fine one of +-``n_fine`` steps around
    its minimum, then a parabola; the quality is the least coarse J at least min(1, half / 2)
    away over J_min, 1 when the minimum may lie beyond the grid.  Shared by the course and
    speed search (`search`) and the chords of fixes (`fix_course`).
    """
    coarse = np.arange(-half, half + 0.5 * coarse_step, coarse_step)
    cost_coarse = cost_of(coarse)
    t0 = coarse[int(np.argmin(cost_coarse))]
    tau, j_min, info = fine_minimum(cost_of, t0, n_fine, grid_step)
    far = np.abs(coarse - tau) >= min(1.0, 0.5 * half)
    quality = float(cost_coarse[far].min() / max(j_min, 1e-12)) if far.any() else 1.0
    if abs(tau) > half - coarse_step:
        quality = 1.0       # the minimum may lie beyond the search
    return tau, j_min, info, quality


def fine_minimum(cost_of, t0, n_fine, grid_step=GRID_STEP):
    """
    Return (tau, J_min, information) on a grid of +-``n_fine`` steps around ``t0``.

    The grid's minimum refined by a parabola through it and its neighbours (`grid_minimum`).
    """
    taus = t0 + np.arange(-n_fine, n_fine + 1) * grid_step
    cost_fine = cost_of(taus)
    j = int(np.argmin(cost_fine))
    tau = float(taus[j])
    if 0 < j < len(taus) - 1:
        c0, c1, c2 = cost_fine[j - 1], cost_fine[j], cost_fine[j + 1]
        den = c0 - 2.0 * c1 + c2
        if den > 0.0:
            tau += 0.5 * grid_step * (c0 - c2) / den
    j_min, info = cost_of(np.array([tau]), info=True)
    return tau, float(j_min[0]), info


def search(half, hist, course, speeds, edge=EDGE):
    """
    Search +-``half`` [s]: (tau, sigma, quality, samples), or None (too few samples).

    ``hist``: the IMU history (t, psi, U); ``course``, ``speeds``: `TimeOffset`'s samples.

    The samples are those every candidate finds in the IMU history (the newest wait
    until the IMU is ``half`` past them); a minimum at the edge has quality 1.
    """
    ht = hist[0]
    course, speeds = sample_rows(course), sample_rows(speeds)   # once, not per `samples`
    c, s = samples(course, speeds, ht[0] + half + edge, ht[-1] - half - edge)
    n = len(c) + len(s)
    if n < MIN_SAMPLES:
        return None
    tau, j_min, info, quality = grid_minimum(Cost(c, s, hist), half, FINE_STEPS)
    # the fine grid again on the samples its candidates find in the history: the newest
    # wait only |tau| + the grid + RATE_SPAN, not half + EDGE (a drive-off's first seconds)
    reach = abs(tau) + FINE_STEPS * GRID_STEP + RATE_SPAN
    if reach < half + edge:
        c2, s2 = samples(course, speeds, ht[0] + reach, ht[-1] - reach)
        if len(c2) + len(s2) > n:
            c, s, n = c2, s2, len(c2) + len(s2)
            tau, j_min, info = fine_minimum(Cost(c, s, hist), tau, FINE_STEPS)
    s2 = j_min / max(n - 6, 1)
    sigma = math.sqrt(s2 / info) if info > 0.0 else math.inf
    return float(tau), sigma, quality, n


def sample_rows(rows):
    """Return `TimeOffset`'s course or speed samples (tuples of 4) as an (N, 4) float array."""
    return np.array(rows, dtype=float).reshape(-1, 4)


def samples(course, speeds, lo, hi):
    """
    Return the course (N, 4) and speed (M, 3: t, u, var) samples stamped in [lo, hi].

    The speed is |v| where it exceeds `SLOW` sigma, else the velocity along the nearest
    such sample's direction: the norm of a velocity at rest is biased (0.125 m/s for a
    0.1 m/s noise), which read as the GNSS leading a drive-off by 0.14 s.
    """
    c = np.asarray(course, dtype=float).reshape(-1, 4)
    c = c[(c[:, 0] >= lo) & (c[:, 0] <= hi)]
    c = c if len(c) >= 5 else c[:0]
    s = np.zeros((0, 3))
    a = np.asarray(speeds, dtype=float).reshape(-1, 4)
    if len(a) < 5:
        return c, s                 # (settled: no speeds)
    a = a[(a[:, 0] >= lo) & (a[:, 0] <= hi)]
    u = np.hypot(a[:, 1], a[:, 2])
    is_fast = u > SLOW * np.sqrt(a[:, 3])
    fast = np.flatnonzero(is_fast)
    if len(a) >= 5 and len(fast):
        j = np.clip(np.searchsorted(a[fast, 0], a[:, 0]), 1, len(fast)) - 1
        later = np.minimum(j + 1, len(fast) - 1)
        j = np.where(np.abs(a[fast[later], 0] - a[:, 0]) < np.abs(a[fast[j], 0] - a[:, 0]),
                     later, j)
        ref = fast[j]
        along = (a[:, 1] * a[ref, 1] + a[:, 2] * a[ref, 2]) / u[ref]
        s = np.stack([a[:, 0], np.where(is_fast, u, along), a[:, 3]], axis=1)
        if np.ptp(s[:, 1]) < 3.0 * SPEED_MODEL_SIGMA:
            s = s[:0]       # a steady speed: no information, and a free scale
    return c, s


def cost(taus, c, s, hist, info=False):
    """
    Return J(tau) for each candidate: the capped weighted residuals after the fits.

    With ``info``, also the Gauss-Newton information sum w r^2 at the single candidate
    (the rates as differences over +-`RATE_SPAN`: vibration is no information).
    """
    return Cost(c, s, hist)(taus, info)


class Cost:
    """
    J(tau) on fixed samples (`cost`), what no candidate changes computed once.

    The weights, the times from their mean, the course fit's normal matrix (its regressors
    1 and t_k - t_mean do not move with tau) and the speed fit's fixed columns: a search
    evaluates the coarse grid, the fine one and the single candidate on the same samples.
    Bit for bit `cost` as it was: the course fit's einsum and solve broadcast the one normal
    matrix over the candidates, each row's sums over its samples in the same order
    (`test_toff_speed` against a copy of the per-call code; 1.10 -> 0.72 ms a search on the
    throughput drive's 82, replayed, `bench/speed_equivalence.py`: every case identical).
    """

    __slots__ = ('hist', 'terms')

    def __init__(self, c, s, hist):
        self.hist = hist
        self.terms = []
        for rows, course in ((c, True), (s, False)):
            if not len(rows):
                continue
            tk = rows[:, 0]
            x = tk - tk.mean()
            fixed = np.stack((np.ones(len(tk)), x), axis=1)[None]       # (1, N, 2)
            if course:
                w = 1.0 / (rows[:, 2] + MODEL_SIGMA ** 2)
                lever = rows[:, 3] if rows[:, 3].any() else None
                y = rows[:, 1][None, :]
            else:
                w = 1.0 / (rows[:, 2] + SPEED_MODEL_SIGMA ** 2)
                y = rows[:, 1]
                # (in the lever arm's slot) the prior's mean, +-1: the sign of the free fit
                # at tau = 0 (an IMU mounted backwards reads -1 until its mounting is found)
                a0 = np.stack((np.ones(len(tk)), x, np.interp(tk, hist[0], hist[2])),
                              axis=1)[None]
                lever = -1.0 if _lsq_residual(y[None], a0, w[None])[1][0, 2] < 0.0 else 1.0
            # the normal matrix of the regressors 1 and x (`_lsq_residual`, for one row)
            aw = fixed * w[None, :, None]
            ata = np.einsum('rki,rkj->rij', aw, fixed) + _RIDGE[2]
            fixed, aw = fixed[0], aw[0]
            self.terms.append((course, tk, x, w, y, lever, fixed, aw, ata, np.intp(len(tk))))

    def __call__(self, taus, info=False):
        """Return J per candidate ``taus`` (and the information at a single one, `cost`)."""
        ht, hp, hu = self.hist
        total = np.zeros(len(taus))
        fisher = 0.0
        for course, tk, x, w, y, lever, fixed, aw, ata, count in self.terms:
            t_imu = tk[None, :] + taus[:, None]
            shape = t_imu.shape
            series = hp if course else hu
            if course:
                # the IMU heading moved to the antenna's course by w_z l_x / u (no lever
                # arm: no term, and not the two interpolations of a rate times zero)
                d = y - np.interp(t_imu, ht, hp)
                if lever is not None:
                    d = d - _rate(t_imu, ht, series) * lever
                # remove a circular mean first so that the wrap does not split the residuals
                z = np.add.reduce(np.exp(1j * d), 1) / count
                mean = np.arctan2(z.imag, z.real)      # np.angle
                res = wrap_angle(d - mean[:, None])
                res, beta = _fixed_residual(res, fixed, aw, ata)
                penalty, cap = 0.0, CAP
            else:
                wb = np.broadcast_to(w, shape)
                a = np.stack((np.broadcast_to(fixed[:, 0], shape),
                              np.broadcast_to(x, shape), np.interp(t_imu, ht, hu)), axis=2)
                res, beta, penalty = _lsq_residual(np.broadcast_to(y, shape), a, wb,
                                                   (2, lever, SCALE_SIGMA ** -2))
                cap = SPEED_CAP
            res = np.minimum(np.abs(res), cap)
            total += np.add.reduce(w * res * res, 1) + penalty
            if info:
                # d(model)/dtau: the yaw rate, or s times the forward acceleration
                g = _rate(t_imu, ht, series)
                if not course:
                    g = beta[:, 2:3] * g
                r, _ = _fixed_residual(g, fixed, aw, ata)
                fisher += float(np.sum(w * r * r))
        return (total, fisher) if info else total


_RIDGE = {p: 1e-9 * np.eye(p) for p in (2, 3)}


def wrap_angle(angle):
    """
    Return (angle + pi) % (2 pi) - pi, bit for bit, at a fifth of numpy's floor remainder.

    np.remainder is fmod plus the divisor where the signs differ (numpy's npy_divmod; its
    zero's sign is gone once pi is subtracted).
    """
    m = np.fmod(angle + np.pi, 2.0 * np.pi)
    return np.where(m < 0.0, m + 2.0 * np.pi, m) - np.pi


def _rate(t, ht, series):
    """Return the series' rate at ``t`` as a difference over +-`RATE_SPAN`."""
    return (np.interp(t + RATE_SPAN, ht, series)
            - np.interp(t - RATE_SPAN, ht, series)) / (2.0 * RATE_SPAN)


def _fixed_residual(y, fixed, aw, ata):
    """
    Return (residual, beta) of `_lsq_residual` with regressors the same for every row.

    ``fixed`` (N, P), ``aw`` it times the weights, ``ata`` (1, P, P) its normal matrix
    (ridge in).
    """
    aty = np.einsum('ki,rk->ri', aw, y)
    beta = np.linalg.solve(ata, aty[:, :, None])[:, :, 0]
    return y - np.einsum('ki,ri->rk', fixed, beta), beta
