"""
A GNSS-only baseline: a constant-velocity Kalman filter with a glitch-resistant gate.

What the INS filter must beat.  State x = (p, v) in a local NED frame about the first fix
(3 + 3), white-acceleration process noise of spectral density q [m^2/s^3] per axis
(``q_h`` horizontal, default 1: a car's turns and a rover's wander alike; ``q_v`` vertical),
per axis over dt [Bar-Shalom, Estimation with Applications to Tracking and Navigation,
Sec. 6.2.2]:

    F = [[1, dt], [0, 1]],   Q = q [[dt^3/3, dt^2/2], [dt^2/2, dt]]

Position fixes update p with their own covariance, GNSS velocities (when present) update v.
Each update passes a chi-square gate (probability ``gate_prob``, the Wilson-Hilferty
approximation of the quantile); a rejected fix is kept.  After ``reset_after`` rejected fixes
in a row the filter restarts on them, as a glitch-resistant receiver does, but only if they
confirm each other (a constant-velocity line through them fits within the same gate) and the
jump is reachable (at most ``max_speed`` from the last accepted fix): a burst of (0, 0, 0)
fixes is never followed.  numpy only.
"""

import math

from gnss_ins_fusion.core.nav import earth
import numpy as np

_Z = {0.99: 2.3263, 0.999: 3.0902, 0.9999: 3.7190}   # standard normal quantiles


def chi2_quantile(prob, dof):
    """Chi-square quantile by Wilson-Hilferty: dof (1 - 2/(9 dof) + z sqrt(2/(9 dof)))^3."""
    z = _Z[prob]
    a = 2.0 / (9.0 * dof)
    return dof * (1.0 - a + z * math.sqrt(a)) ** 3


def to_local(lat, lon, h, origin):
    """Geodetic (arrays) to NED [m] about ``origin`` = (lat0, lon0, h0)."""
    return earth.lla_to_ned(lat, lon, h, *origin)


