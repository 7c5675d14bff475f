"""
Line-of-sight geometry, atmospheric delays and weights against hand-derived values.

(core/gnss/atmosphere.py)
"""

import math

from gnss_ins_fusion.core.gnss import atmosphere as atm
from gnss_ins_fusion.core.nav import earth
import numpy as np
import pytest

C = 299792458.0
# RTKLIB's ion_default (a GPS broadcast set from 2004/1/1).
ALPHA = [0.1118e-07, -0.7451e-08, -0.5961e-07, 0.1192e-06]
BETA = [0.1167e+06, -0.2294e+06, -0.1311e+06, 0.1049e+07]
RAD = math.radians


def _az_diff(a, b):
    """Smallest absolute difference of two azimuths [rad]."""
    d = abs(a - b) % (2.0 * math.pi)
    return min(d, 2.0 * math.pi - d)


# --- elevation / azimuth --------------------------------------------------------------------

def test_satellite_along_the_ellipsoid_normal_is_at_zenith():
    lat, lon = RAD(47.0), RAD(8.0)
    rx = earth.lla_to_ecef(lat, lon, 400.0)
    sat = earth.lla_to_ecef(lat, lon, 20200e3)     # same geodetic lat/lon: on the normal
    el, _ = atm.elevation_azimuth(rx, sat)
    assert isinstance(el, float)
    assert el == pytest.approx(math.pi / 2.0, abs=1e-9)


@pytest.mark.parametrize('lat_deg,lon_deg', [(47.0, 8.0), (-33.9, 151.2), (0.0, -90.0)])
def test_satellites_due_north_and_east_on_the_horizontal_plane(lat_deg, lon_deg):
    lat, lon = RAD(lat_deg), RAD(lon_deg)
    rx = earth.lla_to_ecef(lat, lon, 100.0)
    c_ne = earth.mat_en(lat, lon)                  # columns: north, east, down in ECEF
    sats = np.array([rx + 2e7 * c_ne[:, 0], rx + 2e7 * c_ne[:, 1]])
    el, az = atm.elevation_azimuth(rx, sats)
    assert el.shape == (2,)
    np.testing.assert_allclose(el, 0.0, atol=1e-12)
    assert _az_diff(az[0], 0.0) < 1e-12
    assert az[1] == pytest.approx(math.pi / 2.0, abs=1e-12)


def test_random_geometry_matches_an_independent_ned_computation():
    rng = np.random.default_rng(7)
    lat, lon, h = RAD(-23.4), RAD(-46.6), 760.0
    rx = earth.lla_to_ecef(lat, lon, h)
    sats = rng.normal(size=(50, 3)) * 2.6e7
    el, az = atm.elevation_azimuth(rx, sats)
    # Independent: NED components d_n = C_e^n d_e; el = asin(-D / |d|), az = atan2(E, N).
    d_ned = (sats - rx) @ earth.mat_en(lat, lon)
    rng_ = np.linalg.norm(d_ned, axis=1)
    el_ref = np.arcsin(-d_ned[:, 2] / rng_)
    az_ref = np.mod(np.arctan2(d_ned[:, 1], d_ned[:, 0]), 2.0 * math.pi)
    np.testing.assert_allclose(el, el_ref, atol=1e-10)
    assert max(_az_diff(a, b) for a, b in zip(az, az_ref)) < 1e-10
    assert np.all((az >= 0.0) & (az < 2.0 * math.pi))


# --- Klobuchar --------------------------------------------------------------------------------

def test_klobuchar_published_example_gps_toolbox_ovstedal():
    # GPS Toolbox, Ovstedal's Klobuchar program (www.ngs.noaa.gov/gps-toolbox/ovstedal.htm):
    # lat 40 deg, lon 260 deg, az 210 deg, el 20 deg, t = 593100 s -> 23.784 m on L1.
    alpha = [0.382e-07, 0.149e-07, -0.179e-06, 0.0]
    beta = [0.143e+06, 0.0, -0.328e+06, 0.113e+06]
    d = atm.klobuchar_delay(alpha, beta, 0.698131701, 4.53785606, 0.34906585, 3.66519143,
                            593100.0)
    assert d == pytest.approx(23.784, abs=1e-3)
    # Longitude 260 deg and -100 deg are the same place (local time wraps by 86400 s).
    d2 = atm.klobuchar_delay(alpha, beta, 0.698131701, 4.53785606 - 2.0 * math.pi,
                             0.34906585, 3.66519143, 593100.0)
    assert d2 == pytest.approx(d, rel=1e-12)


