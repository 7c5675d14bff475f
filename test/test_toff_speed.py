"""The cheaper time-offset code computes the numbers of the code it replaced, bit for bit."""

import math

from gnss_ins_fusion.core.engine import fix_course, toff_search
from gnss_ins_fusion.core.engine.toff_consider import OffsetConsider
from gnss_ins_fusion.core.engine.toff_search import (
    CAP, MODEL_SIGMA, RATE_SPAN, SCALE_SIGMA, SPEED_CAP, SPEED_MODEL_SIGMA)
import numpy as np
import pytest


def _lsq_reference(y, a, w, prior=None):
    """Return `toff_search._lsq_residual` as it was (per-row normal matrices)."""
    aw = a * w[:, :, None]
    ata = np.einsum('rki,rkj->rij', aw, a) + 1e-9 * np.eye(a.shape[2])
    aty = np.einsum('rki,rk->ri', aw, y)
    if prior is not None:
        col, mean, weight = prior
        ata[:, col, col] += weight
        aty[:, col] += weight * mean
    beta = np.linalg.solve(ata, aty[:, :, None])[:, :, 0]
    penalty = 0.0 if prior is None else prior[2] * (beta[:, prior[0]] - prior[1]) ** 2
    return y - np.einsum('rki,ri->rk', a, beta), beta, penalty


def _cost_reference(taus, c, s, hist, info=False):
    """Return `toff_search.cost` as it was before `toff_search.Cost` (every part per call)."""
    ht, hp, hu = hist
    total = np.zeros(len(taus))
    fisher = 0.0
    for rows, course in ((c, True), (s, False)):
        if not len(rows):
            continue
        tk = rows[:, 0]
        t_imu = tk[None, :] + taus[:, None]
        x = np.broadcast_to(tk - tk.mean(), t_imu.shape)
        ones = np.ones(t_imu.shape)
        series = hp if course else hu

        def rate(t):
            return (np.interp(t + RATE_SPAN, ht, series)
                    - np.interp(t - RATE_SPAN, ht, series)) / (2.0 * RATE_SPAN)
        if course:
            w = 1.0 / (rows[:, 2] + MODEL_SIGMA ** 2)
            d = rows[:, 1][None, :] - np.interp(t_imu, ht, hp)
            if rows[:, 3].any():
                d = d - rate(t_imu) * rows[:, 3]
            mean = np.angle(np.mean(np.exp(1j * d), axis=1))
            y, a, cap = (d - mean[:, None] + np.pi) % (2.0 * np.pi) - np.pi, (ones, x), CAP
        else:
            w = 1.0 / (rows[:, 2] + SPEED_MODEL_SIGMA ** 2)
            y = np.broadcast_to(rows[:, 1], t_imu.shape)
            a, cap = (ones, x, np.interp(t_imu, ht, hu)), SPEED_CAP
        w = np.broadcast_to(w, t_imu.shape)
        res, beta, penalty = _lsq_reference(y, np.stack(a, axis=2), w,
                                            None if course else (2, 1.0, SCALE_SIGMA ** -2))
        res = np.minimum(np.abs(res), cap)
        total += np.sum(w * res * res, axis=1) + penalty
        if info:
            g = rate(t_imu) if course else beta[:, 2:3] * rate(t_imu)
            r, _, _ = _lsq_reference(g, np.stack(a[:2], axis=2), w)
            fisher += float(np.sum(w * r * r))
    return (total, fisher) if info else total


