"""
GNSS position/velocity fix simulator (loosely coupled measurements) with faults.

Epochs are stamped at t0 + k / rate (t0 = first truth sample) and the truth is interpolated
there (cubic Hermite, `Truth.interpolate`).  The antenna sits at the FRD lever arm l from the
IMU:

    r_a^e = r_b^e + C_n^e C_b^n l                                   (antenna position)
    v_a^n = v_b^n + C_b^n (omega_eb_b x l),  omega_eb_b = omega_ib_b - C_n^b omega_ie_n
                                                                    (antenna velocity)

(the second is C_b^n (omega_nb_b x l) plus the tiny transport-rate term omega_en_n x C_b^n l).
Position errors are drawn in the local NED frame [m] and applied through ECEF, so the reported
(lat, lon, h) are exact to the drawn error.  The reported covariance is the honest nominal one,
diag(sigma_h^2, sigma_h^2, sigma_v^2): faults are *not* reflected in it.  Velocity noise is
white and unaffected by the position faults.

Correlated fix errors (``gm_sigma_h``, ``gm_sigma_v``, ``gm_time``): a first-order
Gauss-Markov part added to the white noise, as single-point fixes have from multipath and
the atmosphere (about 1 m over about 60 s).  The reported covariance stays the white part's,
as receivers report it (``gm_in_covariance``: the marginal one); the part is drawn from its
own generator, so the other draws of a seed do not change.
"""

import dataclasses

from gnss_ins_fusion.core.nav import earth
from gnss_ins_fusion.sim.imu_errors import gauss_markov
import numpy as np


@dataclasses.dataclass
class GnssConfig:
    """
    GNSS receiver model.  Times are on the truth clock [s].

    rate        fix rate [Hz]
    sigma_h     horizontal position noise per axis (N and E) [m]
    sigma_v     vertical position noise [m]
    sigma_vel   velocity noise per NED axis [m/s]
    lever_arm   antenna position in the IMU body frame, FRD (3,) [m]
    latency     arrival time - measurement stamp [s]
    corr_time   position-noise correlation time [s] (first-order Gauss-Markov, stationary
                std sigma_h/sigma_v); 0 = white
    gm_sigma_h  stationary std of an added Gauss-Markov position error per horizontal axis
                [m] (0: none); not in the reported covariance
    gm_sigma_v  the same vertically [m]
    gm_time     its correlation time [s]
    gm_in_covariance  report the marginal covariance (white + Gauss-Markov variances)
                instead of the white part's
    outages     ((t0, t1), ...): no epochs with t0 <= t < t1
    steps       ((t0, t1, offset_ned (3,) [m]), ...): constant position offset
    ramps       ((t0, t1, rate [m/s], direction_ned (3,)), ...): offset growing at ``rate``
                along the unit ``direction`` from 0 at t0
    bursts      ((t0, t1, probability, sigma [m]), ...): multipath-like, each epoch in the
                window gets extra N(0, sigma^2) noise on all three axes with ``probability``
    """

    rate: float = 5.0
    sigma_h: float = 1.5
    sigma_v: float = 3.0
    sigma_vel: float = 0.1
    lever_arm: tuple = (0.0, 0.0, 0.0)
    latency: float = 0.0
    corr_time: float = 0.0
    gm_sigma_h: float = 0.0
    gm_sigma_v: float = 0.0
    gm_time: float = 60.0
    gm_in_covariance: bool = False
    outages: tuple = ()
    steps: tuple = ()
    ramps: tuple = ()
    bursts: tuple = ()

    def replace(self, **changes):
        """Return a copy with some fields changed."""
        return dataclasses.replace(self, **changes)


@dataclasses.dataclass
class GnssData:
    """
    Simulated GNSS fixes, M epochs (after outages).

    t (M,) measurement stamps [s]; arrival_t (M,) = t + latency [s];
    lat, lon (M,) [rad], h (M,) [m]: measured antenna position;
    pos_cov_ned (M,3,3) [m^2] reported; vel_ned (M,3) [m/s] measured antenna velocity;
    vel_cov_ned (M,3,3) [m^2/s^2]; fault (M,) bool: a step/ramp/burst affected the epoch;
    true_lat, true_lon, true_h (M,), true_vel_ned (M,3): the true antenna position/velocity;
    pos_error_ned (M,3) [m]: the total error added (noise + faults); config: the GnssConfig.
    """

    t: np.ndarray
    arrival_t: np.ndarray
    lat: np.ndarray
    lon: np.ndarray
    h: np.ndarray
    pos_cov_ned: np.ndarray
    vel_ned: np.ndarray
    vel_cov_ned: np.ndarray
    fault: np.ndarray
    true_lat: np.ndarray
    true_lon: np.ndarray
    true_h: np.ndarray
    true_vel_ned: np.ndarray
    pos_error_ned: np.ndarray
    config: GnssConfig = None

    def __len__(self):
        return len(self.t)


def epoch_times(truth, rate):
    """Stamps t0 + k / rate inside [t0, t_end] (t0, t_end: first/last truth sample) [s]."""
    t0, t1 = float(truth.t[0]), float(truth.t[-1])
    n = int(np.floor((t1 - t0) * rate + 1e-9)) + 1
    return t0 + np.arange(n) / rate