def test_klobuchar_hand_computation_daytime():
    # Receiver lat 35 deg, lon 135 deg; satellite el 30 deg, az 45 deg; GPS tow 192800 s.
    # IS-GPS-200N Figure 20-4, by hand (semicircles unless stated):
    #   E = 30/180 = 0.166666666667, phi_u = 35/180, lambda_u = 135/180
    #   psi = 0.0137 / (E + 0.11) - 0.022                  = 0.0275180722892
    #   phi_i = phi_u + psi cos(45 deg)                     = 0.213902659965   (|.| < 0.416)
    #   lambda_i = lambda_u + psi sin(45 deg) / cos(pi phi_i) = 0.774864148179
    #   phi_m = phi_i + 0.064 cos(pi (lambda_i - 1.617))    = 0.157613412969
    #   t = 4.32e4 lambda_i + 192800 mod 86400              = 53474.1312013 s
    #   F = 1 + 16 (0.53 - E)^3                             = 1.76742459259
    #   AMP = sum alpha_n phi_m^n                           = 8.99151087465e-9 s
    #   PER = sum beta_n phi_m^n                            = 81393.9850451 s  (> 72000)
    #   x = 2 pi (t - 50400) / PER                          = 0.237306675499 rad (< 1.57)
    #   T = F (5e-9 + AMP (1 - x^2/2 + x^4/24))             = 2.42835707796e-8 s
    #   delay = c T                                         = 7.28003137303 m
    psi = 0.0137 / (30.0 / 180.0 + 0.11) - 0.022
    assert psi == pytest.approx(0.0275180722892, rel=1e-11)
    phi_i = 35.0 / 180.0 + psi * math.cos(RAD(45.0))
    lam_i = 135.0 / 180.0 + psi * math.sin(RAD(45.0)) / math.cos(math.pi * phi_i)
    phi_m = phi_i + 0.064 * math.cos(math.pi * (lam_i - 1.617))
    assert (phi_i, lam_i, phi_m) == pytest.approx(
        (0.213902659965, 0.774864148179, 0.157613412969), rel=1e-11)
    amp = sum(a * phi_m ** n for n, a in enumerate(ALPHA))
    per = sum(b * phi_m ** n for n, b in enumerate(BETA))
    assert (amp, per) == pytest.approx((8.99151087465e-9, 81393.9850451), rel=1e-11)
    d = atm.klobuchar_delay(ALPHA, BETA, RAD(35.0), RAD(135.0), RAD(30.0), RAD(45.0), 192800.0)
    assert isinstance(d, float)
    assert d == pytest.approx(7.28003137303, rel=1e-9)
    assert d == pytest.approx(C * 2.42835707796e-8, rel=1e-9)


def test_klobuchar_vectorised_and_the_night_floor():
    # lon 0, az 0 -> lambda_i = 0 and t = GPS time mod 86400. At t = 0 (midnight),
    # x = 2 pi (0 - 50400) / PER with PER >= 72000 -> |x| >= 4.4 > 1.57: T = F * 5e-9.
    el = np.radians([5.0, 30.0, 90.0])
    d = atm.klobuchar_delay(ALPHA, BETA, RAD(45.0), 0.0, el, np.zeros(3), 7.0 * 86400.0)
    e_sc = el / math.pi
    np.testing.assert_allclose(d, C * 5e-9 * (1.0 + 16.0 * (0.53 - e_sc) ** 3), rtol=1e-12)
    # At 30 deg: F = 1.76742459259 -> 1.76742459259 * 5e-9 * c = 2.64932434... m.
    assert d[1] == pytest.approx(1.76742459259 * 5e-9 * C, rel=1e-11)


