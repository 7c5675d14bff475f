"""Attitude representations (core/attitude.py) against hand-built rotations."""

import math

from gnss_ins_fusion.core.nav import attitude as att
import numpy as np
import pytest

TOL = 1e-12


def rx(a):
    c, s = math.cos(a), math.sin(a)
    return np.array([[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]])


def ry(a):
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])


def rz(a):
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def _random_quats(rng, n):
    q = rng.standard_normal((n, 4))
    q /= np.linalg.norm(q, axis=1, keepdims=True)
    q[q[:, 0] < 0.0] *= -1.0
    return q


def _random_rotvecs(rng, n):
    """Axis * angle with angles spread over (0, pi), plus tiny ones and ones near pi."""
    axes = rng.standard_normal((n, 3))
    axes /= np.linalg.norm(axes, axis=1, keepdims=True)
    ang = rng.uniform(0.0, math.pi, n)
    ang[:10] = 10.0 ** rng.uniform(-12, -8, 10)          # tiny, incl. ~1e-9
    ang[10:20] = math.pi - 10.0 ** rng.uniform(-6, -2, 10)   # near pi
    ang[20] = 1e-9
    return axes * ang[:, None]


def _same_rotation_quat(q1, q2, tol=TOL):
    # q and -q are the same rotation
    return min(np.max(np.abs(q1 - q2)), np.max(np.abs(q1 + q2))) < tol


def test_skew_is_cross_product():
    rng = np.random.default_rng(0)
    for _ in range(50):
        a, b = rng.standard_normal(3), rng.standard_normal(3)
        np.testing.assert_allclose(att.skew(a) @ b, np.cross(a, b), atol=1e-15)
        np.testing.assert_allclose(att.cross3(a, b), np.cross(a, b), atol=1e-15)
        np.testing.assert_array_equal(att.skew(a).T, -att.skew(a))
    np.testing.assert_array_equal(att.skew([1.0, 2.0, 3.0]),
                                  [[0.0, -3.0, 2.0], [3.0, 0.0, -1.0], [-2.0, 1.0, 0.0]])
    np.testing.assert_array_equal(att.cross3([1.0, 0.0, 0.0], [0.0, 1.0, 0.0]), [0.0, 0.0, 1.0])


def test_hamilton_product_hand_example():
    # i * j = k, j * i = -k, i * i = -1 (Hamilton)
    one, i, j, k = np.eye(4)
    np.testing.assert_array_equal(att.quat_mult(i, j), k)
    np.testing.assert_array_equal(att.quat_mult(j, i), -k)
    np.testing.assert_array_equal(att.quat_mult(j, k), i)
    np.testing.assert_array_equal(att.quat_mult(k, i), j)
    np.testing.assert_array_equal(att.quat_mult(i, i), -one)
    # (1 + 2i + 3j + 4k)(5 + 6i + 7j + 8k) = -60 + 12i + 30j + 24k (expanded by hand)
    np.testing.assert_array_equal(att.quat_mult([1.0, 2.0, 3.0, 4.0], [5.0, 6.0, 7.0, 8.0]),
                                  [-60.0, 12.0, 30.0, 24.0])
    np.testing.assert_array_equal(att.quat_conj([1.0, 2.0, 3.0, 4.0]), [1.0, -2.0, -3.0, -4.0])


def test_quat_mult_composes_like_matrices():
    rng = np.random.default_rng(1)
    for p, q in zip(_random_quats(rng, 50), _random_quats(rng, 50)):
        np.testing.assert_allclose(att.quat_to_mat(att.quat_mult(p, q)),
                                   att.quat_to_mat(p) @ att.quat_to_mat(q), atol=1e-14)
        np.testing.assert_allclose(att.quat_mult(p, att.quat_conj(p)), [1.0, 0, 0, 0],
                                   atol=1e-15)


def test_quat_to_mat_equals_sandwich_product():
    rng = np.random.default_rng(2)
    for q in _random_quats(rng, 100):
        v = rng.standard_normal(3)
        qv = np.concatenate([[0.0], v])
        rotated = att.quat_mult(att.quat_mult(q, qv), att.quat_conj(q))
        assert abs(rotated[0]) < 1e-14
        np.testing.assert_allclose(att.quat_to_mat(q) @ v, rotated[1:], atol=1e-14)


