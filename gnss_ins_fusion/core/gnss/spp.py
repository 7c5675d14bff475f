"""
Single-point positioning: weighted least squares on code pseudoranges.

It also gives the Doppler velocity and receiver clock drift, and DOPs.  Used to start the
filter, as a fallback and for comparison.

    sol = solve_epoch(t_rx, sats, pseudorange, store, iono=nav.iono, pr_rate=rate, cn0=cn0)
    sol.pos_ecef, sol.vel_ecef, sol.clock_m, sol.dop, sol.residuals

Measurement model for satellite s of system k at receiver time t_rx [m]:

    P = |r_s(t_tx) - r| + c dt_k - c (dt_s - TGD_s) + I + T + e           (code)
    Pdot = u . (v_s - v) + c ddt - c ddt_s + (Sagnac rate) + e             (Doppler)

with r_s in the ECEF frame of t_rx (Earth rotation during the flight applied), u the unit
line of sight, one receiver clock dt_k per system (the inter-system biases are their
differences), one clock drift ddt, Klobuchar I scaled to the signal's frequency and the
Saastamoinen/Niell troposphere T (`atmosphere`).  Weights 1/sigma^2 from elevation and C/N0.
The signals are each system's single-frequency reference: GPS/QZSS L1 C/A, Galileo E1,
BeiDou B1I, whose group delays the broadcast TGD/BGD refer to (`ephemeris.group_delay`).
"""

import dataclasses
import datetime
import math

from gnss_ins_fusion.core.gnss import atmosphere, gnss_time
from gnss_ins_fusion.core.gnss.ephemeris import (C_LIGHT, group_delay, OMEGA_E_GPS, sagnac_rotate,
                                                 SatState, transmit_state)
from gnss_ins_fusion.core.nav import earth
import numpy as np

# carrier of each system's reference signal [Hz] (for the ionosphere's 1/f^2 scaling)
FREQ_HZ = {'G': 1575.42e6, 'J': 1575.42e6, 'E': 1575.42e6, 'C': 1561.098e6}
_OMEGA_E = OMEGA_E_GPS


class BroadcastSource:
    """Satellite states from broadcast ephemerides (`ephemeris.EphemerisStore`)."""

    def __init__(self, store):
        self.store = store

    def usable(self, sat, t_rx, pr):
        return self.store.select(sat, t_rx - pr / C_LIGHT) is not None

    def state(self, sat, t_rx, pr, rx_pos):
        """
        Return (SatState in the ECEF frame of t_rx, clock offset for this signal [s]).

        The clock offset is the satellite clock minus its group delay.
        """
        eph = self.store.select(sat, t_rx - pr / C_LIGHT)
        st, _ = transmit_state(eph, t_rx, pr, rx_pos=rx_pos)
        return st, st.clock_bias - group_delay(eph)


class GivenSource:
    """
    Satellite states given with the measurements.

    They come from the observation table's optional columns, or GSDC's derived data:
    ``states[sat] = SatState`` at transmit time in the ECEF frame of that time, its clock
    offset with the group delay already included.
    """

    def __init__(self, states):
        self.states = states

    def usable(self, sat, t_rx, pr):
        return sat in self.states

    def state(self, sat, t_rx, pr, rx_pos):
        st = self.states[sat]
        tau = pr / C_LIGHT if rx_pos is None else np.linalg.norm(st.pos - rx_pos) / C_LIGHT
        pos, vel = sagnac_rotate(st.pos, st.vel, tau)
        if rx_pos is not None:
            pos, vel = sagnac_rotate(st.pos, st.vel, np.linalg.norm(pos - rx_pos) / C_LIGHT)
        return SatState(pos=pos, vel=vel, clock_bias=st.clock_bias,
                        clock_drift=st.clock_drift), st.clock_bias


@dataclasses.dataclass
class SppSolution:
    """
    One epoch's solution.

    ``pos_ecef`` [m], ``vel_ecef`` [m/s] (NaN without Doppler), ``clock_m``: receiver clock
    per system, c dt_k [m]; ``clock_drift_m_s`` c ddt [m/s]; ``cov_pos`` (3, 3) [m^2] ECEF from
    the weights; ``dop``: GDOP, PDOP, HDOP, VDOP; ``sats``: the satellites used, with their
    ``residuals`` [m] and ``elevation`` [rad]; ``sigma0``: a-posteriori unit-weight sigma
    (1 when the weights are right); ``n_iter``; ``ok`` and ``reason`` when not ok.
    """

    t: float
    ok: bool
    reason: str = ''
    pos_ecef: np.ndarray = None
    vel_ecef: np.ndarray = None
    clock_m: dict = None
    clock_drift_m_s: float = math.nan
    cov_pos: np.ndarray = None
    dop: dict = None
    sats: list = None
    residuals: np.ndarray = None
    elevation: np.ndarray = None
    sigma0: float = math.nan
    n_iter: int = 0


