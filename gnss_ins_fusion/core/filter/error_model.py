"""
INS error dynamics: the continuous F, the noise G Qc G^T, and their discretisation.

Error = estimate - truth, position error in NED metres, phi-angle attitude error (see
`gnss_ins_fusion.core.nav.state`).  With the sensor model measured = (1 + s) true + b + w, the
compensated-sensor errors are  df^b = -dba - diag(f^b) dsa - w_a  and
dw_ib^b = -dbg - diag(w_ib^b) dsg - w_g.  The error equations [Shin eq. 2.64-2.66;
Groves Sec. 14.2.4] are

    d(dr)/dt  = F_rr dr + dv
    d(dv)/dt  = C_b^n df^b + [f^n x] phi - [(2 w_ie + w_en) x] dv
                + [v x] (2 dw_ie + dw_en) + dg
    d(phi)/dt = -[w_in x] phi + dw_in - C_b^n dw_ib^b

where dw_ie and dw_en are the rate perturbations caused by dr (and dv) through the geodetic
relations, and dg = (0, 0, 2 g / (R + h) dr_D) is the height-gravity coupling.  F_rr follows
from differentiating dr_N = (R_M+h) dlat, dr_E = (R_N+h) cos(lat) dlon, dr_D = -dh along
the trajectory (derivation in the docstring of `_position_block`).  Biases and scale
factors are first-order Gauss-Markov processes; the lever arm is a random constant; the
receiver clock is a bias-drift pair; the IMU-to-vehicle mounting error is a random constant
with a small random walk (``mount_psd``: a mounting that settles or flexes), so its F rows
are zero; so is the wheel-odometry scale factor (``odo_scale_psd``: tyre wear, pressure and
load change the rolling radius slowly) [Groves 2nd ed. Sec. 16.3].  The correlated GNSS fix
error (``GPOS``) is a first-order Gauss-Markov process per NED axis, d(db)/dt = -db / tau +
w, E[w w] = 2 sigma_k^2 / tau [Brown & Hwang, Sec. 8.2 (coloured measurement noise by state
augmentation); Groves Sec. 14.3]: its sigmas follow the fixes' reported covariance
(`gnss_ins_fusion.core.filter.fix_error`).
"""

import dataclasses
import math

from gnss_ins_fusion.core.nav import earth, units
import numpy as np

INF = math.inf


@dataclasses.dataclass(frozen=True)
class ProcessNoise:
    """
    Continuous-time noise parameters, SI (build with `from_spec` from datasheet units).

    gyro_psd, accel_psd: white-noise spectral densities [rad^2/s], [m^2/s^3];
    *_bias_sigma, *_scale_sigma: Gauss-Markov steady-state sigmas [rad/s], [m/s^2], [-];
    *_tau: correlation times [s] (inf: random constant);
    lever_arm_psd [m^2/s]; clock_bias_psd [m^2/s], clock_drift_psd [m^2/s^3];
    mount_psd [rad^2/s] (random walk of the mounting angles); odo_scale_psd [1/s] (random
    walk of the wheel-odometry scale factor, ``ODOSF``); time_offset_psd [s^2/s]
    (random walk of the IMU-GNSS time offset, ``TOFF``: its error dynamics are F = 0);
    fix_error_tau [s], fix_error_var (3,) [m^2]: the correlation time and the steady-state
    variances (N, E, D) of the ``GPOS`` Gauss-Markov states.
    """

    gyro_psd: float
    accel_psd: float
    gyro_bias_sigma: float
    gyro_bias_tau: float
    accel_bias_sigma: float
    accel_bias_tau: float
    gyro_scale_sigma: float
    accel_scale_sigma: float
    scale_tau: float
    lever_arm_psd: float
    clock_bias_psd: float
    clock_drift_psd: float
    mount_psd: float
    # the wheel-odometry scale factor (ODOSF): a random walk (0: a random constant), F = 0
    odo_scale_psd: float = 0.0
    time_offset_psd: float = 0.0
    fix_error_tau: float = INF
    fix_error_var: tuple = (0.0, 0.0, 0.0)

    @staticmethod
    def from_spec(spec, clock_bias_psd=0.0, clock_drift_psd=0.0, lever_arm_psd=0.0,
                  mount_psd=0.0, time_offset_psd=0.0, fix_error_tau=INF):
        """Noise of an `ImuSpec` (datasheet units) converted to SI by `units`."""
        return ProcessNoise(
            gyro_psd=units.arw_to_si(spec.arw) ** 2,
            accel_psd=units.vrw_to_si(spec.vrw) ** 2,
            gyro_bias_sigma=units.deg_per_h_to_si(spec.gyro_bias_instability),
            gyro_bias_tau=spec.gyro_bias_corr_time,
            accel_bias_sigma=units.mg_to_si(spec.accel_bias_instability),
            accel_bias_tau=spec.accel_bias_corr_time,
            gyro_scale_sigma=units.ppm_to_si(spec.gyro_scale_factor),
            accel_scale_sigma=units.ppm_to_si(spec.accel_scale_factor),
            scale_tau=spec.scale_factor_corr_time,
            lever_arm_psd=lever_arm_psd,
            clock_bias_psd=clock_bias_psd,
            clock_drift_psd=clock_drift_psd,
            mount_psd=mount_psd,
            time_offset_psd=time_offset_psd,
            fix_error_tau=fix_error_tau)


