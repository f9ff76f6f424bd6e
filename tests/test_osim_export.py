"""kneeopt -> OpenSim 4.6 -> kneeopt: the spline form of any one-DoF mechanism, the spherical knee as
itself (a BallJoint and two ConstantDistanceConstraints), and the import of what was exported.
OpenSim runs in a process of its own (``osim_support.py``); its tests skip with a reason without it."""

from __future__ import annotations

import tomllib

import numpy as np
import pytest
from helpers import ROOT, assert_says
from osim_support import opensim_call, opensim_poses, require_opensim
from scipy.optimize import brentq

from kneeopt.errors import InfeasiblePoseError, ModelError
from kneeopt.geometry.rotations import matrix_from_axis_angle, matrix_from_rpy, rotation_angle
from kneeopt.kinematics.sweep import sweep
from kneeopt.model import load_mechanism
from kneeopt.osim.read import mechanism_from_osim
from kneeopt.osim.write import ball_coordinates, mechanism_model, spline_model
from kneeopt.paths import project_urdf_file

SPHERICAL = project_urdf_file("ciszkiewicz2014_spherical.urdf")
KNOTS_DEG = np.linspace(50, 80, 31)  # inside delta's feasible interval [48.51, 81.01] deg
TOL_KNOT_M = 1e-9  # 1e-6 mm


@pytest.fixture(scope="module")
def spherical():
    return load_mechanism(SPHERICAL)


@pytest.fixture(scope="module")
def spherical_export(spherical):
    return spline_model(spherical, "delta", np.radians(KNOTS_DEG))


def _point_errors_m(mech, T_a, T_b):
    """Largest distance (per pose) between the moving body's origin and named points placed by two pose sets."""
    pts = [np.zeros(3)] + [mech.point_xyz(p.name) for p in mech.points if p.link == mech.moving_link]
    err = np.zeros(len(T_a))
    for p in pts:
        a = np.einsum("nij,j->ni", T_a[:, :3, :3], p) + T_a[:, :3, 3]
        b = np.einsum("nij,j->ni", T_b[:, :3, :3], p) + T_b[:, :3, 3]
        err = np.maximum(err, np.linalg.norm(a - b, axis=1))
    return err


def _angle_errors_deg(T_a, T_b):
    return np.degrees(rotation_angle(np.einsum("nji,njk->nik", T_a[:, :3, :3], T_b[:, :3, :3])))


# --------------------------------------------------------------------------- without OpenSim


def test_spline_error_is_measured_and_small(spherical, spherical_export):
    e = spherical_export
    assert e.residual < 1e-12
    assert 0 < e.error_mm < 0.05 and 0 < e.error_deg < 0.2  # measured: 0.0127 mm, 0.0837 deg (31 knots)
    # the stated error is the largest over the checked values: recompute it
    dense = sweep(spherical, "delta", e.checked)
    err = _point_errors_m(spherical, dense.motion.poses, e.poses(e.checked)).max() * 1e3
    assert abs(err - e.error_mm) < 1e-12
    assert e.errors_mm.max() == e.error_mm and e.errors_deg.max() == e.error_deg
    # kneeopt's own axis values between the knots, on the knots' branch of the angles
    assert np.abs(np.diff(np.degrees(e.checked_values[:, 0]))).max() < 5
    # more knots, smaller error
    finer = spline_model(spherical, "delta", np.radians(np.linspace(50, 80, 61)))
    assert finer.error_mm < e.error_mm / 4


def test_import_of_exported_model_gives_the_same_motion(spherical, spherical_export, tmp_path):
    path = tmp_path / "spherical.osim"
    path.write_text(spherical_export.text)
    back = mechanism_from_osim(path, f"{spherical.name}_joint")
    assert (back.fixed_link, back.moving_link) == (spherical.fixed_link, spherical.moving_link)
    e = spherical_export
    at_knots = sweep(back, "delta", e.knots)
    between = sweep(back, "delta", e.checked)
    assert at_knots.feasible.all() and between.feasible.all()
    assert max(at_knots.residual.max(), between.residual.max()) < 1e-12
    # the imported mechanism moves as the splines do, and at the knots as kneeopt's own knee
    np.testing.assert_allclose(between.motion.poses, e.poses(e.checked), rtol=0, atol=1e-12)
    np.testing.assert_allclose(at_knots.motion.poses, sweep(spherical, "delta", e.knots).motion.poses, rtol=0,
                               atol=1e-12)
    dense = sweep(spherical, "delta", e.checked)
    assert _point_errors_m(spherical, between.motion.poses, dense.motion.poses).max() * 1e3 <= e.error_mm + 1e-12


