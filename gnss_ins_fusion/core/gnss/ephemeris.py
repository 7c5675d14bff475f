"""
Satellite position, velocity and clock from broadcast Kepler ephemerides.

The systems are GPS, Galileo, BeiDou and QZSS; the module also chooses the ephemeris for
an epoch.

    pvc = satellite_state(eph, t_gpst)        # SatState: ECEF pos, vel, clock bias, drift
    eph = store.select('G05', t_gpst)         # EphemerisStore: healthy, nearest Toe

Positions are in the ECEF frame at the time ``t`` itself (WGS-84 / Galileo GTRF / CGCS2000:
the same to centimetres).  The Earth rotation during the signal's flight (Sagnac) is applied
where the receiver is known (`transmit_state`).  All times are GPS time [s].
"""

import dataclasses
import math

import numpy as np

C_LIGHT = 299792458.0                   # [m/s]

# gravitational constant [m^3/s^2] and Earth rate [rad/s] each system's ICD prescribes
# [IS-GPS-200 Table 20-IV; Galileo OS SIS ICD Table 59; BDS-SIS-ICD-B1I 3.0 Table 5-9]
_MU = {'G': 3.986005e14, 'J': 3.986005e14, 'E': 3.986004418e14, 'C': 3.986004418e14}
# the GPS ICD's Earth rate, also the Sagnac rate of the range models (spp, GnssRaw, sim)
OMEGA_E_GPS = 7.2921151467e-5
_OMEGA_E = {'G': OMEGA_E_GPS, 'J': OMEGA_E_GPS, 'E': OMEGA_E_GPS,
            'C': 7.292115e-5}
# ephemeris age limits |t - Toe| [s] (GPS fit interval 4 h; Galileo and BeiDou as RTKLIB)
MAX_AGE = {'G': 7200.0 + 60.0, 'J': 7200.0 + 60.0, 'E': 14400.0, 'C': 21600.0}
# BeiDou GEO satellites (BDS-SIS-ICD-B1I 3.0 sec. 5.2.4.12): C01-C05, C59-C63
_BDS_GEO = {1, 2, 3, 4, 5, 59, 60, 61, 62, 63}


@dataclasses.dataclass
class SatState:
    """
    Satellite ECEF position [m] and velocity [m/s], and its clock offset [s] and drift [s/s].

    The relativistic correction is included in the clock, the group delay not (see
    `group_delay`).
    """

    pos: np.ndarray
    vel: np.ndarray
    clock_bias: float
    clock_drift: float


def _is_geo(sat):
    return sat[0] == 'C' and int(sat[1:]) in _BDS_GEO


