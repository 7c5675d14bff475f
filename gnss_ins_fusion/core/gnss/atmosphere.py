"""
Line-of-sight geometry, atmospheric delays and pseudorange weights (numpy only).

Angles in radians, heights in metres above the WGS-84 ellipsoid, delays in metres, time in
float seconds. Sources:
* Klobuchar: IS-GPS-200N sec. 20.3.3.5.2.5 and Figure 20-4.
* Saastamoinen (1972), "Atmospheric correction for the troposphere and stratosphere in radio
  ranging of satellites", Geophys. Monogr. 15, with the Davis et al. (1985) gravity factor; the
  standard atmosphere and vapour-pressure forms of RTKLIB's ``tropmodel`` (Takasu, RTKLIB
  2.4.2 manual, App. E.5).
* Niell (1996), "Global mapping functions for the atmosphere delay at radio wavelengths",
  JGR 101(B2), 3227-3246 (Table 3 coefficients, continued fraction, height correction).
"""

import math

from gnss_ins_fusion.core.nav import earth
import numpy as np

C_LIGHT = 299792458.0               # speed of light [m/s] (IS-GPS-200 value)
F_L1 = 1575.42e6                    # GPS L1 carrier [Hz]
H_MIN, H_MAX = -100.0, 1.0e4        # height range of the tropospheric model [m]
_TWO_PI = 2.0 * math.pi

# Niell (1996) Table 3, rows a, b, c; columns |lat| = 15, 30, 45, 60, 75 deg.
_NMF_LAT_DEG = np.array([15.0, 30.0, 45.0, 60.0, 75.0])
_NMF_HYD_AVG = np.array([
    [1.2769934e-3, 1.2683230e-3, 1.2465397e-3, 1.2196049e-3, 1.2045996e-3],
    [2.9153695e-3, 2.9152299e-3, 2.9288445e-3, 2.9022565e-3, 2.9024912e-3],
    [62.610505e-3, 62.837393e-3, 63.721774e-3, 63.824265e-3, 64.258455e-3]])
_NMF_HYD_AMP = np.array([
    [0.0, 1.2709626e-5, 2.6523662e-5, 3.4000452e-5, 4.1202191e-5],
    [0.0, 2.1414979e-5, 3.0160779e-5, 7.2562722e-5, 11.723375e-5],
    [0.0, 9.0128400e-5, 4.3497037e-5, 84.795348e-5, 170.37206e-5]])
_NMF_WET = np.array([
    [5.8021897e-4, 5.6794847e-4, 5.8118019e-4, 5.9727542e-4, 6.1641693e-4],
    [1.4275268e-3, 1.5138625e-3, 1.4572752e-3, 1.5007428e-3, 1.7599082e-3],
    [4.3472961e-2, 4.6729510e-2, 4.3908931e-2, 4.4626982e-2, 5.4736038e-2]])
_NMF_HT = (2.53e-5, 5.49e-3, 1.14e-3)   # hydrostatic height-correction a, b, c [per km]
_NMF_DOY0 = 28.0                        # phase of the seasonal term [day of year]
_HALF_YEAR = 365.25 / 2.0               # southern-hemisphere seasonal shift [days]


def _out(x):
    """Return a 0-d array as a float, anything else unchanged."""
    return float(x) if np.ndim(x) == 0 else x


def elevation_azimuth(rx_ecef, sat_ecef):
    """
    Elevation and azimuth of satellites seen from one receiver (geodetic local ENU frame).

    Parameters
    ----------
    rx_ecef : array_like, shape (3,)
        Receiver position, ECEF [m].
    sat_ecef : array_like, shape (N, 3) or (3,)
        Satellite positions, ECEF [m].

    Returns
    -------
    elevation, azimuth : ndarray, shape (N,), or float for a (3,) input
        Elevation above the local horizontal plane [rad] in [-pi/2, pi/2]; azimuth clockwise
        from geodetic north [rad] in [0, 2 pi).

    """
    rx = np.asarray(rx_ecef, dtype=float).reshape(3)
    lat, lon, _ = earth.ecef_to_lla(rx)
    sl, cl, so, co = math.sin(lat), math.cos(lat), math.sin(lon), math.cos(lon)
    # Rows: east, north, up (ellipsoid normal) in ECEF: the NED axes of Groves eq. 2.150.
    c_enu = np.array([[-so, co, 0.0], [-sl * co, -sl * so, cl], [cl * co, cl * so, sl]])
    enu = (np.asarray(sat_ecef, dtype=float) - rx) @ c_enu.T
    east, north, up = enu[..., 0], enu[..., 1], enu[..., 2]
    el = np.arctan2(up, np.hypot(east, north))
    az = np.arctan2(east, north)
    az = np.where(az < 0.0, az + _TWO_PI, az)
    # -tiny + 2 pi rounds to 2 pi: fold it back into [0, 2 pi).
    az = np.where(az >= _TWO_PI, 0.0, az)
    return _out(el), _out(az)


