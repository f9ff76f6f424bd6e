"""Geometry fits (seed 001 section 3.1) on exact and degenerate data."""

import numpy as np
import pytest

from kneeopt.errors import DataError
from kneeopt.geometry import matrix_from_axis_angle
from kneeopt.kinematics.fits import (
    fit_circle,
    fit_common_radius,
    fit_plane,
    fit_sphere,
    project_onto_plane,
)


def _random_rotation(rng):
    return matrix_from_axis_angle(rng.normal(size=3), rng.uniform(0.1, 3.0))


def test_plane_recovered_exactly(rng):
    R = _random_rotation(rng)
    uv = rng.uniform(-0.1, 0.1, size=(40, 2))
    p0 = np.array([0.3, -0.2, 0.5])
    pts = p0 + uv @ R[:, :2].T
    fit = fit_plane(pts)
    assert abs(abs(fit.normal @ R[:, 2]) - 1.0) < 1e-12
    assert np.abs(fit.residuals).max() < 1e-12
    assert abs(fit.normal @ (p0 - fit.point)) < 1e-12
    assert not fit.ill_conditioned


def test_plane_flags_collinear_points():
    t = np.linspace(0, 1, 10)
    fit = fit_plane(np.column_stack([t, 2 * t, 3 * t]))
    assert fit.ill_conditioned


def test_projection_onto_plane_lies_in_plane(rng):
    pts = rng.normal(size=(20, 3)) * [0.1, 0.1, 0.01]
    fit = fit_plane(pts)
    proj = project_onto_plane(pts, fit)
    assert np.abs((proj.projected - fit.point) @ fit.normal).max() < 1e-14
    np.testing.assert_allclose(proj.projected, proj.origin + proj.planar @ proj.R[:, :2].T, atol=1e-14)
    np.testing.assert_allclose(pts - proj.projected, proj.distances[:, None] * fit.normal, atol=1e-14)
    np.testing.assert_allclose(proj.R.T @ proj.R, np.eye(3), atol=1e-14)
    assert np.linalg.det(proj.R) > 0


@pytest.mark.parametrize("arc", [2 * np.pi, 0.5])
def test_circle_recovered_exactly(rng, arc):
    c, r = np.array([0.12, -0.04]), 0.035
    t = rng.uniform(0, arc, 25)
    pts = c + r * np.column_stack([np.cos(t), np.sin(t)])
    fit = fit_circle(pts)
    assert fit.converged and not fit.ill_conditioned
    assert np.abs(fit.center - c).max() < 1e-9 and abs(fit.radius - r) < 1e-9
    assert np.abs(fit.residuals).max() < 1e-9


def test_circle_with_fixed_radius_fits_centre_only(rng):
    c, r = np.array([1.0, 2.0]), 0.5
    t = rng.uniform(0, 1.0, 10)
    pts = c + r * np.column_stack([np.cos(t), np.sin(t)])
    fit = fit_circle(pts, radius=r, start=(c + 0.05, r))
    assert fit.radius == r and np.abs(fit.center - c).max() < 1e-9


def test_circle_on_collinear_points_is_flagged():
    x = np.linspace(0, 1, 8)
    fit = fit_circle(np.column_stack([x, 2 * x + 1]))
    assert fit.ill_conditioned


def test_circle_with_noise_is_close(rng):
    c, r = np.array([0.0, 0.0]), 1.0
    t = np.linspace(0, 2 * np.pi, 200, endpoint=False)
    pts = c + r * np.column_stack([np.cos(t), np.sin(t)]) + rng.normal(0, 1e-3, (200, 2))
    fit = fit_circle(pts)
    assert np.abs(fit.center - c).max() < 5e-4 and abs(fit.radius - r) < 5e-4
    assert 0.5e-3 < fit.rms < 1.5e-3


def test_sphere_recovered_exactly(rng):
    c, r = np.array([0.111, 0.036, -0.028]), 0.108
    d = rng.normal(size=(30, 3))
    d[:, 2] = np.abs(d[:, 2])  # half a sphere
    pts = c + r * d / np.linalg.norm(d, axis=1, keepdims=True)
    fit = fit_sphere(pts)
    assert fit.converged and not fit.ill_conditioned
    assert np.abs(fit.center - c).max() < 1e-9 and abs(fit.radius - r) < 1e-9
    assert np.abs(fit.residuals).max() < 1e-9


def test_sphere_on_coplanar_points_is_flagged():
    t = np.linspace(0, 2, 20)
    fit = fit_sphere(np.column_stack([np.cos(t), np.sin(t), np.zeros_like(t)]))
    assert fit.ill_conditioned


def test_common_radius_circles(rng):
    r = 0.04
    c = np.array([[0.0, 0.0], [0.002, -0.001]])
    g = [c[k] + r * np.column_stack([np.cos(t), np.sin(t)]) for k, t in enumerate([rng.uniform(0, 0.4, 15), rng.uniform(0.5, 1.0, 15)])]
    fit = fit_common_radius(g)
    assert abs(fit.radius - r) < 1e-9 and np.abs(fit.centers - c).max() < 1e-9


def test_bad_input_is_a_data_error():
    with pytest.raises(DataError, match="at least 3"):
        fit_plane(np.zeros((2, 3)))
    with pytest.raises(DataError, match=r"\(n, 2\)"):
        fit_circle(np.zeros((5, 3)))
    with pytest.raises(DataError, match="not finite"):
        fit_sphere(np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, np.nan], [1, 1, 1.0]]))
