"""
Heading-free navigation: position and velocity from GNSS alone until the heading is known.

`HeadingFree` is a constant-velocity Kalman filter in a local NED frame at a datum (the
first fix it accepts): state x = (r_ned, v_ned), white acceleration noise of PSD ``q_h``
(horizontal) and ``q_v`` (vertical) [m^2/s^3]:

    Phi = [[I, dt I], [0, I]],  Q = q [[dt^3/3 I, dt^2/2 I], [dt^2/2 I, dt I]]

[Groves Sec. 9.4.2.2, the GNSS-only navigation filter].  Its state is the antenna's (the
output moves it to the IMU, `free_output`).  It is fed the GNSS fixes, the GNSS velocity,
and a zero velocity while the IMU says the vehicle is at rest.  Every update is gated
(chi-square, false-alarm probability `GATE_P_FA`); after `RESET_AFTER` fixes rejected in a
row the filter is built again from a consistent cluster of the latest fixes, except at
rest, where the IMU proves that a jumping fix is the receiver's fault: then only when the
cluster shows a significant motion (the IMU cannot tell a smooth start from rest) or after
`HOLD_AFTER` rejections.

`consistent_cluster` is the start test: the latest `CLUSTER_FIXES` fixes (and the GNSS
velocities of the same span) must fit one constant-velocity track within their covariances
(plus a manoeuvre allowance), so that one spike, a step or a null-island fix never starts
the filter, and the velocity never comes from a single fix difference.
"""


from gnss_ins_fusion.core.filter.gating import chi2_threshold
from gnss_ins_fusion.core.nav import earth
import numpy as np
from scipy.linalg.lapack import dposv

CLUSTER_FIXES = 3        # fixes of the start cluster
CLUSTER_SPAN = 10.0      # [s] longest span of the start cluster
MANOEUVRE_ACCEL = 2.0    # [m/s^2] acceleration a constant-velocity track may miss
MAX_CONDITION = 1e12     # condition number of the start fit's information matrix, at most
GATE_P_FA = 1e-3         # false-alarm probability of the start test and of the updates
RESET_AFTER = 5          # fixes rejected in a row (moving) before the filter is rebuilt
HOLD_AFTER = 30          # the same at rest
Q_HORIZONTAL = 0.1       # [m^2/s^3] white-acceleration PSD, horizontal
Q_VERTICAL = 0.1         # [m^2/s^3] the same, vertical
# flat indices (6 x 6, row-major) of Q's entries: the diagonals of its four 3 x 3 blocks
_Q_ENTRIES = np.array([6 * r + c for r, c in
                       [(k, k) for k in range(3)] + [(k, k + 3) for k in range(3)]
                       + [(k + 3, k) for k in range(3)] + [(k + 3, k + 3) for k in range(3)]])


def plausible_fix(fix):
    """Return a reason string for a fix no receiver gives while working, or '' (null island)."""
    if abs(fix.lat) < 1e-9 and abs(fix.lon) < 1e-9:
        return 'null island (0, 0)'
    return ''


