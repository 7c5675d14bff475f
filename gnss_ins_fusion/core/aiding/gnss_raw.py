"""
Tightly coupled GNSS aiding: code pseudoranges and pseudorange rates of one receiver epoch.

Model for satellite s of system k (the SPP model of `gnss.spp`, about the INS antenna) [m]:

    P_s    = |r_s - r_a| + b + isb_k - c dt_s + I_s + T_s + e
    Pdot_s = u_s . (v_s - v_a) + d - c ddt_s + w_e/c (vs_y x_a + ys va_x - vs_x y_a - xs va_y) + e

r_a, v_a: antenna position and velocity from the INS and the lever arm (ECEF); r_s, v_s: the
satellite at transmit time, rotated into the ECEF frame of reception by the Earth's rotation
during the flight (Sagnac); u_s = (r_s - r_a) / |r_s - r_a|; b, d: receiver clock bias and
drift (``StateIndex.CLK``); isb_k: inter-system bias of system k against the first system of
``systems`` (``StateIndex.ISB``).  Satellite clock dt_s includes its group delay.  I, T: the
delays the table gives, else Klobuchar and Saastamoinen/Niell at the INS position.

z = predicted - measured, H = dz/d(error state) as everywhere (`measurement`).  Any number of
satellites from one up gives an update: each row stands on its own.

Clock jumps: a receiver that steers its clock in steps (millisecond resets) shifts every
pseudorange of an epoch by the same amount.  `common_code_offset` gives that shift; the
engine absorbs it into the clock state before the update (`correction`), so a jump never
reaches the position.
"""

import copy
import dataclasses
import math

from gnss_ins_fusion.core.aiding import raw_jacobian, raw_rows, raw_start
from gnss_ins_fusion.core.aiding.gnss import (add_mount_lever_jacobian, antenna_lla,
                                              antenna_velocity, select_lever_arm)
from gnss_ins_fusion.core.filter.measurement import Linearization, Measurement
from gnss_ins_fusion.core.gnss import atmosphere, gnss_time, obs_table
from gnss_ins_fusion.core.gnss.ephemeris import (C_LIGHT, group_delay, OMEGA_E_GPS, rotate_z_rows,
                                                 satellite_state)
from gnss_ins_fusion.core.gnss.spp import day_of_year, FREQ_HZ
from gnss_ins_fusion.core.nav import earth
from gnss_ins_fusion.core.nav.attitude import skew
import numpy as np

_OMEGA_E = OMEGA_E_GPS


@dataclasses.dataclass(frozen=True)
class RawSettings:
    """
    Settings of the tightly coupled pseudorange and pseudorange-rate model.

    ``systems``: the systems used, the first the clock reference ('GEC'); elevation mask [deg];
    ``code_sigma_zenith`` [m] and ``rate_sigma_zenith`` [m/s] where the table gives no sigma (they
    grow as 1/sin(el) (`atmosphere.elevation_weight_sigma` form)); ``use_rate``: the
    pseudorange-rate rows. The atmosphere's model errors are added to the code variance as RTKLIB
    does (rtkpos.c, ERR_BRDCI and ERR_SAAS): (``iono_model_error`` x I)^2 [-, a fraction of the
    delay] and (``tropo_model_error`` / (sin el + 0.1))^2 [m]. Those errors change slowly
    (``error_correlation_time`` [s]); at ``epoch_interval`` [s] their variance is inflated by
    `correlated_inflation`. ``code_slow_share`` [-]: the share of the code noise variance that
    varies slowly too (multipath), for the integrity tests (`integrity_monitor`: the filter follows
    slow errors, and they reach the innovations reduced).
    """

    systems: str
    elevation_mask_deg: float
    code_sigma_zenith: float
    rate_sigma_zenith: float
    use_rate: bool
    iono_model_error: float
    tropo_model_error: float
    error_correlation_time: float
    epoch_interval: float
    code_slow_share: float

    @property
    def correlated_inflation(self):
        """
        Return the variance inflation of the atmosphere's correlated model errors.

        (1 + phi) / (1 - phi), phi = exp(-dt / tau): the variance of the mean of an AR(1) error
        over many epochs is that factor times the white-noise answer, so a filter that weights the
        atmosphere's slowly varying model errors as white noise inflated by it keeps an honest
        covariance (1 when tau is 0: white).
        """
        if self.error_correlation_time <= 0.0:
            return 1.0
        phi = math.exp(-self.epoch_interval / self.error_correlation_time)
        return (1.0 + phi) / (1.0 - phi)