def test_klobuchar_phase_cutoff_and_period_floor():
    # beta = 0 -> PER floored at 72000 s. lon = 0, az = 0 -> t = GPS time of day.
    # 1.57 / (2 pi) = 0.24987 of a period: t = 50400 + 0.2498 * 72000 -> x = 1.56954 (cosine
    # term), t = 50400 + 0.2500 * 72000 -> x = pi/2 = 1.5708 >= 1.57 (floor).
    alpha = [1e-8, 0.0, 0.0, 0.0]                   # AMP = 1e-8 s everywhere
    el = RAD(90.0)
    f_obl = 1.0 + 16.0 * (0.53 - 0.5) ** 3
    t_in = 50400.0 + 0.2498 * 72000.0
    x = 2.0 * math.pi * 0.2498
    d_in = atm.klobuchar_delay(alpha, [0.0] * 4, 0.0, 0.0, el, 0.0, t_in)
    assert d_in == pytest.approx(C * f_obl * (5e-9 + 1e-8 * (1 - x * x / 2 + x ** 4 / 24)),
                                 rel=1e-9)
    d_out = atm.klobuchar_delay(alpha, [0.0] * 4, 0.0, 0.0, el, 0.0, 50400.0 + 18000.0)
    assert d_out == pytest.approx(C * f_obl * 5e-9, rel=1e-12)
    # AMP < 0 is floored at 0: noon gives only the constant term.
    d_neg = atm.klobuchar_delay([-1e-8, 0.0, 0.0, 0.0], [0.0] * 4, 0.0, 0.0, el, 0.0, 50400.0)
    assert d_neg == pytest.approx(C * f_obl * 5e-9, rel=1e-12)


def test_klobuchar_pierce_point_latitude_clamp():
    # az 0 at lat 80 and 85 deg: phi_u + psi > 0.416 in both, so phi_i = 0.416 and, with
    # sin A = 0, lambda_i = lambda_u: the two delays are identical; the same holds south.
    args = (RAD(20.0), 0.0, 45000.0)
    n80 = atm.klobuchar_delay(ALPHA, BETA, RAD(80.0), RAD(10.0), *args)
    n85 = atm.klobuchar_delay(ALPHA, BETA, RAD(85.0), RAD(10.0), *args)
    assert n80 == n85
    s80 = atm.klobuchar_delay(ALPHA, BETA, RAD(-80.0), RAD(10.0), RAD(20.0), math.pi, 45000.0)
    s85 = atm.klobuchar_delay(ALPHA, BETA, RAD(-85.0), RAD(10.0), RAD(20.0), math.pi, 45000.0)
    assert s80 == pytest.approx(s85, rel=1e-14)
    # Unclamped at 60 deg: a different value.
    assert atm.klobuchar_delay(ALPHA, BETA, RAD(60.0), RAD(10.0), *args) != n80


def test_iono_scale():
    # f_L1 = 154 * 10.23 MHz, f_L2 = 120 * 10.23 MHz -> (154/120)^2 = 1.64694444...
    assert atm.iono_scale(1227.60e6) == pytest.approx((154.0 / 120.0) ** 2, rel=1e-14)
    assert atm.iono_scale(1575.42e6) == 1.0


# --- Saastamoinen -----------------------------------------------------------------------------

def test_saastamoinen_sea_level_standard_atmosphere():
    # h = 0: p = 1013.25 hPa, T = 288.15 K, RH = 0.5.
    # e = 6.108 * 0.5 * exp((17.15 * 288.15 - 4684) / (288.15 - 38.45))
    #   = 3.054 * exp(1.03232879455) = 8.57439984216 hPa
    # ZHD = 0.0022768 * 1013.25 / (1 - 0.00266 cos 90deg - 0) = 2.3069676 m
    # ZWD = 0.002277 * (1255 / 288.15 + 0.05) * e = 0.002277 * 4.40537046677 * e = 0.0860100 m
    zhd, zwd = atm.saastamoinen_zenith(RAD(45.0), 0.0)
    assert zhd == pytest.approx(2.3069676, rel=1e-12)
    assert zwd == pytest.approx(0.002277 * 4.40537046677 * 8.57439984216, rel=1e-10)
    assert 2.3 < zhd + zwd < 2.5
    # Explicit meteorology in SI (Pa, K) equal to the standard atmosphere gives the same.
    assert atm.saastamoinen_zenith(RAD(45.0), 0.0, 101325.0, 288.15) == pytest.approx(
        (zhd, zwd), rel=1e-12)