@dataclasses.dataclass(frozen=True)
class SppConfig:
    """
    Settings of the single-point solution.

    ``elevation_mask_deg`` [deg]; ``max_iter``; ``tol_m`` [m] step that ends the
    iteration; ``use_iono``/``use_tropo``; ``cn0_weighting``; ``min_cn0_dbhz`` [dB-Hz]
    (signals below are not used); ``doppler_sigma`` [m/s] at zenith.
    """

    elevation_mask_deg: float = 10.0
    max_iter: int = 10
    tol_m: float = 1e-4
    use_iono: bool = True
    use_tropo: bool = True
    cn0_weighting: bool = True
    min_cn0_dbhz: float = 0.0
    doppler_sigma: float = 0.1


def solve_epoch(t_rx, sats, pseudorange, source, iono=None, pr_rate=None, cn0=None,
                x0=None, config=SppConfig(), extra_delay=None):
    """
    Solve one epoch (see the module docstring).

    Parameters
    ----------
    t_rx : float
        Receiver time of the epoch, GPS time [s].
    sats : sequence of str
        Satellite ids ('G05'); systems without an ephemeris are skipped.
    pseudorange : (N,) [m]
        NaN entries are skipped.
    source : `BroadcastSource` or `GivenSource`
        Where the satellite states come from.
    iono : dict, optional
        The navigation header's 'GPSA'/'GPSB' Klobuchar coefficients.
    pr_rate : (N,) [m/s], optional
        Pseudorange rates (Doppler times -wavelength).
    cn0 : (N,) [dB-Hz], optional
        Carrier-to-noise density of each signal.
    x0 : (3,) [m], optional
        A priori position (default: the Earth's centre).
    config : SppConfig
        The solution's settings.
    extra_delay : (N,) [m], optional
        Delays known from elsewhere (e.g. GSDC's modelled ionosphere and troposphere), used
        instead of the models here.

    """
    pr = np.asarray(pseudorange, dtype=float)
    cn0 = None if cn0 is None else np.asarray(cn0, dtype=float)
    use = []
    for k, sat in enumerate(sats):
        if not math.isfinite(pr[k]) or pr[k] <= 0.0:
            continue
        if cn0 is not None and config.min_cn0_dbhz > 0.0 and not cn0[k] >= config.min_cn0_dbhz:
            continue
        if source.usable(sat, t_rx, pr[k]):
            use.append((k, sat))
    x = np.zeros(3) if x0 is None else np.asarray(x0, dtype=float).copy()
    systems = sorted({s[0] for _, s in use})
    clk = dict.fromkeys(systems, 0.0)
    known = x0 is not None
    week, tow = gnss_time.week_tow(t_rx)
    for it in range(1, config.max_iter + 1):
        rows, res, var, kept, el_kept, geo = [], [], [], [], [], []
        lat = lon = h = None
        if known:
            lat, lon, h = earth.ecef_to_lla(x)
        for k, sat in use:
            st, dt_sat = source.state(sat, t_rx, pr[k], x if known else None)
            los = st.pos - x
            rho = float(np.linalg.norm(los))
            u = los / rho
            el = math.pi / 2
            corr = 0.0
            if known:
                el, az = atmosphere.elevation_azimuth(x, st.pos)
                if el < math.radians(config.elevation_mask_deg):
                    continue
                if extra_delay is not None:
                    corr = extra_delay[k]
                elif config.use_iono and iono and 'GPSA' in iono and 'GPSB' in iono:
                    corr += atmosphere.klobuchar_delay(
                        iono['GPSA'], iono['GPSB'], lat, lon, el, az, tow) * \
                        atmosphere.iono_scale(FREQ_HZ[sat[0]])
                if config.use_tropo and extra_delay is None:
                    corr += atmosphere.tropo_delay(lat, h, el, day_of_year(t_rx))
            # P - (rho + c dt_k - c (dt_s - TGD) + I + T)
            pred = rho + clk[sat[0]] - C_LIGHT * dt_sat + corr
            res.append(pr[k] - pred)
            rows.append(np.r_[-u, [1.0 if s == sat[0] else 0.0 for s in systems]])
            c = cn0[k] if (cn0 is not None and config.cn0_weighting) else None
            var.append(atmosphere.elevation_weight_sigma(max(el, 1e-3), c) ** 2)
            kept.append((k, sat, st))
            el_kept.append(el)
            geo.append(u)
        n_par = 3 + len(systems)
        # a system with no satellite left adds an unobservable clock: drop its column
        H = np.array(rows) if rows else np.zeros((0, n_par))
        present = [j for j in range(len(systems)) if H.shape[0] and H[:, 3 + j].any()]
        if len(rows) < 3 + len(present):
            return SppSolution(t=t_rx, ok=False, n_iter=it,
                               reason=f'{len(rows)} usable satellites for {3 + len(present)} '
                                      'unknowns')
        H = H[:, list(range(3)) + [3 + j for j in present]]
        w = 1.0 / np.array(var)
        z = np.array(res)
        # dx = (H^T W H)^-1 H^T W z, by a least-squares solve of the whitened system
        sw = np.sqrt(w)
        dx, *_ = np.linalg.lstsq(H * sw[:, None], z * sw, rcond=None)
        x = x + dx[:3]
        for j, col in enumerate(present):
            clk[systems[col]] += dx[3 + j]
        if np.linalg.norm(dx[:3]) < config.tol_m and known:
            break
        known = True
    # covariance and residuals at the solution (the last linearization)
    v = z - H @ dx
    dof = len(z) - H.shape[1]
    sigma0 = math.sqrt(float(v @ (w * v)) / dof) if dof > 0 else math.nan
    n_mat = H.T @ (w[:, None] * H)
    cov = np.linalg.inv(n_mat)
    sol = SppSolution(
        t=t_rx, ok=True, pos_ecef=x, clock_m={systems[c]: clk[systems[c]] for c in present},
        cov_pos=cov[:3, :3], dop=_dops(H, x), sats=[s for _, s, _ in kept], residuals=v,
        elevation=np.array(el_kept), sigma0=sigma0, n_iter=it)
    if pr_rate is not None:
        _velocity(sol, kept, np.asarray(pr_rate, dtype=float), np.array(geo), config)
    return sol


