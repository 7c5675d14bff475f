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

Outputs are the vehicle's (base_link, REP-105: the frame the user's lever arms are measured
in), not the IMU case's: `Mounting.vehicle_row` turns the engine's output row into
    C_n^v = C_n^b C_v^b^T  (q_nv = q_nb conj(q_vb)),   omega_v = C_v^b omega_b,
the velocity is then resolved in v by the Odometry conversion, and `vehicle_covariance`
gives the attitude error of that frame: with mat_vb_est = (I - [m x]) mat_vb,
    C_n^v,est = (I - [phi x]) C_n^v (I + [m x]) = (I - [(phi - C_n^v m) x]) C_n^v,
so phi_v = phi - C_n^v m, and the mounting's sigma enters the published orientation's
covariance.  An identity mounting (a straight IMU, or one the edge rotation
``input.imu_mount_rpy_deg`` has already put into the vehicle's axes) leaves the row as it is.
"""

import math

from gnss_ins_fusion.core.aiding.gnss import select_lever_arm
from gnss_ins_fusion.core.engine.carry import Carry, set_block
from gnss_ins_fusion.core.engine.mount_yaw import YawCheck
from gnss_ins_fusion.core.nav import earth
from gnss_ins_fusion.core.nav.attitude import (euler_to_quat, quat_mult, quat_normalize,
                                               quat_to_euler, quat_to_mat)
from gnss_ins_fusion.core.nav.state import pad_covariance
from gnss_ins_fusion.core.nav.strapdown import PVA_QUAT
import numpy as np

# the initializer's heading sources that are the vehicle's course, not the IMU's heading
COURSE_SOURCES = ('course', 'course over a baseline', 'track shape')
_SOURCE_KEY = 'start_heading_'
IDENTITY_W = 1.0 - 1e-12    # |q_w| at or above: an identity mounting (below 3e-6 rad)
MAX_RESEEDS = 3             # yaw re-seeds in an engine's life (`mount_yaw`): then no more
RESEED_REASON = 'IMU mounting yaw in the wrong quadrant: re-seeded'
YAW_UNCHECKED = 'unchecked: no GNSS velocity'


class Mounting:
    """The engine's mounting estimate across starts and resets (see the module docstring)."""

    def __init__(self, engine):
        cfg = engine.cfg
        self.engine, self.idx = engine, engine.idx
        self.quat_cfg = np.asarray(euler_to_quat(*cfg.mount_rpy), dtype=float)
        self.sigma = np.asarray(cfg.mount_sigma, dtype=float)   # roll, pitch, yaw [rad]
        # (quat_vb, MOUNT covariance block or None) carried over a reset (`carry`); every
        # start reads it, none takes it: it is the engine's mounting until the next reset
        self.carried = Carry()
        # the start heading is a GNSS course (see the module docstring)
        self.course_start = (cfg.heading is None and not cfg.ahrs_enable
                             and cfg.gyrocompass != 'on')
        self._sources = {}      # the initializer's start_heading_* counts at the last start
        self._out = (None, None)    # (quat_vb, (conj quaternion, mat_vb rows) or None)
        self.yaw_check = YawCheck()  # a yaw in the wrong quadrant (`mount_yaw`)
        self._reseed = None         # the mounting the next start takes (a re-seed), or None
        self._start_quat = self.quat_vb     # the mounting this start began with
        self.reseeds = []           # the yaw corrections made [rad]
        self.vel_seen = False       # a GNSS velocity reached the yaw check (`check_yaw`)

    @property
    def quat_vb(self):
        """Return the start value: the mounting carried over a reset, else the configured one."""
        return self.quat_cfg if self.carried.value is None else self.carried.value

    def _started_from_course(self):
        """Whether this start's heading is a GNSS course (the module docstring)."""
        counts = {k: v for k, v in self.engine.counters.items() if k.startswith(_SOURCE_KEY)}
        moved = [k for k, v in counts.items() if v > self._sources.get(k, 0)]
        self._sources = counts
        if len(moved) != 1:
            return self.course_start
        return moved[0][len(_SOURCE_KEY):] in {s.replace(' ', '_') for s in COURSE_SOURCES}

    def start(self, nav, P0, placed=False):
        """
        Return (nav, P0) with the mounting set for a start.

        ``nav.quat_vb`` left at the identity takes the engine's mounting (the configured
        one, or the estimate carried over a reset); a P0 of the layout without the MOUNT
        states (the last block) is extended by them, and a zero MOUNT block takes the
        initial sigmas (or the carried covariance).  ``placed``: the position is the
        antenna's moved through ``nav.lever_arm`` with ``nav``'s attitude as given
        (`start_state.start_nav`); it is placed again with the final attitude and mounting,
        r_imu = r_ant - C_n^b l^b, l^b = C_v^b^T l^v (`aiding.gnss.select_lever_arm`).
        """
        idx = self.idx
        yaw_m = 0.0
        nav_in = nav
        course = self._started_from_course()
        self.yaw_check.restart()
        if not course:
            # the heading is the IMU's own: a mounting yaw error does not make it wrong,
            # the vehicle-frame velocity shows it (`mount_yaw`)
            self.yaw_check.verdict = 'heading confirmed'
        if np.allclose(nav.quat_vb, (1.0, 0.0, 0.0, 0.0)):
            nav = nav.copy()
            nav.quat_vb = self.quat_vb.copy()
            if course:
                # the IMU's heading is the vehicle's (the course) plus the mounting yaw
                yaw_m = float(quat_to_euler(nav.quat_vb)[2])
                nav.quat_nb = quat_mult(euler_to_quat(0.0, 0.0, yaw_m), nav.quat_nb)
        if placed:
            nav = _place_again(nav_in, nav, idx)
        self._start_quat = np.asarray(nav.quat_vb, dtype=float)
        self.yaw_check.yaw_start = float(quat_to_euler(self._start_quat)[2])
        if idx.MOUNT is None:
            return nav, P0
        P0 = pad_covariance(np.asarray(P0, dtype=float), idx.dim)
        sl = idx.MOUNT
        if not P0[sl, sl].any():
            P0 = P0.copy()
            cov = self.carried.cov
            set_block(P0, range(sl.start, sl.stop), cov if cov is not None else np.diag(
                self.sigma[list(idx.mount_axes())] ** 2))
            if course:
                # phi_D = m_z - d(chi): the heading inherits the mounting-yaw uncertainty
                k, d = sl.start + idx.mount_axes().index(2), idx.ATT.start + 2
                P0[d, d] += P0[k, k]
                P0[d, k] = P0[k, d] = P0[k, k]
        return nav, P0

    def vehicle_row(self, row):
        """
        Return the output row (t, PVA, rate) of the vehicle frame (module docstring).

        The mounting in use: the estimate while navigating, else the start value.  Scalar
        code, cached per mounting (the per-sample output path).
        """
        if row is None:
            return None
        eng = self.engine
        quat_vb = eng.propagator.nominal.quat_vb if eng.kf is not None else self.quat_vb
        if quat_vb is not self._out[0]:
            vw, vx, vy, vz = (float(v) for v in quat_vb)
            conv = None if abs(vw) >= IDENTITY_W else (
                (vw, vx, vy, vz), tuple(tuple(r) for r in quat_to_mat((vw, vx, vy, vz)).tolist()))
            self._out = (quat_vb, conv)
        conv = self._out[1]
        if conv is None:
            return row
        (vw, vx, vy, vz), (m0, m1, m2) = conv
        t, pva, w = row
        pw, px, py, pz = pva[PVA_QUAT]
        # q_nv = q_nb * conj(q_vb) (Hamilton, scalar first)
        quat = (pw * vw + px * vx + py * vy + pz * vz, -pw * vx + px * vw - py * vz + pz * vy,
                -pw * vy + px * vz + py * vw - pz * vx, -pw * vz - px * vy + py * vx + pz * vw)
        w0, w1, w2 = w
        rate = (m0[0] * w0 + m0[1] * w1 + m0[2] * w2, m1[0] * w0 + m1[1] * w1 + m1[2] * w2,
                m2[0] * w0 + m2[1] * w1 + m2[2] * w2)
        return t, tuple(pva[:PVA_QUAT.start]) + quat, rate

    def check_yaw(self, meas, nav):
        """
        Feed a new GNSS velocity to the wrong-quadrant check (`mount_yaw`); act on its verdict.

        ``nav`` the state it was applied to.  A re-seed turns the mounting yaw by the error
        found, counted ``mount_yaw_reseeded``, and restarts the engine (a deferred reset:
        `RESEED_REASON`), whose next start takes the new mounting with the initial sigmas.
        Only with the mounting states (NHC or wheel odometry in use) and ``mount.yaw_check``.
        """
        eng = self.engine
        self.vel_seen = True
        if (self.idx.MOUNT is None or not eng.cfg.mount_yaw_check
                or len(self.reseeds) >= MAX_RESEEDS):
            eng.propagator.nominal.dv_free = None
            return
        vel, mat_nb = meas.vel_ned, nav.mat_nb
        vel_v = nav.mat_vb @ (mat_nb.T @ vel)
        # the INS's velocity increment since the start, in a frame the updates do not
        # rotate (`mount_yaw`), summed per IMU sample only while the check wants it
        nom, chk = eng.propagator.nominal, self.yaw_check
        if chk.verdict != 'pending':
            nom.dv_free = None
        elif nom.dv_free is None:
            nom.dv_free = (0.0, 0.0)
        dv = nom.dv_free if abs(eng.propagator.t - meas.time) < 1e-3 else None
        cov = meas.cov_ned
        found = chk.add(meas.time, vel, dv, vel_v, float(cov[0][0] + cov[1][1]))
        if found is None:
            return
        kind, err = found
        # yaw_true = yaw_est - err: the start's mounting turned by -err about the vehicle's
        # z (Euler yaw - err); what the states made of a wrong yaw is dropped (turned with
        # the IMU, a pitch estimate would become a roll nothing estimates)
        self._reseed = quat_normalize(quat_mult(euler_to_quat(0.0, 0.0, -err),
                                                self._start_quat))
        self.reseeds.append(-err)
        eng.counters['mount_yaw_reseeded'] += 1
        eng.counters[f'mount_yaw_reseeded_{kind}'] += 1
        eng.health.deferred_reset = RESEED_REASON

    def keep(self):
        """Carry the current estimate and its covariance over a reset (none: no-op)."""
        eng = self.engine
        if self._reseed is not None:
            # a re-seed (`check_yaw`): the new yaw with the initial sigmas
            self.carried.keep(self._reseed, None)
            self._reseed = None
            return
        if eng.kf is None:
            return
        mount = self.idx.MOUNT
        self.carried.keep(np.asarray(eng.propagator.nominal.quat_vb, dtype=float),
                          None if mount is None else eng.kf.P[mount, mount].copy())

    def report(self):
        """
        Return the mounting as ((roll, pitch, yaw), (rotation sigmas x, y, z)) [rad].

        The Euler angles of ``mat_vb`` (the IMU's attitude in the vehicle frame), and the
        1-sigma of its error as a small rotation (rotation vector) about each vehicle axis
        x, y, z, which is what the MOUNT states are: not the sigmas of the Euler angles
        (the two agree only near a level mounting; with a 10 deg pitch a yaw rotation
        error is a yaw and a roll Euler error).  From the MOUNT covariance where estimated,
        else the configured initial sigma (about x without ``mount.estimate_roll``; all
        three without the states, where the mounting is ``mount.rpy_deg`` as given).
        Before navigation, and between a reset and the next start: the start value (the
        carried estimate).
        """
        eng, idx = self.engine, self.idx
        navigating = eng.kf is not None
        quat = np.asarray(eng.propagator.nominal.quat_vb if navigating else self.quat_vb,
                          dtype=float)
        rpy = tuple(float(a) for a in quat_to_euler(quat))
        sig = self.sigma.copy()
        cov = eng.kf.P[idx.MOUNT, idx.MOUNT] if navigating and idx.MOUNT is not None \
            else self.carried.cov
        if cov is not None:
            # the errors are small rotations about the vehicle axes (rotation vector)
            sig[list(idx.mount_axes())] = np.sqrt(np.maximum(np.diag(cov), 0.0))
        return rpy, tuple(float(s) for s in sig)

    def summary(self):
        """
        Return the report in degrees as a JSON-ready dict (the replay report).

        ``rpy_deg`` the Euler angles, ``rotation_sigma_deg`` the sigmas of the rotation
        error about the vehicle axes x, y, z (`report`); ``yaw_check`` the verdict of the
        wrong-quadrant check (`mount_yaw`), `YAW_UNCHECKED` while no GNSS velocity has come
        (it needs them: a GNSS with fixes only, the Husky, is never checked).
        """
        rpy, sig = self.report()
        check = 'off'
        if self.idx.MOUNT is not None and self.engine.cfg.mount_yaw_check:
            check = self.yaw_check.verdict
            if not self.vel_seen and check in ('pending', 'heading confirmed'):
                check = YAW_UNCHECKED
        return {'rpy_deg': [math.degrees(a) for a in rpy],
                'rotation_sigma_deg': [math.degrees(s) for s in sig],
                'estimated': self.idx.MOUNT is not None,
                'yaw_check': check,
                'yaw_reseeds_deg': [math.degrees(a) for a in self.reseeds]}

    def values(self):
        """Return the report for /diagnostics: strings by key, angles in degrees."""
        d = self.summary()
        return {'mount_rpy_deg': ' '.join(f'{a:.2f}' for a in d['rpy_deg']),
                'mount_rotation_sigma_deg': ' '.join(f'{s:.2f}'
                                                     for s in d['rotation_sigma_deg']),
                'mount_estimated': 'yes' if d['estimated'] else 'no',
                'mount_yaw_check': d['yaw_check'] + ''.join(
                    f' {a:+.0f}' for a in d['yaw_reseeds_deg'])}


def _place_again(nav_in, nav, idx):
    """
    Return ``nav`` with the IMU position placed with its own attitude and mounting.

    ``nav_in``'s position is r_ant - C(nav_in) l, the arm taken as it is with the attitude the
    start had before the mounting (right with an identity mounting only); the antenna stays.
    """
    lever = np.asarray(nav_in.lever_arm, dtype=float)
    if not lever.any():
        return nav
    # d(NED) = C_n^b,in l - C_n^b l^b: the antenna where it was, the IMU under it
    d_ned = quat_to_mat(nav_in.quat_nb) @ lever - quat_to_mat(nav.quat_nb) @ select_lever_arm(
        nav, idx, None)
    if not np.any(np.abs(d_ned) > 1e-9):
        return nav
    nav = nav.copy() if nav is nav_in else nav
    r_m, r_n = earth.radii(nav.lat)
    nav.lat = nav.lat + d_ned[0] / (r_m + nav.h)
    nav.lon = nav.lon + d_ned[1] / ((r_n + nav.h) * math.cos(nav.lat))
    nav.h = nav.h - d_ned[2]
    return nav


def vehicle_attitude(quat_nb, quat_vb):
    """Return mat_nv = mat_nb mat_vb^T, the vehicle frame's attitude in n."""
    return quat_to_mat(quat_nb) @ quat_to_mat(quat_vb).T


_EYE3 = np.eye(3)
_EYE3.flags.writeable = False


def vehicle_covariance(P, idx, mat_nv):
    """
    Return P with its ATT rows and columns the vehicle frame's attitude error (a copy).

    phi_v = phi - C_n^v m (module docstring), m the MOUNT states; without them (a fixed
    mounting) or for a P of another size (heading-free) P itself.
    """
    P = np.asarray(P, dtype=float)
    if idx.MOUNT is None or P.shape[0] != idx.dim:
        return P
    T = np.zeros((3, idx.dim))
    T[:, idx.ATT] = _EYE3
    T[:, idx.MOUNT] = -np.asarray(mat_nv, dtype=float)[:, list(idx.mount_axes())]
    rows = T @ P                      # cov(phi_v, x)
    out = P.copy()
    out[idx.ATT, :] = rows
    out[:, idx.ATT] = rows.T
    out[idx.ATT, idx.ATT] = rows @ T.T
    return out