def test_saastamoinen_at_height_and_the_height_clip():
    # h = 1000 m, lat 30 deg: p = 1013.25 (1 - 0.022557)^5.2568 = 898.730122566 hPa,
    # T = 281.65 K, e = 3.054 exp((17.15 * 281.65 - 4684) / 243.2) = 5.57339524339 hPa,
    # ZHD = 0.0022768 p / (1 - 0.00266 * 0.5 - 0.00028) = 2.04952848392 m,
    # ZWD = 0.002277 (1255 / 281.65 + 0.05) e = 0.0571824782 m.
    zhd, zwd = atm.saastamoinen_zenith(RAD(30.0), 1000.0)
    assert zhd == pytest.approx(0.0022768 * 898.730122566 / (1 - 0.00133 - 0.00028), rel=1e-11)
    assert zhd == pytest.approx(2.04952848392, rel=1e-11)
    assert zwd == pytest.approx(0.002277 * (1255 / 281.65 + 0.05) * 5.57339524339, rel=1e-11)
    # Heights are clipped to [-100, 10000] m (finite at the Earth's centre, where SPP starts).
    lat = RAD(30.0)
    assert atm.saastamoinen_zenith(lat, -6.4e6) == atm.saastamoinen_zenith(lat, -100.0)
    assert atm.saastamoinen_zenith(lat, 5e4) == atm.saastamoinen_zenith(lat, 1e4)
    assert np.all(np.isfinite(atm.saastamoinen_zenith(lat, -6.4e6)))


# --- Niell ------------------------------------------------------------------------------------

@pytest.mark.parametrize('lat_deg', [-70.0, -20.0, 0.0, 37.0, 52.0, 89.0])
def test_niell_is_one_at_zenith(lat_deg):
    m_h, m_w = atm.niell_mapping(math.pi / 2.0, RAD(lat_deg), 1500.0, 200.0)
    assert m_h == pytest.approx(1.0, abs=1e-9)    # height correction 1/sin - f = 0 at 90 deg
    assert m_w == pytest.approx(1.0, abs=1e-9)


def test_niell_at_five_degrees_and_an_exact_value():
    # Niell (1996): the hydrostatic mapping at 5 deg is about 10.15 at mid latitudes.
    for doy in (28.0, 120.0, 210.0):
        m_h, m_w = atm.niell_mapping(RAD(5.0), RAD(45.0), 0.0, doy)
        assert 10.1 < m_h < 10.2
        assert 10.5 < m_w < 11.0
    # Exact at lat 45 deg (a table row), doy 28 (cos term = 1), h = 0, el 30 deg (sin = 0.5):
    # a = 1.2465397e-3 - 2.6523662e-5, b = 2.9288445e-3 - 3.0160779e-5,
    # c = 63.721774e-3 - 4.3497037e-5; m = (1 + a/(1 + b/(1 + c))) / (s + a/(s + b/(s + c))).
    a, b, c = 1.2465397e-3 - 2.6523662e-5, 2.9288445e-3 - 3.0160779e-5, 63.721774e-3 - 4.3497037e-5
    s = 0.5
    m_ref = (1 + a / (1 + b / (1 + c))) / (s + a / (s + b / (s + c)))
    m_h, _ = atm.niell_mapping(RAD(30.0), RAD(45.0), 0.0, 28.0)
    assert m_h == pytest.approx(m_ref, rel=1e-12)
    assert m_h == pytest.approx(1.99, abs=0.01)


def test_niell_monotonic_height_correction_and_latitude_clamp():
    el = np.radians(np.linspace(3.0, 90.0, 200))
    m_h, m_w = atm.niell_mapping(el, RAD(40.0), 300.0, 15.0)
    assert m_h.shape == el.shape
    assert np.all(np.diff(m_h) < 0.0) and np.all(np.diff(m_w) < 0.0)
    # Higher stations map more hydrostatic delay at low elevation (positive correction).
    assert (atm.niell_mapping(RAD(10.0), RAD(40.0), 2000.0, 15.0)[0]
            > atm.niell_mapping(RAD(10.0), RAD(40.0), 0.0, 15.0)[0])
    # Below 15 deg latitude the 15 deg coefficients hold (no amplitude there: no season).
    assert atm.niell_mapping(RAD(7.0), RAD(5.0), 0.0, 10.0) == pytest.approx(
        atm.niell_mapping(RAD(7.0), RAD(15.0), 0.0, 190.0), rel=1e-14)


