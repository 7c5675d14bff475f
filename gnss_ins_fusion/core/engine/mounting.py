"""
The IMU-to-vehicle mounting: its start value, its covariance, its report.

The vehicle constraints (NHC, wheel odometry: `gnss_ins_fusion.core.aiding.vehicle`) hold in
the vehicle frame v, which the mounting ``mat_vb`` relates to the body (IMU) frame.  Its
start value is ``mount.rpy_deg`` (the IMU's roll, pitch and yaw in the vehicle frame, after
the edge rotation ``input.imu_mount_rpy_deg``).  With ``states.mounting`` (on by default
when NHC or wheel odometry is used) the filter estimates the residual misalignment as the
MOUNT error states (`gnss_ins_fusion.core.nav.state`): pitch and yaw, and roll with
``mount.estimate_roll``.

Observability: at rest, the levelled IMU attitude is the vehicle's tilt plus the mounting
tilt, which one rest cannot separate; in motion NHC sees a mounting pitch as vertical and a
mounting yaw as lateral velocity (v_v = (u, 0, 0) gives dv_v/dm = [v_v x], rows (0, 0, -u) and
(0, u, 0)), so both become observable at speed; the roll (a rotation about the direction of
travel) only through the lever-arm terms in turns.

Start from a GNSS course: the course is the vehicle's heading, the IMU's heading is that plus
the mounting yaw m (the IMU's yaw in the vehicle frame).  So the start attitude is turned by
the mounting's yaw, and the heading error takes the mounting-yaw error with it: with
phi_D = -d(psi) and m_z = -d(yaw_m) (the error conventions of `gnss_ins_fusion.core.nav.state`)
    phi_D = m_z - d(chi):   var(phi_D) += var(m_z),   cov(phi_D, m_z) = var(m_z).
A heading that is the IMU's own (``init.heading_deg``, an AHRS, gyrocompassing, velocity
matching) is left as it is: the start's source is the initializer's ``start_heading_<source>``
counter that moved (`COURSE_SOURCES` are the course ones); a start that bypasses the
initializer (`InsEngine.initialize` called directly) goes by the configuration (a course
unless ``init.heading_deg``, ``ahrs.enable`` or ``init.gyrocompass: on``).  Before
vehicle.kind ground turned NHC (and so these states) on by default, a navigation-grade IMU
that gyrocompassed at rest with ``init.gyrocompass: auto`` started with the mounting-yaw
sigma (5 deg) added to its 0.5 deg heading.

An estimate outlives a reset of the engine: the next start takes it with its covariance (a
vehicle's mounting does not change when the filter loses its position).
"""

import math

from gnss_ins_fusion.core.nav.attitude import (euler_to_quat, quat_mult, quat_to_euler,
                                               quat_to_mat)
import numpy as np

# the initializer's heading sources that are the vehicle's course, not the IMU's heading
COURSE_SOURCES = ('course', 'course over a baseline', 'track shape')
_SOURCE_KEY = 'start_heading_'


