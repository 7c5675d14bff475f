"""
The engine's nominal state: what the error state corrects, in named fields of plain floats.

`Nominal` holds the navigation solution as the strapdown step wants it (the PVA tuple laid
out by `strapdown.PVA_POS`, `PVA_VEL`, `PVA_QUAT`) with the sensor-error estimates, the lever
arm, the receiver clock, the IMU-to-vehicle mounting (``quat_vb``), the IMU-GNSS time
offset (``time_offset``) and the wheel-odometry scale factor (``odo_scale``), and the
closed-loop correction that removes an estimated error from it.  Plain floats on purpose:
numpy scalars here would make every strapdown step several times slower.
"""

import math
import operator

from gnss_ins_fusion.core.nav import earth, strapdown
from gnss_ins_fusion.core.nav.state import NavState
from gnss_ins_fusion.core.nav.strapdown import PVA_QUAT, PVA_VEL
import numpy as np

ACCEL_LOWPASS = 0.2     # [s] time constant of the low-passed acceleration (`accel_ned`)


class Nominal:
    """The nominal navigation state (see the module docstring)."""

    __slots__ = ('pva', 'vel_prev', 'gyro_bias', 'accel_bias', 'gyro_scale', 'accel_scale',
                 'lever_arm', 'clock', 'clock_known', 'isb', 'increments',
                 'quat_vb', 'time_offset', 'vel_lp', 'att_fix', 'fix_rows', 'dv_free',
                 'fix_seen', 'fix_error', 'odo_scale')

    def __init__(self, nav):
        self.pva = strapdown.make_pva(nav.lat, nav.lon, nav.h, nav.vel_ned, nav.quat_nb)
        self.vel_prev = tuple(map(float, nav.vel_ned))   # velocity one interval earlier
        self.gyro_bias = tuple(map(float, nav.gyro_bias))
        self.accel_bias = tuple(map(float, nav.accel_bias))
        self.gyro_scale = tuple(map(float, nav.gyro_scale))
        self.accel_scale = tuple(map(float, nav.accel_scale))
        self.lever_arm = np.array(nav.lever_arm, dtype=float)
        self.clock = (float(nav.clock_bias), float(nav.clock_drift))     # [m, m/s]
        # the receiver clock state holds nothing until the first raw epoch sets it
        self.clock_known = False
        self.isb = np.array(nav.isb, dtype=float)
        self.quat_vb = tuple(map(float, nav.quat_vb))   # body (IMU) to vehicle frame
        self.time_offset = float(nav.time_offset)       # IMU-GNSS, left after the applied [s]
        self.fix_error = tuple(map(float, nav.fix_error))   # GNSS fixes' slow error, NED [m]
        self.odo_scale = float(nav.odo_scale)           # wheel-odometry scale factor k [-]
        # the velocity low-passed over ACCEL_LOWPASS: (v - vel_lp) / ACCEL_LOWPASS is the
        # low-passed acceleration (`accel_ned`)
        self.vel_lp = self.vel_prev
        # the latest interval's compensated increments (dth [rad], dv [m/s], FRD) and its
        # length dt [s]: `rate_comp` and `force_comp` are computed from them when read
        self.increments = ((0.0, 0.0, 0.0), (0.0, 0.0, 0.0), 1.0)
        # the mounting-yaw check's evidence (`mount_yaw`): the attitude corrections the
        # updates made since this start, q_fix (C_n^b = C(q_fix) C_free), rows N, E of
        # C(q_fix)^T, and the horizontal velocity increment sum C_free dv^b (N, E) [m/s],
        # or None while nobody wants it; fix_seen: dv_free has been on (`_track_fix`)
        self.att_fix = (1.0, 0.0, 0.0, 0.0)
        self.fix_rows = ((1.0, 0.0, 0.0), (0.0, 1.0, 0.0))
        self.dv_free = None
        self.fix_seen = False

    def save(self):
        """Return a copy to restart from (a checkpoint's record); arrays copied."""
        out = Nominal.__new__(Nominal)
        out.load(self)
        return out

    def load(self, saved):
        """Take every field of ``saved`` (a `save` record), arrays copied."""
        for name, value in zip(Nominal.__slots__, _FIELDS(saved)):
            setattr(self, name, value)
        self.lever_arm = saved.lever_arm.copy()
        self.isb = saved.isb.copy()

    def nav_state(self, t):
        """Return the state as a `NavState` at time ``t``."""
        p = self.pva
        # one array for the vectors, each field a view of its own part of it (one allocation;
        # the tuple built at once, not by concatenations, and read by fromiter: the same
        # values, a third faster)
        dth, dv, dt = self.increments
        inv = 1.0 / dt
        a = np.fromiter((*p[PVA_VEL], *p[PVA_QUAT], *self.gyro_bias, *self.accel_bias,
                         *self.gyro_scale, *self.accel_scale,
                         dth[0] * inv, dth[1] * inv, dth[2] * inv,
                         dv[0] * inv, dv[1] * inv, dv[2] * inv,
                         *self.quat_vb, *self._accel_ned(), *self.fix_error), float)
        return NavState(t=t, lat=p[strapdown.PVA_LAT], lon=p[strapdown.PVA_LON],
                        h=p[strapdown.PVA_HEIGHT], vel_ned=a[0:3], quat_nb=a[3:7],
                        gyro_bias=a[7:10], accel_bias=a[10:13], gyro_scale=a[13:16],
                        accel_scale=a[16:19], lever_arm=self.lever_arm.copy(),
                        clock_bias=self.clock[0], clock_drift=self.clock[1],
                        isb=self.isb.copy(), omega_ib_b=a[19:22], f_ib_b=a[22:25],
                        quat_vb=a[25:29], time_offset=self.time_offset,
                        accel_ned=a[29:32], fix_error=a[32:35], odo_scale=self.odo_scale)

    @property
    def rate_comp(self):
        """Return the latest compensated angular rate dth / dt [rad/s], FRD (a tuple)."""
        dth, _, dt = self.increments
        inv = 1.0 / dt
        return (dth[0] * inv, dth[1] * inv, dth[2] * inv)

    @property
    def force_comp(self):
        """Return the latest compensated specific force dv / dt [m/s^2], FRD (a tuple)."""
        _, dv, dt = self.increments
        inv = 1.0 / dt
        return (dv[0] * inv, dv[1] * inv, dv[2] * inv)

    def accel_ned(self):
        """
        Return the acceleration dv/dt in NED [m/s^2], low-passed over `ACCEL_LOWPASS`.

        For v_lp' = (v - v_lp) / T: v - v_lp = T v_lp', the first-order low-pass of dv/dt
        (the time-offset rows' H, `gnss_ins_fusion.core.aiding.gnss`: a single sample's
        specific force carries the vibration, which the INS velocity integrates too).
        """
        return np.array(self._accel_ned())

    def _accel_ned(self):
        """`accel_ned` as a tuple of floats."""
        v, lp = self.pva[PVA_VEL], self.vel_lp
        k = 1.0 / ACCEL_LOWPASS
        return ((v[0] - lp[0]) * k, (v[1] - lp[1]) * k, (v[2] - lp[2]) * k)

    def lowpass_velocity(self, dt):
        """
        Move the low-passed velocity by one step of ``dt`` [s] (per IMU sample).

        `Propagator.propagate` writes the same operations inline (the per-sample path).
        """
        v, lp = self.pva[PVA_VEL], self.vel_lp
        a = dt / (ACCEL_LOWPASS + dt)
        self.vel_lp = (lp[0] + a * (v[0] - lp[0]), lp[1] + a * (v[1] - lp[1]),
                       lp[2] + a * (v[2] - lp[2]))

    def add_free_increment(self, dv):
        """
        Add the body-frame increment ``dv`` to `dv_free` (per IMU sample, when it is on).

        C_free dv = C(q_fix)^T C_n^b dv: the start's attitude moved by the gyros alone,
        which the updates do not rotate (`mount_yaw`).
        """
        qw, qx, qy, qz = self.pva[PVA_QUAT]
        d0, d1, d2 = dv
        dn = ((qw * qw + qx * qx - qy * qy - qz * qz) * d0 + 2.0 * (qx * qy - qw * qz) * d1
              + 2.0 * (qx * qz + qw * qy) * d2)
        de = (2.0 * (qx * qy + qw * qz) * d0 + (qw * qw - qx * qx + qy * qy - qz * qz) * d1
              + 2.0 * (qy * qz - qw * qx) * d2)
        dd = (2.0 * (qx * qz - qw * qy) * d0 + 2.0 * (qy * qz + qw * qx) * d1
              + (qw * qw - qx * qx - qy * qy + qz * qz) * d2)
        (r0, r1, r2), (s0, s1, s2) = self.fix_rows
        fn, fe = self.dv_free
        self.dv_free = (fn + r0 * dn + r1 * de + r2 * dd, fe + s0 * dn + s1 * de + s2 * dd)

    def speed2(self):
        """Squared speed [m^2/s^2]."""
        vn, ve, vd = self.pva[PVA_VEL]
        return vn * vn + ve * ve + vd * vd

    def inject(self, dx, idx):
        """
        Closed-loop correction x = x_est - dx; the error state is then zero again.

        The same rule as `state.correct` (test_engine checks they agree), written with
        floats because it runs at every update.  The reset Jacobian is taken as G = I: the
        covariance is left as it is after the injection.  The exact one for the attitude
        block is I - [dphi/2 x] [Sola 2017, Sec. 7.3]; dphi is the correction of one
        update (milliradians at most once aligned), so the term changes P by a relative 1e-3
        at most, below what the filter's linearisation resolves; Groves (2013, Sec. 14.1.1)
        and most closed-loop INS implementations take G = I alike.
        """
        lat, lon, h, vn, ve, vd, qw, qx, qy, qz = self.pva
        d = dx.tolist()
        p, v, a = idx.POS.start, idx.VEL.start, idx.ATT.start
        r_m, r_n = earth.radii(lat)
        # dN = (R_M+h) dlat, dE = (R_N+h) cos(lat) dlon, dD = -dh  [Groves eq. 2.119]
        lat1 = lat - d[p] / (r_m + h)
        lon1 = lon - d[p + 1] / ((r_n + h) * math.cos(lat))
        h1 = h + d[p + 2]
        dvn, dve, dvd = d[v], d[v + 1], d[v + 2]
        # mat_nb_true = exp([phi x]) mat_nb_est  ->  q = q(phi) * q_est
        b = strapdown.rotvec_quat(d[a], d[a + 1], d[a + 2])
        q = _unit(_product(b, qw, qx, qy, qz))
        if idx.MOUNT is not None:
            self._track_fix(b)
        self.pva = (lat1, lon1, h1, vn - dvn, ve - dve, vd - dvd, q[0], q[1], q[2], q[3])
        vp = self.vel_prev
        self.vel_prev = (vp[0] - dvn, vp[1] - dve, vp[2] - dvd)
        vp = self.vel_lp
        self.vel_lp = (vp[0] - dvn, vp[1] - dve, vp[2] - dvd)

        x, k = self.gyro_bias, idx.BG.start
        self.gyro_bias = (x[0] - d[k], x[1] - d[k + 1], x[2] - d[k + 2])
        x, k = self.accel_bias, idx.BA.start
        self.accel_bias = (x[0] - d[k], x[1] - d[k + 1], x[2] - d[k + 2])
        if idx.SG is not None:
            x, k = self.gyro_scale, idx.SG.start
            self.gyro_scale = (x[0] - d[k], x[1] - d[k + 1], x[2] - d[k + 2])
            x, k = self.accel_scale, idx.SA.start
            self.accel_scale = (x[0] - d[k], x[1] - d[k + 1], x[2] - d[k + 2])
        if idx.LEVER is not None:
            self.lever_arm = self.lever_arm - dx[idx.LEVER]
        if idx.CLK is not None:
            self.clock = (self.clock[0] - d[idx.CLK.start], self.clock[1] - d[idx.CLK.start + 1])
        if idx.ISB is not None:
            self.isb = self.isb - dx[idx.ISB]
        if idx.MOUNT is not None:
            self.quat_vb = _mount_corrected(self.quat_vb, d, idx)
        if idx.ODOSF is not None:
            self.odo_scale -= d[idx.ODOSF.start]
        if idx.TOFF is not None:
            self.time_offset -= d[idx.TOFF.start]
        if idx.GPOS is not None:
            x, k = self.fix_error, idx.GPOS.start
            self.fix_error = (x[0] - d[k], x[1] - d[k + 1], x[2] - d[k + 2])

    def _track_fix(self, b):
        """
        Turn q_fix by the update's q(phi) ``b``, while the mounting-yaw check may read it.

        q_fix = q(phi) q_fix: the corrections made since the start (`add_free_increment`
        reads it, only while `dv_free` is on).  The mounting-yaw check turns `dv_free` on
        (0, 0) at its first GNSS velocity and off (None) once it has decided, for the rest of
        this start (`Mounting.check_yaw`; a new start is a new `Nominal`): None after it has
        been on means decided, and q_fix is no longer needed.  Before the check begins it is
        None too and q_fix must follow (the check's frame is the start's).  Without the MOUNT
        states the check never runs (`inject` does not call this).
        """
        if self.dv_free is not None:
            self.fix_seen = True
        elif self.fix_seen:
            return
        self.att_fix = fw, fx, fy, fz = _product(b, *self.att_fix)
        # rows N, E of C(q_fix)^T: columns N, E of C(q_fix) [Groves eq. 2.34]
        self.fix_rows = ((fw * fw + fx * fx - fy * fy - fz * fz, 2.0 * (fx * fy + fw * fz),
                          2.0 * (fx * fz - fw * fy)),
                         (2.0 * (fx * fy - fw * fz), fw * fw - fx * fx + fy * fy - fz * fz,
                          2.0 * (fy * fz + fw * fx)))


# every field of a `Nominal` in one call, in the order of its slots (`load`)
_FIELDS = operator.attrgetter(*Nominal.__slots__)


def _mount_corrected(quat_vb, d, idx):
    """mat_vb_true = exp([m x]) mat_vb_est -> q = q(m) * q_est (as the attitude); d a list."""
    m = [0.0, 0.0, 0.0]
    k = idx.MOUNT.start
    for axis in idx.mount_axes():
        m[axis] = d[k]
        k += 1
    return _unit(_product(strapdown.rotvec_quat(*m), *quat_vb))


def _product(b, qw, qx, qy, qz):
    """Return the Hamilton product b * q (scalar first) as a tuple of floats."""
    bw, bx, by, bz = b
    return (bw * qw - bx * qx - by * qy - bz * qz, bw * qx + bx * qw + by * qz - bz * qy,
            bw * qy - bx * qz + by * qw + bz * qx, bw * qz + bx * qy - by * qx + bz * qw)


def _unit(q):
    """Return the quaternion ``q`` normalised, its scalar part made non-negative."""
    inv = 1.0 / math.sqrt(q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3])
    if q[0] < 0.0:
        inv = -inv
    return (q[0] * inv, q[1] * inv, q[2] * inv, q[3] * inv)
