"""
The propagator: strapdown mechanization sample by sample and the covariance accumulation.

Each IMU interval is integrated from the trapezoidal increments of the compensated rates
(`strapdown.step`, with the previous interval's increments for coning and sculling); the
increments are summed until the next covariance epoch, whose transition matrix is that of
the mean specific force and rate over the interval [Groves Sec. 14.2.6].  Plain floats on
purpose (the per-sample path).
"""

from gnss_ins_fusion.core.engine.nominal import ACCEL_LOWPASS
from gnss_ins_fusion.core.filter import error_model
from gnss_ins_fusion.core.nav import strapdown
from gnss_ins_fusion.core.nav.strapdown import PVA_HEIGHT, PVA_LAT, PVA_QUAT, PVA_VEL
import numpy as np

ZERO3 = (0.0, 0.0, 0.0)


class Propagator:
    """Mechanization state between samples and the covariance accumulator."""

    __slots__ = ('nominal', 't', 'last', 'last_held', 'dth_prev', 'dv_prev', 'dt_prev',
                 'acc_w0', 'acc_w1', 'acc_w2', 'acc_f0', 'acc_f1', 'acc_f2', 'acc_dt',
                 'acc_limit', 'idx', 'noise', 'gqg', 'gqg_diag', 'mat_f', 'eye',
                 'q_scale', 'white_psd', 'cov_cache')
    # restored from a checkpoint (with the nominal state and the time)
    SAVED = ('last', 'last_held', 'dth_prev', 'dv_prev', 'dt_prev', 'white_psd')

    def __init__(self, cfg, idx):
        self.nominal = None         # `Nominal`, while navigating
        self.t = None               # time of the navigation solution [s]
        self.last = None            # last raw sample (t, w, f) as float tuples
        self.last_held = False      # ``last`` is the previous rates held to ``t``
        self.dth_prev = self.dv_prev = ZERO3   # previous interval's increments
        self.dt_prev = 0.0
        self.acc_limit = 2.0 * cfg.cov_interval    # longest linearisation interval
        self.idx, self.noise = idx, cfg.noise
        # G Qc G^T does not depend on the state for isotropic sensor noise: computed once
        self.gqg = error_model.noise_rate(idx, cfg.noise)
        # diagonal (white noise isotropic per sensor, independent drives): its diagonal, a
        # view that follows every change of gqg (`set_q_scale` writes the diagonal only)
        self.gqg_diag = self.gqg.diagonal()
        if np.count_nonzero(self.gqg) > np.count_nonzero(self.gqg_diag):
            self.gqg_diag = None    # (a correlated noise model: the full product)
        self.q_scale = 1.0
        self.white_psd = (cfg.noise.accel_psd, cfg.noise.gyro_psd)   # (`set_white_psd`)
        self.mat_f = np.zeros((idx.dim, idx.dim))
        self.eye = np.eye(idx.dim)
        self.cov_cache = None       # (P it came from, time, P at that time) of covariance_now
        self.reset_accumulator()

    def set_q_scale(self, scale):
        """
        Scale the white-noise densities (VRW, ARW) in G Qc G^T by ``scale`` (adaptive Q).

        In place, at a measurement (never per sample); the Gauss-Markov drives are kept.
        """
        idx, gqg = self.idx, self.gqg
        v, a = idx.VEL.start, idx.ATT.start
        accel_psd, gyro_psd = self.white_psd
        for k in range(3):
            gqg[v + k, v + k] = accel_psd * scale
            gqg[a + k, a + k] = gyro_psd * scale
        self.q_scale = scale

    def set_white_psd(self, accel_psd, gyro_psd):
        """
        Raise the white-noise densities to at least these [m^2/s^3], [rad^2/s] (`rest_noise`).

        Never below the configured ``imu.*`` figures; the adaptive scale applies on top.
        """
        self.white_psd = (max(self.noise.accel_psd, accel_psd),
                          max(self.noise.gyro_psd, gyro_psd))
        self.set_q_scale(self.q_scale)

    def start(self, nominal, t):
        """Start from ``nominal`` at ``t`` (no previous interval)."""
        self.nominal = nominal
        self.dth_prev = self.dv_prev = ZERO3
        self.dt_prev = 0.0
        self.t = t
        self.reset_accumulator()

    def reset_accumulator(self):
        """Start a new linearisation interval."""
        # the sums of the angular and velocity increments (attributes, not a list: fewer
        # operations per sample)
        self.acc_w0 = self.acc_w1 = self.acc_w2 = self.acc_f0 = self.acc_f1 = self.acc_f2 = 0.0
        self.acc_dt = 0.0

    def interpolate(self, tm, t1, w1, f1):
        """Rates at tm, linearly between the last sample and (t1, w1, f1)."""
        t0, w0, f0 = self.last
        a = (tm - t0) / (t1 - t0)
        b = 1.0 - a
        return ((b * w0[0] + a * w1[0], b * w0[1] + a * w1[1], b * w0[2] + a * w1[2]),
                (b * f0[0] + a * f1[0], b * f0[1] + a * f1[1], b * f0[2] + a * f1[2]))

    def propagate(self, t, w, f):
        """
        Mechanize from the last sample to (t, w, f); accumulate for the covariance.

        Returns True when the accumulated interval reached its limit (long split intervals
        or gaps): the caller then propagates the covariance, to keep the linearisation
        interval bounded.
        """
        t0, w0, f0 = self.last
        self.last, self.last_held = (t, w, f), False
        dt = t - t0
        nom = self.nominal
        bg, ba, sg, sa = nom.gyro_bias, nom.accel_bias, nom.gyro_scale, nom.accel_scale
        h = 0.5 * dt
        # compensated increments: (raw - b dt) / (1 + s)  (sensor model of core.state);
        # scale factors all zero (no SG, SA states): the division by 1.0 is x itself
        if sg == ZERO3 and sa == ZERO3:
            dth = ((w0[0] + w[0]) * h - bg[0] * dt, (w0[1] + w[1]) * h - bg[1] * dt,
                   (w0[2] + w[2]) * h - bg[2] * dt)
            dv = ((f0[0] + f[0]) * h - ba[0] * dt, (f0[1] + f[1]) * h - ba[1] * dt,
                  (f0[2] + f[2]) * h - ba[2] * dt)
        else:
            dth = (((w0[0] + w[0]) * h - bg[0] * dt) / (1.0 + sg[0]),
                   ((w0[1] + w[1]) * h - bg[1] * dt) / (1.0 + sg[1]),
                   ((w0[2] + w[2]) * h - bg[2] * dt) / (1.0 + sg[2]))
            dv = (((f0[0] + f[0]) * h - ba[0] * dt) / (1.0 + sa[0]),
                  ((f0[1] + f[1]) * h - ba[1] * dt) / (1.0 + sa[1]),
                  ((f0[2] + f[2]) * h - ba[2] * dt) / (1.0 + sa[2]))
        # previous increments rescaled to this interval's length (irregular sampling; the
        # same interval: themselves, x 1.0 exactly)
        if dt == self.dt_prev:
            dth_p, dv_p = self.dth_prev, self.dv_prev
        elif self.dt_prev > 0.0:
            r = dt / self.dt_prev
            p, u = self.dth_prev, self.dv_prev
            dth_p = (p[0] * r, p[1] * r, p[2] * r)
            dv_p = (u[0] * r, u[1] * r, u[2] * r)
        else:
            dth_p, dv_p = dth, dv
        pva = nom.pva
        new = strapdown.step(pva, nom.vel_prev, dth_p, dv_p, dth, dv, dt)
        nom.vel_prev = pva[PVA_VEL]
        nom.pva = new
        if nom.dv_free is not None:
            nom.add_free_increment(dv)    # the mounting-yaw check's evidence (`mount_yaw`)
        if self.idx.TOFF is not None:
            # the time-offset rows' acceleration (`Nominal.lowpass_velocity`, inlined: the
            # same operations, one call less per sample)
            lp = nom.vel_lp
            a = dt / (ACCEL_LOWPASS + dt)
            nom.vel_lp = (lp[0] + a * (new[3] - lp[0]), lp[1] + a * (new[4] - lp[1]),
                          lp[2] + a * (new[5] - lp[2]))
        self.dth_prev, self.dv_prev, self.dt_prev = dth, dv, dt
        self.t = t
        nom.increments = (dth, dv, dt)     # (`Nominal.rate_comp`, `force_comp`)
        self.acc_w0 += dth[0]
        self.acc_w1 += dth[1]
        self.acc_w2 += dth[2]
        self.acc_f0 += dv[0]
        self.acc_f1 += dv[1]
        self.acc_f2 += dv[2]
        self.acc_dt += dt
        return self.acc_dt >= self.acc_limit

    def pending_transition(self):
        """(Phi, Qd) of the interval accumulated since the last covariance epoch, or None."""
        dt = self.acc_dt
        if dt <= 0.0:
            return None
        inv = 1.0 / dt
        pva = self.nominal.pva
        mat_f = error_model.system_matrix(
            self.idx, pva[PVA_LAT], pva[PVA_HEIGHT], pva[PVA_VEL], pva[PVA_QUAT],
            (self.acc_f0 * inv, self.acc_f1 * inv, self.acc_f2 * inv),
            (self.acc_w0 * inv, self.acc_w1 * inv, self.acc_w2 * inv),
            self.noise, out_F=self.mat_f)
        return error_model.discretize(mat_f, self.gqg, dt, eye=self.eye, gqg_diag=self.gqg_diag)

    def covariance_now(self, P, max_age):
        """
        Return the filter's covariance ``P`` propagated to ``t``: read it, never write it.

        Without moving the covariance epochs (reading must not change what the filter
        computes next).  ``max_age`` > 0 accepts ``P`` itself when its epoch is at most that
        old, or the answer of an earlier call at most ``max_age`` ago for the same ``P``
        (the filter replaces P at every step, never changes it in place).
        """
        if max_age > 0.0 and self.acc_dt < max_age:
            return P
        cache = self.cov_cache
        if (max_age > 0.0 and cache is not None and cache[0] is P
                and 0.0 <= self.t - cache[1] < max_age):
            return cache[2]
        phi_qd = self.pending_transition()
        if phi_qd is None:
            out = P.copy()
        else:
            phi, qd = phi_qd
            out = phi @ P @ phi.T + qd
            out = 0.5 * (out + out.T)
        self.cov_cache = (P, self.t, out)
        return out