def test_quat_to_mat_hand_example():
    # 90 deg about z: x -> y (active rotation, v_a = C v_b)
    q = np.array([math.cos(math.pi / 4.0), 0.0, 0.0, math.sin(math.pi / 4.0)])
    np.testing.assert_allclose(att.quat_to_mat(q), rz(math.pi / 2.0), atol=1e-15)
    np.testing.assert_allclose(att.quat_to_mat(q) @ [1.0, 0.0, 0.0], [0.0, 1.0, 0.0],
                               atol=1e-15)
    np.testing.assert_allclose(att.rotvec_to_mat([0.0, 0.0, math.pi / 2.0]), rz(math.pi / 2.0),
                               atol=1e-15)
    np.testing.assert_allclose(att.rotvec_to_mat([0.3, 0.0, 0.0]), rx(0.3), atol=1e-15)
    np.testing.assert_allclose(att.rotvec_to_mat([0.0, -1.1, 0.0]), ry(-1.1), atol=1e-15)


def test_quat_mat_round_trip():
    rng = np.random.default_rng(3)
    qs = _random_quats(rng, 300)
    # include the identity, 180-deg rotations about each axis and near-180 ones
    extra = [[1.0, 0, 0, 0], [0, 1.0, 0, 0], [0, 0, 1.0, 0], [0, 0, 0, 1.0],
             att.rotvec_to_quat([0.0, 0.0, math.pi - 1e-7])]
    for q in list(qs) + [np.asarray(e, float) for e in extra]:
        m = att.quat_to_mat(q)
        np.testing.assert_allclose(m @ m.T, np.eye(3), atol=1e-14)
        q2 = att.mat_to_quat(m)
        assert q2[0] >= 0.0
        assert abs(np.linalg.norm(q2) - 1.0) < 1e-15
        assert _same_rotation_quat(q2, q), (q, q2)
        np.testing.assert_allclose(att.quat_to_mat(q2), m, atol=TOL)


def test_rotvec_round_trips_including_tiny_and_near_pi():
    rng = np.random.default_rng(4)
    for rv in _random_rotvecs(rng, 300):
        q = att.rotvec_to_quat(rv)
        assert abs(np.linalg.norm(q) - 1.0) < 1e-15
        rv2 = att.quat_to_rotvec(q)
        np.testing.assert_allclose(rv2, rv, rtol=TOL, atol=1e-20)
        rv3 = att.mat_to_rotvec(att.rotvec_to_mat(rv))
        np.testing.assert_allclose(rv3, rv, atol=TOL)


def test_rotvec_tiny_angle_precision():
    rv = np.array([1e-9, -2e-9, 3e-9])
    q = att.rotvec_to_quat(rv)
    np.testing.assert_allclose(q[1:], 0.5 * rv, rtol=1e-15)
    assert q[0] == pytest.approx(1.0, abs=1e-17)
    np.testing.assert_allclose(att.quat_to_rotvec(q), rv, rtol=1e-15)
    # the matrix is I + [rv x] to first order
    np.testing.assert_allclose(att.rotvec_to_mat(rv), np.eye(3) + att.skew(rv), atol=1e-17)
    np.testing.assert_allclose(att.quat_to_rotvec([1.0, 0.0, 0.0, 0.0]), np.zeros(3), atol=0)


def test_rotvec_angle_in_zero_pi():
    # 1.5 pi about +z is 0.5 pi about -z
    rv = att.quat_to_rotvec(att.rotvec_to_quat([0.0, 0.0, 1.5 * math.pi]))
    np.testing.assert_allclose(rv, [0.0, 0.0, -0.5 * math.pi], atol=1e-15)
    # the quaternion sign does not change the rotation vector
    q = att.rotvec_to_quat([0.2, -0.4, 0.9])
    np.testing.assert_allclose(att.quat_to_rotvec(-q), [0.2, -0.4, 0.9], atol=1e-15)


