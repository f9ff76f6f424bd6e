"""Geometry: Horn's absolute orientation, Grood-Suntay angles, rotations and SE(3) helpers."""

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from kneeopt.geometry import (
    grood_suntay_from_pose,
    grood_suntay_from_poses,
    horn_absolute_orientation,
    inverse_pose,
    matrix_from_axis_angle,
    matrix_from_grood_suntay,
    matrix_from_quaternion,
    matrix_from_rpy,
    pose_from,
    rotation_angle,
    rpy_from_matrix,
)

angles = st.floats(-1.4, 1.4)


def random_rotation(rng):
    q = rng.standard_normal(4)
    return matrix_from_quaternion(q / np.linalg.norm(q))


def test_quaternion_matrix_is_a_rotation(rng):
    for _ in range(20):
        R = random_rotation(rng)
        assert np.allclose(R.T @ R, np.eye(3), atol=1e-14)
        assert np.isclose(np.linalg.det(R), 1.0)


def test_horn_recovers_a_known_pose(rng):
    for _ in range(20):
        R = random_rotation(rng)
        p = rng.uniform(-0.05, 0.05, 3)
        b = rng.uniform(-0.03, 0.03, (5, 3))
        a = b @ R.T + p
        res = horn_absolute_orientation(a, b)
        assert np.allclose(res.R, R, atol=1e-12)
        assert np.allclose(res.p, p, atol=1e-14)
        assert res.rms < 1e-14
        assert res.q[0] >= 0


def test_horn_least_squares_with_noise(rng):
    """With noise the result is the best rotation: no small perturbation lowers the error."""
    R = random_rotation(rng)
    b = rng.uniform(-0.03, 0.03, (8, 3))
    a = b @ R.T + rng.normal(0, 1e-4, (8, 3))
    res = horn_absolute_orientation(a, b)

    def err(Rt, pt):
        return np.sum((b @ Rt.T + pt - a) ** 2)

    e0 = err(res.R, res.p)
    for _ in range(50):
        dR = matrix_from_axis_angle(rng.standard_normal(3), 1e-3)
        Rt = dR @ res.R
        pt = a.mean(0) - Rt @ b.mean(0)
        assert err(Rt, pt) >= e0


def test_horn_rejects_too_few_points():
    import pytest

    with pytest.raises(ValueError):
        horn_absolute_orientation(np.zeros((2, 3)), np.zeros((2, 3)))


@given(angles, angles, angles)
@settings(max_examples=200, deadline=None)
def test_grood_suntay_round_trip(a, b, g):
    R = matrix_from_grood_suntay(a, b, g)
    gs = grood_suntay_from_pose(pose_from(R, [1, 2, 3]))
    assert np.allclose([gs.alpha, gs.beta, gs.gamma], [a, b, g], atol=1e-12)
    assert np.allclose(gs.p, [1, 2, 3])


def test_grood_suntay_matrix_is_the_seed_equation():
    """Eq. 2.16 equals Rz(alpha)-style composition: check orthonormality and the pure rotations."""
    a = 0.7
    R = matrix_from_grood_suntay(a, 0, 0)
    # pure flexion: rotation about z_t by -alpha with the seed's sign (r12 = -sin(alpha))
    assert np.allclose(R, [[np.cos(a), -np.sin(a), 0], [np.sin(a), np.cos(a), 0], [0, 0, 1]])
    R = matrix_from_grood_suntay(0.3, -0.2, 0.5)
    assert np.allclose(R.T @ R, np.eye(3), atol=1e-15)
    assert np.isclose(np.linalg.det(R), 1.0)


def test_grood_suntay_from_poses_matches_scalar(rng):
    T = np.array([pose_from(matrix_from_grood_suntay(*rng.uniform(-1, 1, 3)), rng.normal(size=3)) for _ in range(10)])
    arr = grood_suntay_from_poses(T)
    for k in range(10):
        gs = grood_suntay_from_pose(T[k])
        assert np.allclose(arr[k], [gs.alpha, gs.beta, gs.gamma, *gs.p])


def test_pose_helpers(rng):
    R = random_rotation(rng)
    T = pose_from(R, rng.normal(size=3))
    assert np.allclose(inverse_pose(T) @ T, np.eye(4), atol=1e-14)
    rpy = rng.uniform(-1, 1, 3)
    assert np.allclose(rpy_from_matrix(matrix_from_rpy(rpy)), rpy)
    assert np.isclose(rotation_angle(matrix_from_axis_angle([0, 0, 1], 0.4)), 0.4)


def test_rotation_angle_of_a_stack_is_exact_near_zero():
    R = np.array([matrix_from_axis_angle([1, 2, 3], a) for a in (1e-9, 0.3, 3.0)])
    assert np.allclose(rotation_angle(R), [1e-9, 0.3, 3.0], rtol=1e-9, atol=0)
