"""Screw axes between successive poses: a known screw motion, and the spherical knee's centre A3 (Eq. 2.20)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from kneeopt.errors import DataError
from kneeopt.geometry import matrix_from_axis_angle
from kneeopt.kinematics.centre import joint_centre
from kneeopt.kinematics.screw import closest_point_to_lines, successive_screw_axes
from kneeopt.kinematics.sweep import sweep
from kneeopt.model import load_mechanism
from kneeopt.units import DEG

ROOT = Path(__file__).resolve().parents[1]


def _screw(point, direction, angle, slide):
    """Displacement: rotate by angle about the line (point, direction), slide along it."""
    R = matrix_from_axis_angle(direction, angle)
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
    T0[:3, :3] = matrix_from_axis_angle(rng.normal(size=3), 1.0)
    T0[:3, 3] = rng.normal(size=3) * 0.1
    D = _screw(c, s, angle, slide)
    res = successive_screw_axes(np.array([T0, D @ T0, D @ D @ T0]))
    assert res.defined.all() and len(res.angles) == 2
    for k in range(2):
        sign = np.sign(res.directions[k] @ s)
        assert np.allclose(res.directions[k], sign * s, atol=1e-9)
        assert res.angles[k] == pytest.approx(angle, abs=1e-9)
        assert sign * res.translations[k] == pytest.approx(slide, abs=1e-9)
        off = res.points[k] - c  # the reported point lies on the axis
        assert np.linalg.norm(off - np.dot(off, s) * s) < 1e-9


def test_spherical_knee_axes_meet_at_A3():
    mech = load_mechanism(ROOT / "urdf" / "ciszkiewicz2014_spherical.urdf")
    res = sweep(mech, "delta", np.linspace(50, 80, 11) * DEG, find_intervals=False)
    c = joint_centre(res.motion)
    assert c.axes_fixed.defined.sum() == 10
    assert np.allclose(c.fixed.point, mech.point_xyz("A3"), atol=1e-9)  # seed 000 Eq. 2.20
    assert np.allclose(c.moving.point, mech.point_xyz("A3f"), atol=1e-9)
    assert c.fixed.g < 1e-9
    assert np.all(np.abs(c.axes_fixed.translations) < 1e-9)  # a spherical pair: pure rotations


def test_parallel_lines_are_flagged():
    res = closest_point_to_lines([[0, 0, 0], [1, 0, 0]], [[0, 0, 1], [0, 0, 1]])
    assert res.ill_conditioned


def test_too_few_poses():
    with pytest.raises(DataError, match="need more than 1 poses"):
        successive_screw_axes(np.eye(4)[None])