class RawLinearization(Linearization):
    """
    A raw epoch's `Linearization`, with the satellites of its code and rate rows.

    The satellites of its code rows are ``used``, those of its rate rows ``used_rate``, in row
    order.
    """

    __slots__ = ('used', 'used_rate')


class GnssRaw(Measurement):
    """
    One receiver epoch of code pseudoranges and rates (see the module docstring).

    Parameters (arrays of N satellites)
    ----------
    time : float   time of validity on the filter's clock [s]
    t_gpst : float   receiver time of the epoch, GPS time [s] (for the Klobuchar model)
    sats : list of str   'G05', ...
    pseudorange, pseudorange_sigma : (N,) [m]   (sigma NaN: from the settings)
    rate, rate_sigma : (N,) [m/s]   pseudorange rates (NaN: no rate row)
    sat_pos, sat_vel : (N, 3)   satellite ECEF at transmit time, in the frame of that time
    sat_clock : (N,) [m]   c x satellite clock offset, group delay included
    sat_clock_drift : (N,) [m/s]
    iono, tropo : (N,) [m]   delays to use (NaN: the models here)
    cn0 : (N,) [dB-Hz], optional   C/N0 (the single-point solution's weights, `gnss.spp`)
    klobuchar : (alpha, beta) or None
    settings : `RawSettings`
    lever_arm : (3,) FRD [m], optional (see `aiding_gnss`)

    """

    kind = 'gnss_raw'
    absolute = True

    def __init__(self, time, t_gpst, sats, pseudorange, pseudorange_sigma, rate, rate_sigma,
                 sat_pos, sat_vel, sat_clock, sat_clock_drift, iono, tropo, klobuchar=None,
                 settings=None, lever_arm=None, cn0=None):
        super().__init__(time)
        self.t_gpst = float(t_gpst)
        keep = [k for k, s in enumerate(sats) if s[0] in settings.systems]
        self.sats = [sats[k] for k in keep]
        arr = (lambda a, shape=(): np.asarray(a, dtype=float)[keep].reshape((-1,) + shape))
        self.pr, self.pr_sigma = arr(pseudorange), arr(pseudorange_sigma)
        self.rate, self.rate_sigma = arr(rate), arr(rate_sigma)
        self.sat_pos, self.sat_vel = arr(sat_pos, (3,)), arr(sat_vel, (3,))
        self.sat_clock, self.sat_clock_drift = arr(sat_clock), arr(sat_clock_drift)
        self.iono, self.tropo = arr(iono), arr(tropo)
        self.cn0 = arr(np.full(len(sats), np.nan) if cn0 is None else cn0)
        self.klobuchar = klobuchar
        self.settings = settings
        self.lever_arm = None if lever_arm is None else np.asarray(lever_arm, dtype=float)
        self.system_index = np.array([settings.systems.index(s[0]) for s in self.sats], int)
        self.dropped = raw_rows.screen_rows(self)

    def without(self, sats):
        """Return a copy of this epoch with the satellites ``sats`` left out (fault exclusion)."""
        out = copy.copy(self)
        keep = np.array([s not in set(sats) for s in self.sats], dtype=bool)
        out.sats = [s for s, k in zip(self.sats, keep) if k]
        for name in ('pr', 'pr_sigma', 'rate', 'rate_sigma', 'sat_pos', 'sat_vel',
                     'sat_clock', 'sat_clock_drift', 'iono', 'tropo', 'cn0', 'system_index'):
            setattr(out, name, getattr(self, name)[keep])
        out.integrity = None
        return out

    def check(self):
        """At least one satellite with a finite, positive pseudorange and position."""
        if not math.isfinite(self.time) or not math.isfinite(self.t_gpst):
            return 'non-finite time'
        ok = np.isfinite(self.pr) & (self.pr > 0.0) & np.isfinite(self.sat_pos).all(axis=1)
        ok &= np.isfinite(self.sat_clock)
        if not ok.any():
            return 'no satellite with a usable pseudorange and position'
        return ''

    @classmethod
    def from_table(cls, time, table, store=None, klobuchar=None, settings=None,
                   lever_arm=None):
        """
        Build the epoch from an observation table (`gnss.obs_table`).

        The rows an integrity monitor flagged are left out: the satellite states the table gives,
        else those of ``store`` (`ephemeris.EphemerisStore`) at transmit time; rows with neither
        keep NaN states and are not used.
        """
        sats = obs_table.sat_ids(table)
        n = len(sats)
        week, tow = (int(table['gps_week'][0]), float(table['gps_tow'][0])) if n else (0, 0.0)
        # a time of week outside the week (or a week before 1980 + 1024 * 8) is corrupt
        t_rx = (gnss_time.gpst_from_week_tow(week, tow)
                if n and 0.0 <= tow < 604800.0 and 0 <= week < 8192 else math.nan)
        pos = np.column_stack([table['sat_x'], table['sat_y'], table['sat_z']])
        vel = np.column_stack([table['sat_vx'], table['sat_vy'], table['sat_vz']])
        clk = table['sat_clock_bias'].astype(float)
        drift = table['sat_clock_drift'].astype(float)
        if store is not None and math.isfinite(t_rx):
            for k in np.flatnonzero(~np.isfinite(pos).all(axis=1) | ~np.isfinite(clk)):
                pr = float(table['pseudorange'][k])
                # transmit time in GPS time: t_rx - P/c minus the satellite clock offset
                t_sv = t_rx - pr / C_LIGHT
                eph = store.select(sats[k], t_sv) if math.isfinite(pr) else None
                if eph is None:
                    continue
                st = satellite_state(eph, t_sv - satellite_state(eph, t_sv).clock_bias)
                pos[k], vel[k] = st.pos, st.vel
                clk[k] = C_LIGHT * (st.clock_bias - group_delay(eph))
                drift[k] = C_LIGHT * st.clock_drift
        # an unknown satellite clock drift is ~1e-12 s/s (3e-4 m/s): taken as 0
        drift = np.where(np.isfinite(drift), drift, 0.0)
        # signals an integrity monitor flagged are not used (`obs_table.FLAG_EXCLUDED`)
        pr = np.where(table['integrity_flags'] & obs_table.FLAG_EXCLUDED, np.nan,
                      table['pseudorange'])
        return cls(time, t_rx, sats, pr, table['pseudorange_sigma'],
                   table['pseudorange_rate'], table['pseudorange_rate_sigma'], pos, vel, clk,
                   drift, table['iono_delay'], table['tropo_delay'], klobuchar, settings,
                   lever_arm, cn0=table['cn0'])

    def spp_solution(self):
        """Return the epoch's single-point solution at the antenna (`raw_start.spp_solution`)."""
        return raw_start.spp_solution(self)

    def startup_measurements(self):
        """Return the epoch's fixes for the initializer (`raw_start.startup_measurements`)."""
        return raw_start.startup_measurements(self)

    def _geometry(self, nav, idx):
        """Antenna ECEF position and velocity, satellites rotated for the flight, ranges."""
        lever = select_lever_arm(nav, idx, self.lever_arm)
        lat, lon, h = antenna_lla(nav, lever)
        r_a = earth.lla_to_ecef(lat, lon, h)
        mat_en = earth.mat_en(lat, lon)                           # ECEF <- NED
        # Earth-referenced antenna velocity, the model of `GnssVelocity`
        v_a_ned = antenna_velocity(nav, lever)[0]
        v_a = mat_en @ v_a_ned
        # Sagnac: rotate each satellite by w_e tau, tau = |r_s - r_a| / c, twice
        # [IS-GPS-200 20.3.3.4.3.4]
        tau = np.linalg.norm(self.sat_pos - r_a, axis=1) / C_LIGHT
        for _ in range(2):
            pos, _ = rotate_z_rows(self.sat_pos, self.sat_vel, _OMEGA_E * tau)
            tau = np.linalg.norm(pos - r_a, axis=1) / C_LIGHT
        pos, vel = rotate_z_rows(self.sat_pos, self.sat_vel, _OMEGA_E * tau)
        los = pos - r_a
        rho = np.linalg.norm(los, axis=1)
        u = los / rho[:, None]
        return lever, (lat, lon, h), r_a, v_a_ned, v_a, mat_en, pos, vel, rho, u

    def common_code_offset(self, nav, idx):
        """
        Return (median code innovation [m], its spread [m], number of code rows).

        A clock jump moves every pseudorange by the same amount (`Linearization.code_offset`).
        """
        return self.linearize(nav, idx).code_offset()

    def reset_fix(self):
        """Return the epoch's single-point position fix, or None without one."""
        fixes = [m for m in self.startup_measurements() if m.reset_fix() is m]
        return fixes[0] if fixes else None

    def rows_dropped(self):
        """{reason: rows} made unusable on construction (`raw_rows.screen_rows`)."""
        return self.dropped

    def model(self, nav, idx, inflate=True):
        """
        Return (z, H, R): the code rows first, then the rate rows.

        ``inflate=False``: R without the correlation inflation of the atmosphere errors,
        the variance of this one epoch (what a test of this epoch's innovations needs; the
        filter weights with the inflated one).  Pure: nothing on the epoch changes.
        """
        lin = self.linearize(nav, idx)
        return lin.z, lin.H, (lin.R if inflate else lin.R_epoch)

    def linearize(self, nav, idx):
        """
        Return the epoch's `Linearization` (one evaluation of the model).

        Its ``groups`` {satellite: [code row, rate row]} are the integrity monitor's fault
        groups, ``used`` / ``used_rate`` the satellites of the code and rate rows (above
        the mask), ``slow_variance`` the slowly varying share of each code row's variance.
        """
        s = self.settings
        lever, (lat, lon, h), r_a, v_a_ned, v_a, mat_en, pos, vel, rho, u = \
            self._geometry(nav, idx)
        el, az = atmosphere.elevation_azimuth(r_a, pos)
        el, az = np.atleast_1d(el), np.atleast_1d(az)
        ok = (el >= math.radians(s.elevation_mask_deg)) & np.isfinite(self.pr) & (self.pr > 0)
        ok &= np.isfinite(self.sat_clock) & np.isfinite(self.sat_pos).all(axis=1)
        code = np.flatnonzero(ok)
        rate = np.flatnonzero(ok & np.isfinite(self.rate)) if s.use_rate else code[:0]
        # delays: given, else the models at the INS antenna position
        iono = self.iono.copy()
        miss = ~np.isfinite(iono)
        if miss.any():
            if self.klobuchar is not None:
                _, tow = gnss_time.week_tow(self.t_gpst)
                scale = np.array([atmosphere.iono_scale(FREQ_HZ[sat[0]]) for sat in self.sats])
                iono[miss] = (atmosphere.klobuchar_delay(
                    self.klobuchar[0], self.klobuchar[1], lat, lon, np.maximum(el, 1e-3),
                    az, tow) * scale)[miss]
            else:
                iono[miss] = 0.0
        tropo = self.tropo.copy()
        miss = ~np.isfinite(tropo)
        if miss.any():
            doy = day_of_year(self.t_gpst)
            tropo[miss] = np.atleast_1d(atmosphere.tropo_delay(
                lat, h, np.maximum(el, math.radians(3.0)), doy))[miss]
        clk = nav.clock_bias
        isb = np.r_[0.0, np.asarray(nav.isb, dtype=float)]
        sysk = self.system_index
        # P_pred = rho + b + isb_k - c dt_s + I + T
        p_pred = rho + clk + isb[sysk] - self.sat_clock + iono + tropo
        dv = vel - v_a
        # Pdot_pred = u . (v_s - v_a) + d - c ddt_s + Sagnac rate
        r_pred = (np.einsum('ij,ij->i', u, dv) + nav.clock_drift - self.sat_clock_drift
                  + _OMEGA_E / C_LIGHT * (vel[:, 1] * r_a[0] + pos[:, 1] * v_a[0]
                                          - vel[:, 0] * r_a[1] - pos[:, 0] * v_a[1]))
        m = code.size + rate.size
        z = np.empty(m)
        H = np.zeros((m, idx.dim))
        sigma = np.empty(m)
        z[:code.size] = p_pred[code] - self.pr[code]
        z[code.size:] = r_pred[rate] - self.rate[rate]
        # line of sight in NED: d rho / d r_a(NED) = -u_ned
        u_ned = u @ mat_en
        c_nb = nav.mat_nb
        c_l = c_nb @ lever
        H[:code.size, idx.POS] = -u_ned[code]
        # r_a = r + C l and C_est l = C l + (C l) x phi  ->  -u^T [(C l) x]
        H[:code.size, idx.ATT] = -u_ned[code] @ skew(c_l)
        if idx.LEVER is not None:
            H[:code.size, idx.LEVER] = -u_ned[code] @ c_nb
        add_mount_lever_jacobian(H[:code.size], nav, idx, lever, -u_ned[code] @ c_nb)
        if idx.CLK is not None:
            H[:code.size, idx.CLK.start] = 1.0
            H[code.size:, idx.CLK.start + 1] = 1.0
        if idx.ISB is not None:
            for j, k in enumerate(sysk[code]):
                if k > 0:
                    H[j, idx.ISB.start + k - 1] = 1.0
        if rate.size:
            raw_jacobian.rate_rows(H[code.size:], nav, idx, lever, u_ned[rate], rho[rate],
                                   dv[rate] @ mat_en, mat_en, pos[rate], v_a_ned)
        sin_el = np.sin(np.maximum(el, 1e-3))
        sig_c = np.where(np.isfinite(self.pr_sigma) & (self.pr_sigma > 0), self.pr_sigma,
                         s.code_sigma_zenith / sin_el)
        sig_r = np.where(np.isfinite(self.rate_sigma) & (self.rate_sigma > 0),
                         self.rate_sigma, s.rate_sigma_zenith / sin_el)
        # + (k_I I)^2 + (sigma_T / (sin el + 0.1))^2: the atmosphere models' own errors
        var_atm = (s.iono_model_error * iono) ** 2 + (s.tropo_model_error / (sin_el + 0.1)) ** 2
        var_c = sig_c * sig_c + s.correlated_inflation * var_atm
        var_e = sig_c * sig_c + var_atm
        sigma_e = sigma.copy()
        sigma[:code.size] = np.sqrt(var_c[code])
        sigma[code.size:] = sig_r[rate]
        sigma_e[:code.size] = np.sqrt(var_e[code])
        sigma_e[code.size:] = sig_r[rate]
        # the slowly varying share of each code row's variance (the atmosphere models'
        # errors, not inflated, and code_slow_share of the noise: multipath):
        # `integrity.monitor` treats it apart from the white noise
        slow = np.zeros(m)
        slow[:code.size] = ((var_e - sig_c * sig_c) + s.code_slow_share * sig_c * sig_c)[code]
        used = [self.sats[k] for k in code]
        used_rate = [self.sats[k] for k in rate]
        groups = {sat: [j] for j, sat in enumerate(used)}
        for j, sat in enumerate(used_rate):
            groups[sat].append(len(used) + j)
        lin = RawLinearization(z, H, np.diag(sigma * sigma), np.diag(sigma_e * sigma_e), slow,
                               groups, code.size)
        lin.used, lin.used_rate = used, used_rate
        return lin
