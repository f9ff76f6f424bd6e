"""One branch at a time: sweeps into and past a fold keep the rows of one branch and name the fold;
single poses that Newton cannot reach are sought by continuation; the sphere_plane normal's sense."""

import json

import numpy as np
import pinocchio as pin
import pytest
from helpers import ROOT, SPHERICAL_URDF, assert_says

from kneeopt.cli import main
from kneeopt.errors import InfeasiblePoseError, ModelError
from kneeopt.kinematics.closures import SpherePlaneTerm
from kneeopt.kinematics.solver import ClosedLoopSolver, Fold
from kneeopt.kinematics.state import Kinematics
from kneeopt.kinematics.sweep import sweep
from kneeopt.kinematics.vector_method import SphericalKneeGeometry, vector_method
from kneeopt.model import load_mechanism
from kneeopt.units import DEG

TIBIA_FIXED = ROOT / "urdf" / "feikes2003.urdf"  # the Feikes 2003 knee of the zoo
FEMUR_FIXED = ROOT / "tests" / "data" / "two_contact_femur_fixed.urdf"
FOUR_DOF = ROOT / "urdf" / "arredondo2019_free_tibia.urdf"
# the 4-DoF knee with three ligaments held at their full-extension lengths moves with one knee DoF
FOUR_DOF_HOLD = {"ACL_length": 0.0, "PCL_length": 0.0, "LCL_length": 0.0}


def refined(solver, res, step=0.5 * DEG):
    """The sweep's poses recomputed by a continuation with a finer step from its first row."""
    drv = res.motion.driver
    n = int(np.ceil(abs(drv[-1] - drv[0]) / step)) + 1
    fine = np.unique(np.concatenate([np.linspace(drv[0], drv[-1], n), drv]))
    if drv[-1] < drv[0]:
        fine = fine[::-1]
    path = solver.track(fine, res.q[0], find_intervals=False)
    assert path.feasible.all(), "the finer continuation lost the branch between two rows"
    return np.array([path.solutions[int(np.flatnonzero(fine == v)[0])].q for v in drv])


def assert_one_branch(solver, res):
    """Rows of one branch: each closed (as reported and recomputed), inside the one feasible interval,
    the same as a finer continuation's, of one orientation; values past a fold lie beyond it, with no row."""
    assert len(res.intervals) <= 1
    assert res.residual.max() < 1e-12  # [m]
    assert solver.closure_residual(res.q).max() < 1e-12
    drv = res.motion.driver
    assert np.allclose(drv, res.requested[res.feasible], atol=1e-12)
    lo, hi = res.intervals[0]
    assert np.all((drv >= lo - 1e-9) & (drv <= hi + 1e-9))
    for f in res.folds:
        assert isinstance(f, Fold)
        assert f.value == pytest.approx(lo if f.direction < 0 else hi, abs=1e-12)
        assert np.all((f.past - f.value) * f.direction > 0)
        assert not np.isin(drv, f.past).any()
    assert np.array_equal(~res.feasible & ~res.past_fold, np.isin(res.requested, res.unsolved_values))
    if len(res.q) > 1:
        # the moving body's pose (the ligament chains' idle spins are not determined, and may differ)
        kin = Kinematics(solver.mech)
        ref = np.array([kin.update(q, jacobians=False).relative_pose() for q in refined(solver, res)])
        gap = np.abs(ref - res.motion.poses).max()
        assert gap < 1e-9, f"a row's T_fixed_moving differs from the finer continuation's by {gap:.2e}"
    if solver.rows == int(solver.active.sum()):  # a curve: one sign of det[closures; driver] between folds
        _, J = solver.evaluate(res.q, drv)
        signs = np.sign(np.linalg.det(J[:, :, solver.active]))
        assert np.all(signs == signs[0])