def test_euler_to_mat_matches_hand_zyx():
    rng = np.random.default_rng(5)
    for _ in range(100):
        r, p, y = rng.uniform(-math.pi, math.pi), rng.uniform(-1.5, 1.5), \
            rng.uniform(-math.pi, math.pi)
        np.testing.assert_allclose(att.euler_to_mat(r, p, y), rz(y) @ ry(p) @ rx(r),
                                   atol=1e-15)
        np.testing.assert_allclose(att.quat_to_mat(att.euler_to_quat(r, p, y)),
                                   rz(y) @ ry(p) @ rx(r), atol=1e-15)


def test_euler_hand_examples():
    # yaw 90 deg: body forward (x_b) points East (y_n)
    np.testing.assert_allclose(att.euler_to_mat(0.0, 0.0, math.pi / 2.0) @ [1.0, 0.0, 0.0],
                               [0.0, 1.0, 0.0], atol=1e-15)
    # pitch +30 deg (nose up): forward has a negative Down component
    np.testing.assert_allclose(att.euler_to_mat(0.0, math.radians(30.0), 0.0) @ [1.0, 0, 0],
                               [math.sqrt(3.0) / 2.0, 0.0, -0.5], atol=1e-15)
    # roll +30 deg (right wing down): body right axis gets a positive Down component
    np.testing.assert_allclose(att.euler_to_mat(math.radians(30.0), 0.0, 0.0) @ [0.0, 1.0, 0],
                               [0.0, math.sqrt(3.0) / 2.0, 0.5], atol=1e-15)


def test_euler_round_trips():
    rng = np.random.default_rng(6)
    eul = np.column_stack([rng.uniform(-math.pi, math.pi, 300),
                           rng.uniform(-1.55, 1.55, 300),
                           rng.uniform(-math.pi, math.pi, 300)])
    eul[:10] = rng.uniform(-1e-9, 1e-9, (10, 3))         # tiny angles
    eul[10:15, 1] = rng.choice([-1.0, 1.0], 5) * (math.pi / 2.0 - 1e-4)   # near gimbal lock
    for r, p, y in eul:
        m = att.euler_to_mat(r, p, y)
        np.testing.assert_allclose(att.mat_to_euler(m), [r, p, y], atol=TOL)
        q = att.euler_to_quat(r, p, y)
        np.testing.assert_allclose(att.quat_to_euler(q), [r, p, y], atol=TOL)
        assert q[0] >= 0.0
        assert _same_rotation_quat(q, att.mat_to_quat(m))
        # through the rotation vector as well
        rv = att.mat_to_rotvec(m)
        np.testing.assert_allclose(att.mat_to_euler(att.rotvec_to_mat(rv)), [r, p, y],
                                   atol=1e-11)


def test_quat_normalize_sign_and_norm():
    q = att.quat_normalize([-2.0, 0.0, 0.0, 0.0])
    np.testing.assert_array_equal(q, [1.0, 0.0, 0.0, 0.0])
    q = att.quat_normalize([0.0, 3.0, 4.0, 0.0])
    np.testing.assert_allclose(q, [0.0, 0.6, 0.8, 0.0], atol=1e-16)


def test_wrap_angle():
    assert att.wrap_angle(math.pi) == pytest.approx(math.pi)
    assert att.wrap_angle(-math.pi) == pytest.approx(math.pi)      # (-pi, pi]
    assert att.wrap_angle(3.0 * math.pi) == pytest.approx(math.pi)
    assert att.wrap_angle(0.0) == 0.0
    assert att.wrap_angle(2.0 * math.pi + 0.1) == pytest.approx(0.1, abs=1e-14)
    assert att.wrap_angle(-2.0 * math.pi - 0.1) == pytest.approx(-0.1, abs=1e-14)
    assert att.wrap_angle(math.radians(270.0)) == pytest.approx(math.radians(-90.0), abs=1e-14)
    a = np.linspace(-20.0, 20.0, 1001)
    w = att.wrap_angle(a)
    assert np.all(w > -math.pi) and np.all(w <= math.pi)
    np.testing.assert_allclose(np.cos(w), np.cos(a), atol=1e-12)
    np.testing.assert_allclose(np.sin(w), np.sin(a), atol=1e-12)
