"""Behaviour the mutation score (benchmarks/mutation.py) found unguarded: each test here fails for a
plausible one-line bug that the rest of the suite let pass.

- a ChArUco view showing fewer corners than a pose needs is not a detection;
- a motion built in Python refuses a rotation that is not one, naming the sample;
- the end of a branch's feasible interval is located to the resolution asked, on both of its paths
  (pseudo-arclength continuation where the closures leave a curve, driver steps and bisection where
  they leave more), against the closed form of a two-link arm's fold.
"""

from __future__ import annotations

import numpy as np
import pytest

from kneeopt.errors import DataError
from kneeopt.kinematics.solver import ClosedLoopSolver
from kneeopt.kinematics.sweep import sweep
from kneeopt.measure.boards import MIN_CHARUCO_CORNERS, Board, _charuco_detector
from kneeopt.measure.synthetic import BoardView, SyntheticCamera, look_at_pose, vga_camera
from kneeopt.model import parse_mechanism
from kneeopt.motion import ORTHONORMAL_TOL, Motion
from kneeopt.units import DEG


# ---------------------------------------------------------------- ChArUco: the fewest corners of a view
def _charuco_view(spec: str, keep_fraction: float) -> tuple[Board, np.ndarray, int]:
    """A board 0.4 m in front of a VGA camera, the image right of ``keep_fraction`` of its width
    painted white; with the number of corners OpenCV's ChArUco detector itself reports."""
    board = Board.parse(spec)
    img = SyntheticCamera(vga_camera(), supersample=2).render([BoardView(board, look_at_pose([0.0, 0.0, 0.4]))])
    img[:, int(keep_fraction * img.shape[1]):] = 255
    _, ids, _, _ = _charuco_detector(board).detectBoard(img)
    return board, img, 0 if ids is None else len(ids)


def test_a_charuco_view_with_fewer_corners_than_a_pose_needs_is_not_found():
    assert MIN_CHARUCO_CORNERS == 4  # a planar pose (IPPE) needs four points
    board, img, raw = _charuco_view("charuco:4x4:20mm:14mm", 0.65)
    assert raw == MIN_CHARUCO_CORNERS - 1  # the view shows three corners (the case is what it claims)
    assert board.detect(img) is None


def test_a_charuco_view_with_exactly_the_fewest_corners_is_found():
    board, img, raw = _charuco_view("charuco:3x3:20mm:14mm", 1.0)  # the smallest board: 4 inner corners
    assert raw == MIN_CHARUCO_CORNERS
    det = board.detect(img)
    assert det is not None and sorted(det.ids.tolist()) == [0, 1, 2, 3]
    assert det.image_points.shape == (4, 2) and det.object_points.shape == (4, 3)


# ---------------------------------------------------------------- Motion: rotations that are not
def _poses(n: int = 5) -> np.ndarray:
    return np.tile(np.eye(4), (n, 1, 1))


def test_a_motion_refuses_a_rotation_1e_3_off_orthonormal_naming_the_sample():
    poses = _poses()
    poses[3, 0, 1] = 1e-3  # R^T R - I reaches 1e-3
    poses[4, :3, :3] *= 1.0 + 1e-3
    with pytest.raises(DataError, match=r"motion sample 3: the rotation of pose 3 is not orthonormal "
                                        r"\(max \|R\^T R - I\| = 0\.001, at most 1e-06\); 2 of 5 poses are off"):
        Motion(poses)


def test_a_motion_accepts_a_rotation_within_the_tolerance():
    poses = _poses()
    poses[2, 0, 1] = 0.5 * ORTHONORMAL_TOL
    assert len(Motion(poses)) == 5


def test_a_motion_refuses_a_reflection_naming_the_sample():
    poses = _poses()
    poses[2, 2, 2] = -1.0  # orthonormal, determinant -1
    with pytest.raises(DataError, match=r"motion sample 2: pose 2 holds a reflection \(determinant -1\)"):
        Motion(poses)


# ---------------------------------------------------------------- interval ends against a closed form
# A two-link arm driven by its first joint j1 (0.1 m), the tip of the second 0.08 m out, held 0.05 m from
# P = (0.15, 0, 0): |elbow - P|^2 = 0.0325 - 0.03 cos j1 reaches (0.08 + 0.05)^2 at the fold, so the
# feasible interval is [-FOLD, FOLD].
FOLD = float(np.arccos(0.52))  # [rad]
TWO_LINK = """<robot name="two">
  <link name="base"/><link name="l1"/><link name="l2"/>{extra_link}
  <joint name="j1" type="revolute"><parent link="base"/><child link="l1"/><axis xyz="0 0 1"/>
    <limit lower="-3" upper="3"/></joint>
  <joint name="j2" type="revolute"><parent link="l1"/><child link="l2"/><origin xyz="0.1 0 0"/><axis xyz="0 0 1"/>
    <limit lower="-3" upper="3"/></joint>{extra_joint}
  <kneeopt fixed="base" moving="{tip}" femur="{tip}" tibia="base">
    <point name="T" link="{tip}" xyz="0.08 0 0"/><point name="P" link="base" xyz="0.15 0.0 0"/>
    <closure name="c" type="distance" point1="T" point2="P" length="0.05"/>
  </kneeopt></robot>"""