# ---------------------------------------------------------------- sweeps into and past a fold
def test_tibia_fixed_sweep_into_hyperextension_stops_at_the_fold():
    mech = load_mechanism(TIBIA_FIXED)
    solver = ClosedLoopSolver(mech, "flexion")
    values = np.arange(0.0, -91.0, -5.0) * DEG
    res = sweep(mech, "flexion", values, solver=solver)
    assert_one_branch(solver, res)
    assert np.allclose(res.motion.driver / DEG, [0, -5, -10, -15])
    (fold,) = res.folds
    assert fold.direction == -1 and fold.value / DEG == pytest.approx(-15.12, abs=0.01)
    assert np.allclose(fold.past / DEG, np.arange(-20.0, -91.0, -5.0))
    # no other branch's poses (the femur-fixed symptom: gamma near 155 deg, translations over 40 mm)
    gs = res.motion.grood_suntay()
    assert np.abs(np.degrees(gs[:, 2])).max() < 60 and np.abs(gs[:, 3:]).max() < 0.010
    # the fold is real: inside it the branch has a pose, past it continuation reports the same fold
    last = res.q[-1]
    assert solver.solve(fold.value + 0.05 * DEG, last).residual < 1e-12
    with pytest.raises(InfeasiblePoseError) as e:
        solver.solve(fold.value - 0.05 * DEG, last)
    assert e.value.fold == pytest.approx(fold.value, abs=1e-6)


def test_tibia_fixed_sweep_to_deep_flexion_names_the_upper_fold():
    mech = load_mechanism(TIBIA_FIXED)
    solver = ClosedLoopSolver(mech, "flexion")
    res = sweep(mech, "flexion", np.arange(0.0, 176.0, 5.0) * DEG, solver=solver)
    assert_one_branch(solver, res)
    (fold,) = res.folds
    assert fold.direction == 1 and fold.value / DEG == pytest.approx(162.80, abs=0.01)
    assert np.allclose(fold.past / DEG, [165, 170, 175])
    assert res.motion.driver[-1] / DEG == pytest.approx(160)


@pytest.mark.parametrize("stop", [90.0, -90.0])
def test_femur_fixed_sweeps_keep_one_branch(stop):
    """Whatever the flexion convention of the femur-fixed file, each sweep keeps one branch."""
    mech = load_mechanism(FEMUR_FIXED)
    solver = ClosedLoopSolver(mech, "flexion")
    res = sweep(mech, "flexion", np.linspace(0.0, stop, 19) * DEG, solver=solver)
    assert_one_branch(solver, res)
    # rows run from the start without a gap, up to the fold if there is one
    assert res.feasible[: res.feasible.sum()].all()
    assert res.feasible.all() or len(res.folds) == 1


def test_femur_fixed_knee_folds_in_one_of_the_two_directions():
    mech = load_mechanism(FEMUR_FIXED)
    folds = [f for stop in (90.0, -90.0)
             for f in sweep(mech, "flexion", np.linspace(0.0, stop, 19) * DEG).folds]
    assert len(folds) == 1  # hyperextension: +11.11 deg today, -15.12 deg as the tibia-fixed file
    assert 5 < abs(folds[0].value / DEG) < 20


def test_spherical_knee_delta_folds_are_the_vector_methods():
    mech = load_mechanism(SPHERICAL_URDF)
    solver = ClosedLoopSolver(mech, "delta")
    res = sweep(mech, "delta", np.arange(40.0, 90.1, 2.0) * DEG, solver=solver)
    assert_one_branch(solver, res)
    lo, hi = res.folds
    assert lo.value / DEG == pytest.approx(48.5130, abs=1e-4) and hi.value / DEG == pytest.approx(81.0141, abs=1e-4)
    assert np.allclose(lo.past / DEG, np.arange(40.0, 48.1, 2.0))
    assert np.allclose(hi.past / DEG, np.arange(82.0, 90.1, 2.0))
    # 40 deg is past the fold: the branch is the reference pose's own, and the first value with a row was
    # reached from the reference pose by continuation, on the reference's assembly
    assert res.start == "continuation" and res.start_assembly == 1 and (res.assembly == 1).all()
    # the vector method (seed 000 Eq. 2.1) has a real solution just inside each fold and none just outside
    geom = SphericalKneeGeometry.from_mechanism(mech)
    eps = 1e-4 * DEG
    vm = vector_method(geom, [lo.value + eps, lo.value - eps, hi.value - eps, hi.value + eps], (-1, 1))
    assert vm.valid.tolist() == [True, False, True, False]


def test_spherical_knee_flexion_sweep_past_its_fold():
    mech = load_mechanism(SPHERICAL_URDF)
    solver = ClosedLoopSolver(mech, "flexion")
    res = sweep(mech, "flexion", np.arange(100.0, 176.0, 5.0) * DEG, solver=solver)
    assert_one_branch(solver, res)
    (fold,) = res.folds
    assert fold.direction == 1 and 145 < fold.value / DEG < 150
    assert res.motion.driver[-1] / DEG == pytest.approx(145)
    assert solver.solve(fold.value - 0.05 * DEG, res.q[-1]).residual < 1e-12
    with pytest.raises(InfeasiblePoseError, match="reached a fold at"):
        solver.solve(fold.value + 0.05 * DEG, res.q[-1])