def antenna_truth(tr, lever_arm):
    """Return the true antenna (lat, lon, h, vel_ned) for an (interpolated) Truth ``tr``."""
    lever = np.asarray(lever_arm, dtype=float)
    mat_nb = tr.mat_nb
    r_e = earth.lla_to_ecef(tr.lat, tr.lon, tr.h)
    mat_en = np.array([earth.mat_en(la, lo) for la, lo in zip(tr.lat, tr.lon)])
    w_ie = np.array([earth.earth_rate_ned(la) for la in tr.lat])
    # r_a^e = r_b^e + C_n^e C_b^n l
    lever_n = mat_nb @ lever
    lat, lon, h = earth.ecef_to_lla(r_e + np.einsum('mij,mj->mi', mat_en, lever_n))
    # omega_eb_b = omega_ib_b - C_n^b omega_ie_n;  v_a = v + C_b^n (omega_eb_b x l)
    w_eb = tr.omega_ib_b - np.einsum('mji,mj->mi', mat_nb, w_ie)
    vel = tr.vel_ned + np.einsum('mij,mj->mi', mat_nb, np.cross(w_eb, lever))
    return lat, lon, h, vel, mat_en


def _fault_offsets(t, cfg, rng):
    """Fault position offsets (M,3) NED [m] and the per-epoch fault flag (M,)."""
    off = np.zeros((len(t), 3))
    flag = np.zeros(len(t), dtype=bool)
    for t0, t1, offset in cfg.steps:
        on = (t >= t0) & (t < t1)
        off[on] += np.asarray(offset, dtype=float)
        flag |= on
    for t0, t1, rate, direction in cfg.ramps:
        on = (t >= t0) & (t < t1)
        d = np.asarray(direction, dtype=float)
        off[on] += rate * (t[on] - t0)[:, None] * (d / np.linalg.norm(d))
        flag |= on
    for t0, t1, prob, sigma in cfg.bursts:
        hit = rng.random(len(t)) < prob               # drawn for every epoch: deterministic
        extra = sigma * rng.standard_normal((len(t), 3))
        on = (t >= t0) & (t < t1) & hit
        off[on] += extra[on]
        flag |= on
    return off, flag


def simulate_gnss(truth, config=None, seed=0):
    """
    Simulate GNSS fixes of the antenna along ``truth``.

    Parameters
    ----------
    truth : Truth
        The vehicle's true trajectory.
    config : GnssConfig, optional
        The receiver's rates, noise and outages (default `GnssConfig()`).
    seed : int or None
        Seed of ``np.random.SeedSequence``; noise for every nominal epoch is drawn before the
        outages are removed, so an outage does not change the other epochs.

    Returns
    -------
    GnssData

    """
    cfg = GnssConfig() if config is None else config
    t = epoch_times(truth, cfg.rate)
    tr = truth.interpolate(t)
    lat_a, lon_a, h_a, vel_a, mat_en = antenna_truth(tr, cfg.lever_arm)
    # (spawn(4)'s first three children are spawn(3)'s: the correlated part changes no draw)
    rng_pos, rng_vel, rng_fault, rng_gm = (np.random.default_rng(s)
                                           for s in np.random.SeedSequence(seed).spawn(4))
    m = len(t)
    sig = np.array([cfg.sigma_h, cfg.sigma_h, cfg.sigma_v])
    if cfg.corr_time > 0.0:
        noise = gauss_markov(rng_pos, t, 1.0, cfg.corr_time) * sig
    else:
        noise = rng_pos.standard_normal((m, 3)) * sig
    if cfg.gm_sigma_h > 0.0 or cfg.gm_sigma_v > 0.0:
        # x_k+1 = phi x_k + sigma sqrt(1 - phi^2) w_k  (`imu_errors.gauss_markov`)
        noise = noise + gauss_markov(rng_gm, t, 1.0, cfg.gm_time) * np.array(
            [cfg.gm_sigma_h, cfg.gm_sigma_h, cfg.gm_sigma_v])
    reported_gm = (np.array([cfg.gm_sigma_h, cfg.gm_sigma_h, cfg.gm_sigma_v])
                   if cfg.gm_in_covariance else np.zeros(3))
    fault_off, fault = _fault_offsets(t, cfg, rng_fault)
    err = noise + fault_off
    r_e = earth.lla_to_ecef(lat_a, lon_a, h_a) + np.einsum('mij,mj->mi', mat_en, err)
    lat, lon, h = earth.ecef_to_lla(r_e)
    vel = vel_a + cfg.sigma_vel * rng_vel.standard_normal((m, 3))
    keep = np.ones(m, dtype=bool)
    for t0, t1 in cfg.outages:
        keep &= ~((t >= t0) & (t < t1))
    k = np.count_nonzero(keep)
    return GnssData(
        t=t[keep], arrival_t=t[keep] + cfg.latency, lat=lat[keep], lon=lon[keep], h=h[keep],
        pos_cov_ned=np.tile(np.diag(sig ** 2 + reported_gm ** 2), (k, 1, 1)), vel_ned=vel[keep],
        vel_cov_ned=np.tile(np.eye(3) * cfg.sigma_vel ** 2, (k, 1, 1)), fault=fault[keep],
        true_lat=lat_a[keep], true_lon=lon_a[keep], true_h=h_a[keep],
        true_vel_ned=vel_a[keep], pos_error_ned=err[keep], config=cfg)