# a third joint spinning the tip about the line through T: nothing determines it, so the closures
# leave a surface, not a curve, and the ends are found by driver steps and bisection
SPIN = ("\n  <joint name=\"j3\" type=\"revolute\"><parent link=\"l2\"/><child link=\"l3\"/><axis xyz=\"1 0 0\"/>"
        "\n    <limit lower=\"-3\" upper=\"3\"/></joint>")


def two_link(spin: bool) -> tuple[ClosedLoopSolver, object]:
    text = TWO_LINK.format(extra_link='<link name="l3"/>' if spin else "", extra_joint=SPIN if spin else "",
                           tip="l3" if spin else "l2")
    solver = ClosedLoopSolver(parse_mechanism(text, "two.urdf"), "j1")
    start = solver.solve(0.0, np.array([0.0, 1.0, 0.0] if spin else [0.0, 1.0]))
    return solver, start


@pytest.mark.parametrize("spin", [False, True], ids=["curve", "surface"])
def test_interval_end_is_within_its_default_resolution_of_the_fold(spin):
    """interval_end's default resolution is 0.01 deg: the end lies inside the branch, at most that far from the fold."""
    solver, start = two_link(spin)
    for direction in (1.0, -1.0):
        end = solver.interval_end(start, direction)
        inside = FOLD - direction * end  # how far inside the branch the end lies [rad]
        assert -1e-9 <= inside <= 0.01 * DEG, f"end {np.degrees(end)} deg, fold {np.degrees(FOLD)} deg"


def test_the_arclength_path_finds_the_fold_far_more_precisely_than_its_resolution():
    solver, start = two_link(spin=False)
    assert solver.interval_end(start, 1.0) == pytest.approx(FOLD, abs=1e-9)
    assert solver.interval_end(start, -1.0) == pytest.approx(-FOLD, abs=1e-9)


def test_the_steps_path_finds_the_fold_to_the_resolution_asked():
    solver, start = two_link(spin=True)
    for resolution in (1e-6, 1e-3 * DEG):
        end = solver.interval_end(start, 1.0, resolution)
        assert FOLD - resolution <= end <= FOLD + 1e-12


@pytest.mark.parametrize("spin", [False, True], ids=["curve", "surface"])
def test_a_track_and_a_sweep_locate_the_interval_to_their_default_resolution(spin):
    """track (and sweep, through it) document a default resolution of 0.01 deg for the feasible interval."""
    solver, start = two_link(spin)
    path = solver.track(np.linspace(0.0, 1.2, 25), start.q)
    ((lo, hi),) = path.intervals
    assert -FOLD - 1e-9 <= lo <= -FOLD + 0.01 * DEG and FOLD - 0.01 * DEG <= hi <= FOLD + 1e-9
    (fold,) = path.folds
    assert fold.direction == 1 and fold.value == hi
    res = sweep(solver.mech, "j1", np.linspace(0.0, 1.2, 25), q_start=start.q, solver=solver)  # q = 0 is singular
    ((lo, hi),) = res.intervals
    assert FOLD - 0.01 * DEG <= hi <= FOLD + 1e-9


# ---------------------------------------------------------------- a step over two folds
# The angle at V between V->P and V->Q, P on a circle of radius R about the joint and V just outside it
# (D = 1.0001 R), Q off V at right angles to the line to the centre: its largest value, where V->P touches
# the circle, is 90 deg + asin(R / D); the smallest follows 2 acos(R / D) = 1.62 deg of the joint's turn
# later, so one continuation step can pass both folds.
R_ARM, D_VERTEX = 0.1, 0.10001
VIEW = f"""<robot name="view">
  <link name="base"/><link name="arm"/>
  <joint name="j" type="continuous"><parent link="base"/><child link="arm"/><axis xyz="0 0 1"/></joint>
  <kneeopt fixed="base" moving="arm" femur="arm" tibia="base">
    <point name="P" link="arm" xyz="{R_ARM} 0 0"/><point name="V" link="base" xyz="{D_VERTEX} 0 0"/>
    <point name="Q" link="base" xyz="{D_VERTEX} 0.1 0"/>
    <driver name="view" type="angle" vertex="V" point1="P" point2="Q"/>
  </kneeopt></robot>"""