def test_spline_export_refuses_knots_without_a_pose(spherical):
    with pytest.raises(InfeasiblePoseError, match=r"no pose at delta = 82, 84 deg; feasible interval"):
        spline_model(spherical, "delta", np.radians([50.0, 60.0, 70.0, 82.0, 84.0]))


def test_exact_export_needs_parts_opensim_has():
    """A sphere-on-plane contact has no OpenSim constraint (more in tests/test_osim_exact.py)."""
    contacts = load_mechanism(project_urdf_file("feikes2003.urdf"))
    with pytest.raises(ModelError, match="closure 'medial' of kind 'sphere_plane' has no OpenSim constraint"):
        mechanism_model(contacts)


def test_export_command(tmp_path, capsys):
    from kneeopt.cli import main

    out = tmp_path / "knee.osim"
    fig = tmp_path / "knee.png"
    assert main(["export", str(SPHERICAL), "--osim", str(out), "--start", "50", "--stop", "80", "--knots", "31",
                 "--figure", str(fig)]) == 0
    assert fig.read_bytes()[:4] == b"\x89PNG"
    msg = capsys.readouterr().out
    assert_says(msg, "spline error between the knots 0.0127 mm, 0.0837 deg")  # to a unit of the last digit
    assert "<CustomJoint" in out.read_text()
    bad = tmp_path / "bad.osim"
    assert main(["export", str(SPHERICAL), "--osim", str(bad), "--start", "50", "--stop", "85"]) == 1
    assert "no pose at delta" in capsys.readouterr().err
    assert not bad.exists()  # nothing half-written
    assert main(["export", str(SPHERICAL), "--osim", str(bad)]) == 1
    assert "give --start and --stop" in capsys.readouterr().err
    exact = tmp_path / "exact.osim"
    assert main(["export", str(SPHERICAL), "--osim", str(exact), "--exact"]) == 0
    assert "<BallJoint" in exact.read_text() and exact.read_text().count("<ConstantDistanceConstraint") == 2


# --------------------------------------------------------------------------- with OpenSim 4.6


def test_opensim_poses_of_the_spline_model(spherical, spherical_export, tmp_path):
    """At the knots OpenSim's pose equals kneeopt's (1e-6 mm); between them it is the splines' pose, within the
    stated spline error of kneeopt's."""
    require_opensim()
    e = spherical_export
    path = tmp_path / "spherical.osim"
    path.write_text(e.text)
    f, m = spherical.fixed_link, spherical.moving_link
    T_knots = opensim_poses(path, "delta", e.knots, f, m)
    assert _point_errors_m(spherical, T_knots, sweep(spherical, "delta", e.knots).motion.poses).max() < TOL_KNOT_M
    T_between = opensim_poses(path, "delta", e.checked, f, m)
    np.testing.assert_allclose(T_between, e.poses(e.checked), rtol=0, atol=1e-12)
    dense = sweep(spherical, "delta", e.checked).motion.poses
    assert _point_errors_m(spherical, T_between, dense).max() * 1e3 <= e.error_mm + 1e-9
    assert _angle_errors_deg(T_between, dense).max() <= e.error_deg + 1e-9


def _zoo_entries():
    out = []
    paths = sorted((ROOT / "data").glob("zoo_*.toml"))
    assert len(paths) >= 6, f"the zoo's catalogue files are not in {ROOT / 'data'}"
    for p in paths:
        entry = tomllib.loads(p.read_text())
        if entry.get("assembles", True):
            out.append(pytest.param(entry, id=entry["name"]))
    return out


def _zoo_driver(mech, lo_deg, hi_deg):
    """The joint whose limits are the entry's range (OpenSim's coordinate), else anatomical flexion."""
    for j in mech.joints:
        if j.lower is not None and j.upper is not None and np.allclose(np.degrees([j.lower, j.upper]),
                                                                       [lo_deg, hi_deg], atol=1e-6):
            return j.name
    return "flexion"