def test_spherical_knee_flexion_interval_ends_at_the_range_not_at_the_angle_wrap():
    """Flexion is an atan2 angle: where the branch reaches -180 deg the driver wraps; that is the
    end of the driver's range, not a fold."""
    mech = load_mechanism(SPHERICAL_URDF)
    for values in (np.array([0.0]), np.array([-170.0, -179.0])):
        res = sweep(mech, "flexion", values * DEG)
        assert res.intervals[0][0] == pytest.approx(-np.pi)
        assert not res.folds


def test_four_dof_knee_with_three_ligaments_held_folds():
    """Full extension lies 0.11 deg from one fold, and the other is about 32.6 deg away on the other side
    (the femur-fixed file: which side is which depends on the flexion convention, so both are swept)."""
    mech = load_mechanism(FOUR_DOF)
    solver = ClosedLoopSolver(mech, "flexion", hold=FOUR_DOF_HOLD)
    folds = {}
    for sign in (1.0, -1.0):
        res = sweep(mech, "flexion", sign * np.arange(0.0, 61.0, 5.0) * DEG, hold=FOUR_DOF_HOLD, solver=solver)
        assert_one_branch(solver, res)
        (fold,) = res.folds
        assert fold.direction == sign
        folds[sign] = (fold, res)
    near, far = sorted(folds.values(), key=lambda fr: abs(fr[0].value))
    assert 0 < abs(near[0].value) / DEG < 0.5 and len(near[1].q) == 1  # only the start row
    assert 30 < abs(far[0].value) / DEG < 35
    fold, res = far
    assert np.allclose(np.abs(res.motion.driver) / DEG, np.arange(0.0, 31.0, 5.0))
    # the fold is found by driver steps and bisection to 0.01 deg
    assert solver.solve(fold.value - fold.direction * 0.01 * DEG, res.q[-1]).residual < 1e-12
    with pytest.raises(InfeasiblePoseError, match="reached a fold at"):
        solver.solve(fold.value + fold.direction * 0.02 * DEG, res.q[-1])


def test_four_dof_knee_folds_agree_between_its_two_files():
    """The RRPP file and the free-tibia file are the same knee: the same rows and the same fold."""
    values = np.arange(0.0, 61.0, 5.0) * DEG
    a = sweep(load_mechanism(FOUR_DOF), "flexion", values, hold=FOUR_DOF_HOLD)
    b = sweep(load_mechanism(ROOT / "urdf" / "arredondo2019_rrpp_4sps.urdf"), "flexion", values, hold=FOUR_DOF_HOLD)
    assert np.array_equal(a.feasible, b.feasible) and not a.feasible.all()
    assert np.abs(a.motion.poses - b.motion.poses).max() < 1e-9
    (fa,), (fb,) = a.folds, b.folds
    assert abs(fa.value - fb.value) < 0.01 * DEG and np.array_equal(fa.past, fb.past)


def test_four_dof_knee_flexion_alone_has_no_fold_and_ends_at_the_acl_length_limit():
    """With the ligaments' lengths free, the branch does not fold; the ACL's length joint meets its <limit>
    (+30.03 mm) near 111 deg, and the values beyond are past that limit (no row), not solved outside it.
    (Flexion alone leaves the tibia three degrees of freedom, which the minimum-norm steps keep where they
    are: the poses, and so where the ACL meets its limit, depend a few mm on the path taken.)"""
    mech = load_mechanism(FOUR_DOF)
    res = sweep(mech, "flexion", np.arange(0.0, 151.0, 10.0) * DEG)
    (end,) = res.folds
    assert end.kind == "limit" and end.joint == "ACL_length" and end.direction == 1
    assert 105 < end.value / DEG < 115
    assert np.allclose(end.past / DEG, np.arange(120.0, 151.0, 10.0))
    assert res.feasible.sum() == 12 and res.intervals[0][1] == end.value
    js = mech.pinocchio.joints["ACL_length"]
    upper = mech.joint("ACL_length").upper
    assert (res.q[:, js.idx_q] <= upper + 1e-12).all() and res.q[-1, js.idx_q] > 0.5 * upper