def _gm_psd(sigma, tau):
    """Driving-noise density of a first-order Gauss-Markov process: 2 sigma^2 / tau."""
    return 0.0 if math.isinf(tau) else 2.0 * sigma * sigma / tau


def _gm_rate(tau):
    """-1/tau, the GM process's F entry (0 for a random constant)."""
    return 0.0 if math.isinf(tau) else -1.0 / tau


def _position_block(lat, h, vel, r_m, r_n):
    """
    F_rr and F_rv: the values of their non-zero entries, in the order of `_entries`.

    d(dr_N)/dt = dv_N - v_D/(R_M+h) dr_N + v_N/(R_M+h) dr_D
    d(dr_E)/dt = dv_E + v_E tan/(R_M+h) dr_N - (v_D/(R_N+h) + v_N tan/(R_M+h)) dr_E
                 + v_E/(R_N+h) dr_D
    d(dr_D)/dt = dv_D
    (from dr_N = (R_M+h) dlat etc. with dlat/dt = v_N/(R_M+h), dlon/dt = v_E/((R_N+h) cos),
    dh/dt = -v_D; the slow variation of R_M, R_N with latitude is neglected.)
    """
    vn, ve, vd = vel
    rmh, rnh = r_m + h, r_n + h
    tl = math.tan(lat)
    return [-vd / rmh, vn / rmh, ve * tl / rmh, -(vd / rnh + vn * tl / rmh), ve / rnh,
            1.0, 1.0, 1.0]


def continuous_model(idx, lat, h, vel, quat_nb, f_b, w_b, noise, out_F=None):
    """Continuous F (dim x dim) and the noise covariance rate G Qc G^T (dim x dim)."""
    F = system_matrix(idx, lat, h, vel, quat_nb, f_b, w_b, noise, out_F)
    return F, noise_rate(idx, noise)


