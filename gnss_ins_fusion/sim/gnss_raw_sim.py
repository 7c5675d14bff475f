"""
Raw GNSS observation simulator (pseudorange, pseudorange rate) for tightly coupled fusion.

Each epoch is one observation table (`gnss_ins_fusion.core.gnss.obs_table`) built from a
broadcast constellation (a RINEX navigation file) seen from the true antenna:

    P    = rho + b - c (dt_s - TGD_s) + I (1 + f_I n_s) + T (1 + f_T m_s) + mp_s + e_P
    Pdot = u . (v_s - v) + d - c ddt_s + w_e/c (vs_y x + ys v_x - vs_x y - xs v_y) + e_D

rho is the geometric range from the satellite at transmit time (rotated into the ECEF frame
of reception, Sagnac) to the antenna, b and d the receiver clock bias and drift [m, m/s],
dt_s/ddt_s the broadcast satellite clock, I the Klobuchar ionosphere and T the Saastamoinen/
Niell troposphere (`atmosphere`) with a hidden per-satellite model error (n_s, m_s ~ N(0, 1)),
mp_s a per-satellite first-order Gauss-Markov multipath and e white noise; mp and e grow as
1/sin(el).  These are the models `spp.solve_epoch` removes, so with every error off the
solver recovers the truth exactly (the tests check it to a centimetre).

Epochs are stamped on the truth clock at t0 + k / rate (`gnss_sim.epoch_times`); the true GPS
time of an epoch is gps_start + t.  The table's gps_week/gps_tow are the *receiver* time
gps_start + t + b/c, as a real receiver's time tag carries its clock error.
"""

import dataclasses
import math

from gnss_ins_fusion.core.gnss import atmosphere, gnss_time, obs_table
from gnss_ins_fusion.core.gnss.clock import clock_psd
from gnss_ins_fusion.core.gnss.ephemeris import (C_LIGHT, EphemerisStore, group_delay, OMEGA_E_GPS,
                                                 sagnac_rotate, satellite_state)
from gnss_ins_fusion.core.gnss.rinex_nav import read_nav
from gnss_ins_fusion.core.gnss.spp import day_of_year, FREQ_HZ
from gnss_ins_fusion.core.nav import earth
from gnss_ins_fusion.sim.gnss_sim import antenna_truth, epoch_times
import numpy as np

_OMEGA_E = OMEGA_E_GPS
_FLIGHT = 0.075                 # nominal GPS flight time [s]: first guess, ephemeris choice


@dataclasses.dataclass
class RawGnssConfig:
    """
    Raw GNSS receiver and environment model.  Times are on the truth clock [s].

    See the module docstring for the measurement model; the fields are documented inline.
    """

    rate: float = 1.0                 # epochs per second [Hz]
    nav_file: str = None              # RINEX navigation file with the constellation (required)
    gps_start: float = None           # GPS time [s] of truth time 0 (default: first Toe + 1 h)
    systems: str = 'G'                # systems of the nav file to use (G, E, C, J)
    elevation_mask_deg: float = 10.0
    lever_arm: tuple = (0.0, 0.0, 0.0)   # antenna in the IMU body frame, FRD [m]
    latency: float = 0.0              # arrival - stamp [s]
    sigma_code_zenith: float = 0.5    # white code noise at zenith [m], x 1/sin(el)
    sigma_rate_zenith: float = 0.05   # white pseudorange-rate noise at zenith [m/s], x 1/sin(el)
    multipath_sigma: float = 0.5      # Gauss-Markov multipath stationary std at zenith [m]
    multipath_tau: float = 30.0       # its correlation time [s]
    iono_error_frac: float = 0.2      # true iono = Klobuchar (1 + frac n_s), n_s ~ N(0, 1)
    tropo_error_frac: float = 0.05    # true tropo = model (1 + frac m_s), m_s ~ N(0, 1)
    clock_h0: float = 2e-19           # oscillator Allan coefficient h0 (white frequency) [s]
    clock_h_2: float = 2e-20          # h_-2 (random-walk frequency) [1/s]
    clock_bias0: float = 3e5          # initial receiver clock bias c dt [m]
    clock_drift0: float = 50.0        # initial drift c ddt [m/s]
    clock_jumps: tuple = ()           # ((t, jump [m]), ...): clock resets at truth time t
    windows: tuple = ()               # ((t0, t1, max_sats), ...): keep the max_sats highest
    canyon: tuple = ()                # ((t0, t1, street_az_deg, wall_el_deg), ...): visible
    #                                   when el > wall_el |sin(az - street_az)|
    with_satellite_states: bool = False   # fill sat_x..sat_clock_drift, iono/tropo_delay
    faults: tuple = ()                # ((sat, t0, t1, step [m], ramp [m/s]), ...): a
    #                                   pseudorange fault on one satellite while t0 <= t < t1,
    #                                   step + ramp (t - t0); the rate is not touched

    def replace(self, **changes):
        """Return a copy with some fields changed."""
        return dataclasses.replace(self, **changes)