def test_interval_end_where_one_step_can_pass_two_folds():
    """A continuation step that passes two folds (the driver turned back, its rate along the curve of the same sign
    at both ends) is shortened until it holds one: the end found is the first fold, from every start."""
    solver = ClosedLoopSolver(parse_mechanism(VIEW, "view.urdf"), "view")
    largest = np.pi / 2 + np.arcsin(R_ARM / D_VERTEX)
    theta = np.linspace(-np.pi, np.pi, 2_000_001)
    assert solver.driver_values(theta[:, None]).max() == pytest.approx(largest, abs=1e-9)  # the closed form
    ends = []
    for theta0 in np.linspace(2.0, 4.0, 9):
        q0 = np.array([theta0])
        start = solver.solve(float(solver.driver_values(q0[None, :])[0]), q0)
        ends.append(solver.interval_end(start, 1.0))
    assert np.all(np.abs(np.array(ends) - largest) <= 0.01 * DEG), np.degrees(np.array(ends) - largest)


# ---------------------------------------------------------------- survivors of the score's sample (seed 0)
def test_a_board_spec_beyond_its_dictionary_names_the_ids_it_needs():
    """A 5x7 ChArUco board holds 17 markers: from id 40 it needs 40..56, and 4X4_50 has 0..49."""
    with pytest.raises(DataError, match=r"needs marker ids 40\.\.56 but dictionary 4X4_50 has ids 0\.\.49"):
        Board.parse("charuco:5x7:10mm:7mm:4X4_50:40")


def test_a_charuco_board_and_a_chessboard_of_the_same_inner_size_can_be_told_apart():
    from kneeopt.measure.boards import check_distinct

    charuco, chess = Board.parse("charuco:10x7:10mm:7mm"), Board.parse("chess:9x6:10mm")
    assert charuco.inner_size == chess.inner_size == (9, 6)
    check_distinct(charuco, chess)  # no error: one is found by its markers, the other by its squares
    check_distinct(chess, charuco)
    with pytest.raises(DataError, match="cannot be told apart"):
        check_distinct(chess, Board.parse("chess:9x6:15mm"))
    small = Board.parse("chess:7x4:10mm")  # chessboards of different corner counts, either way round
    check_distinct(small, chess)
    check_distinct(chess, small)


@pytest.mark.parametrize("spin_deg", [0.0, 180.0])
def test_a_chessboard_whose_outer_squares_leave_the_image_is_ordered(spin_deg):
    """The canonical order reads the colour of the squares diagonally outside the first and the last
    corner, at pixels clipped to the image: with the board's lowest corners 0.4 square from the bottom
    edge one of those squares' centres lies outside it, and corners given in either order (as found, or
    turned by 180 degrees in the board's plane) still come out in the board's own order."""
    from kneeopt.measure.boards import _canonical_order

    board = Board.parse("chess:9x6:10mm")
    pose = look_at_pose([0.0, 0.0, 0.25], tilt_deg=(0.0, 0.0, spin_deg))
    img = SyntheticCamera(vga_camera(distortion=False), supersample=2).render([BoardView(board, pose)])
    det = board.detect(img)
    assert det is not None
    grid = det.image_points.reshape(board.rows, board.cols, 2)
    spacing = float(np.median(np.linalg.norm(np.diff(grid, axis=1), axis=2)))  # [px]
    shift = int(round(img.shape[0] - 1 - det.image_points[:, 1].max() - 0.4 * spacing))
    moved = np.full_like(img, 255)
    moved[shift:] = img[: img.shape[0] - shift]
    outside = det.image_points[:, 1].max() + shift + 0.5 * spacing  # the outer square's centre [px]
    assert outside > img.shape[0] + 1  # the case is what it claims
    det2 = board.detect(moved)
    assert det2 is not None
    expected = det.image_points + [0.0, shift]
    assert np.abs(det2.image_points - expected).max() < 0.05  # [px], the same order
    turned = det2.image_points.reshape(board.rows, board.cols, 2)[::-1, ::-1].reshape(-1, 2)
    assert np.abs(_canonical_order(moved, turned, board.cols, board.rows) - expected).max() < 0.05


