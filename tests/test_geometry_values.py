"""kinematics/spatial.py against Pinocchio and by-hand computations at random poses."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from kneeopt import geometry as sp

# --------------------------------------------------------------------------- geometry


def test_se3_helpers_against_pinocchio(rng):
    for _ in range(10):
        M = pin.SE3.Random()
        T = M.homogeneous
        np.testing.assert_allclose(sp.inverse_pose(T), M.inverse().homogeneous, atol=1e-14)
        stack = np.array([T, T @ T])
        np.testing.assert_allclose(sp.inverse_pose(stack)[1], np.linalg.inv(T @ T), atol=1e-12)
        w, v = rng.normal(size=3), rng.normal(size=3)
        np.testing.assert_allclose(sp.skew(w) @ v, np.cross(w, v), atol=1e-15)
        rpy = rng.uniform(-3, 3, 3) * np.array([1, 0.5, 1])
        np.testing.assert_allclose(sp.matrix_from_rpy(rpy), pin.rpy.rpyToMatrix(*rpy), atol=1e-14)
        np.testing.assert_allclose(sp.rpy_from_matrix(sp.matrix_from_rpy(rpy)), rpy, atol=1e-12)
        axis, angle = rng.normal(size=3), rng.uniform(-3, 3)
        np.testing.assert_allclose(sp.matrix_from_axis_angle(axis * 7.0, angle),
                                   pin.exp3(axis / np.linalg.norm(axis) * angle), atol=1e-14)
        qv = rng.normal(size=4)
        qv /= np.linalg.norm(qv)
        np.testing.assert_allclose(sp.matrix_from_quaternion(qv),
                                   pin.Quaternion(qv[0], qv[1], qv[2], qv[3]).matrix(), atol=1e-14)
    T = sp.pose_from(np.eye(3)[[1, 2, 0]], [1.0, 2.0, 3.0])
    assert T[3].tolist() == [0, 0, 0, 1] and T[:3, 3].tolist() == [1, 2, 3] and T[0, 1] == 1.0
    assert sp.pose_from().tolist() == np.eye(4).tolist()


def test_matrix_to_rpy_gimbal_lock():
    for pitch in (np.pi / 2, -np.pi / 2):
        R = sp.matrix_from_rpy([0.3, pitch, 0.2])
        rpy = sp.rpy_from_matrix(R)
        assert rpy[0] == 0.0 and rpy[1] == pytest.approx(pitch, abs=1e-12)
        np.testing.assert_allclose(sp.matrix_from_rpy(rpy), R, atol=1e-12)


def test_rotation_angle_against_log3(rng):
    angles = np.concatenate([[1e-9, 1e-5, 0.3, 2.0, np.pi - 1e-7], rng.uniform(0, np.pi, 10)])
    Rs = []
    for a in angles:
        axis = rng.normal(size=3)
        R = sp.matrix_from_axis_angle(axis, a)
        Rs.append(R)
        assert sp.rotation_angle(R) == pytest.approx(a, rel=1e-9, abs=1e-14)
    np.testing.assert_allclose(sp.rotation_angle(np.array(Rs)), angles, rtol=1e-9, atol=1e-14)
    assert isinstance(sp.rotation_angle(np.eye(3)), float) and sp.rotation_angle(np.eye(3)) == 0.0


def test_horn_recovers_a_transform_and_reports_rms(rng):
    R = pin.exp3(rng.normal(size=3))
    p = rng.normal(scale=0.05, size=3)
    b = rng.normal(scale=0.03, size=(8, 3))
    a = b @ R.T + p
    h = sp.horn_absolute_orientation(a, b)
    np.testing.assert_allclose(h.R, R, atol=1e-12)
    np.testing.assert_allclose(h.p, p, atol=1e-12)
    assert h.q[0] >= 0 and h.rms < 1e-12
    np.testing.assert_allclose(h.T, sp.pose_from(R, p), atol=1e-12)
    np.testing.assert_allclose(h.centroid_a, a.mean(0)) and np.testing.assert_allclose(h.centroid_b, b.mean(0))
    noisy = a + rng.normal(scale=1e-3, size=a.shape)
    h2 = sp.horn_absolute_orientation(noisy, b)
    rms = np.sqrt(np.mean(np.sum((b @ h2.R.T + h2.p - noisy) ** 2, axis=1)))
    assert h2.rms == pytest.approx(rms, rel=1e-12) and h2.rms > 1e-4
    # the least-squares optimum: any nearby rotation does worse
    for _ in range(5):
        Rp = h2.R @ pin.exp3(rng.normal(scale=1e-3, size=3))
        pp = noisy.mean(0) - Rp @ b.mean(0)
        assert np.sqrt(np.mean(np.sum((b @ Rp.T + pp - noisy) ** 2, axis=1))) > h2.rms
    with pytest.raises(ValueError):
        sp.horn_absolute_orientation(a[:2], b[:2])
    with pytest.raises(ValueError):
        sp.horn_absolute_orientation(a, b[:5])


def test_grood_suntay_round_trip_and_vectorised(rng):
    for _ in range(20):
        al, be, ga = rng.uniform(-3, 3), rng.uniform(-1.5, 1.5), rng.uniform(-3, 3)
        R = sp.matrix_from_grood_suntay(al, be, ga)
        np.testing.assert_allclose(R @ R.T, np.eye(3), atol=1e-14)
        assert np.linalg.det(R) == pytest.approx(1.0, abs=1e-14)
        np.testing.assert_allclose(sp.grood_suntay_from_matrix(R), (al, be, ga), atol=1e-12)
        p = rng.normal(size=3)
        g = sp.grood_suntay_from_pose(sp.pose_from(sp.matrix_from_grood_suntay(al, be, ga), p))
        np.testing.assert_allclose([g.alpha, g.beta, g.gamma], [al, be, ga], atol=1e-12)
        np.testing.assert_allclose(g.p, p)
    # alpha is flexion about the fixed frame's z: Rz(alpha) with beta = gamma = 0 (seed 000 Eq. 2.16)
    assert sp.matrix_from_grood_suntay(0.4, 0, 0)[1].tolist() == pytest.approx([np.sin(0.4), np.cos(0.4), 0.0])


def test_axis_angles_and_distances_by_hand(rng):
    A = np.array([pin.SE3.Random().homogeneous for _ in range(5)])
    B = np.array([pin.SE3.Random().homogeneous for _ in range(5)])
    ang, dist = sp.axis_angles_and_distances(A, B)
    for i in range(5):
        for k in range(3):
            c = np.clip(A[i, :3, k] @ B[i, :3, k], -1, 1)
            assert ang[i, k] == pytest.approx(np.arccos(c), abs=1e-7)
        assert dist[i] == pytest.approx(np.linalg.norm(A[i, :3, 3] - B[i, :3, 3]), abs=1e-15)


def test_horn_with_three_points_and_shapes(rng):
    R = pin.exp3(rng.normal(size=3))
    p = rng.normal(scale=0.05, size=3)
    b = rng.normal(scale=0.03, size=(3, 3))
    h = sp.horn_absolute_orientation(b @ R.T + p, b)  # three points are enough
    np.testing.assert_allclose(h.R, R, atol=1e-12)
    np.testing.assert_allclose(h.N, h.N.T)
    assert h.N.shape == (4, 4) and np.trace(h.N) == pytest.approx(0.0, abs=1e-15)  # Eq. 2.13 is traceless
    for bad in (np.zeros((4, 2)), np.zeros((4,)), np.zeros((2, 4, 3))):
        with pytest.raises(ValueError):
            sp.horn_absolute_orientation(bad, bad)
