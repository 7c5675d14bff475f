"""The speed-ups compute the same numbers as the code they replace, bit for bit."""

import math

from gnss_ins_fusion.core.aiding.gnss import GnssPosition
from gnss_ins_fusion.core.engine.nominal import Nominal
from gnss_ins_fusion.core.engine.toff_search import cost
from gnss_ins_fusion.core.filter import error_model
from gnss_ins_fusion.core.filter.adaptive import NisWindow
from gnss_ins_fusion.core.filter.ekf import ErrorStateKalman, UpdatePolicy
from gnss_ins_fusion.core.filter.fix_error import CAP_FLOOR, CAP_SLACK, FixErrorStates
from gnss_ins_fusion.core.filter.whiteness import FixCorrelationConfig
from gnss_ins_fusion.core.nav.state import NavState, StateIndex
from gnss_ins_fusion.core.params import defaults
import numpy as np
import pytest


def test_discretize_with_the_diagonal_is_the_full_product():
    """Phi G Qc G^T with G Qc G^T diagonal: the column scaling equals the matrix product."""
    rng = np.random.default_rng(3)
    n = 21
    F = rng.standard_normal((n, n)) * (rng.random((n, n)) < 0.3)
    gqg = np.diag(rng.random(n) * 1e-6)
    gqg[5, 5] = 0.0                     # a random constant (no drive)
    phi_full, qd_full = error_model.discretize(F, gqg, 0.1)
    phi, qd = error_model.discretize(F, gqg, 0.1, gqg_diag=gqg.diagonal())
    assert np.array_equal(phi, phi_full)
    assert np.array_equal(qd, qd_full)


def test_nis_window_count_is_the_ratios_number():
    """`NisWindow.count` gives the number `ratio` counts, stamps repeated and a replay too."""
    win = NisWindow(span=10.0)
    stamps = [0.0, 0.5, 0.5, 1.0, 2.0, 2.0, 2.0, 3.5, 7.0, 11.0, 12.0, 12.0]
    for k, t in enumerate(stamps):
        win.add('gnss_vel', t, 1.0 + 0.1 * k, 3, math.inf)
    for until in (-1.0, 0.0, 0.5, 1.0, 2.0, 2.5, 11.0, 12.0, 12.5, math.inf):
        assert win.count('gnss_vel', until) == win.ratio('gnss_vel', until=until)[1]
    assert win.count('gnss_pos', 5.0) == 0
    win.add('gnss_vel', 4.0, 1.0, 3, math.inf)      # back in time: the window starts again
    assert win.count('gnss_vel', 4.0) == 0
    assert win.count('gnss_vel') == 1 == win.ratio('gnss_vel')[1]


def test_toff_cost_without_a_lever_arm_is_the_full_formula():
    """With l_x = 0 the course term skips rate x 0: J(tau) is that of a negligible arm."""
    rng = np.random.default_rng(5)
    ht = np.arange(0.0, 80.0, 0.02)
    hp = np.cumsum(0.002 * np.sin(0.3 * ht) + 1e-4 * rng.standard_normal(ht.size))
    hu = np.cumsum(0.01 * np.cos(0.2 * ht))
    tk = np.arange(20.0, 60.0, 0.5)
    course = np.stack([tk, np.interp(tk + 0.1, ht, hp) + 0.01 * rng.standard_normal(tk.size),
                       np.full(tk.size, 1e-4), np.zeros(tk.size)], axis=1)
    tiny = course.copy()
    tiny[:, 3] = 1e-300                 # nonzero: the rate term is computed, and is nothing
    speeds = np.zeros((0, 3))
    taus = np.arange(-2.0, 2.01, 0.25)
    hist = (ht, hp, hu)
    assert np.array_equal(cost(taus, course, speeds, hist), cost(taus, tiny, speeds, hist))
    j0, info0 = cost(np.array([0.1]), course, speeds, hist, info=True)
    j1, info1 = cost(np.array([0.1]), tiny, speeds, hist, info=True)
    assert np.array_equal(j0, j1) and info0 == info1
    # and a real arm does change it (the term is there when it counts)
    arm = course.copy()
    arm[:, 3] = 0.5
    assert not np.array_equal(cost(taus, course, speeds, hist), cost(taus, arm, speeds, hist))


