"""
WGS-84 Earth model: constants, radii of curvature, normal gravity, frame rates, conversions.

Geodetic latitude/longitude in radians, heights in metres above the ellipsoid, ECEF in metres.
Local frames: NED (the core's navigation frame) and ENU (ROS, REP-105) about a datum.
"""

import math

import numpy as np

# WGS-84 defining constants (NIMA TR8350.2, Table 3.1).
A = 6378137.0                       # semi-major axis [m]
F = 1.0 / 298.257223563             # flattening [-]
OMEGA_IE = 7.292115e-5              # Earth rotation rate [rad/s]
GM = 3.986004418e14                 # gravitational constant [m^3/s^2]
# Derived constants.
B = A * (1.0 - F)                   # semi-minor axis [m]
E2 = F * (2.0 - F)                  # first eccentricity squared [-]
EP2 = E2 / (1.0 - E2)               # second eccentricity squared [-]
# Somigliana normal gravity (TR8350.2 eq. 4-1): equatorial gravity and its constant k.
GAMMA_E = 9.7803253359              # [m/s^2]
SOMIGLIANA_K = 0.00193185265241     # [-]
# m = omega^2 a^2 b / GM (TR8350.2 eq. 4-3 term).
M_RATIO = OMEGA_IE ** 2 * A ** 2 * B / GM


def radii(lat):
    """
    Meridian and prime-vertical radii of curvature [m] at geodetic latitude ``lat`` [rad].

    R_M = a (1 - e^2) / (1 - e^2 sin^2 lat)^(3/2),  R_N = a / sqrt(1 - e^2 sin^2 lat)
    [Groves eq. 2.105, 2.106].
    """
    s2 = math.sin(lat) ** 2
    w = 1.0 - E2 * s2
    r_n = A / math.sqrt(w)
    r_m = r_n * (1.0 - E2) / w
    return r_m, r_n


def gravity(lat, h):
    """
    Magnitude of normal gravity [m/s^2] at latitude ``lat`` [rad] and height ``h`` [m].

    Somigliana on the ellipsoid [TR8350.2 eq. 4-1]:
        g0 = g_e (1 + k sin^2 lat) / sqrt(1 - e^2 sin^2 lat)
    with the second-order height correction [TR8350.2 eq. 4-3; Groves eq. 2.140 form]:
        g = g0 (1 - 2/a (1 + f + m - 2 f sin^2 lat) h + 3 h^2 / a^2)
    Gravity points along +Down in NED (plumb-line deflection ignored).
    """
    s2 = math.sin(lat) ** 2
    g0 = GAMMA_E * (1.0 + SOMIGLIANA_K * s2) / math.sqrt(1.0 - E2 * s2)
    return g0 * (1.0 - 2.0 / A * (1.0 + F + M_RATIO - 2.0 * F * s2) * h + 3.0 * h * h / (A * A))


def gravity_ned(lat, h):
    """Return the normal gravity vector in NED [m/s^2]: (0, 0, g)."""
    return np.array([0.0, 0.0, gravity(lat, h)])


def earth_rate_ned(lat):
    """Earth rotation rate resolved in NED, omega_ie_n [rad/s] [Groves eq. 5.41]."""
    return np.array([OMEGA_IE * math.cos(lat), 0.0, -OMEGA_IE * math.sin(lat)])


def transport_rate_ned(lat, h, vel_ned):
    """
    Transport rate omega_en_n [rad/s] of the NED frame over the ellipsoid [Groves eq. 5.44].

    omega_en_n = (v_E/(R_N+h), -v_N/(R_M+h), -v_E tan(lat)/(R_N+h))
    """
    r_m, r_n = radii(lat)
    v_n, v_e = vel_ned[0], vel_ned[1]
    return np.array([v_e / (r_n + h), -v_n / (r_m + h), -v_e * math.tan(lat) / (r_n + h)])


def lla_to_ecef(lat, lon, h):
    """Geodetic (lat, lon [rad], h [m]) to ECEF [m] [Groves eq. 2.112]. Accepts arrays."""
    lat = np.asarray(lat, dtype=float)
    lon = np.asarray(lon, dtype=float)
    h = np.asarray(h, dtype=float)
    sl = np.sin(lat)
    r_n = A / np.sqrt(1.0 - E2 * sl * sl)
    cl = np.cos(lat)
    x = (r_n + h) * cl * np.cos(lon)
    y = (r_n + h) * cl * np.sin(lon)
    z = (r_n * (1.0 - E2) + h) * sl
    return np.stack([x, y, z], axis=-1)