def _dops(H, x):
    """GDOP, PDOP, HDOP, VDOP from the unweighted geometry, position rotated to ENU."""
    lat, lon, _ = earth.ecef_to_lla(x)
    q = np.linalg.inv(H.T @ H)
    mat_en = earth.mat_en(lat, lon)           # ECEF <- NED
    q_ned = mat_en.T @ q[:3, :3] @ mat_en
    return {'GDOP': math.sqrt(np.trace(q)), 'PDOP': math.sqrt(np.trace(q[:3, :3])),
            'HDOP': math.sqrt(q_ned[0, 0] + q_ned[1, 1]), 'VDOP': math.sqrt(q_ned[2, 2])}


def _velocity(sol, kept, pr_rate, geo, config):
    """
    Receiver velocity and clock drift from the pseudorange rates of the used satellites.

    Pdot = u . (v_s - v) + c ddt - c ddt_s + w_e/c (vs_y x + ys v_x - vs_x y - xs v_y) (the last
    term: the Sagnac range's rate, as RTKLIB's resdop).
    """
    x = sol.pos_ecef
    rows, z, w = [], [], []
    for (k, sat, st), u, el in zip(kept, geo, sol.elevation):
        if not math.isfinite(pr_rate[k]):
            continue
        pred = (u @ st.vel - C_LIGHT * st.clock_drift
                + _OMEGA_E / C_LIGHT * (st.vel[1] * x[0] - st.vel[0] * x[1]))
        rows.append(np.r_[-u - _OMEGA_E / C_LIGHT * np.array([-st.pos[1], st.pos[0], 0.0]),
                          1.0])
        z.append(pr_rate[k] - pred)
        w.append(1.0 / (config.doppler_sigma / max(math.sin(el), 0.1)) ** 2)
    if len(rows) < 4:
        return
    H, z, w = np.array(rows), np.array(z), np.array(w)
    sw = np.sqrt(w)
    sol_v, *_ = np.linalg.lstsq(H * sw[:, None], z * sw, rcond=None)
    sol.vel_ecef = sol_v[:3]
    sol.clock_drift_m_s = float(sol_v[3])


def day_of_year(t_gpst):
    """Day of year (1 on 1 January) with its fraction, for the seasonal mapping terms."""
    days = int(t_gpst // 86400.0)
    d = datetime.date(1980, 1, 6) + datetime.timedelta(days=days)
    return float(d.timetuple().tm_yday) + (t_gpst - days * 86400.0) / 86400.0