@pytest.mark.parametrize('m, n', [(3, 6), (12, 20)])      # float sums, numpy's reductions
@pytest.mark.parametrize('bad', [math.nan, math.inf, -math.inf])
@pytest.mark.parametrize('where', ['z', 'H', 'R'])
def test_ekf_finite_test_by_float_sums_finds_every_non_finite_entry(bad, where, m, n):
    """The sums of Python floats find a NaN or an Inf anywhere, as numpy's reductions do."""
    rng = np.random.default_rng(7)
    args = {'z': rng.standard_normal(m), 'H': rng.standard_normal((m, n)),
            'R': np.diag(rng.random(m) + 0.5)}
    P = np.diag(rng.random(n) + 0.1)
    flat = args[where].reshape(-1)
    flat[rng.integers(flat.size)] = bad
    kf = ErrorStateKalman(P)
    rec, dx = kf.update('x', 0.0, args['z'], args['H'], args['R'], UpdatePolicy(0.0, 'none'))
    assert dx is None and rec.reason == 'non-finite measurement'
    assert np.array_equal(kf.P, P)


def test_ekf_finite_entries_whose_sum_overflows_are_not_non_finite():
    """A sum that overflows (every entry finite) falls back on the elementwise test."""
    kf = ErrorStateKalman(np.eye(2))
    rec, dx = kf.update('x', 0.0, [1.0, 1.0], np.eye(2), np.diag([1e308, 1e308]),
                        UpdatePolicy(0.0, 'none'))
    assert rec.reason != 'non-finite measurement'
    assert dx is not None and np.isfinite(dx).all()
    # the weights of an update without a robust scheme: ones, read-only (one shared array)
    assert np.array_equal(rec.weight, [1.0, 1.0]) and not rec.weight.flags.writeable


def _cap_reference(fe, P, b_est, meas):
    """`FixErrorStates.cap` as written with numpy scalar indexing (the code it replaced)."""
    g = fe.idx.GPOS.start
    share = float(meas.fix_error_share or 0.0)
    dx = None
    for k in range(3):
        c = max(share * meas.cov_ned[k, k], CAP_FLOOR)
        p = P[g + k, g + k]
        if p <= CAP_SLACK * c:
            continue
        r = c * p / (p - c)
        col = P[:, g + k].copy()
        gain = col / (p + r)
        if dx is None:
            dx = np.zeros(P.shape[0])
        dx += gain * (b_est[k] - dx[g + k])
        P = P - np.outer(gain, col)
        P = 0.5 * (P + P.T)
    return P, dx


@pytest.mark.parametrize('share', [0.0, 0.05, 0.3])
def test_fix_error_cap_in_floats_is_the_numpy_indexed_loop(share):
    """The GPOS cap with the diagonals as floats: the same P and dx, bit for bit."""
    idx = StateIndex.build(fix_error=True)
    fe = FixErrorStates(FixCorrelationConfig.from_params(defaults()), idx, 60.0,
                        np.zeros((idx.dim, idx.dim)))
    rng = np.random.default_rng(11)
    a = rng.standard_normal((idx.dim, idx.dim))
    P = a @ a.T + np.eye(idx.dim)
    g = idx.GPOS.start
    P[g:g + 3, g:g + 3] += np.diag([9.0, 0.001, 4.0])  # axes above the cap and one below
    meas = GnssPosition(1.0, 0.8, 0.1, 400.0, np.diag([4.0, 3.0, 9.0]))
    meas.fix_error_share = share
    meas.fix_error_rise = 0.0       # the cap itself (a rising share is `_raise`'s, its test)
    b_est = (0.3, -0.2, 0.5)
    P_ref, dx_ref = _cap_reference(fe, P, b_est, meas)
    P_new, dx_new = fe.cap(P, b_est, meas)
    assert np.array_equal(P_new, P_ref)
    assert (dx_new is None and dx_ref is None) or np.array_equal(dx_new, dx_ref)
    assert dx_ref is not None       # the case where the cap does something is covered


def test_nominal_save_and_load_copy_every_field():
    """`Nominal.save`/`load` take every slot, and copy the arrays (no shared state)."""
    nav = NavState(t=0.0, lat=0.8, lon=0.1, h=400.0, vel_ned=np.array([1.0, 2.0, 3.0]),
                   quat_nb=np.array([1.0, 0.0, 0.0, 0.0]), lever_arm=np.array([0.1, 0.2, 0.3]))
    nom = Nominal(nav)
    nom.dv_free, nom.odo_scale = (0.5, -0.5), 0.01
    saved = nom.save()
    for name in Nominal.__slots__:
        a, b = getattr(saved, name), getattr(nom, name)
        assert np.array_equal(a, b) if isinstance(a, np.ndarray) else a == b, name
    assert saved.lever_arm is not nom.lever_arm and saved.isb is not nom.isb
    nom.lever_arm[0] = 9.0
    assert saved.lever_arm[0] == 0.1
