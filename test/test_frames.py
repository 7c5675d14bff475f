"""ROS (ENU/FLU) <-> core (NED/FRD) conversions (core/frames.py), by hand."""

import math

from gnss_ins_fusion.core.nav import frames
from gnss_ins_fusion.core.nav.attitude import (euler_to_mat, euler_to_quat, quat_conj, quat_mult,
                                               quat_to_mat)
import numpy as np
import pytest


def _rot(q, v):
    """Rotate v by q: q * v * q^-1 by quaternion algebra (independent of quat_to_mat)."""
    return quat_mult(quat_mult(q, np.concatenate([[0.0], v])), quat_conj(q))[1:]


def _same_quat(q1, q2, tol=1e-12):
    return min(np.max(np.abs(np.asarray(q1) - q2)), np.max(np.abs(np.asarray(q1) + q2))) < tol


def test_enu_ned_vectors_by_hand():
    np.testing.assert_array_equal(frames.enu_to_ned([1.0, 2.0, 3.0]), [2.0, 1.0, -3.0])
    np.testing.assert_array_equal(frames.ned_to_enu([2.0, 1.0, -3.0]), [1.0, 2.0, 3.0])
    # East (ENU x) is NED y; Up is -Down
    np.testing.assert_array_equal(frames.enu_to_ned([1.0, 0.0, 0.0]), [0.0, 1.0, 0.0])
    np.testing.assert_array_equal(frames.enu_to_ned([0.0, 0.0, 1.0]), [0.0, 0.0, -1.0])
    # batched
    v = np.array([[1.0, 2.0, 3.0], [4.0, 5.0, 6.0]])
    np.testing.assert_array_equal(frames.enu_to_ned(v), [[2.0, 1.0, -3.0], [5.0, 4.0, -6.0]])
    np.testing.assert_array_equal(frames.MAT_NED_ENU @ [1.0, 2.0, 3.0], [2.0, 1.0, -3.0])


def test_flu_frd_vectors_by_hand():
    np.testing.assert_array_equal(frames.flu_to_frd([1.0, 2.0, 3.0]), [1.0, -2.0, -3.0])
    np.testing.assert_array_equal(frames.frd_to_flu([1.0, -2.0, -3.0]), [1.0, 2.0, 3.0])
    np.testing.assert_array_equal(frames.MAT_FRD_FLU @ [1.0, 2.0, 3.0], [1.0, -2.0, -3.0])
    v = np.arange(12.0).reshape(4, 3)
    np.testing.assert_array_equal(frames.frd_to_flu(frames.flu_to_frd(v)), v)


def test_permutations_are_proper_rotations_and_involutions():
    for m in (frames.MAT_NED_ENU, frames.MAT_FRD_FLU):
        np.testing.assert_array_equal(m @ m, np.eye(3))
        np.testing.assert_array_equal(m @ m.T, np.eye(3))
    # both frames of each pair are right-handed, so both maps are proper rotations:
    # FRD <-> FLU is 180 deg about x; NED <-> ENU swaps x/y (det -1) and flips z (det -1)
    assert np.linalg.det(frames.MAT_FRD_FLU) == pytest.approx(1.0)
    assert np.linalg.det(frames.MAT_NED_ENU) == pytest.approx(1.0)


def test_covariance_enu_to_ned_by_hand():
    # ENU covariance with distinct entries [[a, d, e], [d, b, f], [e, f, c]]
    a, b, c, d, e, f = 4.0, 9.0, 16.0, 0.5, -0.7, 1.1
    cov_enu = np.array([[a, d, e], [d, b, f], [e, f, c]])
    expected_ned = np.array([[b, d, -f], [d, a, -e], [-f, -e, c]])
    np.testing.assert_array_equal(frames.cov_enu_to_ned(cov_enu), expected_ned)
    np.testing.assert_array_equal(frames.cov_ned_to_enu(expected_ned), cov_enu)
    # body frame covariance FLU -> FRD: the y and z cross terms with x change sign
    cov_flu = np.array([[a, d, e], [d, b, f], [e, f, c]])
    cov_frd = frames.MAT_FRD_FLU @ cov_flu @ frames.MAT_FRD_FLU.T
    np.testing.assert_array_equal(cov_frd, [[a, -d, -e], [-d, b, f], [-e, f, c]])