@pytest.mark.parametrize("entry", _zoo_entries())
def test_every_zoo_model_exports_to_opensim(entry, tmp_path):
    """Export -> OpenSim 4.6 -> poses equal to kneeopt's at the knots, within the spline error between them."""
    require_opensim()
    mech = load_mechanism(project_urdf_file(entry["urdf"]))
    lo, hi = entry["driver_range_deg"]
    driver = _zoo_driver(mech, lo, hi)
    if driver == "flexion":
        span = np.radians([lo, hi])
    else:  # the coordinate's own range, to every digit
        span = np.array([mech.joint(driver).lower, mech.joint(driver).upper])
    e = spline_model(mech, driver, np.linspace(span[0], span[1], 41))
    path = tmp_path / f"{entry['name']}.osim"
    path.write_text(e.text)
    f, m = mech.fixed_link, mech.moving_link
    T_knots = opensim_poses(path, driver, e.knots, f, m)
    assert _point_errors_m(mech, T_knots, sweep(mech, driver, e.knots).motion.poses).max() < TOL_KNOT_M
    T_between = opensim_poses(path, driver, e.checked, f, m)
    dense = sweep(mech, driver, e.checked).motion.poses
    assert _point_errors_m(mech, T_between, dense).max() * 1e3 <= e.error_mm + 1e-9
    assert _angle_errors_deg(T_between, dense).max() <= e.error_deg + 1e-9
    # and back: the imported export moves as OpenSim does
    back = sweep(mechanism_from_osim(path, f"{mech.name}_joint"), driver, e.checked)
    np.testing.assert_allclose(back.motion.poses, T_between, rtol=0, atol=1e-12)
    print(f"{entry['name']}: driver {driver} [{lo:g}, {hi:g}] deg, 41 knots: spline error {e.error_mm:.3g} mm, "
          f"{e.error_deg:.3g} deg")


def _ball_values(mech, T):
    """The BallJoint coordinates of the exported spherical knee at kneeopt's pose ``T_tibia_femur``."""
    _, rpy = mech.joint_origin(mech.joint("knee"))
    q = ball_coordinates(matrix_from_rpy(rpy).T @ T[:3, :3])
    return {f"knee_r{k}": float(v) for k, v in zip("xyz", q)}


@pytest.mark.parametrize("rel", ["urdf/ciszkiewicz2014_spherical.urdf", "data/ciszkiewicz2014_estimated20.urdf",
                                 "data/ciszkiewicz2014_estimated18.urdf"])
def test_exact_spherical_model_holds_kneeopt_pose(rel, tmp_path):
    """Set to kneeopt's pose and assembled, OpenSim's BallJoint knee stays within 1e-6 mm of it, at seven
    values of delta across the feasible interval (the published sets' too)."""
    require_opensim()
    spherical = load_mechanism(ROOT / rel)
    path = tmp_path / "exact.osim"
    path.write_text(mechanism_model(spherical))
    (lo, hi), = sweep(spherical, "delta", np.radians(np.arange(1.0, 180.0))).intervals
    deltas = np.linspace(lo + np.radians(0.5), hi - np.radians(0.5), 7)  # to 0.5 deg from either fold
    res = sweep(spherical, "delta", deltas)
    assert res.feasible.all()
    markers = [p.name for p in spherical.points]
    out = opensim_call("assemble", path=str(path), coordinates=[_ball_values(spherical, T) for T in res.motion.poses],
                       fixed=spherical.fixed_link, moving=spherical.moving_link, markers=markers)["results"]
    worst = max(_point_errors_m(spherical, np.array([r["assembled"]["pose"]]), T[None]).max()
                for T, r in zip(res.motion.poses, out))
    print(f"{rel}: delta {np.degrees(deltas[0]):.2f} ... {np.degrees(deltas[-1]):.2f} deg, assembled within "
          f"{worst * 1e3:.2e} mm of kneeopt's pose")
    for T, r in zip(res.motion.poses, out):
        assert r["error"] is None
        for stage in ("set", "assembled"):
            assert _point_errors_m(spherical, np.array([r[stage]["pose"]]), T[None]).max() < TOL_KNOT_M, stage
        # markers: the tibia is welded to ground at the origin, so ground = the tibia frame
        for name in markers:
            p = spherical.point_xyz(name)
            link = spherical.point(name).link
            want = p if link == spherical.fixed_link else T[:3, :3] @ p + T[:3, 3]
            assert np.linalg.norm(np.array(r["assembled"]["markers"][name]) - want) < TOL_KNOT_M