def lla_to_ecef_scalar(lat, lon, h):
    """`lla_to_ecef` for one point, as a float tuple (no arrays: for per-sample code)."""
    sl = math.sin(lat)
    r_n = A / math.sqrt(1.0 - E2 * sl * sl)
    cl = math.cos(lat)
    return ((r_n + h) * cl * math.cos(lon), (r_n + h) * cl * math.sin(lon),
            (r_n * (1.0 - E2) + h) * sl)


def ecef_to_lla(r_e):
    """
    ECEF [m] to geodetic (lat, lon [rad], h [m]). Accepts (3,) or (N, 3).

    Bowring's initial parametric latitude followed by Newton refinement of the latitude
    equation; converges to below 1e-12 rad within three iterations anywhere outside the
    Earth's centre [Groves Sec. 2.4.2, Bowring 1976].
    """
    r_e = np.asarray(r_e, dtype=float)
    x, y, z = r_e[..., 0], r_e[..., 1], r_e[..., 2]
    lon = np.arctan2(y, x)
    p = np.hypot(x, y)
    # Bowring's formula for an excellent starting latitude.
    beta = np.arctan2(z * A, p * B)
    lat = np.arctan2(z + EP2 * B * np.sin(beta) ** 3, p - E2 * A * np.cos(beta) ** 3)
    for _ in range(3):
        sl = np.sin(lat)
        r_n = A / np.sqrt(1.0 - E2 * sl * sl)
        # tan(lat) = (z + e^2 R_N sin(lat)) / p, solved by fixed point (quadratic here).
        lat = np.arctan2(z + E2 * r_n * sl, p)
    sl = np.sin(lat)
    cl = np.cos(lat)
    # h from the better-conditioned projection onto the ellipsoid normal.
    h = p * cl + z * sl - A * np.sqrt(1.0 - E2 * sl * sl)
    return lat, lon, h


def mat_en(lat, lon):
    """Rotation matrix from NED at (lat, lon) to ECEF, C_n^e [Groves eq. 2.150]."""
    sl, cl = math.sin(lat), math.cos(lat)
    so, co = math.sin(lon), math.cos(lon)
    return np.array([
        [-sl * co, -so, -cl * co],
        [-sl * so, co, -cl * so],
        [cl, 0.0, -sl],
    ])


# Constant permutation between NED and ENU (its own inverse).
MAT_ENU_NED = np.array([[0.0, 1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, -1.0]])


def lla_to_ned(lat, lon, h, lat0, lon0, h0):
    """Geodetic to local NED [m] about the datum (lat0, lon0, h0). Accepts arrays."""
    d_e = lla_to_ecef(lat, lon, h) - lla_to_ecef(lat0, lon0, h0)
    return d_e @ mat_en(lat0, lon0)


def ned_to_lla(r_ned, lat0, lon0, h0):
    """Local NED [m] about the datum to geodetic (lat, lon [rad], h [m]). Accepts (N, 3)."""
    r_e = np.asarray(r_ned, dtype=float) @ mat_en(lat0, lon0).T + lla_to_ecef(lat0, lon0, h0)
    return ecef_to_lla(r_e)


def lla_to_enu(lat, lon, h, lat0, lon0, h0):
    """Geodetic to local ENU [m] about the datum (REP-105 ``map``-style frame)."""
    return lla_to_ned(lat, lon, h, lat0, lon0, h0) @ MAT_ENU_NED.T


def enu_to_lla(r_enu, lat0, lon0, h0):
    """Local ENU [m] about the datum to geodetic (lat, lon [rad], h [m])."""
    return ned_to_lla(np.asarray(r_enu, dtype=float) @ MAT_ENU_NED.T, lat0, lon0, h0)


def dlla_to_dned(lat, h):
    """
    Diagonal of the map from (dlat, dlon, dh) [rad, rad, m] to a small NED offset [m].

    dN = (R_M + h) dlat, dE = (R_N + h) cos(lat) dlon, dD = -dh [Groves eq. 2.119].
    """
    r_m, r_n = radii(lat)
    return np.array([r_m + h, (r_n + h) * math.cos(lat), -1.0])
