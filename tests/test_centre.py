"""Finite screw axes and the joint centre (seed Eq. 2.20): closed form against known centres and the NLP."""

from __future__ import annotations

import json

import numpy as np
import pytest
from helpers import assert_same_text_and_numbers

from kneeopt.cli import main
from kneeopt.errors import DataError
from kneeopt.geometry import matrix_from_axis_angle, pose_from
from kneeopt.kinematics.centre import joint_centre
from kneeopt.kinematics.screw import closest_point_to_lines, displacement, screw_axis
from kneeopt.motion import Motion
from kneeopt.nlp.centre import centre_nlp
from kneeopt.units import MM


def spherical_motion(rng, c_fixed, c_moving, n=12):
    poses = []
    for _ in range(n):
        R = matrix_from_axis_angle(rng.normal(size=3), rng.uniform(0.1, 1.2))
        poses.append(pose_from(R, c_fixed - R @ c_moving))  # c_moving lands on c_fixed
    return Motion(np.array(poses), fixed_frame="tibia", moving_frame="femur")


def test_screw_axis_reproduces_the_displacement(rng):
    for _ in range(20):
        u = rng.normal(size=3)
        u /= np.linalg.norm(u)
        phi = rng.uniform(0.05, 3.0)
        c = rng.normal(size=3) * 0.05
        s_ = rng.normal() * 0.01
        R = matrix_from_axis_angle(u, phi)
        D = pose_from(R, c - R @ c + s_ * u)  # rotation about the line through c, slide along it
        T_a = pose_from(matrix_from_axis_angle(rng.normal(size=3), 0.7), rng.normal(size=3) * 0.02)
        ax = screw_axis(displacement(T_a, D @ T_a))
        assert np.allclose(ax.direction, u, atol=1e-9) and abs(ax.angle - phi) < 1e-9
        assert abs(ax.translation - s_) < 1e-12
        assert np.linalg.norm(np.cross(ax.point - c, u)) < 1e-12  # the point is on the axis
        assert abs(ax.point @ u) < 1e-12  # and nearest the origin


def test_centre_of_spherical_motion_to_1e6_mm(rng):
    cf = np.array([-3.0, 20.0, -10.0]) * MM
    cm = np.array([-3.1, 0.4, -6.9]) * MM
    res = joint_centre(spherical_motion(rng, cf, cm))
    assert np.linalg.norm(res.fixed.point - cf) / MM < 1e-6
    assert np.linalg.norm(res.moving.point - cm) / MM < 1e-6
    assert np.linalg.norm(res.mapped - cm) / MM < 1e-6
    assert res.fixed.g / MM < 1e-6


def test_closed_form_equals_nlp(rng):
    p = rng.normal(size=(8, 3)) * 0.02
    d = rng.normal(size=(8, 3))
    cf = closest_point_to_lines(p, d)
    chk = centre_nlp(p, d)
    assert chk.status == "solved"
    assert np.linalg.norm(chk.point - cf.point) < 1e-12
    assert abs(chk.g - cf.g) < 1e-12
    # and it is a minimum: moving away increases g
    for _ in range(5):
        x = cf.point + rng.normal(size=3) * 1e-4
        dd = d / np.linalg.norm(d, axis=1, keepdims=True)
        r = (x - p) - np.einsum("ni,ni->n", x - p, dd)[:, None] * dd
        assert np.sqrt((r * r).sum()) > cf.g


def test_motion_without_rotation_has_no_centre():
    m = Motion(np.tile(np.eye(4), (3, 1, 1)))
    with pytest.raises(DataError):
        joint_centre(m)


def test_cli_centre(tmp_path, rng):
    m = spherical_motion(rng, np.array([0.01, 0.02, 0.0]), np.array([0.0, 0.0, 0.005]))
    m.to_csv(tmp_path / "m.csv")
    assert main(["centre", str(tmp_path / "m.csv"), "--out", str(tmp_path / "c")]) == 0
    doc = json.loads((tmp_path / "c" / "centre.json").read_text())
    assert np.allclose(doc["centre_fixed_mm"], [10.0, 20.0, 0.0], atol=1e-6)
    assert np.allclose(doc["centre_moving_mm"], [0.0, 0.0, 5.0], atol=1e-6)
    assert doc["nlp_check"]["status"] == "solved"


def test_cli_centre_is_the_api_centre(tmp_path, rng):
    """``kneeopt centre`` runs :func:`kneeopt.api.centre`: the same files; without the check no ``nlp_check``."""
    import kneeopt.api

    m = spherical_motion(rng, np.array([0.0, 0.03, 0.01]), np.array([0.002, 0.0, 0.0]))
    m.to_csv(tmp_path / "m.csv")
    report = kneeopt.api.centre(tmp_path / "m.csv", tmp_path / "api", check=False)
    assert report.check is None and np.allclose(report.result.fixed.point / MM, [0.0, 30.0, 10.0], atol=1e-6)
    assert sorted(f.name for f in report.files) == ["axes.csv", "centre.json"]
    assert main(["centre", str(tmp_path / "m.csv"), "--no-check", "--out", str(tmp_path / "cli")]) == 0
    a, c = (json.loads((tmp_path / d / "centre.json").read_text()) for d in ("api", "cli"))
    assert "nlp_check" not in a and a.pop("closed_form_time_s") >= 0 and c.pop("closed_form_time_s") >= 0
    assert a["poses"] == len(m) and a["motion"] == str(tmp_path / "m.csv")
    # the same keys, words and numbers (1e-12 relative): the two files compared by value, not by digits
    assert_same_text_and_numbers(json.dumps(c, sort_keys=True), json.dumps(a, sort_keys=True), rtol=1e-12, atol=1e-15)
    assert_same_text_and_numbers((tmp_path / "cli" / "axes.csv").read_text(), (tmp_path / "api" / "axes.csv").read_text(),
                                 rtol=1e-12, atol=1e-15)
    with pytest.raises(DataError, match=r"none.csv"):
        kneeopt.api.centre(tmp_path / "none.csv", tmp_path / "x")
