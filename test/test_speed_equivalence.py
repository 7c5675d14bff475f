"""The speed-ups compute the same numbers as the code they replace, bit for bit."""

import math

from gnss_ins_fusion.core.engine.toff_search import cost
from gnss_ins_fusion.core.filter import error_model
from gnss_ins_fusion.core.filter.adaptive import NisWindow
import numpy as np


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
