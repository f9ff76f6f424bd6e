"""Screw axes of displacements and the point closest to lines."""

import numpy as np
import pytest

from kneeopt.errors import DataError
from kneeopt.geometry import axis_angle_from_matrix, matrix_from_axis_angle, pose_from
from kneeopt.kinematics.screw import (
    closest_point_to_lines,
    displacement,
    screw_axis,
    successive_screw_axes,
)
from kneeopt.motion import Motion


def _screw(s, c, angle, k):
    R = matrix_from_axis_angle(s, angle)
    return pose_from(R, (np.eye(3) - R) @ c + k * np.asarray(s))


@pytest.mark.parametrize("angle", [1e-4, 0.3, 2.0, np.pi - 1e-3, np.pi])
def test_screw_axis_recovers_construction(rng, angle):
    s = rng.normal(size=3)
    s /= np.linalg.norm(s)
    c = rng.normal(size=3)
    c -= (c @ s) * s
    k = rng.normal()
    a = screw_axis(_screw(s, c, angle, k))
    sign = np.sign(a.direction @ s)
    assert np.abs(a.direction - sign * s).max() < 1e-8
    assert abs(a.angle - angle) < 1e-8
    assert np.abs(a.point - c).max() < 1e-6 * max(1.0, 1e-4 / angle)
    assert abs(a.translation - sign * k) < 1e-8
    assert a.defined
    assert abs(a.point @ a.direction) < 1e-12  # closest to the origin
    np.testing.assert_allclose(a.moment, np.cross(a.point, a.direction))


def test_axis_points_move_along_the_axis(rng):
    D = pose_from(matrix_from_axis_angle(rng.normal(size=3), 0.8), rng.normal(size=3))
    a = screw_axis(D)
    for lam in (-1.0, 0.0, 2.5):
        x = a.point + lam * a.direction
        y = D[:3, :3] @ x + D[:3, 3]
        np.testing.assert_allclose(y, x + a.translation * a.direction, atol=1e-12)


def test_pure_translation_is_undefined():
    a = screw_axis(pose_from(np.eye(3), [0.0, 0.003, 0.0]))
    assert not a.defined and np.isnan(a.point).all()
    np.testing.assert_allclose(a.direction, [0, 1, 0])
    assert a.translation == pytest.approx(0.003)


def test_rotation_axis_angle_near_pi():
    s = np.array([1.0, 2.0, -2.0]) / 3.0
    axis, angle = axis_angle_from_matrix(matrix_from_axis_angle(s, np.pi))
    assert angle == pytest.approx(np.pi) and abs(abs(axis @ s) - 1) < 1e-12


def test_successive_axes_of_a_fixed_axis_rotation(rng):
    s = np.array([0.0, 0.6, 0.8])
    c = np.array([0.1, 0.2, -0.15])
    base = pose_from(matrix_from_axis_angle([1, 0, 0], 0.3), [0.0, 0.1, 0.0])
    poses = np.array([_screw(s, c, a, 0.01 * a) @ base for a in np.linspace(0, 1.2, 13)])
    ax = successive_screw_axes(Motion(poses))
    assert ax.directions.shape == (12, 3) and ax.pairs[0].tolist() == [0, 1]
    assert np.abs(np.abs(ax.directions @ s) - 1).max() < 1e-10
    assert np.allclose(ax.angles, 0.1) and np.allclose(ax.translations, 0.001)
    cp = closest_point_to_lines(ax.points, ax.directions)
    assert cp.ill_conditioned  # parallel lines do not define a point
    # in the moving frame the displacements are the same screw seen from the body
    D = displacement(poses[0], poses[1], "moving")
    np.testing.assert_allclose(D, np.linalg.inv(poses[0]) @ poses[1], atol=1e-12)


def test_closest_point_to_lines_exact_and_g(rng):
    x = np.array([0.11, 0.036, -0.028])
    d = rng.normal(size=(8, 3))
    pts = x + rng.normal(size=(8, 1)) * d
    cp = closest_point_to_lines(pts, d)
    assert np.abs(cp.point - x).max() < 1e-12 and cp.g < 1e-12 and not cp.ill_conditioned
    # moving the lines away by known distances gives g = sqrt(sum l^2) (seed 000 Eq. 2.20)
    off = np.cross(d, rng.normal(size=(8, 3)))
    off *= (0.001 * np.arange(1, 9) / np.linalg.norm(off, axis=1))[:, None]
    cp2 = closest_point_to_lines(pts + off, d)
    assert cp2.g == pytest.approx(np.sqrt(np.sum(cp2.distances**2)))
    assert cp2.g <= np.sqrt(np.sum((0.001 * np.arange(1, 9)) ** 2)) + 1e-15


def test_bad_lines_raise():
    with pytest.raises(DataError):
        closest_point_to_lines(np.zeros((1, 3)), np.ones((1, 3)))
    with pytest.raises(DataError):
        successive_screw_axes(np.eye(4)[None])