def system_matrix(idx, lat, h, vel, quat_nb, f_b, w_b, noise, out_F=None):
    """
    Continuous-time error dynamics matrix F (dim x dim).

    Parameters
    ----------
    idx : StateIndex
        The error-state layout.
    lat, h : float
        Latitude [rad], height [m] (mid-interval).
    vel : (3,) float
        NED velocity [m/s].
    quat_nb : (4,) float
        Attitude, FRD body to NED.
    f_b, w_b : (3,) float
        Mean compensated specific force [m/s^2] and rate [rad/s], FRD.
    noise : ProcessNoise
        The sensor-error processes (correlation times of the Gauss-Markov states).
    out_F : ndarray, optional
        A (dim, dim) array to overwrite (avoids an allocation).

    Notes
    -----
    The entries are computed with floats and written by one numpy assignment (`_entries`):
    it runs at every covariance epoch and measurement.

    """
    n = idx.dim
    F = out_F if out_F is not None else np.empty((n, n))
    F.fill(0.0)
    vn, ve, vd = float(vel[0]), float(vel[1]), float(vel[2])
    r_m, r_n = earth.radii(lat)
    rmh, rnh = r_m + h, r_n + h
    sl, cl = math.sin(lat), math.cos(lat)
    tl = sl / cl
    W = earth.OMEGA_IE
    # C_b^n as float rows (`quat_to_mat`'s expressions) and f^n = C_b^n f^b, in floats
    m = _rows(quat_nb)
    fb = [float(f_b[0]), float(f_b[1]), float(f_b[2])]
    f_n0, f_n1, f_n2 = (row[0] * fb[0] + row[1] * fb[1] + row[2] * fb[2] for row in m)
    g = earth.gravity(lat, h)
    # w_ie^n, w_en^n [Groves eq. 5.41, 5.44]
    wie0, wie2 = W * cl, -W * sl
    wen0, wen1, wen2 = ve / rnh, -vn / rmh, -ve * tl / rnh

    # Rate perturbations from position, dlat = dr_N/(R_M+h), dh = -dr_D:
    #   d w_ie / d(dr):  rows (N, E, D), only the dr_N column: W (-sin, 0, -cos) / (R_M+h)
    ie_n0, ie_n2 = -W * sl / rmh, -W * cl / rmh
    #   d w_en / d(dr):  (0, 0, v_E/(R_N+h)^2), (0, 0, -v_N/(R_M+h)^2),
    #                    (-v_E/((R_N+h) cos^2 (R_M+h)), 0, -v_E tan/(R_N+h)^2)
    en_02, en_12 = ve / rnh ** 2, -vn / rmh ** 2
    en_20, en_22 = -ve / (rnh * cl * cl) / rmh, -ve * tl / rnh ** 2
    #   d w_en / d v:  (0, 1/(R_N+h), 0), (-1/(R_M+h), 0, 0), (0, -tan/(R_N+h), 0)
    env_01, env_10, env_21 = 1.0 / rnh, -1.0 / rmh, -tl / rnh
    # d(dv)/dt from dr: [v x] (2 dw_ie + dw_en) + dg;  A = 2 a_ie + a_en_r has the entries
    # A00, A02, A12, A20, A22 (the rest zero);  [v x] A written out
    A00, A20 = 2.0 * ie_n0, 2.0 * ie_n2 + en_20
    A02, A12, A22 = en_02, en_12, en_22
    # d(dv)/dt from dv: [v x] dw_en/dv - [(2 w_ie + w_en) x], written out
    c0, c1, c2 = 2.0 * wie0 + wen0, wen1, 2.0 * wie2 + wen2
    # d(phi)/dt = -[w_in x] phi + dw_in
    w_in0, w_in1, w_in2 = -(wie0 + wen0), -wen1, -(wie2 + wen2)
    # the entries in the order of `_entries` (one numpy assignment, not one per entry)
    vals = _position_block(lat, h, (vn, ve, vd), r_m, r_n) + [
        ve * A20, -vd * A12 + ve * A22, vd * A00 - vn * A20, vd * A02 - vn * A22, -ve * A00,
        -ve * A02 + vn * A12 + 2.0 * g / (math.sqrt(r_m * r_n) + h),
        -vd * env_10, ve * env_21 + c2, -c1, -c2, vd * env_01 - vn * env_21, c0,
        vn * env_10 + c1, -ve * env_01 - c0,
        # [f^n x] phi
        -f_n2, f_n1, f_n2, -f_n0, -f_n1, f_n0,
        -w_in2, w_in1, w_in2, -w_in0, -w_in1, w_in0,
        ie_n0, en_02, en_12, ie_n2 + en_20, en_22, env_01, env_10, env_21]
    # sensor errors: C df^b = -C dba - C diag(f) dsa ;  -C dw_ib = C dbg + C diag(w) dsg
    vals += [-x for row in m for x in row]
    vals += [x for row in m for x in row]
    rg, ra = _gm_rate(noise.gyro_bias_tau), _gm_rate(noise.accel_bias_tau)
    vals += [rg, rg, rg, ra, ra, ra]
    if idx.SG is not None:
        wb = [float(x) for x in w_b]
        vals += [-x * fb[j] for row in m for j, x in enumerate(row)]
        vals += [x * wb[j] for row in m for j, x in enumerate(row)]
        rs = _gm_rate(noise.scale_tau)
        vals += [rs] * 6
    if idx.CLK is not None:
        vals.append(1.0)
    if idx.GPOS is not None:
        vals += [_gm_rate(noise.fix_error_tau)] * 3
    F.flat[_entries(idx)] = vals
    return F


