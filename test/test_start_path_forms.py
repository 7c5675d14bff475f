"""The cheaper forms of the start-up path compute what the dense textbook forms do."""

import collections

from gnss_ins_fusion.core.init.heading_free import HeadingFree
from gnss_ins_fusion.core.init.level_frame import LevelFrame
from gnss_ins_fusion.core.nav import earth
import numpy as np


def _dense_step(x, P, q, dt, H, y, R):
    """Return the textbook predict (dense Phi, Q) and Joseph update with a dense H."""
    phi = np.eye(6)
    phi[0:3, 3:6] = np.eye(3) * dt
    Q = np.zeros((6, 6))
    Q[0:3, 0:3] = np.diag(q * dt ** 3 / 3.0)
    Q[0:3, 3:6] = Q[3:6, 0:3] = np.diag(q * dt ** 2 / 2.0)
    Q[3:6, 3:6] = np.diag(q * dt)
    x, P = phi @ x, phi @ P @ phi.T + Q
    S = H @ P @ H.T + R
    K = P @ H.T @ np.linalg.inv(S)
    ikh = np.eye(6) - K @ H
    return x + K @ (y - H @ x), ikh @ P @ ikh.T + K @ R @ K.T


def test_heading_free_update_matches_the_dense_kalman_step():
    rng = np.random.default_rng(3)
    a = rng.standard_normal((6, 6))
    P0 = a @ a.T + np.eye(6)
    x0 = rng.standard_normal(6)
    free = HeadingFree(0.0, x0, P0, (0.8, 0.2, 10.0))
    x, P = x0.copy(), P0.copy()
    t = 0.0
    for k in range(20):
        dt = 0.1 + 0.05 * (k % 3)
        t += dt
        s = 3 * (k % 2)                       # position, then velocity
        H = np.zeros((3, 6))
        H[:, s:s + 3] = np.eye(3)
        y = H @ x + 0.1 * rng.standard_normal(3)
        R = np.diag(rng.uniform(0.05, 0.5, 3))
        assert free._update(t, s, y, R)
        x, P = _dense_step(x, P, free.q, dt, H, y, R)
        np.testing.assert_allclose(free.x, x, rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(free.P, P, rtol=1e-10, atol=1e-12)
    # a prediction without an update is the dense one as well, and leaves the filter as it is
    x_before, P_before = free.x.copy(), free.P.copy()
    xp, Pp = free.predicted(t + 0.7)
    xd, Pd = _dense_step(x, P, free.q, 0.7, np.zeros((3, 6)), np.zeros(3), np.eye(3))
    np.testing.assert_allclose(xp, xd, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(Pp, Pd, rtol=1e-12, atol=1e-12)
    np.testing.assert_array_equal(free.x, x_before)
    np.testing.assert_array_equal(free.P, P_before)


def test_heading_free_gate_rejects_a_jump_and_keeps_the_state():
    free = HeadingFree(0.0, np.zeros(6), np.eye(6), (0.8, 0.2, 10.0))
    x, P = free.x.copy(), free.P.copy()
    assert not free._update(0.1, 0, np.array([50.0, 0.0, 0.0]), np.eye(3))
    np.testing.assert_array_equal(free.x, x)
    np.testing.assert_array_equal(free.P, P)


def test_heading_free_ned_is_lla_to_ned_at_its_datum():
    datum = (0.8, 0.2, 100.0)
    free = HeadingFree(0.0, np.zeros(6), np.eye(6), datum)
    fix = collections.namedtuple('Fix', 'lat lon h')(0.80002, 0.19997, 97.5)
    np.testing.assert_allclose(free.ned(fix), earth.lla_to_ned(fix.lat, fix.lon, fix.h, *datum),
                               rtol=0.0, atol=1e-8)


def test_level_history_entry_before_is_the_latest_one_a_span_earlier():
    lv = LevelFrame()
    rng = np.random.default_rng(5)
    t = 0.0
    for _ in range(700):
        t += float(rng.uniform(0.001, 0.01))
        lv.history.append((t, t * 2.0, -t))
    hist = list(lv.history)
    for span in (0.0, 0.003, 0.5, 1.0, 2.9, 100.0):
        j = len(hist) - 1
        while j > 0 and hist[-1][0] - hist[j][0] < span:
            j -= 1
        assert lv.entry_before(span) == hist[j]