@pytest.mark.parametrize("spin_deg", [0.0, 180.0])
def test_a_chessboard_on_a_dark_background_is_ordered_by_its_own_squares(spin_deg):
    """The colours that fix corner 0 are read inside the board's outer squares, not beside the board:
    with everything beyond the outer squares black, corners given either way round come out in the
    board's own order."""
    import cv2

    from kneeopt.measure.boards import _canonical_order

    board = Board.parse("chess:9x6:10mm")
    pose = look_at_pose([0.0, 0.0, 0.25], tilt_deg=(0.0, 0.0, spin_deg))
    img = SyntheticCamera(vga_camera(distortion=False), supersample=2).render([BoardView(board, pose)])
    det = board.detect(img)
    assert det is not None
    g = det.image_points.reshape(board.rows, board.cols, 2)
    outer = np.array([g[0, 0] + 1.5 * (g[0, 0] - g[1, 1]), g[0, -1] + 1.5 * (g[0, -1] - g[1, -2]),
                      g[-1, -1] + 1.5 * (g[-1, -1] - g[-2, -2]), g[-1, 0] + 1.5 * (g[-1, 0] - g[-2, 1])])
    mask = np.zeros_like(img)
    cv2.fillConvexPoly(mask, np.round(outer).astype(np.int32), 255)
    dark = np.where(mask > 0, img, 0).astype(np.uint8)
    for pts in (det.image_points, g[::-1, ::-1].reshape(-1, 2)):
        assert np.abs(_canonical_order(dark, pts.copy(), board.cols, board.rows) - det.image_points).max() == 0.0


def test_a_workspace_spec_built_in_python_has_the_files_defaults():
    from pathlib import Path

    from kneeopt.kinds.knee4dof.spec import WorkspaceSpec, read_workspace
    from kneeopt.kinds.registry import Table

    assert WorkspaceSpec("synthetic") == read_workspace(Table({"format": "synthetic"}, Path("p.toml"), "workspace"))


def test_a_mechanism_and_its_parameters_are_immutable():
    import dataclasses

    mech = parse_mechanism(TWO_LINK.format(extra_link="", extra_joint="", tip="l2"), "two.urdf")
    with pytest.raises(dataclasses.FrozenInstanceError):
        mech.name = "other"  # type: ignore[misc]
    with pytest.raises(dataclasses.FrozenInstanceError):
        next(iter(mech.parameters.values())).value = 1.0  # type: ignore[misc]
    view = parse_mechanism(VIEW, "view.urdf")
    with pytest.raises(dataclasses.FrozenInstanceError):
        view.drivers[0].vertex = "P"  # type: ignore[misc]


def test_simm_spline_through_the_knots_of_a_cubic_is_that_cubic(rng):
    """OpenSim's SimmSpline gives each end piece the third derivative of the cubic through the four knots
    at that end, so knots of a cubic give the cubic back (values and slopes, to round-off), and past the
    ends the lines of its end slopes. (Checked against OpenSim itself in tests/test_osim_*.py, in a child
    process.)"""
    from kneeopt.kinematics.closures import PiecewisePolynomial

    def cubic(x):
        return 0.3 - 1.2 * x + 0.7 * x**2 + 0.25 * x**3

    def slope(x):
        return -1.2 + 1.4 * x + 0.75 * x**2

    for n in (4, 5, 7):
        x = np.sort(rng.uniform(-1.0, 2.0, n))
        f = PiecewisePolynomial.simm_spline(x, cubic(x))
        t = np.linspace(x[0], x[-1], 201)
        assert np.abs(f(t) - cubic(t)).max() < 1e-11
        assert np.abs(f.derivative(t) - slope(t)).max() < 1e-10
        for end, side in ((x[0], -0.5), (x[-1], 0.5)):
            assert f(end + side) == pytest.approx(cubic(end) + side * slope(end), abs=1e-10)


def test_the_sweep_command_prints_the_largest_closure_residual_in_mm(tmp_path, capsys):
    """The summary line's residual is the largest of the CSV's closure_residual_mm column (as printed, 3 digits)."""
    import csv
    import re

    from helpers import SPHERICAL_URDF

    from kneeopt.cli import main

    out = tmp_path / "D"
    assert main(["sweep", str(SPHERICAL_URDF), "--driver", "delta", "--start", "56", "--stop", "64",
                 "--step", "4", "--out", str(out)]) == 0
    printed = float(re.search(r"largest closure residual ([0-9.e+-]+) mm", capsys.readouterr().out).group(1))
    lines = [ln for ln in (out / "sweep.csv").read_text().splitlines() if not ln.startswith("#")]
    largest = max(float(r["closure_residual_mm"]) for r in csv.DictReader(lines))
    assert printed == pytest.approx(largest, rel=5e-3, abs=1e-300)
    assert printed < 1e-9


@pytest.mark.parametrize("bad", [float("nan"), float("inf"), float("-inf")])
def test_a_toml_number_that_is_not_finite_is_refused_naming_the_key(bad):
    """TOML writes nan and inf as numbers; a problem file's number must be finite."""
    from pathlib import Path

    from kneeopt.errors import KneeoptError
    from kneeopt.kinds.registry import Table

    with pytest.raises(KneeoptError, match=r"tol.*must be a finite number"):
        Table({"tol": bad}, Path("p.toml"), "solver").number("tol")
