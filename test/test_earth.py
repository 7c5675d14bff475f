"""WGS-84 Earth model against hand-derived values (core/earth.py)."""

import math

from gnss_ins_fusion.core.nav import earth
import numpy as np
import pytest

A = 6378137.0
F = 1.0 / 298.257223563
E2 = F * (2.0 - F)
B = A * (1.0 - F)
OMEGA = 7.292115e-5


def test_constants_match_wgs84_definition():
    assert earth.A == A
    assert earth.F == pytest.approx(F, rel=1e-15)
    assert earth.E2 == pytest.approx(0.00669437999014, rel=1e-12)
    assert earth.B == pytest.approx(6356752.314245, abs=1e-5)
    assert earth.OMEGA_IE == OMEGA


def test_radii_at_equator():
    r_m, r_n = earth.radii(0.0)
    assert r_n == pytest.approx(A, abs=1e-9)
    assert r_m == pytest.approx(A * (1.0 - E2), abs=1e-9)


@pytest.mark.parametrize('lat', [math.pi / 2.0, -math.pi / 2.0])
def test_radii_at_poles(lat):
    r_m, r_n = earth.radii(lat)
    r_pole = A / math.sqrt(1.0 - E2)          # = a^2 / b
    assert r_pole == pytest.approx(A * A / B, rel=1e-14)
    assert r_m == pytest.approx(r_pole, abs=1e-6)
    assert r_n == pytest.approx(r_pole, abs=1e-6)


def test_radii_symmetric_and_monotonic():
    lats = np.radians(np.linspace(0.0, 90.0, 19))
    rm = np.array([earth.radii(la)[0] for la in lats])
    rn = np.array([earth.radii(la)[1] for la in lats])
    assert np.all(np.diff(rm) > 0.0) and np.all(np.diff(rn) > 0.0)
    assert np.all(rm <= rn + 1e-6)
    for la in lats:
        assert earth.radii(-la) == pytest.approx(earth.radii(la), rel=1e-15)


def test_gravity_equator_and_pole():
    assert earth.gravity(0.0, 0.0) == pytest.approx(9.7803253359, abs=1e-10)
    assert earth.gravity(math.pi / 2.0, 0.0) == pytest.approx(9.8321849378, abs=1e-9)
    assert earth.gravity(-math.pi / 2.0, 0.0) == pytest.approx(9.8321849378, abs=1e-9)
    # 45 deg: Somigliana by hand, g_e (1 + k/2) / sqrt(1 - e^2/2)
    g45 = 9.7803253359 * (1.0 + 0.00193185265241 / 2.0) / math.sqrt(1.0 - E2 / 2.0)
    assert earth.gravity(math.radians(45.0), 0.0) == pytest.approx(g45, abs=1e-12)


@pytest.mark.parametrize('lat_deg', [0.0, 30.0, 45.0, 60.0, 90.0])
def test_gravity_height_term_free_air_gradient(lat_deg):
    lat = math.radians(lat_deg)
    g0 = earth.gravity(lat, 0.0)
    # free-air gradient ~ 3.086e-6 s^-2
    assert earth.gravity(lat, 1000.0) == pytest.approx(g0 - 3.086e-3, abs=1e-5)
    assert earth.gravity(lat, -100.0) == pytest.approx(g0 + 3.086e-4, abs=1e-6)
    assert earth.gravity_ned(lat, 1000.0) == pytest.approx([0.0, 0.0, earth.gravity(lat, 1e3)])