# ---------------------------------------------------------------- single poses far from the reference
@pytest.mark.parametrize("target", [120.0, 150.0, 160.0])
def test_tibia_fixed_single_pose_found_by_continuation(target):
    """Inside [-15.12, 162.80] deg; Newton from the reference does not get there, continuation does,
    and it lands where a sweep from the reference lands."""
    mech = load_mechanism(TIBIA_FIXED)
    solver = ClosedLoopSolver(mech, "flexion")
    sol = solver.solve(target * DEG)
    assert sol.method == "continuation"
    assert sol.residual < 1e-12 and sol.driver_value == pytest.approx(target * DEG, abs=1e-12)
    path = solver.track(np.arange(0.0, target + 0.1, 5.0) * DEG, find_intervals=False)
    assert np.linalg.norm(pin.difference(solver.model, path.solutions[-1].q, sol.q)) < 1e-8


def test_spherical_knee_flexion_95_found_by_continuation():
    mech = load_mechanism(SPHERICAL_URDF)
    solver = ClosedLoopSolver(mech, "flexion")
    sol = solver.solve(95 * DEG)
    assert sol.method == "continuation"
    path = solver.track(np.arange(0.0, 95.1, 5.0) * DEG, find_intervals=False)
    assert np.linalg.norm(pin.difference(solver.model, path.solutions[-1].q, sol.q)) < 1e-8


def test_near_pose_is_found_by_continuation_and_the_reference_value_by_newton():
    """No Newton step from the reference to a target (it may land on another assembly): a pose 30 deg away
    is reached by continuation, on the reference's assembly; the reference's own value is Newton's."""
    solver = ClosedLoopSolver(load_mechanism(TIBIA_FIXED), "flexion")
    sol = solver.solve(30 * DEG)
    assert sol.method == "continuation" and sol.assembly == 1
    assert solver.solve(0.0).method == "newton" and solver.solve(0.0).assembly == 1


def test_no_real_solution_names_the_fold_continuation_reached():
    solver = ClosedLoopSolver(load_mechanism(TIBIA_FIXED), "flexion")
    with pytest.raises(InfeasiblePoseError) as e:
        solver.solve(-95 * DEG)
    msg = str(e.value)
    assert msg.startswith("no real solution at flexion = -95 deg on the branch of the reference pose")
    assert_says(msg, "continuation from the reference pose (flexion = 0 deg) reached a fold at -15.1196 deg")
    assert msg.endswith("before -95 deg")
    assert e.value.fold / DEG == pytest.approx(-15.12, abs=0.01)


def test_no_pose_past_the_fold_is_sought_by_newton_from_the_reference():
    """Newton from the reference to -95 deg stops off the closures; solve does not take that step: it
    follows the branch, which ends at the fold, where the closures hold (the error's residual, [m])."""
    solver = ClosedLoopSolver(load_mechanism(TIBIA_FIXED), "flexion")
    _, _, ok, r = solver._assemble(solver.q_reference, -95 * DEG)
    assert not ok[0]
    closures, gap = np.abs(r[0, : solver.m]).max(), abs(r[0, -1])
    assert closures < 0.05 < gap  # [m] and [rad]: the driver's row is the larger number
    with pytest.raises(InfeasiblePoseError) as e:
        solver.solve(-95 * DEG)
    assert e.value.residual == 0.0 and "Newton" not in str(e.value)


@pytest.mark.parametrize("target", [95.0, -95.0])
def test_femur_fixed_single_poses_are_found_or_a_fold_is_named(target):
    """Convention-agnostic: a pose on the reference's branch (the same as a sweep's), or a fold between."""
    solver = ClosedLoopSolver(load_mechanism(FEMUR_FIXED), "flexion")
    try:
        sol = solver.solve(target * DEG)
    except InfeasiblePoseError as e:
        assert "reached a fold at" in str(e)
        assert 0 < (e.fold / DEG) / target < 1  # the fold lies between the reference (0 deg) and the target
        return
    assert sol.residual < 1e-12
    path = solver.track(np.linspace(0.0, target, 20) * DEG, find_intervals=False)
    assert path.feasible.all()
    assert np.linalg.norm(pin.difference(solver.model, path.solutions[-1].q, sol.q)) < 1e-8