def klobuchar_delay(alpha, beta, lat, lon, elevation, azimuth, t_gps_tow):
    """
    GPS broadcast (Klobuchar) ionospheric group delay on L1 [m], IS-GPS-200N Figure 20-4.

    Parameters
    ----------
    alpha : array_like, shape (4,)
        Broadcast alpha_0..3 [s, s/semicircle, s/semicircle^2, s/semicircle^3] (RINEX 2
        ION ALPHA, RINEX 3 'GPSA').
    beta : array_like, shape (4,)
        Broadcast beta_0..3 [s, s/semicircle, ...] (RINEX 2 ION BETA, RINEX 3 'GPSB').
    lat, lon : float
        Receiver geodetic latitude and longitude [rad].
    elevation, azimuth : array_like, shape (N,) or scalar
        Satellite elevation and azimuth (clockwise from north) [rad].
    t_gps_tow : float
        GPS time [s] (time of week or of day: only its value modulo 86400 s matters).

    Returns
    -------
    ndarray, shape (N,), or float
        Slant L1 group delay [m] = c * T_iono; use `iono_scale` for other frequencies.

    """
    alpha = np.asarray(alpha, dtype=float).reshape(4)
    beta = np.asarray(beta, dtype=float).reshape(4)
    el = np.asarray(elevation, dtype=float) / math.pi       # [semicircles]
    az = np.asarray(azimuth, dtype=float)                   # [rad]
    phi_u, lam_u = lat / math.pi, lon / math.pi             # [semicircles]
    # Earth-centred angle psi = 0.0137 / (E + 0.11) - 0.022 [semicircles] (IS-GPS-200N
    # 20.3.3.5.2.5, Figure 20-4; all the steps below).
    psi = 0.0137 / (el + 0.11) - 0.022
    # Pierce-point latitude phi_i = phi_u + psi cos A, clamped to |phi_i| <= 0.416.
    phi_i = np.clip(phi_u + psi * np.cos(az), -0.416, 0.416)
    # Pierce-point longitude lambda_i = lambda_u + psi sin A / cos(phi_i).
    lam_i = lam_u + psi * np.sin(az) / np.cos(phi_i * math.pi)
    # Geomagnetic latitude phi_m = phi_i + 0.064 cos(lambda_i - 1.617).
    phi_m = phi_i + 0.064 * np.cos((lam_i - 1.617) * math.pi)
    # Local time t = 4.32e4 lambda_i + GPS time [s], wrapped to 0 <= t < 86400.
    t = np.mod(4.32e4 * lam_i + t_gps_tow, 86400.0)
    t = np.where(t >= 86400.0, t - 86400.0, t)              # mod of -tiny rounds to 86400
    # Obliquity factor F = 1 + 16 (0.53 - E)^3.
    f_obl = 1.0 + 16.0 * (0.53 - el) ** 3
    # AMP = sum alpha_n phi_m^n (floored at 0) [s]; PER = sum beta_n phi_m^n (>= 72000) [s].
    powers = np.asarray(phi_m)[..., None] ** np.arange(4)
    amp = np.maximum(powers @ alpha, 0.0)
    per = np.maximum(powers @ beta, 72000.0)
    # Phase x = 2 pi (t - 50400) / PER [rad].
    x = _TWO_PI * (t - 50400.0) / per
    # T_iono = F [5e-9 + AMP (1 - x^2/2 + x^4/24)] if |x| < 1.57, else F * 5e-9 [s].
    day = 5.0e-9 + amp * (1.0 - x * x / 2.0 + x ** 4 / 24.0)
    t_iono = f_obl * np.where(np.abs(x) < 1.57, day, 5.0e-9)
    return _out(C_LIGHT * t_iono)