class ConstantVelocityFilter:
    """The baseline filter (module docstring); positions in a local NED frame [m]."""

    def __init__(self, q_h=1.0, q_v=0.1, gate_prob=0.999, reset_after=5, max_speed=70.0,
                 vel_sigma0=10.0):
        self.q = np.array([q_h, q_h, q_v])
        self.gate_prob, self.reset_after = gate_prob, int(reset_after)
        self.max_speed, self.vel_sigma0 = max_speed, vel_sigma0
        self.x, self.P, self.t = None, None, None
        self.rejected = []                      # (t, pos, cov) since the last accepted fix
        self.t_accepted = None
        self.counts = {'accepted': 0, 'rejected': 0, 'resets': 0, 'vel_accepted': 0,
                       'vel_rejected': 0}

    def predicted(self, t):
        """(x, P) predicted to ``t`` without changing the filter."""
        dt = t - self.t
        F = np.eye(6)
        F[:3, 3:] = dt * np.eye(3)
        Q = np.zeros((6, 6))
        dt = abs(dt)
        Q[:3, :3] = np.diag(self.q * dt ** 3 / 3.0)
        Q[:3, 3:] = Q[3:, :3] = np.diag(self.q * dt ** 2 / 2.0)
        Q[3:, 3:] = np.diag(self.q * dt)
        return F @ self.x, F @ self.P @ F.T + Q

    def _predict(self, t):
        if t != self.t:
            self.x, self.P = self.predicted(t)
            self.t = t

    def _update(self, rows, z, R):
        """Gated update of x[rows] with z (3,), R (3,3); True when accepted."""
        H = np.zeros((3, 6))
        H[:, rows] = np.eye(3)
        y = z - H @ self.x
        S = H @ self.P @ H.T + R
        nis = float(y @ np.linalg.solve(S, y))
        if not nis <= chi2_quantile(self.gate_prob, 3):
            return False
        K = self.P @ H.T @ np.linalg.inv(S)
        self.x = self.x + K @ y
        I_KH = np.eye(6) - K @ H
        self.P = I_KH @ self.P @ I_KH.T + K @ R @ K.T       # Joseph form
        return True

    def _start(self, t, pos, cov, vel=None, vel_cov=None):
        self.t = t
        self.x = np.concatenate([pos, np.zeros(3) if vel is None else vel])
        self.P = np.zeros((6, 6))
        self.P[:3, :3] = cov
        self.P[3:, 3:] = (np.eye(3) * self.vel_sigma0 ** 2) if vel_cov is None else vel_cov
        self.rejected, self.t_accepted = [], t

    def update_position(self, t, pos, cov):
        """Feed a fix (NED [m], covariance [m^2]): 'start', 'accepted', 'rejected' or 'reset'."""
        pos, cov = np.asarray(pos, dtype=float), np.asarray(cov, dtype=float)
        if self.x is None:
            self._start(t, pos, cov)
            return 'start'
        self._predict(t)
        if self._update(slice(0, 3), pos, cov):
            self.rejected, self.t_accepted = [], t
            self.counts['accepted'] += 1
            return 'accepted'
        self.counts['rejected'] += 1
        self.rejected.append((t, pos, cov))
        if len(self.rejected) >= self.reset_after and self._try_reset():
            return 'reset'
        return 'rejected'

    def _try_reset(self):
        """Restart on the last rejected fixes if they confirm each other and are reachable."""
        recent = self.rejected[-self.reset_after:]
        ts = np.array([r[0] for r in recent])
        ps = np.array([r[1] for r in recent])
        w = np.array([np.linalg.inv(r[2]) for r in recent])
        tau = ts - ts[-1]
        # weighted least squares of p = a + b tau, per fix weight W_k (3x3)
        A = np.zeros((6, 6))
        rhs = np.zeros(6)
        for k in range(len(ts)):
            G = np.hstack([np.eye(3), tau[k] * np.eye(3)])
            A += G.T @ w[k] @ G
            rhs += G.T @ w[k] @ ps[k]
        cov_ab = np.linalg.inv(A)
        ab = cov_ab @ rhs
        chi2 = sum(float((ps[k] - ab[:3] - tau[k] * ab[3:])
                         @ w[k] @ (ps[k] - ab[:3] - tau[k] * ab[3:])) for k in range(len(ts)))
        if chi2 > chi2_quantile(self.gate_prob, 3 * (len(ts) - 2)):
            return False
        last_p = self.x[:3] - self.x[3:] * (self.t - self.t_accepted)   # p at the last accept
        reach = self.max_speed * (self.t - self.t_accepted) + 3.0 * math.sqrt(
            float(np.trace(recent[-1][2])))
        if np.linalg.norm(ab[:3] - last_p) > reach or np.linalg.norm(ab[3:]) > self.max_speed:
            return False
        self._start(self.t, ab[:3], cov_ab[:3, :3], ab[3:], cov_ab[3:, 3:] + np.eye(3) * 0.01)
        self.counts['resets'] += 1
        return True

    def update_velocity(self, t, vel, cov):
        """Feed a velocity (NED [m/s], covariance); True when accepted."""
        if self.x is None:
            return False
        self._predict(t)
        ok = self._update(slice(3, 6), np.asarray(vel, dtype=float),
                          np.asarray(cov, dtype=float))
        self.counts['vel_accepted' if ok else 'vel_rejected'] += 1
        return ok


def run_cv(fixes, velocities, out_times, **kwargs):
    """
    Run the baseline over stamped fixes and return its positions at ``out_times``.

    Parameters
    ----------
    fixes : iterable of (t, pos_ned (3,), cov (3,3))
        Position fixes in a local NED frame [s, m, m^2].
    velocities : iterable of (t, vel_ned (3,), cov (3,3))
        GNSS velocities [s, m/s, m^2/s^2] (may be empty).
    out_times : (M,) array
        Increasing output times [s]; each output is the prediction from every measurement
        stamped at or before it.
    **kwargs
        `ConstantVelocityFilter` settings.

    Returns
    -------
    (pos (M,3), cov (M,3,3), valid (M,) bool, filter): NaN before the first fix.

    """
    kf = ConstantVelocityFilter(**kwargs)
    events = sorted([(float(t), 0, p, c) for t, p, c in fixes]
                    + [(float(t), 1, v, c) for t, v, c in velocities], key=lambda e: e[:2])
    out_times = np.asarray(out_times, dtype=float)
    pos = np.full((len(out_times), 3), np.nan)
    cov = np.full((len(out_times), 3, 3), np.nan)
    j = 0
    for i, t in enumerate(out_times):
        while j < len(events) and events[j][0] <= t:
            te, kind, z, c = events[j]
            if kind == 0:
                kf.update_position(te, z, c)
            else:
                kf.update_velocity(te, z, c)
            j += 1
        if kf.x is not None:
            x, P = kf.predicted(t)
            pos[i], cov[i] = x[:3], P[:3, :3]
    return pos, cov, np.isfinite(pos[:, 0]), kf