@dataclasses.dataclass
class RawGnssData:
    """
    Simulated raw observations, M epochs.

    t (M,) epoch stamps on the truth clock [s]; arrival_t (M,) = t + latency [s];
    t_gpst (M,) the true GPS time of each epoch [s]; tables: M observation tables
    (`obs_table.DTYPE`, rows by satellite id, gps_week/gps_tow the receiver time);
    clock_bias (M,) true c dt [m]; clock_drift (M,) true c ddt [m/s]; n_visible (M,) rows per
    table; antenna_ecef (M, 3) [m] and antenna_vel_ecef (M, 3) [m/s] the true antenna;
    elevation, azimuth: M arrays (one value per row) [rad]; config; store: the
    `EphemerisStore` used; iono: the navigation header's Klobuchar coefficients.
    """

    t: np.ndarray
    arrival_t: np.ndarray
    t_gpst: np.ndarray
    tables: list
    clock_bias: np.ndarray
    clock_drift: np.ndarray
    n_visible: np.ndarray
    antenna_ecef: np.ndarray
    antenna_vel_ecef: np.ndarray
    elevation: list
    azimuth: list
    config: RawGnssConfig
    store: object
    iono: dict

    def __len__(self):
        return len(self.t)


def _clock(rng, t, cfg):
    """Draw the true receiver clock bias (M,) [m] and drift (M,) [m/s] at the epochs ``t``."""
    q_b, q_d = clock_psd(cfg.clock_h0, cfg.clock_h_2)
    dt = np.diff(t)
    n_d, n_b = rng.standard_normal((2, len(dt)))
    # b_k+1 = b_k + d_k dt + w_b,  d_k+1 = d_k + w_d,  cov(w_b, w_d) = Q(dt) [Brown & Hwang
    # sec. 9.3]; drawn as w_d = sqrt(q_d dt) n_d, w_b = w_d dt/2 + sqrt(q_b dt + q_d dt^3/12) n_b
    w_d = np.sqrt(q_d * dt) * n_d
    w_b = 0.5 * dt * w_d + np.sqrt(q_b * dt + q_d * dt ** 3 / 12.0) * n_b
    drift = cfg.clock_drift0 + np.r_[0.0, np.cumsum(w_d)]
    bias = cfg.clock_bias0 + np.r_[0.0, np.cumsum(drift[:-1] * dt + w_b)]
    for t_jump, jump in cfg.clock_jumps:
        bias[t >= t_jump] += jump
    return bias, drift


def _multipath(rng, t, n_sat, tau):
    """
    Draw unit-variance first-order Gauss-Markov sequences (M, n_sat), one per satellite.

    x_k+1 = phi x_k + sqrt(1 - phi^2) w_k, phi = exp(-dt / tau), x_0 ~ N(0, 1).
    """
    w = rng.standard_normal((len(t), n_sat))
    out = np.empty_like(w)
    out[0] = w[0]
    phi = np.exp(-np.diff(t) / tau) if tau > 0.0 else np.zeros(len(t) - 1)
    for k in range(len(t) - 1):
        out[k + 1] = phi[k] * out[k] + math.sqrt(1.0 - phi[k] ** 2) * w[k + 1]
    return out


def _transmit(eph, t_rx, r_rx):
    """
    Satellite at the transmission of the signal received at true GPS time ``t_rx`` by ``r_rx``.

    (SatState at T_tx in the frame of T_tx, position and velocity rotated into the frame of t_rx,
    geometric range [m]).
    """
    # light time: |R_z(w_e tau) r_s(t_rx - tau) - r_rx| = c tau, with the Earth's rotation
    # during the flight applied to the satellite [IS-GPS-200 20.3.3.4.3.4]; 3 iterations
    # (each reduces the error by |rho_dot|/c ~ 3e-6)
    tau = _FLIGHT
    for _ in range(3):
        st = satellite_state(eph, t_rx - tau)
        pos, vel = sagnac_rotate(st.pos, st.vel, tau)
        tau = float(np.linalg.norm(pos - r_rx)) / C_LIGHT
    st = satellite_state(eph, t_rx - tau)
    pos, vel = sagnac_rotate(st.pos, st.vel, tau)
    return st, pos, vel, float(np.linalg.norm(pos - r_rx))