def test_lla_to_ecef_known_points():
    assert earth.lla_to_ecef(0.0, 0.0, 0.0) == pytest.approx([A, 0.0, 0.0], abs=1e-9)
    assert earth.lla_to_ecef(0.0, math.pi / 2.0, 0.0) == pytest.approx([0.0, A, 0.0], abs=1e-9)
    assert earth.lla_to_ecef(0.0, math.pi, 100.0) == pytest.approx([-A - 100.0, 0.0, 0.0],
                                                                   abs=1e-8)
    np.testing.assert_allclose(earth.lla_to_ecef(math.pi / 2.0, 0.3, 0.0), [0.0, 0.0, B],
                               atol=1e-6)
    np.testing.assert_allclose(earth.lla_to_ecef(-math.pi / 2.0, 0.0, 50.0),
                               [0.0, 0.0, -B - 50.0], atol=1e-6)
    # 45 deg N, 0 E, h = 0: x = R_N cos45, z = R_N (1 - e^2) sin45
    r_n = A / math.sqrt(1.0 - E2 / 2.0)
    s = math.sqrt(0.5)
    np.testing.assert_allclose(earth.lla_to_ecef(math.pi / 4.0, 0.0, 0.0),
                               [r_n * s, 0.0, r_n * (1.0 - E2) * s], atol=1e-8)


def test_lla_to_ecef_vectorised_shape():
    lat = np.array([0.0, 0.5, 1.0])
    out = earth.lla_to_ecef(lat, np.zeros(3), np.zeros(3))
    assert out.shape == (3, 3)
    np.testing.assert_allclose(out[1], earth.lla_to_ecef(0.5, 0.0, 0.0), atol=0)


def test_ecef_to_lla_known_points():
    lat, lon, h = earth.ecef_to_lla(np.array([A + 10.0, 0.0, 0.0]))
    assert (lat, lon) == pytest.approx((0.0, 0.0), abs=1e-15)
    assert h == pytest.approx(10.0, abs=1e-8)
    lat, lon, h = earth.ecef_to_lla(np.array([0.0, 0.0, B + 5.0]))
    assert lat == pytest.approx(math.pi / 2.0, abs=1e-14)
    assert h == pytest.approx(5.0, abs=1e-8)
    lat, lon, h = earth.ecef_to_lla(np.array([0.0, -A, 0.0]))
    assert lon == pytest.approx(-math.pi / 2.0, abs=1e-15)
    assert h == pytest.approx(0.0, abs=1e-8)