def satellite_state(eph, t):
    """
    Position, velocity and clock of ``eph``'s satellite at GPS time ``t`` [s].

    The algorithm of IS-GPS-200 Table 20-IV (orbit) and 20.3.3.3.3.1 (clock), which the
    Galileo and BeiDou ICDs repeat with their own constants; BeiDou GEO satellites use the
    rotation of BDS-SIS-ICD-B1I 3.0 sec. 5.2.4.12.  Velocity by the analytic derivatives.
    """
    system = eph.sat[0]
    mu, omega_e = _MU[system], _OMEGA_E[system]
    a = eph.sqrt_a * eph.sqrt_a
    # n = sqrt(mu / A^3) + dn;  t_k = t - toe;  M_k = M0 + n t_k
    n = math.sqrt(mu / (a * a * a)) + eph.delta_n
    tk = t - eph.toe
    mk = eph.m0 + n * tk
    # Kepler's equation M = E - e sin E, by Newton's method
    ek = mk
    for _ in range(10):
        d = (ek - eph.e * math.sin(ek) - mk) / (1.0 - eph.e * math.cos(ek))
        ek -= d
        if abs(d) < 1e-14:
            break
    sin_e, cos_e = math.sin(ek), math.cos(ek)
    # true anomaly, argument of latitude, second-harmonic corrections
    q = math.sqrt(1.0 - eph.e * eph.e)
    vk = math.atan2(q * sin_e, cos_e - eph.e)
    phi = vk + eph.omega
    s2, c2 = math.sin(2.0 * phi), math.cos(2.0 * phi)
    uk = phi + eph.cus * s2 + eph.cuc * c2
    rk = a * (1.0 - eph.e * cos_e) + eph.crs * s2 + eph.crc * c2
    ik = eph.i0 + eph.idot * tk + eph.cis * s2 + eph.cic * c2
    # rates: dE/dt, dv/dt and the corrected elements' rates [IS-GPS-200 Table 20-IV, rates]
    ek_dot = n / (1.0 - eph.e * cos_e)
    vk_dot = ek_dot * q / (1.0 - eph.e * cos_e)
    ik_dot = eph.idot + 2.0 * vk_dot * (eph.cis * c2 - eph.cic * s2)
    uk_dot = vk_dot + 2.0 * vk_dot * (eph.cus * c2 - eph.cuc * s2)
    rk_dot = eph.e * a * ek_dot * sin_e + 2.0 * vk_dot * (eph.crs * c2 - eph.crc * s2)
    # position in the orbital plane
    su, cu = math.sin(uk), math.cos(uk)
    xp, yp = rk * cu, rk * su
    xp_dot = rk_dot * cu - yp * uk_dot
    yp_dot = rk_dot * su + xp * uk_dot
    si, ci = math.sin(ik), math.cos(ik)
    if _is_geo(eph.sat):
        # GEO: the node in an inertial-like frame, then R_Z(w_e t_k) R_X(-5 deg)
        om = eph.omega0 + eph.omega_dot * tk - omega_e * eph.toe_sow
        om_dot = eph.omega_dot
    else:
        # Omega_k = Omega0 + (Omega_dot - w_e) t_k - w_e toe
        om = eph.omega0 + (eph.omega_dot - omega_e) * tk - omega_e * eph.toe_sow
        om_dot = eph.omega_dot - omega_e
    so, co = math.sin(om), math.cos(om)
    x = xp * co - yp * ci * so
    y = xp * so + yp * ci * co
    z = yp * si
    vx = xp_dot * co - yp_dot * ci * so + yp * si * so * ik_dot - om_dot * y
    vy = xp_dot * so + yp_dot * ci * co - yp * si * co * ik_dot + om_dot * x
    vz = yp_dot * si + yp * ci * ik_dot
    pos, vel = np.array([x, y, z]), np.array([vx, vy, vz])
    if _is_geo(eph.sat):
        pos, vel = _geo_rotation(pos, vel, omega_e * tk, omega_e)
    # clock: af0 + af1 dt + af2 dt^2 + dt_r,  dt_r = F e sqrt(A) sin E_k,  F = -2 sqrt(mu)/c^2
    # [IS-GPS-200 20.3.3.3.3.1]
    f_rel = -2.0 * math.sqrt(mu) / (C_LIGHT * C_LIGHT)
    dt = t - eph.toc
    bias = eph.af0 + eph.af1 * dt + eph.af2 * dt * dt + f_rel * eph.e * eph.sqrt_a * sin_e
    drift = eph.af1 + 2.0 * eph.af2 * dt + f_rel * eph.e * eph.sqrt_a * cos_e * ek_dot
    return SatState(pos=pos, vel=vel, clock_bias=bias, clock_drift=drift)


def _geo_rotation(pos, vel, angle, omega_e):
    """Rotate a BeiDou GEO: r = R_Z(w_e t_k) R_X(-5 deg) r_GK and its rate [BDS ICD 5.2.4.12]."""
    c5, s5 = math.cos(math.radians(-5.0)), math.sin(math.radians(-5.0))
    rx = np.array([[1.0, 0.0, 0.0], [0.0, c5, s5], [0.0, -s5, c5]])
    ca, sa = math.cos(angle), math.sin(angle)
    rz = np.array([[ca, sa, 0.0], [-sa, ca, 0.0], [0.0, 0.0, 1.0]])
    drz = omega_e * np.array([[-sa, ca, 0.0], [-ca, -sa, 0.0], [0.0, 0.0, 0.0]])
    p = rx @ pos
    return rz @ p, rz @ (rx @ vel) + drz @ p


def group_delay(eph):
    """
    Return the group delay a single-frequency user subtracts from the satellite clock [s].

    GPS/QZSS L1 C/A: TGD [IS-GPS-200 20.3.3.3.3.2]; Galileo E1: BGD(E1, E5b) [OS SIS ICD 5.1.5];
    BeiDou B1I: TGD1 [BDS ICD 5.2.4.10].
    """
    return eph.tgd