# ---------------------------------------------------------------- the command line
def test_cli_names_the_fold_and_the_values_past_it(tmp_path, capsys):
    out = tmp_path / "T"
    code = main(["sweep", str(TIBIA_FIXED), "--driver", "flexion", "--start", "0", "--stop", "-90", "--step", "5",
                 "--out", str(out), "--no-figure"])
    assert code == 0  # rows of one branch, the fold named: a valid result
    err = capsys.readouterr().err
    assert_says(err, "15 value(s) past the fold at -15.12 deg: -20, -25, -30")
    summary = json.loads((out / "sweep.json").read_text())
    (fold,) = summary["folds_deg"]
    assert fold == pytest.approx(-15.12, abs=0.01)
    (lo, hi), = summary["feasible_intervals_deg"]
    assert lo == fold
    (past,) = summary["past_fold"]
    assert past["fold_deg"] == fold and past["side"] == "below"
    assert np.allclose(past["values_deg"], np.arange(-20.0, -91.0, -5.0))
    assert summary["unsolved_values_deg"] == []
    assert summary["samples_solved"] == 4


def test_cli_single_pose_by_continuation(tmp_path, capsys):
    out = tmp_path / "P"
    assert main(["sweep", str(TIBIA_FIXED), "--driver", "flexion", "--start", "150", "--stop", "150", "--step", "1",
                 "--out", str(out), "--no-figure"]) == 0
    captured = capsys.readouterr()
    assert ("branch of the reference configuration (flexion = 0 deg), on the reference configuration's assembly; "
            "every value reached from it by continuation along the driver") in captured.out
    assert captured.err == ""
    summary = json.loads((out / "sweep.json").read_text())
    assert summary["samples_solved"] == 1 and summary["start"] == "continuation"
    assert summary["assembly"] == "reference" and summary["rows_per_assembly"]["reference"] == 1


def test_cli_first_value_past_the_fold_is_said_once(tmp_path, capsys):
    """-20 deg lies past the fold at -15.12 deg: the fold line says why it has no row, and nothing else is
    said on stderr (the rows are the reference configuration's branch, reached by continuation)."""
    out = tmp_path / "F"
    assert main(["sweep", str(TIBIA_FIXED), "--driver", "flexion", "--start", "-20", "--stop", "10", "--step", "5",
                 "--out", str(out), "--no-figure"]) == 0
    err = capsys.readouterr().err.strip().splitlines()
    assert err == ["1 value(s) past the fold at -15.12 deg: -20"]
    summary = json.loads((out / "sweep.json").read_text())
    assert summary["samples_solved"] == 6 and summary["start"] == "continuation"
    (past,) = summary["past_fold"]
    assert past["values_deg"] == [-20.0] and past["side"] == "below"


def test_cli_no_real_solution_past_the_fold_is_an_error(tmp_path, capsys):
    code = main(["sweep", str(TIBIA_FIXED), "--driver", "flexion", "--start", "-95", "--stop", "-95", "--step", "1",
                 "--out", str(tmp_path / "N"), "--no-figure"])
    assert code == 1
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1
    assert_says(err[0], "past the fold at -15.1196 deg")


# ---------------------------------------------------------------- the sphere_plane normal's sense
def test_sphere_centres_are_on_the_normals_positive_side_at_the_first_pose():
    mech = load_mechanism(TIBIA_FIXED)
    solver = ClosedLoopSolver(mech, "flexion")
    q = solver.solve(20 * DEG).q
    bk = solver.bk.update(q[None, :], jacobians=False)
    for t in solver.terms:
        if isinstance(t, SpherePlaneTerm):
            assert t.centre_distance(bk)[0] == pytest.approx(mech.value(t.closure.radius), abs=1e-12)


def test_a_normal_pointing_into_its_body_is_an_error(tmp_path, capsys):
    text = TIBIA_FIXED.read_text()
    old = 'radius="0.0208" plane_point="P_med" normal="0 1 0"'
    assert old in text
    bad = tmp_path / "flipped.urdf"
    bad.write_text(text.replace(old, 'radius="0.0208" plane_point="P_med" normal="0 -1 0"'))
    with pytest.raises(ModelError, match=r"closure name='medial'.*-20\.8 mm from the plane"):
        ClosedLoopSolver(load_mechanism(bad), "flexion").solve(10 * DEG)
    code = main(["sweep", str(bad), "--driver", "flexion", "--start", "0", "--stop", "10", "--step", "5",
                 "--out", str(tmp_path / "F"), "--no-figure"])
    assert code == 1
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "medial" in err[0] and "flipped.urdf" in err[0]
    assert_says(err[0], "-20.8 mm")