def _fit(fixes, vels, still, datum):
    """
    Weighted least-squares constant-velocity fit: (x at the last fix, cov, chi2, dof).

    None when the fit does not determine the track (fixes at one time and nothing else on
    the velocity: an information matrix singular, or as good as, `MAX_CONDITION`).
    """
    t_ref = fixes[-1].time
    rows, ys, covs = [], [], []
    for f in fixes:
        dt = f.time - t_ref
        r = earth.lla_to_ned(f.lat, f.lon, f.h, *datum)
        rows.append(np.hstack([np.eye(3), dt * np.eye(3)]))
        ys.append(np.asarray(r, float))
        # a manoeuvre moves a fix off the straight track by up to a dt^2 / 2
        m = 0.5 * MANOEUVRE_ACCEL * dt * dt
        covs.append(np.asarray(f.cov_ned, float) + np.eye(3) * m * m)
    for v in vels:
        dt = v.time - t_ref
        rows.append(np.hstack([np.zeros((3, 3)), np.eye(3)]))
        ys.append(np.asarray(v.vel_ned, float))
        m = MANOEUVRE_ACCEL * abs(dt)
        covs.append(np.asarray(v.cov_ned, float) + np.eye(3) * m * m)
    if still:
        rows.append(np.hstack([np.zeros((3, 3)), np.eye(3)]))
        ys.append(np.zeros(3))
        covs.append(np.eye(3) * 0.05 ** 2)
    H = np.vstack(rows)
    y = np.concatenate(ys)
    W = np.zeros((len(y), len(y)))
    try:
        for k, c in enumerate(covs):
            W[3 * k:3 * k + 3, 3 * k:3 * k + 3] = np.linalg.inv(c)
    except np.linalg.LinAlgError:        # a singular covariance (checked upstream): no fit
        return None
    info = H.T @ W @ H
    if not np.isfinite(info).all() or np.linalg.cond(info) > MAX_CONDITION:
        return None
    cov = np.linalg.inv(info)
    x = cov @ (H.T @ W @ y)
    e = y - H @ x
    return x, cov, float(e @ W @ e), len(y) - 6


def consistent_cluster(fixes, vels, still, datum=None):
    """
    Test the latest fixes for one consistent constant-velocity track.

    Returns ``(x, cov, reason)``: the state (r_ned at the datum, v_ned) at the last fix and
    its covariance, or (None, None, reason) when the fixes disagree with each other, with
    the GNSS velocity or with a rest the IMU reports.
    """
    fixes = list(fixes)[-CLUSTER_FIXES:]
    if len(fixes) < CLUSTER_FIXES:
        return None, None, 'waiting for consistent GNSS fixes'
    if fixes[-1].time - fixes[0].time > CLUSTER_SPAN:
        return None, None, 'waiting for consistent GNSS fixes (too far apart)'
    datum = datum or (fixes[-1].lat, fixes[-1].lon, fixes[-1].h)
    t0 = fixes[0].time - 1e-3
    vels = [v for v in vels if t0 <= v.time <= fixes[-1].time + 1e-3]
    fit = _fit(fixes, vels, still, datum)
    if fit is None:
        return None, None, 'waiting for consistent GNSS fixes (velocity not determined)'
    x, cov, chi2, dof = fit
    if chi2 > chi2_threshold(dof, GATE_P_FA):
        return None, None, 'GNSS fixes disagree (waiting for a consistent cluster)'
    return x, cov, ''