def _random_lla(rng, n):
    lat = rng.uniform(-math.pi / 2.0, math.pi / 2.0, n)
    # include points within micro-radians of both poles
    lat[: n // 10] = (math.pi / 2.0 - 10.0 ** rng.uniform(-9, -3, n // 10)) * \
        rng.choice([-1.0, 1.0], n // 10)
    lon = rng.uniform(-math.pi, math.pi, n)
    h = rng.uniform(-1000.0, 1e6, n)
    h[n // 10: n // 5] = rng.uniform(-1000.0, 1000.0, n // 10)
    return lat, lon, h


def test_ecef_lla_round_trip_vectorised():
    rng = np.random.default_rng(1)
    lat, lon, h = _random_lla(rng, 2000)
    r = earth.lla_to_ecef(lat, lon, h)
    lat2, lon2, h2 = earth.ecef_to_lla(r)
    assert np.max(np.abs(lat2 - lat)) < 1e-12
    assert np.max(np.abs(np.angle(np.exp(1j * (lon2 - lon))))) < 1e-12
    assert np.max(np.abs(h2 - h)) < 1e-6
    # and back to ECEF
    r2 = earth.lla_to_ecef(lat2, lon2, h2)
    assert np.max(np.abs(r2 - r)) < 1e-6


def test_ecef_lla_round_trip_scalar_high_altitude():
    rng = np.random.default_rng(2)
    for _ in range(200):
        lat = rng.uniform(-1.5, 1.5)
        lon = rng.uniform(-math.pi, math.pi)
        h = rng.uniform(5e5, 1e6)
        lat2, lon2, h2 = earth.ecef_to_lla(earth.lla_to_ecef(lat, lon, h))
        assert abs(lat2 - lat) < 1e-12
        assert abs(lon2 - lon) < 1e-12
        assert abs(h2 - h) < 1e-6


def test_mat_en_hand_values_and_orthonormal():
    # at (0, 0): North = +z_e, East = +y_e, Down = -x_e
    np.testing.assert_allclose(earth.mat_en(0.0, 0.0),
                               [[0.0, 0.0, -1.0], [0.0, 1.0, 0.0], [1.0, 0.0, 0.0]], atol=1e-15)
    # at the north pole, lon 0: North = -x_e, East = +y_e, Down = -z_e
    np.testing.assert_allclose(earth.mat_en(math.pi / 2.0, 0.0),
                               [[-1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, -1.0]],
                               atol=1e-15)
    rng = np.random.default_rng(3)
    for _ in range(100):
        m = earth.mat_en(rng.uniform(-1.57, 1.57), rng.uniform(-math.pi, math.pi))
        np.testing.assert_allclose(m @ m.T, np.eye(3), atol=1e-15)
        assert np.linalg.det(m) == pytest.approx(1.0, abs=1e-14)


def test_mat_en_down_is_ellipsoid_normal():
    lat, lon = math.radians(52.0), math.radians(-1.3)
    # d r_e / d h = -Down (exact for the ellipsoid normal)
    d = earth.lla_to_ecef(lat, lon, 1.0) - earth.lla_to_ecef(lat, lon, 0.0)
    np.testing.assert_allclose(earth.mat_en(lat, lon)[:, 2], -d, atol=1e-9)


def test_ned_enu_point_100m_north():
    lat0, lon0, h0 = math.radians(45.0), math.radians(7.0), 300.0
    r_m, _ = earth.radii(lat0)
    lat = lat0 + 100.0 / (r_m + h0)
    ned = earth.lla_to_ned(lat, lon0, h0, lat0, lon0, h0)
    enu = earth.lla_to_enu(lat, lon0, h0, lat0, lon0, h0)
    # the chord drops below the tangent plane by ~ 100^2 / (2 R) = 0.8 mm
    np.testing.assert_allclose(ned, [100.0, 0.0, 0.0], atol=1e-3)
    np.testing.assert_allclose(enu, [0.0, 100.0, 0.0], atol=1e-3)
    assert ned[2] == pytest.approx(100.0 ** 2 / (2.0 * (r_m + h0)), rel=1e-2)
    assert enu[2] == pytest.approx(-ned[2], abs=1e-12)


def test_ned_enu_point_east_and_up():
    lat0, lon0, h0 = math.radians(-33.0), math.radians(151.0), 20.0
    _, r_n = earth.radii(lat0)
    lon = lon0 + 50.0 / ((r_n + h0) * math.cos(lat0))
    np.testing.assert_allclose(earth.lla_to_ned(lat0, lon, h0, lat0, lon0, h0),
                               [0.0, 50.0, 0.0], atol=1e-3)
    np.testing.assert_allclose(earth.lla_to_enu(lat0, lon0, h0 + 7.0, lat0, lon0, h0),
                               [0.0, 0.0, 7.0], atol=1e-9)
    np.testing.assert_allclose(earth.lla_to_ned(lat0, lon0, h0 + 7.0, lat0, lon0, h0),
                               [0.0, 0.0, -7.0], atol=1e-9)


def test_ned_enu_round_trips():
    rng = np.random.default_rng(4)
    lat0, lon0, h0 = math.radians(45.0), math.radians(7.0), 300.0
    pts = rng.uniform(-5e4, 5e4, (50, 3))
    lat, lon, h = earth.ned_to_lla(pts, lat0, lon0, h0)
    np.testing.assert_allclose(earth.lla_to_ned(lat, lon, h, lat0, lon0, h0), pts, atol=1e-6)
    lat, lon, h = earth.enu_to_lla(pts, lat0, lon0, h0)
    np.testing.assert_allclose(earth.lla_to_enu(lat, lon, h, lat0, lon0, h0), pts, atol=1e-6)
    # the same point in both frames: ENU = (E, N, -D)
    ned = earth.lla_to_ned(lat, lon, h, lat0, lon0, h0)
    np.testing.assert_allclose(pts, ned[:, [1, 0, 2]] * [1.0, 1.0, -1.0], atol=1e-6)


def test_earth_rate_ned_hand_values():
    np.testing.assert_allclose(earth.earth_rate_ned(0.0), [OMEGA, 0.0, 0.0], atol=0)
    np.testing.assert_allclose(earth.earth_rate_ned(math.pi / 2.0), [0.0, 0.0, -OMEGA],
                               atol=1e-20)
    np.testing.assert_allclose(earth.earth_rate_ned(math.radians(60.0)),
                               [OMEGA / 2.0, 0.0, -OMEGA * math.sqrt(3.0) / 2.0], rtol=1e-14,
                               atol=1e-20)
    np.testing.assert_allclose(earth.earth_rate_ned(-math.radians(30.0)),
                               [OMEGA * math.sqrt(3.0) / 2.0, 0.0, OMEGA / 2.0], rtol=1e-14,
                               atol=1e-20)
    # magnitude is the Earth rate everywhere
    assert np.linalg.norm(earth.earth_rate_ned(0.7)) == pytest.approx(OMEGA, rel=1e-15)


def test_transport_rate_hand_values():
    # equator: R_N = a, R_M = a (1 - e^2), tan(0) = 0
    w = earth.transport_rate_ned(0.0, 100.0, np.array([10.0, 20.0, -1.0]))
    np.testing.assert_allclose(w, [20.0 / (A + 100.0), -10.0 / (A * (1.0 - E2) + 100.0), 0.0],
                               rtol=1e-14, atol=1e-22)
    # 45 deg: tan = 1, so the third component is minus the first
    lat = math.pi / 4.0
    r_n = A / math.sqrt(1.0 - E2 / 2.0)
    r_m = r_n * (1.0 - E2) / (1.0 - E2 / 2.0)
    w = earth.transport_rate_ned(lat, 0.0, np.array([0.0, 30.0, 0.0]))
    np.testing.assert_allclose(w, [30.0 / r_n, 0.0, -30.0 / r_n], rtol=1e-14)
    w = earth.transport_rate_ned(lat, 0.0, np.array([30.0, 0.0, 0.0]))
    np.testing.assert_allclose(w, [0.0, -30.0 / r_m, 0.0], rtol=1e-14)
    # at rest there is no transport rate
    np.testing.assert_array_equal(earth.transport_rate_ned(0.5, 10.0, np.zeros(3)), np.zeros(3))


def test_dlla_to_dned_hand_and_finite_difference():
    np.testing.assert_allclose(earth.dlla_to_dned(0.0, 0.0), [A * (1.0 - E2), A, -1.0],
                               rtol=1e-15)
    lat = math.radians(60.0)
    r_m, r_n = earth.radii(lat)
    np.testing.assert_allclose(earth.dlla_to_dned(lat, 500.0),
                               [r_m + 500.0, (r_n + 500.0) * 0.5, -1.0], rtol=1e-14)
    # agrees with the exact NED offset of a tiny (dlat, dlon, dh)
    lat0, lon0, h0 = math.radians(37.0), math.radians(-122.0), 50.0
    d = np.array([2e-7, -3e-7, 0.4])
    ned = earth.lla_to_ned(lat0 + d[0], lon0 + d[1], h0 + d[2], lat0, lon0, h0)
    np.testing.assert_allclose(ned, earth.dlla_to_dned(lat0, h0) * d, atol=2e-5)


def test_lla_to_ecef_scalar_equals_the_array_version():
    for lat, lon, h in ((0.3, -2.0, 100.0), (-1.2, 3.0, -50.0), (1.5707, 0.0, 1e4)):
        np.testing.assert_allclose(earth.lla_to_ecef_scalar(lat, lon, h),
                                   earth.lla_to_ecef(lat, lon, h), rtol=0, atol=1e-9)