def _rows(quat_nb):
    """Return C_b^n of ``quat_nb`` as three row lists of floats [Groves eq. 2.34]."""
    w, x, y, z = (float(v) for v in quat_nb)
    return [[w * w + x * x - y * y - z * z, 2.0 * (x * y - w * z), 2.0 * (x * z + w * y)],
            [2.0 * (x * y + w * z), w * w - x * x + y * y - z * z, 2.0 * (y * z - w * x)],
            [2.0 * (x * z - w * y), 2.0 * (y * z + w * x), w * w - x * x - y * y + z * z]]


# layout key -> flat indices of the entries `system_matrix` writes; None -> (the layout of
# the latest call, its indices): the key is built only for another layout object
_ENTRIES = {}


def _entries(idx):
    """Flat indices into F (row-major) of the entries `system_matrix` writes, in its order."""
    last = _ENTRIES.get(None)
    if last is not None and last[0] is idx:
        return last[1]          # the layout of the previous call (one per engine)
    key = (idx.dim, idx.POS.start, idx.VEL.start, idx.ATT.start, idx.BG.start, idx.BA.start,
           None if idx.SG is None else (idx.SG.start, idx.SA.start),
           None if idx.CLK is None else idx.CLK.start,
           None if idx.GPOS is None else idx.GPOS.start)
    ix = _ENTRIES.get(key)
    if ix is not None:
        _ENTRIES[None] = (idx, ix)
        return ix
    n, p, v, a = idx.dim, idx.POS.start, idx.VEL.start, idx.ATT.start
    rc = [(p, p), (p, p + 2), (p + 1, p), (p + 1, p + 1), (p + 1, p + 2),
          (p, v), (p + 1, v + 1), (p + 2, v + 2),
          (v, p), (v, p + 2), (v + 1, p), (v + 1, p + 2), (v + 2, p), (v + 2, p + 2),
          (v, v), (v, v + 1), (v, v + 2), (v + 1, v), (v + 1, v + 1), (v + 1, v + 2),
          (v + 2, v), (v + 2, v + 1)]
    rc += _skew_entries(v, a) + _skew_entries(a, a)
    rc += [(a, p), (a, p + 2), (a + 1, p + 2), (a + 2, p), (a + 2, p + 2),
           (a, v + 1), (a + 1, v), (a + 2, v + 1)]
    rc += _block_entries(v, idx.BA.start) + _block_entries(a, idx.BG.start)
    bg, ba = idx.BG.start, idx.BA.start
    rc += [(bg + k, bg + k) for k in range(3)] + [(ba + k, ba + k) for k in range(3)]
    if idx.SG is not None:
        sg, sa = idx.SG.start, idx.SA.start
        rc += _block_entries(v, sa) + _block_entries(a, sg)
        rc += [(sg + k, sg + k) for k in range(3)] + [(sa + k, sa + k) for k in range(3)]
    if idx.CLK is not None:
        rc.append((idx.CLK.start, idx.CLK.start + 1))
    if idx.GPOS is not None:
        rc += [(idx.GPOS.start + k, idx.GPOS.start + k) for k in range(3)]
    if len(set(rc)) != len(rc):
        raise AssertionError('system_matrix writes an entry twice')
    ix = _ENTRIES[key] = np.array([r * n + c for r, c in rc], dtype=np.intp)
    _ENTRIES[None] = (idx, ix)
    return ix