def _receiver_time(t_gpst, bias):
    """
    Return the receiver time tag (GPS week, tow [s]) = true GPS time + b/c.

    b/c is added to the tow, not to the 1e9 s count, to keep its precision (float64:
    6e-11 s at tow 4e5 s).
    """
    week, tow = gnss_time.week_tow(t_gpst)
    tow += bias / C_LIGHT
    shift = math.floor(tow / gnss_time.SECONDS_PER_WEEK)
    return week + shift, tow - shift * gnss_time.SECONDS_PER_WEEK


def _visible(t, el, az, cfg):
    """
    Return the boolean mask of the satellites seen at truth time ``t``.

    Elevation mask, street canyons, then the visibility windows (the max_sats highest).
    """
    keep = atmosphere.elevation_mask(el, cfg.elevation_mask_deg)
    for t0, t1, street_az, wall_el in cfg.canyon:
        if t0 <= t < t1:
            # open along the street: el > wall_el |sin(az - street_az)|
            wall = math.radians(wall_el) * np.abs(np.sin(az - math.radians(street_az)))
            keep &= el > wall
    for t0, t1, max_sats in cfg.windows:
        if t0 <= t < t1 and np.count_nonzero(keep) > max_sats:
            order = np.argsort(-np.where(keep, el, -np.inf), kind='stable')
            keep[order[int(max_sats):]] = False
    return keep