def test_level_vehicle_heading_east():
    q_nb = euler_to_quat(0.0, 0.0, math.radians(90.0))
    q_ros = frames.quat_nb_to_enu_flu(q_nb)
    # ROS: facing +x (East) is yaw 0, the identity orientation
    assert _same_quat(q_ros, [1.0, 0.0, 0.0, 0.0])
    fwd = np.array([1.0, 0.0, 0.0])
    # core: body forward (FRD x) maps to NED East
    np.testing.assert_allclose(_rot(q_nb, fwd), [0.0, 1.0, 0.0], atol=1e-15)
    # ROS: body forward (FLU x) maps to ENU East
    np.testing.assert_allclose(_rot(q_ros, fwd), [1.0, 0.0, 0.0], atol=1e-15)
    # body left (FLU y) is North in ENU; body right (FRD y) is South in NED
    np.testing.assert_allclose(_rot(q_ros, [0.0, 1.0, 0.0]), [0.0, 1.0, 0.0], atol=1e-15)
    np.testing.assert_allclose(_rot(q_nb, [0.0, 1.0, 0.0]), [-1.0, 0.0, 0.0], atol=1e-15)


def test_level_vehicle_heading_north_is_ros_yaw_90():
    q_ros = frames.quat_nb_to_enu_flu(np.array([1.0, 0.0, 0.0, 0.0]))
    s = math.sqrt(0.5)
    assert _same_quat(q_ros, [s, 0.0, 0.0, s])          # +90 deg about ENU z (Up)
    np.testing.assert_allclose(_rot(q_ros, [1.0, 0.0, 0.0]), [0.0, 1.0, 0.0], atol=1e-15)


def test_orientation_maps_every_body_vector_consistently():
    """For any attitude: C_enu_flu v_flu == ned->enu of C_nb (flu->frd v)."""
    rng = np.random.default_rng(0)
    for _ in range(100):
        r, p, y = rng.uniform(-3, 3), rng.uniform(-1.5, 1.5), rng.uniform(-3, 3)
        q_nb = euler_to_quat(r, p, y)
        q_ros = frames.quat_nb_to_enu_flu(q_nb)
        assert abs(np.linalg.norm(q_ros) - 1.0) < 1e-14
        v_flu = rng.standard_normal(3)
        lhs = _rot(q_ros, v_flu)
        rhs = frames.ned_to_enu(_rot(q_nb, frames.flu_to_frd(v_flu)))
        np.testing.assert_allclose(lhs, rhs, atol=1e-13)
        # ROS Euler (about ENU axes): same roll, opposite pitch, yaw = 90 deg - yaw
        m_ros = frames.mat_nb_to_enu_flu(euler_to_mat(r, p, y))
        np.testing.assert_allclose(m_ros, euler_to_mat(r, -p, math.pi / 2.0 - y), atol=1e-13)
        np.testing.assert_allclose(quat_to_mat(q_ros), m_ros, atol=1e-13)


def test_orientation_round_trips():
    rng = np.random.default_rng(1)
    for _ in range(100):
        q = rng.standard_normal(4)
        q /= np.linalg.norm(q)
        back = frames.quat_enu_flu_to_nb(frames.quat_nb_to_enu_flu(q))
        assert _same_quat(back, q)
        m = quat_to_mat(q)
        np.testing.assert_allclose(frames.mat_enu_flu_to_nb(frames.mat_nb_to_enu_flu(m)), m,
                                   atol=1e-15)
        v = rng.standard_normal(3)
        np.testing.assert_array_equal(frames.ned_to_enu(frames.enu_to_ned(v)), v)
        np.testing.assert_array_equal(frames.frd_to_flu(frames.flu_to_frd(v)), v)
        cov = np.cov(rng.standard_normal((3, 10)))
        np.testing.assert_allclose(frames.cov_ned_to_enu(frames.cov_enu_to_ned(cov)), cov,
                                   atol=0)


def test_quat_flip_ros_both_ways_and_batched():
    rng = np.random.default_rng(5)
    q = rng.normal(size=(50, 4))
    q /= np.linalg.norm(q, axis=1, keepdims=True)
    flipped = frames.quat_flip_ros(q)
    for a, b in zip(q, flipped):
        ref = frames.quat_nb_to_enu_flu(a)
        assert abs(np.dot(ref, b)) == pytest.approx(1.0, abs=1e-12)
        back = frames.quat_enu_flu_to_nb(b)
        assert abs(np.dot(back, frames.quat_flip_ros(b))) == pytest.approx(1.0, abs=1e-12)
    assert np.all(flipped[:, 0] >= 0.0)