def iono_scale(freq_hz):
    """
    Factor (1575.42e6 / freq)^2 taking an L1 ionospheric group delay to ``freq_hz`` [Hz].

    First-order ionospheric delay scales as 40.3 TEC / f^2, so d(f) = d(L1) (f_L1 / f)^2.
    """
    return (F_L1 / np.asarray(freq_hz, dtype=float)) ** 2


def saastamoinen_zenith(lat, h, pressure=None, temperature=None, humidity=0.5):
    """
    Saastamoinen zenith hydrostatic and wet delays [m].

    Parameters
    ----------
    lat : float or array_like
        Geodetic latitude [rad].
    h : float or array_like
        Height [m]; clipped to [H_MIN, H_MAX] = [-100, 10000] m. RTKLIB instead returns 0
        outside that range; clipping keeps the delay finite and continuous when a
        single-point solution starts far from the Earth's surface (e.g. at its centre, where
        the standard atmosphere would give NaN) and costs nothing for real receivers.
    pressure : float, optional
        Total pressure [Pa]; default the standard atmosphere
        p = 1013.25 (1 - 2.2557e-5 h)^5.2568 hPa.
    temperature : float, optional
        Temperature [K]; default the standard atmosphere T = 15 - 6.5e-3 h + 273.15 K.
    humidity : float
        Relative humidity [0..1] giving the water-vapour pressure e.

    Returns
    -------
    zhd, zwd : float or ndarray
        Zenith hydrostatic and zenith wet delays [m].

    """
    hc = np.clip(np.asarray(h, dtype=float), H_MIN, H_MAX)
    # Standard atmosphere (RTKLIB manual App. E.5, tropmodel): p [hPa], T [K].
    p_hpa = (1013.25 * (1.0 - 2.2557e-5 * hc) ** 5.2568 if pressure is None
             else np.asarray(pressure, dtype=float) / 100.0)
    t_k = 15.0 - 6.5e-3 * hc + 273.15 if temperature is None else np.asarray(temperature, float)
    # Water-vapour pressure e = 6.108 RH exp((17.15 T - 4684) / (T - 38.45)) [hPa] (ibid.).
    e_hpa = 6.108 * humidity * np.exp((17.15 * t_k - 4684.0) / (t_k - 38.45))
    # ZHD = 0.0022768 p / (1 - 0.00266 cos 2 lat - 0.00028 h_km) [Saastamoinen 1972; Davis 1985].
    zhd = 0.0022768 * p_hpa / (1.0 - 0.00266 * np.cos(2.0 * np.asarray(lat)) - 0.00028 * hc / 1e3)
    # ZWD = 0.002277 (1255 / T + 0.05) e [Saastamoinen 1972].
    zwd = 0.002277 * (1255.0 / t_k + 0.05) * e_hpa
    return _out(zhd), _out(zwd)


def _marini(sin_el, a, b, c):
    """Continued fraction of Marini (1972) normalised to 1 at the zenith [Niell 1996]."""
    return (1.0 + a / (1.0 + b / (1.0 + c))) / (sin_el + a / (sin_el + b / (sin_el + c)))


def niell_mapping(elevation, lat, h, doy):
    """
    Niell (1996) hydrostatic and wet mapping functions.

    Parameters
    ----------
    elevation : array_like, shape (N,) or scalar
        Elevation [rad], in (0, pi/2] (non-finite at 0).
    lat : float
        Geodetic latitude [rad]; coefficients are interpolated linearly in |lat| between the
        Table 3 rows (15..75 deg) and held constant outside them.
    h : float
        Height [m] for the hydrostatic height correction (Niell uses height above sea level;
        a 100 m geoid separation changes m_h by < 3e-3 at 5 deg).
    doy : float
        Day of year (UT, fractional allowed). South of the equator half a year is added.

    Returns
    -------
    m_h, m_w : ndarray, shape (N,), or float
        Hydrostatic and wet mapping functions [-].

    """
    s = np.sin(np.asarray(elevation, dtype=float))
    abs_lat = abs(math.degrees(lat))
    t = doy + (_HALF_YEAR if lat < 0.0 else 0.0)
    # Seasonal term: a(lat, t) = a_avg(lat) - a_amp(lat) cos(2 pi (t - 28) / 365.25).
    season = math.cos(_TWO_PI * (t - _NMF_DOY0) / 365.25)
    hyd = [np.interp(abs_lat, _NMF_LAT_DEG, _NMF_HYD_AVG[i])
           - np.interp(abs_lat, _NMF_LAT_DEG, _NMF_HYD_AMP[i]) * season for i in range(3)]
    wet = [np.interp(abs_lat, _NMF_LAT_DEG, _NMF_WET[i]) for i in range(3)]
    # Height correction dm_h = (1 / sin E - f(E; a_ht, b_ht, c_ht)) h_km.
    dm_h = (1.0 / s - _marini(s, *_NMF_HT)) * (h / 1000.0)
    return _out(_marini(s, *hyd) + dm_h), _out(_marini(s, *wet))