def _drive(seed, n_course, n_speed, lever):
    """Return (hist, course, speeds) of a random drive: turns, speed changes, noise."""
    rng = np.random.default_rng(seed)
    ht = np.arange(0.0, 90.0, 0.02)
    hp = np.cumsum(0.003 * np.sin(0.2 * ht + seed) + 1e-4 * rng.standard_normal(ht.size))
    hp += 3.0                           # near the wrap: the circular mean matters
    # a speed above 1 m/s (a speed is a norm: U's swing about zero read as |U|, its sign -1)
    hu = 5.0 + np.cumsum(0.02 * np.cos(0.3 * ht) + 1e-3 * rng.standard_normal(ht.size))
    tk = np.sort(rng.uniform(10.0, 80.0, n_course))
    course = np.stack([tk, np.interp(tk + 0.2, ht, hp) + 0.01 * rng.standard_normal(n_course),
                       rng.uniform(1e-5, 1e-3, n_course), lever * rng.uniform(0.0, 0.3, n_course)],
                      axis=1)
    ts = np.sort(rng.uniform(10.0, 80.0, n_speed))
    u = np.interp(ts + 0.2, ht, hu) + 0.05 * rng.standard_normal(n_speed)
    speeds = np.stack([ts, u, 0.02 * np.abs(u) + 1e-3, np.full(n_speed, 0.01)], axis=1)
    return (ht, hp, hu), course, speeds


@pytest.mark.parametrize('seed, n_course, n_speed, lever', [
    (0, 120, 0, 0.0), (1, 37, 0, 1.0), (2, 0, 90, 0.0), (3, 64, 55, 1.0), (4, 5, 200, 0.0)])
def test_cost_is_the_per_call_formula(seed, n_course, n_speed, lever):
    """`toff_search.cost` (the fixed parts once) gives J and the information as before."""
    hist, course, speeds = _drive(seed, n_course, n_speed, lever)
    c = course[:, :4]
    s = speeds[:, :3]
    cost = toff_search.Cost(c, s, hist)
    for taus in (np.arange(-2.0, 2.01, 0.25), np.arange(-0.75, 0.76, 0.25),
                 0.13 + np.arange(-6, 7) * 0.05):
        assert np.array_equal(cost(taus), _cost_reference(taus, c, s, hist))
        assert np.array_equal(toff_search.cost(taus, c, s, hist),
                              _cost_reference(taus, c, s, hist))
    j, info = cost(np.array([0.137]), info=True)
    j0, info0 = _cost_reference(np.array([0.137]), c, s, hist, info=True)
    assert np.array_equal(j, j0) and info == info0 and info > 0.0


def test_search_is_unchanged_by_the_shared_parts():
    """The whole search over the samples lists gives the estimate the per-call cost gives."""
    hist, course, speeds = _drive(7, 150, 80, 0.0)
    got = toff_search.search(0.75, hist, [tuple(r) for r in course],
                             [tuple(r) for r in speeds])
    saved = toff_search.Cost
    try:
        class Reference:
            def __init__(self, c, s, h):
                self.args = (c, s, h)

            def __call__(self, taus, info=False):
                return _cost_reference(taus, *self.args, info)
        toff_search.Cost = Reference
        want = toff_search.search(0.75, hist, [tuple(r) for r in course],
                                  [tuple(r) for r in speeds])
    finally:
        toff_search.Cost = saved
    assert got is not None and got == want
    assert abs(got[0] - 0.2) < 0.05          # and it finds the offset the drive carries


class _Filter:
    sigma0 = 0.2


class _Offset:
    mode = 'on'
    velocities = True
    engine = None
    realigned = None
    filter = _Filter    # noqa: A003 (the attribute `TimeOffset` has)

    @staticmethod
    def state():
        return None


class _Meas:
    def __init__(self, kind):
        self.kind = kind


class _Lin:
    def __init__(self, n):
        self.R = np.diag(np.arange(1.0, n + 1.0))