class Mounting:
    """The engine's mounting estimate across starts and resets (see the module docstring)."""

    def __init__(self, engine):
        cfg = engine.cfg
        self.engine, self.idx = engine, engine.idx
        self.quat_vb = np.asarray(euler_to_quat(*cfg.mount_rpy), dtype=float)
        self.sigma = np.asarray(cfg.mount_sigma, dtype=float)   # roll, pitch, yaw [rad]
        self.cov = None         # MOUNT covariance block carried over a reset, or None
        # the start heading is a GNSS course (see the module docstring)
        self.course_start = (cfg.heading is None and not cfg.ahrs_enable
                             and cfg.gyrocompass != 'on')
        self._sources = {}      # the initializer's start_heading_* counts at the last start

    def _started_from_course(self):
        """Whether this start's heading is a GNSS course (the module docstring)."""
        counts = {k: v for k, v in self.engine.counters.items() if k.startswith(_SOURCE_KEY)}
        moved = [k for k, v in counts.items() if v > self._sources.get(k, 0)]
        self._sources = counts
        if len(moved) != 1:
            return self.course_start
        return moved[0][len(_SOURCE_KEY):] in {s.replace(' ', '_') for s in COURSE_SOURCES}

    def start(self, nav, P0):
        """
        Return (nav, P0) with the mounting set for a start.

        ``nav.quat_vb`` left at the identity takes the engine's mounting (the configured
        one, or the estimate carried over a reset); a P0 of the layout without the MOUNT
        states (the last block) is extended by them, and a zero MOUNT block takes the
        initial sigmas (or the carried covariance).
        """
        idx = self.idx
        yaw_m = 0.0
        course = self._started_from_course()
        if np.allclose(nav.quat_vb, (1.0, 0.0, 0.0, 0.0)):
            nav = nav.copy()
            nav.quat_vb = self.quat_vb.copy()
            if course:
                # the IMU's heading is the vehicle's (the course) plus the mounting yaw
                yaw_m = float(quat_to_euler(nav.quat_vb)[2])
                nav.quat_nb = quat_mult(euler_to_quat(0.0, 0.0, yaw_m), nav.quat_nb)
        if idx.MOUNT is None:
            return nav, P0
        P0 = np.asarray(P0, dtype=float)
        sl = idx.MOUNT
        if P0.shape[0] == sl.start:
            big = np.zeros((idx.dim, idx.dim))
            big[:sl.start, :sl.start] = P0
            P0 = big
        if not P0[sl, sl].any():
            P0 = P0.copy()
            P0[sl, sl] = self.cov if self.cov is not None else np.diag(
                self.sigma[list(idx.mount_axes())] ** 2)
            if course:
                # phi_D = m_z - d(chi): the heading inherits the mounting-yaw uncertainty
                k, d = sl.start + idx.mount_axes().index(2), idx.ATT.start + 2
                P0[d, d] += P0[k, k]
                P0[d, k] = P0[k, d] = P0[k, k]
        return nav, P0

    def keep(self):
        """Carry the current estimate and its covariance over a reset (none: no-op)."""
        eng = self.engine
        if eng.kf is None:
            return
        self.quat_vb = np.asarray(eng.propagator.nominal.quat_vb, dtype=float)
        if self.idx.MOUNT is not None:
            self.cov = eng.kf.P[self.idx.MOUNT, self.idx.MOUNT].copy()

    def report(self):
        """
        Return the mounting as ((roll, pitch, yaw), (their sigmas)) [rad].

        The Euler angles of ``mat_vb`` (the IMU's attitude in the vehicle frame) and the
        1-sigma of each: from the MOUNT covariance where estimated, else the configured
        initial sigma (roll without ``mount.estimate_roll``; all three without the states,
        where the mounting is ``mount.rpy_deg`` as given).  Before navigation, and between
        a reset and the next start: the start value (the carried estimate).
        """
        eng, idx = self.engine, self.idx
        navigating = eng.kf is not None
        quat = np.asarray(eng.propagator.nominal.quat_vb if navigating else self.quat_vb,
                          dtype=float)
        rpy = tuple(float(a) for a in quat_to_euler(quat))
        sig = self.sigma.copy()
        cov = eng.kf.P[idx.MOUNT, idx.MOUNT] if navigating and idx.MOUNT is not None \
            else self.cov
        if cov is not None:
            # the errors are small rotations about the vehicle axes; near a level mounting
            # they are the Euler-angle errors
            sig[list(idx.mount_axes())] = np.sqrt(np.maximum(np.diag(cov), 0.0))
        return rpy, tuple(float(s) for s in sig)

    def summary(self):
        """Return the report in degrees as a JSON-ready dict (the replay report)."""
        rpy, sig = self.report()
        return {'rpy_deg': [math.degrees(a) for a in rpy],
                'sigma_deg': [math.degrees(s) for s in sig],
                'estimated': self.idx.MOUNT is not None}

    def values(self):
        """Return the report for /diagnostics: strings by key, angles in degrees."""
        d = self.summary()
        return {'mount_rpy_deg': ' '.join(f'{a:.2f}' for a in d['rpy_deg']),
                'mount_sigma_deg': ' '.join(f'{s:.2f}' for s in d['sigma_deg']),
                'mount_estimated': 'yes' if d['estimated'] else 'no'}


def vehicle_attitude(quat_nb, quat_vb):
    """Return mat_nv = mat_nb mat_vb^T, the vehicle frame's attitude in n."""
    return quat_to_mat(quat_nb) @ quat_to_mat(quat_vb).T