def tropo_delay(lat, h, elevation, doy, pressure=None, temperature=None, humidity=0.5):
    """
    Slant tropospheric delay [m] = ZHD m_h + ZWD m_w (Saastamoinen zenith, Niell mapping).

    ``h`` [m] is clipped to [H_MIN, H_MAX] for both parts; other arguments as in
    `saastamoinen_zenith` and `niell_mapping`. Returns shape (N,) or float like ``elevation``.
    """
    zhd, zwd = saastamoinen_zenith(lat, h, pressure, temperature, humidity)
    m_h, m_w = niell_mapping(elevation, lat, float(np.clip(h, H_MIN, H_MAX)), doy)
    return _out(zhd * m_h + zwd * m_w)


def elevation_weight_sigma(elevation, cn0_dbhz=None, sigma0=0.003, sigma_el=0.003,
                           error_ratio=100.0, cn0_coeff=1.1e4):
    """
    Pseudorange standard deviation [m] from elevation and, optionally, C/N0.

    sigma^2 = (R a)^2 + (R b)^2 / sin^2(el)  [+ C 10^(-C/N0 / 10)]

    The first part has the form of RTKLIB's ``varerr`` (rtkpos.c) with its defaults: carrier
    factors a = b = 0.003 m times the code/carrier error ratio R = 100, i.e. 0.3 m. The C/N0
    term has the form of the SIGMA-epsilon model (Hartinger & Brunner 1999) built on the
    thermal-noise tracking jitter of Langley (1997, "GPS receiver system noise", GPS World 8,
    p. 40): a DLL with noise bandwidth B_L and early-late spacing d (chips) gives
    sigma^2 = (c T_c)^2 B_L d / (2 c/n0).
    The default C = 1.1e4 m^2 Hz is that for C/A code (c T_c = 293.05 m), B_L = 0.5 Hz and
    d = 0.5 (1.07e4), the value also used for C/N0 weighting in urban GNSS work. That term
    alone is 0.59 m at 45 dB-Hz and 3.3 m at 30 dB-Hz.

    Parameters
    ----------
    elevation : float or array_like, shape (N,)
        Elevation [rad].
    cn0_dbhz : float or array_like, shape (N,), optional
        Carrier-to-noise density [dB-Hz].
    sigma0, sigma_el : float
        a and b [m] before the error ratio.
    error_ratio : float
        R [-], multiplies a and b.
    cn0_coeff : float
        C [m^2 Hz].

    Returns
    -------
    float or ndarray
        sigma [m]. A scalar elevation <= 0 (or NaN) raises ValueError; in an array those
        entries get inf (zero weight), so a batch never fails on one bad satellite.

    """
    el = np.asarray(elevation, dtype=float)
    if el.ndim == 0 and not el > 0.0:
        raise ValueError(f'elevation must be > 0 rad, got {float(el)}')
    valid = el > 0.0
    s = np.sin(np.where(valid, el, 0.5 * math.pi))
    var = (error_ratio * sigma0) ** 2 + (error_ratio * sigma_el) ** 2 / (s * s)
    if cn0_dbhz is not None:
        # sigma_cn0^2 = C 10^(-C/N0 / 10), C/N0 in dB-Hz.
        var = var + cn0_coeff * 10.0 ** (-np.asarray(cn0_dbhz, dtype=float) / 10.0)
    return _out(np.where(valid, np.sqrt(var), np.inf))


def elevation_mask(elevation, mask_deg):
    """Boolean array: True where elevation [rad] >= mask_deg [deg] (NaN gives False)."""
    return np.asarray(elevation, dtype=float) >= math.radians(mask_deg)