def sagnac_rotate(pos, vel, tau, omega_e=_OMEGA_E['G']):
    """
    Rotate a transmit-time position and velocity into the ECEF frame of the reception time.

    The reception is a flight time ``tau`` [s] later: rotated about z by w_e tau
    [IS-GPS-200 20.3.3.4.3.4].
    """
    a = omega_e * tau
    ca, sa = math.cos(a), math.sin(a)
    rz = np.array([[ca, sa, 0.0], [-sa, ca, 0.0], [0.0, 0.0, 1.0]])
    return rz @ pos, rz @ vel


def rotate_z_rows(pos, vel, angle):
    """Rotate the rows of pos, vel (N, 3) by R_z(angle) = [[c, s, 0], [-s, c, 0], [0, 0, 1]]."""
    c, s = np.cos(angle), np.sin(angle)
    p = np.column_stack([c * pos[:, 0] + s * pos[:, 1], -s * pos[:, 0] + c * pos[:, 1],
                         pos[:, 2]])
    v = np.column_stack([c * vel[:, 0] + s * vel[:, 1], -s * vel[:, 0] + c * vel[:, 1],
                         vel[:, 2]])
    return p, v


def transmit_state(eph, t_rx, pseudorange, rx_pos=None):
    """
    Return the satellite state at the transmission of a signal received at GPS time ``t_rx``.

    The signal has ``pseudorange`` [m]; the state is in the ECEF frame of ``t_rx``.

    The transmit time in the satellite's time is t_rx - P/c; GPS time of transmission is that
    minus the satellite clock offset [IS-GPS-200 20.3.3.3.3.1].  With the receiver position
    ``rx_pos`` the flight time is the geometric range over c and the Earth's rotation during
    it is applied (Sagnac); without it, P/c is used for the rotation.
    Returns (SatState, t_transmit).
    """
    t_sv = t_rx - pseudorange / C_LIGHT
    st = satellite_state(eph, t_sv)
    t_tx = t_sv - st.clock_bias
    st = satellite_state(eph, t_tx)
    tau = t_rx - t_tx
    if rx_pos is not None:
        for _ in range(2):
            p, _ = sagnac_rotate(st.pos, st.vel, tau, _OMEGA_E[eph.sat[0]])
            tau = np.linalg.norm(p - rx_pos) / C_LIGHT
    pos, vel = sagnac_rotate(st.pos, st.vel, tau, _OMEGA_E[eph.sat[0]])
    return SatState(pos=pos, vel=vel, clock_bias=st.clock_bias,
                    clock_drift=st.clock_drift), t_tx


class EphemerisStore:
    """The ephemerides of one or more navigation files, and the choice for an epoch."""

    def __init__(self, *navs):
        self.by_sat = {}
        for nav in navs:
            for sat, ephs in nav.ephemerides.items():
                self.by_sat.setdefault(sat, []).extend(ephs)
        for ephs in self.by_sat.values():
            ephs.sort(key=lambda e: e.toe)

    def select(self, sat, t, allow_unhealthy=False):
        """
        Return the ephemeris of ``sat`` to use at GPS time ``t``, or None when there is none.

        It is healthy, with the nearest Toe within `MAX_AGE`.  Galileo prefers I/NAV records
        (data sources bit 9: clock for E5b/E1, the pair of the BGD used for E1).
        """
        best, best_key = None, None
        limit = MAX_AGE.get(sat[0])
        if limit is None:
            return None
        for e in self.by_sat.get(sat, ()):
            age = abs(t - e.toe)
            if age > limit or (e.health and not allow_unhealthy):
                continue
            if sat[0] == 'E' and e.data_sources and not e.data_sources & (1 << 9):
                key = (1, age)              # F/NAV: only when no I/NAV record fits
            else:
                key = (0, age)
            if best_key is None or key < best_key:
                best, best_key = e, key
        return best


def load_navigation(*paths):
    """
    Read RINEX navigation files into (EphemerisStore, Klobuchar (alpha, beta) or None).

    The first file with GPS ionosphere coefficients gives them; raises OSError or ValueError.
    """
    from gnss_ins_fusion.core.gnss.rinex_nav import read_nav
    navs = [read_nav(p) for p in paths]
    klob = next(((n.iono['GPSA'], n.iono['GPSB']) for n in navs
                 if 'GPSA' in n.iono and 'GPSB' in n.iono), None)
    return EphemerisStore(*navs), klob
