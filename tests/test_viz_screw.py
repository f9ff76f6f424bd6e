"""Screw axes between successive poses: a known screw motion, and the spherical knee's centre A3."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from kneeopt.errors import DataError
from kneeopt.kinematics.spatial import axis_angle_to_matrix
from kneeopt.kinematics.sweep import sweep
from kneeopt.model import load_mechanism
from kneeopt.units import DEG
from kneeopt.viz.screw import nearest_point_to_lines, successive_screw_axes

ROOT = Path(__file__).resolve().parents[1]


def _screw(point, direction, angle, slide):
    """Displacement: rotate by angle about the line (point, direction), slide along it."""
    R = axis_angle_to_matrix(direction, angle)
    D = np.eye(4)
    D[:3, :3] = R
    D[:3, 3] = point - R @ point + slide * direction
    return D


@pytest.mark.parametrize("trial", range(5))
def test_known_screw_motion(trial, rng):
    s = rng.normal(size=3)
    s /= np.linalg.norm(s)
    c = rng.normal(size=3) * 0.05
    angle, slide = rng.uniform(0.01, 0.3), rng.uniform(-0.01, 0.01)
    T0 = np.eye(4)
    T0[:3, :3] = axis_angle_to_matrix(rng.normal(size=3), 1.0)
    T0[:3, 3] = rng.normal(size=3) * 0.1
    D = _screw(c, s, angle, slide)
    poses = np.array([T0, D @ T0, D @ D @ T0])
    res = successive_screw_axes(poses)
    assert res.count == 2
    for k in range(2):
        assert np.allclose(res.directions[k], s, atol=1e-9)
        assert res.angles[k] == pytest.approx(angle, abs=1e-9)
        assert res.translations[k] == pytest.approx(slide, abs=1e-9)
        # the reported point lies on the axis and is the axis point nearest the origin
        off = res.points[k] - c
        assert np.linalg.norm(off - np.dot(off, s) * s) < 1e-9
        assert abs(np.dot(res.points[k], s)) < 1e-9


def test_spherical_knee_axes_meet_at_A3():
    mech = load_mechanism(ROOT / "urdf" / "ciszkiewicz2014_spherical.urdf")
    res = sweep(mech, "delta", np.linspace(50, 80, 11) * DEG, find_intervals=False)
    axes = successive_screw_axes(res.motion)
    assert axes.count == 10
    assert np.allclose(axes.centre, mech.point_xyz("A3"), atol=1e-9)  # seed 000 Eq. 2.20
    assert axes.centre_rms < 1e-9
    assert np.all(np.abs(axes.translations) < 1e-9)  # a spherical pair: pure rotations


def test_nearest_point_parallel_lines_is_nan():
    c, rms = nearest_point_to_lines([[0, 0, 0], [1, 0, 0]], [[0, 0, 1], [0, 0, 1]])
    assert np.isnan(c).all() and np.isnan(rms)


def test_too_few_rotating_steps():
    with pytest.raises(DataError, match="at least two"):
        successive_screw_axes(np.tile(np.eye(4), (4, 1, 1)))