@pytest.mark.parametrize('known', [None, 0.0123])
def test_inflate_and_acceleration_are_the_numpy_formulas(known):
    """The share q u u^T in floats is q * np.outer(u, u); the acceleration the old difference."""
    cons = OffsetConsider(_Offset())
    cons.known_var = known
    rng = np.random.default_rng(11)
    v = None
    for k in range(12):
        v = rng.standard_normal(3) * 7.0
        cons.note_velocity(0.1 * k + 1e-3 * rng.random(), v)
    (t0, *v0), (t1, *v1) = cons.nav_vel[0], cons.nav_vel[-1]
    acc = tuple((b - a) / (t1 - t0) for a, b in zip(v0, v1))
    assert cons.acceleration() == acc

    class Nav:
        vel_ned = v
    for kind, u in (('gnss_pos', v), ('gnss_vel', acc)):
        meas, lin = _Meas(kind), _Lin(3)
        cons.inflate(meas, Nav, lin)
        q = cons.variance()
        if kind == 'gnss_vel' and known is None:
            assert meas.toff_cov is None and np.array_equal(lin.R, _Lin(3).R)
            continue
        uu = np.asarray(u, dtype=float)
        want = q * np.outer(uu, uu)
        assert q > 0.0 and np.array_equal(meas.toff_cov, want)
        assert np.array_equal(lin.R, _Lin(3).R + want)
    assert math.isclose(cons.variance(), 0.04 if known is None else known)


def _directions_reference(taus, ch, hist, speed):
    """Return `fix_course._directions` as it was: one candidate at a time."""
    ht, hp = hist[0], hist[1]
    grid = fix_course._grid(ch)
    out = np.empty((len(taus), len(ch)))
    for i, tau in enumerate(taus):
        psi = np.interp(grid + tau, ht, hp)
        out[i] = np.arctan2((np.sin(psi) * speed).sum(axis=1), (np.cos(psi) * speed).sum(axis=1))
    return out


def test_fix_chords_all_candidates_at_once_are_one_at_a_time():
    """The chords' directions, J, its information and the sandwich sigma are unchanged."""
    hist, _, _ = _drive(9, 0, 0, 0.0)
    rng = np.random.default_rng(9)
    t1 = np.sort(rng.uniform(20.0, 80.0, 60))
    t0 = t1 - rng.uniform(2.5, 5.0, t1.size)
    chi = np.interp(0.5 * (t0 + t1) + 0.1, hist[0], hist[1]) + 0.02 * rng.standard_normal(60)
    ch = np.stack([t0, t1, chi, rng.uniform(1e-5, 1e-3, 60), rng.uniform(3.0, 15.0, 60)],
                  axis=1)
    speed = 0.5 + rng.random((len(ch), fix_course.POINTS))
    taus = np.arange(-1.0, 1.01, 0.1)
    assert np.array_equal(fix_course._directions(taus, ch, hist, speed),
                          _directions_reference(taus, ch, hist, speed))
    saved = fix_course._directions
    try:
        fix_course._directions = _directions_reference
        want = (fix_course._cost(taus, ch, hist, speed),
                fix_course._cost(np.array([0.1]), ch, hist, speed, True),
                fix_course._sandwich(0.1, ch, hist, speed))
    finally:
        fix_course._directions = saved
    assert np.array_equal(fix_course._cost(taus, ch, hist, speed), want[0])
    j, info = fix_course._cost(np.array([0.1]), ch, hist, speed, True)
    assert np.array_equal(j, want[1][0]) and info == want[1][1] and info > 0.0
    assert fix_course._sandwich(0.1, ch, hist, speed) == want[2]


def test_wrap_angle_is_the_floor_remainder():
    """(a + pi) % 2 pi - pi by fmod: the same bits at multiples of pi, signed zeros, NaN."""
    rng = np.random.default_rng(13)
    a = np.concatenate([rng.uniform(-20.0, 20.0, 100000), np.arange(-7, 8) * np.pi,
                        [0.0, -0.0, 1e-300, -1e-300, np.nan, 2.0 * np.pi - 1e-16]])
    want = (a + np.pi) % (2.0 * np.pi) - np.pi
    assert np.array_equal(toff_search.wrap_angle(a), want, equal_nan=True)
    assert np.array_equal(fix_course.wrap_angle(a), want, equal_nan=True)