def simulate_raw_gnss(truth, config, seed=0):
    """
    Simulate raw GNSS observation tables of the antenna along ``truth``.

    Parameters
    ----------
    truth : truth.Truth
        The vehicle's true trajectory.
    config : RawGnssConfig
        ``nav_file`` is required.
    seed : int or None
        Seed of ``np.random.SeedSequence``; clock, code noise, rate noise, multipath and the
        atmospheric model errors have their own streams, so switching one error off leaves
        the others unchanged.

    Returns
    -------
    RawGnssData

    """
    cfg = config
    if cfg is None or cfg.nav_file is None:
        raise ValueError('RawGnssConfig.nav_file is required')
    nav = read_nav(cfg.nav_file)
    store = EphemerisStore(nav)
    sats = sorted(s for s in store.by_sat if s[0] in cfg.systems and s[0] in FREQ_HZ)
    if not sats:
        raise ValueError(f'{cfg.nav_file}: no ephemerides of systems {cfg.systems!r}')
    gps_start = cfg.gps_start
    if gps_start is None:
        gps_start = min(e.toe for s in sats for e in store.by_sat[s]) + 3600.0
    alpha, beta = nav.iono.get('GPSA'), nav.iono.get('GPSB')
    t = epoch_times(truth, cfg.rate)
    m, n_sat = len(t), len(sats)
    t_gpst = gps_start + t
    tr = truth.interpolate(t)
    # antenna: r_a^e = r_b^e + C_n^e C_b^n l;  v_a^e = C_n^e v_a^n (`gnss_sim.antenna_truth`)
    _, _, _, vel_n, mat_en = antenna_truth(tr, cfg.lever_arm)
    lever_n = tr.mat_nb @ np.asarray(cfg.lever_arm, dtype=float)
    r_ant = earth.lla_to_ecef(tr.lat, tr.lon, tr.h) + np.einsum('mij,mj->mi', mat_en, lever_n)
    v_ant = np.einsum('mij,mj->mi', mat_en, vel_n)
    rng_clk, rng_code, rng_rate, rng_mp, rng_atm = (
        np.random.default_rng(s) for s in np.random.SeedSequence(seed).spawn(5))
    bias, drift = _clock(rng_clk, t, cfg)
    n_iono, m_tropo = rng_atm.standard_normal((2, n_sat))
    e_code = rng_code.standard_normal((m, n_sat))
    e_rate = rng_rate.standard_normal((m, n_sat))
    mp = _multipath(rng_mp, t, n_sat, cfg.multipath_tau)
    since = np.full(n_sat, np.nan)             # start of continuous visibility [s]
    tables, els, azs = [], [], []
    for k in range(m):
        tk, r, v = t_gpst[k], r_ant[k], v_ant[k]
        lat, lon, h = earth.ecef_to_lla(r)
        # screen out satellites well below the mask first: the satellite at tk - 75 ms
        # unrotated is within ~300 m (1e-5 rad) of its transmit-time position
        ephs = [(j, store.select(sat, tk - _FLIGHT)) for j, sat in enumerate(sats)]
        ephs = [(j, e) for j, e in ephs if e is not None]
        el0, _ = atmosphere.elevation_azimuth(r, np.array(
            [satellite_state(e, tk - _FLIGHT).pos for _, e in ephs]).reshape(-1, 3))
        found = [(j, e) + _transmit(e, tk, r) for (j, e), el_j in zip(ephs, np.atleast_1d(el0))
                 if el_j > math.radians(cfg.elevation_mask_deg - 1.0)]
        idx = np.array([f[0] for f in found], dtype=int)
        pos = np.array([f[3] for f in found]).reshape(-1, 3)
        el, az = atmosphere.elevation_azimuth(r, pos)
        el, az = np.atleast_1d(el), np.atleast_1d(az)
        keep = _visible(t[k], el, az, cfg)
        seen = np.zeros(n_sat, dtype=bool)
        seen[idx[keep]] = True
        since[~seen] = np.nan
        since[seen & np.isnan(since)] = t[k]
        found = [f for f, kp in zip(found, keep) if kp]
        el, az, idx = el[keep], az[keep], idx[keep]
        n = len(found)
        sin_el = np.sin(el)
        _, tow_true = gnss_time.week_tow(tk)
        # model delays: Klobuchar scaled by (f_L1 / f)^2 [IS-GPS-200 20.3.3.5.2.5] and the
        # Saastamoinen/Niell troposphere, as `spp` removes them
        iono = np.zeros(n)
        if alpha is not None and beta is not None and n:
            scale = atmosphere.iono_scale([FREQ_HZ[sats[j][0]] for j in idx])
            iono = atmosphere.klobuchar_delay(alpha, beta, lat, lon, el, az, tow_true) * scale
        tropo = (np.atleast_1d(atmosphere.tropo_delay(lat, h, el, day_of_year(tk)))
                 if n else np.zeros(0))
        table = obs_table.empty(n)
        table['constellation'] = [ord(sats[j][0]) for j in idx]
        table['svid'] = [int(sats[j][1:]) for j in idx]
        table['band'] = 1
        table['attribute'] = ord('C')
        table['gps_week'], table['gps_tow'] = _receiver_time(tk, bias[k])
        for row, (j, eph, st, p, vs, rho) in enumerate(found):
            u = (p - r) / rho
            # satellite clock for this signal: c (dt_s - TGD) [IS-GPS-200 20.3.3.3.3.1-2]
            sat_clk = C_LIGHT * (st.clock_bias - group_delay(eph))
            # P = rho + b - c (dt_s - TGD) + I (1 + f_I n) + T (1 + f_T m) + mp + e
            # (rho: the range of IS-GPS-200 20.3.3.4.3.4, satellite rotated to the frame of t)
            table['pseudorange'][row] = (
                rho + bias[k] - sat_clk + iono[row] * (1.0 + cfg.iono_error_frac * n_iono[j])
                + tropo[row] * (1.0 + cfg.tropo_error_frac * m_tropo[j])
                + (cfg.multipath_sigma * mp[k, j] + cfg.sigma_code_zenith * e_code[k, j])
                / sin_el[row])
            # Pdot = u.(v_s - v) + d - c ddt_s + w_e/c (vs_y x + ys v_x - vs_x y - xs v_y) + e
            table['pseudorange_rate'][row] = (
                u @ (vs - v) + drift[k] - C_LIGHT * st.clock_drift
                + _OMEGA_E / C_LIGHT * (vs[1] * r[0] + p[1] * v[0] - vs[0] * r[1] - p[0] * v[1])
                + cfg.sigma_rate_zenith * e_rate[k, j] / sin_el[row])
            for f_sat, f0, f1, step, ramp in cfg.faults:
                if f_sat == sats[j] and f0 <= t[k] < f1:
                    table['pseudorange'][row] += step + ramp * (t[k] - f0)
            if cfg.with_satellite_states:
                table['sat_x'][row], table['sat_y'][row], table['sat_z'][row] = st.pos
                table['sat_vx'][row], table['sat_vy'][row], table['sat_vz'][row] = st.vel
                table['sat_clock_bias'][row] = sat_clk
                table['sat_clock_drift'][row] = C_LIGHT * st.clock_drift
        if cfg.with_satellite_states:
            table['iono_delay'] = iono
            table['tropo_delay'] = tropo
        table['pseudorange_sigma'] = math.hypot(cfg.sigma_code_zenith,
                                                cfg.multipath_sigma) / sin_el
        table['pseudorange_rate_sigma'] = cfg.sigma_rate_zenith / sin_el
        table['cn0'] = 35.0 + 15.0 * sin_el
        table['lock_time'] = t[k] - since[idx]
        tables.append(table)
        els.append(el)
        azs.append(az)
    return RawGnssData(
        t=t, arrival_t=t + cfg.latency, t_gpst=t_gpst, tables=tables, clock_bias=bias,
        clock_drift=drift, n_visible=np.array([len(tb) for tb in tables], dtype=int),
        antenna_ecef=r_ant, antenna_vel_ecef=v_ant, elevation=els, azimuth=azs, config=cfg,
        store=store, iono=dict(nav.iono))