def test_exact_spherical_model_where_kneeopt_has_no_pose(spherical, tmp_path):
    """delta = 84 deg, past the fold at 81.01 deg: kneeopt says no pose exists. Given a pose with delta = 84 deg
    (the femur turned about the ball's centre from kneeopt's pose at 81 deg; both links then too short),
    OpenSim's assembly raises nothing: it turns the femur back until the constraints hold, to a delta inside
    kneeopt's feasible interval at its fold."""
    require_opensim()
    from kneeopt.kinematics.solver import ClosedLoopSolver

    with pytest.raises(InfeasiblePoseError) as no_pose:
        ClosedLoopSolver(spherical, "delta").solve(np.radians(84.0))
    fold_deg = np.degrees(no_pose.value.fold)
    P = {p.name: spherical.point_xyz(p.name) for p in spherical.points}
    lengths = {c.name: spherical.value(c.length) for c in spherical.closures}

    def on_femur(T, name):
        return T[:3, :3] @ P[name] + T[:3, 3]

    def delta_deg(T):
        u, v = P["A2"] - P["A1"], on_femur(T, "B1") - P["A1"]
        return float(np.degrees(np.arccos(u @ v / np.linalg.norm(u) / np.linalg.norm(v))))

    def violations_mm(T):
        return [1e3 * (np.linalg.norm(on_femur(T, "B1") - P["A1"]) - lengths["d11"]),
                1e3 * (np.linalg.norm(on_femur(T, "B2") - P["A2"]) - lengths["d22"])]

    T81 = sweep(spherical, "delta", [np.radians(81.0)]).motion.poses[0]
    A3 = P["A3"]
    n = np.cross(P["A1"] - A3, on_femur(T81, "B1") - A3)
    n /= np.linalg.norm(n)

    def turned(theta):
        R = matrix_from_axis_angle(n, theta)
        T = np.eye(4)
        T[:3, :3] = R @ T81[:3, :3]
        T[:3, 3] = R @ (T81[:3, 3] - A3) + A3
        return T

    T84 = turned(brentq(lambda t: delta_deg(turned(t)) - 84.0, -0.3, 0.0))
    assert abs(delta_deg(T84) - 84.0) < 1e-9
    before = violations_mm(T84)
    assert min(abs(v) for v in before) > 1.0  # mm: no pose of the mechanism
    path = tmp_path / "exact.osim"
    path.write_text(mechanism_model(spherical))
    r = opensim_call("assemble", path=str(path), coordinates=[_ball_values(spherical, T84)],
                     fixed=spherical.fixed_link, moving=spherical.moving_link)["results"][0]
    assert np.abs(np.array(r["set"]["pose"]) - T84).max() < 1e-12
    T = np.array(r["assembled"]["pose"])
    after = violations_mm(T)
    moved = float(np.degrees(rotation_angle(T84[:3, :3].T @ T[:3, :3])))
    print(f"delta 84 deg (kneeopt: no pose; fold at {fold_deg:.4f} deg): link errors {before[0]:.3f}, "
          f"{before[1]:.3f} mm; OpenSim's assembly: error {r['error']!r}, delta {delta_deg(T):.4f} deg, "
          f"link errors {after[0]:.1e}, {after[1]:.1e} mm, femur turned {moved:.2f} deg")
    assert r["error"] is None
    assert max(abs(v) for v in after) < 1e-6  # mm: the constraints hold again
    assert 48.51 < delta_deg(T) <= fold_deg + 1e-3  # back inside kneeopt's interval, at its fold


PATELLA = """<robot name="with_patella">
  <link name="tibia"/><link name="femur"/><link name="patella"/>
  <joint name="knee" type="spherical"><parent link="tibia"/><child link="femur"/>
    <origin xyz="0 0 0" rpy="0 0 0"/><pivot parent_point="C" child_point="Cf"/></joint>
  <joint name="pf" type="spherical"><parent link="femur"/><child link="patella"/>
    <origin xyz="0 0 0" rpy="0 0 0"/><pivot parent_point="P" child_point="Pp"/></joint>
  <kneeopt fixed="tibia" moving="femur" femur="femur" tibia="tibia">
    <point name="C" link="tibia" xyz="0 0 0"/><point name="Cf" link="femur" xyz="0 0 0"/>
    <point name="P" link="femur" xyz="0.04 0 0"/><point name="Pp" link="patella" xyz="0 0 0"/>
    <point name="T" link="tibia" xyz="0.04 -0.06 0"/><point name="Tp" link="patella" xyz="0 -0.06 0"/>
    <closure name="tendon" type="coincident" point1="T" point2="Tp"/>
  </kneeopt></robot>"""


def test_exact_model_point_constraint(tmp_path):
    """A coincident closure becomes a PointConstraint that OpenSim's assembly closes again."""
    require_opensim()
    from kneeopt.model import parse_mechanism

    mech = parse_mechanism(PATELLA, "patella.urdf")
    text = mechanism_model(mech)
    assert text.count("<PointConstraint") == 1 and text.count("<BallJoint") == 2
    path = tmp_path / "patella.osim"
    path.write_text(text)
    r = opensim_call("assemble", path=str(path), coordinates=[{"pf_rx": 0.3}], fixed="tibia", moving="femur",
                     markers=["T", "Tp"])["results"][0]
    assert r["error"] is None

    def gap(stage):
        return np.linalg.norm(np.array(r[stage]["markers"]["T"]) - np.array(r[stage]["markers"]["Tp"]))

    assert gap("set") > 0.01  # 18 mm apart as set
    assert gap("assembled") < 1e-9