class HeadingFree:
    """The constant-velocity GNSS filter of the heading-free mode (see the module docstring)."""

    def __init__(self, t, x, cov, datum, lever=(0.0, 0.0, 0.0)):
        self.t = float(t)
        self.x = np.asarray(x, float).copy()
        self.P = np.asarray(cov, float).copy()
        self.datum = tuple(float(v) for v in datum)
        # the datum's ECEF position and C_n^e, for `ned` (once, not per fix)
        self._datum_ecef = np.array(earth.lla_to_ecef_scalar(*self.datum))
        self._mat_en = earth.mat_en(self.datum[0], self.datum[1])
        self.lever = np.array(lever, dtype=float)   # antenna lever arm (FRD) [m]
        self.rejected_in_row = 0
        self.n_updates = 0
        self.q = np.array([Q_HORIZONTAL, Q_HORIZONTAL, Q_VERTICAL])
        self._gate3 = chi2_threshold(3, GATE_P_FA)
        self._phi = np.eye(6)       # the transition matrix (`predicted` sets its dt)

    def predicted(self, t):
        """
        Return (x, P) predicted to ``t`` (the filter is not changed).

        Phi x, Phi P Phi^T + Q with the module docstring's Phi (kept, its dt entries
        filled) and Q added on its nonzero entries (the diagonals of its 3 x 3 blocks).
        """
        dt = t - self.t
        if dt <= 0.0:
            return self.x, self.P
        phi = self._phi
        phi[0, 3] = phi[1, 4] = phi[2, 5] = dt
        P = phi @ self.P @ phi.T
        q0, q1, q2 = self.q.tolist()
        a, b = dt ** 3 / 3.0, dt ** 2 / 2.0
        P.reshape(-1)[_Q_ENTRIES] += (q0 * a, q1 * a, q2 * a, q0 * b, q1 * b, q2 * b,
                                      q0 * b, q1 * b, q2 * b, q0 * dt, q1 * dt, q2 * dt)
        return phi @ self.x, P

    def predicted_state(self, t):
        """Return the state predicted to ``t`` (r + v dt, v), without its covariance."""
        dt = t - self.t
        if dt <= 0.0:
            return self.x
        x = self.x.copy()
        x[0:3] += x[3:6] * dt
        return x

    def _update(self, t, s, y, R):
        """
        Gated update at ``t`` of the position (``s`` 0) or velocity (``s`` 3) by ``y``.

        H = [I 0] or [0 I]: H P is the block of rows ``s``, H P H^T its diagonal block.
        One solve gives S^-1 y (the NIS) and S^-1 H P = K^T; the Joseph form [Groves eq.
        3.58] as a product (positive semi-definite by construction).  A measurement before
        the filter time is used at it.
        """
        x, P = self.predicted(t)
        rows = slice(s, s + 3)
        innov = y - x[rows]
        hp = P[rows]
        S = hp[:, rows] + R
        rhs = np.empty((3, 7))
        rhs[:, 0] = innov
        rhs[:, 1:] = hp
        sol, info = dposv(S, rhs)[1:]
        if info != 0:
            sol = np.linalg.solve(S, rhs)   # (S not positive definite: the general solve)
        nis = float(innov @ sol[:, 0])
        if nis > self._gate3:
            return False
        K = sol[:, 1:].T
        ikh = np.eye(6)
        ikh[:, rows] -= K                   # I - K H
        self.x = x + K @ innov
        self.P = ikh @ P @ ikh.T + K @ R @ K.T
        self.t = max(self.t, t)
        self.n_updates += 1
        return True

    def ned(self, fix):
        """Return the fix's position (3,) in NED at the datum [m]."""
        # (C_n^e)^T (r^e - r^e_datum), as `earth.lla_to_ned` with the datum's terms kept
        d_e = np.array(earth.lla_to_ecef_scalar(float(fix.lat), float(fix.lon), float(fix.h)))
        d_e -= self._datum_ecef
        return d_e @ self._mat_en

    def add_fix(self, fix):
        """Use a fix (gated); returns True when it was accepted."""
        r = self.ned(fix)
        ok = self._update(fix.time, 0, r, np.asarray(fix.cov_ned, float))
        self.rejected_in_row = 0 if ok else self.rejected_in_row + 1
        return ok

    def add_velocity(self, vel):
        """Use a GNSS velocity (gated); returns True when it was accepted."""
        return self._update(vel.time, 3, np.asarray(vel.vel_ned, float),
                            np.asarray(vel.cov_ned, float))

    def release_velocity(self, sigma=2.0):
        """Forget the velocity (a rest ended): its variance becomes ``sigma``^2 [m/s]."""
        self.P[3:6, :] = 0.0
        self.P[:, 3:6] = 0.0
        self.P[3:6, 3:6] = np.eye(3) * sigma ** 2

    def add_zero_velocity(self, t, sigma):
        """Zero velocity at rest (the IMU's stationary verdict)."""
        return self._update(t, 3, np.zeros(3), np.eye(3) * sigma ** 2)

    def lla(self, x):
        """Return (lat, lon, h) of the position of state ``x``."""
        lat, lon, h = earth.ned_to_lla(x[0:3], *self.datum)
        return float(lat), float(lon), float(h)