def test_niell_southern_hemisphere_is_shifted_by_half_a_year():
    el = np.radians([5.0, 10.0, 30.0])
    for doy in (1.0, 28.0, 100.5, 300.0):
        south = atm.niell_mapping(el, RAD(-52.0), 100.0, doy)
        north = atm.niell_mapping(el, RAD(52.0), 100.0, doy + 182.625)
        np.testing.assert_allclose(south, north, rtol=1e-13)
    # And the season matters at 52 deg: January differs from July.
    assert (atm.niell_mapping(RAD(5.0), RAD(52.0), 0.0, 28.0)[0]
            != pytest.approx(atm.niell_mapping(RAD(5.0), RAD(52.0), 0.0, 210.0)[0], rel=1e-6))


def test_tropo_delay_combines_zenith_delays_and_mapping():
    lat, h, doy = RAD(45.0), 0.0, 100.0
    el = np.radians([5.0, 45.0, 90.0])
    zhd, zwd = atm.saastamoinen_zenith(lat, h)
    m_h, m_w = atm.niell_mapping(el, lat, h, doy)
    d = atm.tropo_delay(lat, h, el, doy)
    np.testing.assert_allclose(d, zhd * m_h + zwd * m_w, rtol=1e-14)
    assert d[2] == pytest.approx(zhd + zwd, rel=1e-9)
    assert 23.0 < d[0] < 26.0
    assert math.isfinite(atm.tropo_delay(lat, -6.4e6, RAD(20.0), doy))


# --- weights and mask -------------------------------------------------------------------------

def test_sigma_values_and_monotonic_in_elevation():
    # Defaults a = b = 0.003 m * 100 = 0.3 m: at 90 deg sqrt(0.09 + 0.09); at 30 deg
    # sqrt(0.09 + 0.09 / 0.25) = sqrt(0.45); with C/N0 = 40 dB-Hz add 1.1e4 * 1e-4 = 1.1 m^2.
    assert atm.elevation_weight_sigma(math.pi / 2.0) == pytest.approx(math.sqrt(0.18), rel=1e-12)
    assert atm.elevation_weight_sigma(RAD(30.0)) == pytest.approx(math.sqrt(0.45), rel=1e-12)
    assert (atm.elevation_weight_sigma(RAD(30.0), 40.0)
            == pytest.approx(math.sqrt(1.55), rel=1e-12))
    el = np.radians(np.linspace(1.0, 90.0, 90))
    sig = atm.elevation_weight_sigma(el, np.full(90, 42.0))
    assert np.all(np.isfinite(sig)) and np.all(sig > 0.0)
    assert np.all(np.diff(sig) < 0.0)


def test_sigma_grows_as_cn0_falls():
    cn0 = np.array([50.0, 45.0, 40.0, 35.0, 30.0, 25.0])
    sig = atm.elevation_weight_sigma(np.full(6, RAD(40.0)), cn0)
    assert np.all(np.diff(sig) > 0.0)
    assert sig[0] > atm.elevation_weight_sigma(RAD(40.0))


def test_sigma_non_positive_elevation():
    with pytest.raises(ValueError):
        atm.elevation_weight_sigma(0.0)
    with pytest.raises(ValueError):
        atm.elevation_weight_sigma(-0.1, 45.0)
    sig = atm.elevation_weight_sigma(np.array([-0.2, 0.0, 0.3, np.nan]), [45.0] * 4)
    assert np.isinf(sig[0]) and np.isinf(sig[1]) and np.isinf(sig[3])
    assert np.isfinite(sig[2]) and sig[2] > 0.0


def test_elevation_mask():
    el = np.radians([-5.0, 9.999, 10.0, 45.0, np.nan])
    np.testing.assert_array_equal(atm.elevation_mask(el, 10.0),
                                  [False, False, True, True, False])
    assert atm.elevation_mask(el, 10.0).dtype == bool