def _skew_entries(r, c):
    """(row, column) of [w x] at F[r:r+3, c:c+3], in the order of w's entries in the values."""
    return [(r, c + 1), (r, c + 2), (r + 1, c), (r + 1, c + 2), (r + 2, c), (r + 2, c + 1)]


def _block_entries(r, c):
    """(row, column) of the 3x3 block at F[r:r+3, c:c+3], row-major."""
    return [(r + i, c + j) for i in range(3) for j in range(3)]


def noise_rate(idx, noise):
    """
    G Qc G^T for the layout [Shin eq. 2.70]: white sensor noise rotated into n, GM drives.

    With the same density on every sensor axis C diag(q) C^T = q I, so the result does not
    depend on the attitude and can be computed once.
    """
    n = idx.dim
    q = np.zeros((n, n))
    # C diag(q) C^T = q I for isotropic noise (same density on every axis)
    for k in range(3):
        q[idx.VEL.start + k, idx.VEL.start + k] = noise.accel_psd
        q[idx.ATT.start + k, idx.ATT.start + k] = noise.gyro_psd
        q[idx.BG.start + k, idx.BG.start + k] = _gm_psd(noise.gyro_bias_sigma, noise.gyro_bias_tau)
        q[idx.BA.start + k, idx.BA.start + k] = _gm_psd(noise.accel_bias_sigma,
                                                        noise.accel_bias_tau)
    if idx.SG is not None:
        for k in range(3):
            q[idx.SG.start + k, idx.SG.start + k] = _gm_psd(noise.gyro_scale_sigma,
                                                            noise.scale_tau)
            q[idx.SA.start + k, idx.SA.start + k] = _gm_psd(noise.accel_scale_sigma,
                                                            noise.scale_tau)
    if idx.LEVER is not None:
        for k in range(3):
            q[idx.LEVER.start + k, idx.LEVER.start + k] = noise.lever_arm_psd
    if idx.CLK is not None:
        q[idx.CLK.start, idx.CLK.start] = noise.clock_bias_psd
        q[idx.CLK.start + 1, idx.CLK.start + 1] = noise.clock_drift_psd
    if idx.MOUNT is not None:
        for k in range(idx.MOUNT.start, idx.MOUNT.stop):
            q[k, k] = noise.mount_psd
    if idx.ODOSF is not None:
        q[idx.ODOSF.start, idx.ODOSF.start] = noise.odo_scale_psd
    if idx.TOFF is not None:
        q[idx.TOFF.start, idx.TOFF.start] = noise.time_offset_psd
    if idx.GPOS is not None:
        for k in range(3):
            q[idx.GPOS.start + k, idx.GPOS.start + k] = _gm_psd(
                math.sqrt(noise.fix_error_var[k]), noise.fix_error_tau)
    return q


def discretize(F, gqg, dt, eye=None, gqg_diag=None):
    """
    Second-order transition matrix and trapezoidal process noise [Shin eq. 2.71-2.72].

    Phi = I + F dt + (F dt)^2 / 2
    Qd  = (Phi G Qc G^T Phi^T + G Qc G^T) dt / 2

    ``gqg_diag``: the diagonal of ``gqg`` when that is diagonal (`noise_rate` builds it so):
    Phi G Qc G^T is then Phi with its columns scaled, the same numbers as the product (each
    entry one nonzero term) without its n^3 operations.
    """
    n = F.shape[0]
    fdt = F * dt
    # (the same operations in place: no temporaries)
    half_sq = fdt @ fdt
    half_sq *= 0.5
    phi = (np.eye(n) if eye is None else eye) + fdt
    phi += half_sq
    qd = (phi @ gqg if gqg_diag is None else phi * gqg_diag) @ phi.T
    qd += gqg
    qd *= 0.5 * dt
    return phi, qd
