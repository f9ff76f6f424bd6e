"""One assembly: every pose is on the reference configuration's branch, reached from it by continuation.

The crossed four-bar knee (tests/data/crossed_four_bar.urdf: femur fixed, the tibia on a chain through a
rigid ACL link, the PCL a distance closure; a double crank, so that both assemblies exist at every angle of
the ACL) is checked against its closed form, the intersection of two circles: the tibial ACL insertion on the
circle about the femoral one (radius |ACL|), the tibial PCL insertion on the circle about the femoral PCL
insertion (radius |PCL|) and on the circle about the tibial ACL insertion (radius of the tibia's link), of the
two points the one on the side of the line ACL_t -> PCL_f the reference configuration has (the crossed one: a
double crank never passes that line, so this is the solution continuous from extension). Sweeps start all
around the circle of the driver, single values and ranges in both directions. The non-Grashof variant
(crossed_four_bar_limited.urdf) has folds, with an interval that passes 180 deg; a hinge with a <limit> swept
by Grood-Suntay flexion ends at the limit; a planar (x, y, rz) tibia with two distance closures keeps the
reference assembly too.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from helpers import assert_says

from kneeopt.cli import main
from kneeopt.errors import InfeasiblePoseError
from kneeopt.kinematics.solver import ClosedLoopSolver
from kneeopt.kinematics.sweep import sweep
from kneeopt.model import load_mechanism

DATA = Path(__file__).resolve().parent / "data"
FOUR_BAR = DATA / "crossed_four_bar.urdf"
LIMITED = DATA / "crossed_four_bar_limited.urdf"
HINGE = DATA / "limited_hinge.urdf"
PLANAR = DATA / "planar_two_ligaments.urdf"
DEG = np.pi / 180
TOL_MM = 1e-8  # [mm] poses against the closed form

# insertions [mm] (the files' numbers)
ACL_F, PCL_F = np.array([-10.0, 15.0]), np.array([8.0, 8.0])
ACL_T = np.array([12.0, -12.0])
PCL_T = {FOUR_BAR: np.array([-14.0, -16.0]), LIMITED: np.array([-11.0, -15.5])}
STARTS = np.arange(-180.0, 181.0, 20.0)  # [deg] sweep starts all around the circle


def rot(a):
    c, s = np.cos(a), np.sin(a)
    return np.array([[c, -s], [s, c]])


def cross(a, b):
    return a[0] * b[1] - a[1] * b[0]


def angle(v):
    return np.arctan2(v[1], v[0])


def two_circles(c1, r1, c2, r2, side):
    """The point at ``r1`` from ``c1`` and ``r2`` from ``c2`` with cross(c2 - c1, p - c1) of sign ``side``."""
    d = c2 - c1
    D = np.linalg.norm(d)
    a = (r1 * r1 - r2 * r2 + D * D) / (2 * D)
    h = np.sqrt(r1 * r1 - a * a)
    base = c1 + a * d / D
    n = np.array([-d[1], d[0]]) / D
    return base + side * h * n  # cross(d, n) = D > 0


def four_bar_closed_form(phi, pcl_t, crossed=True):
    """Tibia pose (origin [mm], rotation [rad]) of the four-bar at ACL angle ``phi`` [rad]."""
    c = np.linalg.norm(pcl_t - ACL_T)  # the tibia's link
    b = np.linalg.norm(pcl_t - PCL_F)  # the PCL
    side = np.sign(cross(PCL_F - ACL_T, pcl_t - ACL_T))  # the reference's side of ACL_t -> PCL_f
    a_t = ACL_F + rot(phi) @ (ACL_T - ACL_F)
    p_t = two_circles(a_t, c, PCL_F, b, side if crossed else -side)
    theta = angle(p_t - a_t) - angle(pcl_t - ACL_T)
    return a_t - rot(theta) @ ACL_T, theta


def pose_errors(motion, closed_form):
    """Largest distance [mm] of the tibia's origin from the closed form's, and of its rotation [rad]."""
    e_p, e_r = 0.0, 0.0
    for v, T in zip(motion.driver, motion.poses):
        p, th = closed_form(v)
        e_p = max(e_p, float(np.linalg.norm(T[:2, 3] * 1e3 - p)))
        e_r = max(e_r, abs(float(np.angle(np.exp(1j * (np.arctan2(T[1, 0], T[0, 0]) - th))))))
    return e_p, e_r


@pytest.fixture(scope="module")
def four_bar():
    return load_mechanism(FOUR_BAR)


@pytest.fixture(scope="module")
def limited():
    return load_mechanism(LIMITED)


def test_the_closed_form_is_the_files_reference_pose():
    for path in (FOUR_BAR, LIMITED):
        p, th = four_bar_closed_form(0.0, PCL_T[path])
        assert np.abs(p).max() < 1e-12 and abs(th) < 1e-12
        s = ClosedLoopSolver(load_mechanism(path))  # the file's PCL length is the closed form's at extension
        assert s.closure_residual(s.q_reference)[0] < 1e-15


def test_newton_from_the_reference_can_land_on_the_other_assembly(four_bar):
    """Why no pose is sought by a Newton step from the reference: at -140 deg it converges to the uncrossed
    assembly (the defect once shipped); the solver's own answer is the crossed one."""
    s = ClosedLoopSolver(four_bar, "acl_femur")
    Q, _, ok, _ = s.newton(s.q_reference[None, :], -140 * DEG)
    assert ok[0]
    jumped = s._solutions(Q, np.zeros(1, dtype=int), s.evaluate(Q, -140 * DEG)[0])[0]
    assert s.assembly_of(jumped) == -1
    sol = s.solve(-140 * DEG)
    assert sol.method == "continuation" and sol.assembly == 1
    got = sweep(four_bar, "acl_femur", [-140 * DEG], find_intervals=False).motion
    assert pose_errors(got, lambda v: four_bar_closed_form(v, PCL_T[FOUR_BAR]))[0] < TOL_MM


@pytest.mark.parametrize("start", STARTS)
def test_four_bar_single_values_all_around_the_circle_are_the_crossed_assembly(four_bar, start):
    res = sweep(four_bar, "acl_femur", [start * DEG])
    assert res.feasible.all() and (res.assembly == 1).all() and res.start_assembly == 1
    assert res.start == ("newton" if start == 0 else "continuation")
    e_p, e_r = pose_errors(res.motion, lambda v: four_bar_closed_form(v, PCL_T[FOUR_BAR]))
    assert e_p < TOL_MM and e_r < 1e-10
    assert res.intervals == [[-np.pi, np.pi]] and res.path.branch.whole_circle and not res.folds
    sol = ClosedLoopSolver(four_bar, "acl_femur").solve(start * DEG)
    assert sol.assembly == 1 and sol.driver_value == pytest.approx(start * DEG, abs=1e-12)
    assert np.linalg.norm(sol.q - res.q[0]) < 1e-9


@pytest.mark.parametrize("start", STARTS)
def test_four_bar_ranges_from_every_start_in_both_directions(four_bar, start):
    """Ranges from each start to extension and on, each way: every row the crossed assembly, the last at
    extension the reference pose itself (it was (0, 60, 0) mm once, from a start at -179 deg)."""
    for stop in (0.0, -start if start else 180.0):
        step = 5.0
        n = int(round(abs(stop - start) / step))
        values = np.linspace(start, stop, n + 1) * DEG
        res = sweep(four_bar, "acl_femur", values)
        assert res.feasible.all() and (res.assembly == 1).all()
        e_p, e_r = pose_errors(res.motion, lambda v: four_bar_closed_form(v, PCL_T[FOUR_BAR]))
        assert e_p < TOL_MM and e_r < 1e-10, (start, stop)
    at_extension = sweep(four_bar, "acl_femur", np.linspace(start, 0.0, 10) * DEG).motion.poses[-1]
    assert np.abs(at_extension - np.eye(4)).max() < 1e-12


def test_minus_180_and_180_are_one_pose(four_bar):
    res = sweep(four_bar, "acl_femur", np.array([-180.0, -90.0, 0.0, 90.0, 180.0]) * DEG)
    assert res.feasible.all()
    assert np.abs(res.motion.poses[0] - res.motion.poses[-1]).max() < 1e-12
    s = ClosedLoopSolver(four_bar, "acl_femur")
    a, b = s.solve(-np.pi), s.solve(np.pi)
    assert a.q[0] == pytest.approx(-np.pi, abs=1e-12) and b.q[0] == pytest.approx(np.pi, abs=1e-12)
    assert np.abs(np.angle(np.exp(1j * (a.q - b.q)))).max() < 1e-10


def test_the_other_assembly_from_a_start_configuration(four_bar):
    """A start configuration on the uncrossed assembly: the sweep follows it and says so (-1)."""
    p, th = four_bar_closed_form(0.0, PCL_T[FOUR_BAR], crossed=False)
    q_start = np.array([0.0, th])  # the ACL at 0: the tibia's rotation is the acl_tibia angle
    values = np.arange(-180.0, 181.0, 30.0) * DEG
    res = sweep(four_bar, "acl_femur", values, q_start=q_start)
    assert res.feasible.all() and res.start_assembly == -1 and (res.assembly == -1).all()
    e_p, _ = pose_errors(res.motion, lambda v: four_bar_closed_form(v, PCL_T[FOUR_BAR], crossed=False))
    assert e_p < TOL_MM
    sol = ClosedLoopSolver(four_bar, "acl_femur").solve(-160 * DEG, q_start)
    assert sol.assembly == -1


def test_cli_minus_160_is_the_crossed_assembly(tmp_path, capsys):
    """The command of the defect: `kneeopt sweep ... --start -160 --stop -160`: the tibial insertions in the
    femur frame against the closed form (1e-8 mm), and sweep.json names the reference's assembly."""
    out = tmp_path / "x"
    assert main(["sweep", str(FOUR_BAR), "--driver", "acl_femur", "--start", "-160", "--stop", "-160", "--step", "1",
                 "--out", str(out), "--no-figure"]) == 0
    text = capsys.readouterr().out
    assert "on the reference configuration's assembly; every value reached from it by continuation" in text
    assert "(the whole circle: -180 and 180 deg are one pose)" in text
    rows = [ln.split(",") for ln in (out / "sweep.csv").read_text().splitlines() if not ln.startswith("#")]
    head, row = rows[0], rows[1]
    got = np.array([float(row[head.index(f"ACL_t_{ax}_mm")]) for ax in "xy"])
    p, th = four_bar_closed_form(-160 * DEG, PCL_T[FOUR_BAR])
    assert np.linalg.norm(got - (p + rot(th) @ ACL_T)) < TOL_MM
    summary = json.loads((out / "sweep.json").read_text())
    assert summary["assembly"] == "reference" and summary["rows_per_assembly"]["reference"] == 1
    assert summary["start"] == "continuation" and summary["start_value_deg"] == 0.0
    assert summary["whole_circle"] and summary["feasible_intervals_deg"] == [[-180.0, 180.0]]


def test_cli_start_pose_sweeps_the_other_assembly(tmp_path, capsys):
    _, th = four_bar_closed_form(0.0, PCL_T[FOUR_BAR], crossed=False)
    guess = np.degrees(np.angle(np.exp(1j * th))) + 3.0  # [deg] 3 deg off the uncrossed pose
    out = tmp_path / "o"
    assert main(["sweep", str(FOUR_BAR), "--driver", "acl_femur", "--start", "-90", "--stop", "90", "--step", "45",
                 "--out", str(out), "--no-figure", "--start-pose", f"acl_tibia={guess}"]) == 0
    assert "on the other assembly (not the reference configuration's)" in capsys.readouterr().out
    summary = json.loads((out / "sweep.json").read_text())
    assert summary["assembly"] == "other" and summary["rows_per_assembly"]["other"] == 5
    assert summary["start_configuration"] == {"acl_tibia": pytest.approx(guess, abs=1e-12)}


# ---------------------------------------------------------------- the non-Grashof variant: folds on a circle
def fold_closed_form(pcl_t):
    """The two folds [rad] of the limited four-bar: the ACL angles where |PCL_f - ACL_t| = |tibia link| + |PCL|
    (the tibia's link and the PCL in line), by bisection on each side of the extreme."""
    c = np.linalg.norm(pcl_t - ACL_T) + np.linalg.norm(pcl_t - PCL_F)

    def gap(phi):
        return np.linalg.norm(PCL_F - (ACL_F + rot(phi) @ (ACL_T - ACL_F))) - c

    far = angle(ACL_F - PCL_F) - angle(ACL_T - ACL_F)  # the ACL pointing away from PCL_f: gap largest
    assert gap(far) > 0 > gap(0.0)

    def root(a, b):  # gap(a) < 0 < gap(b)
        for _ in range(200):
            m = 0.5 * (a + b)
            a, b = (m, b) if gap(m) < 0 else (a, m)
        return 0.5 * (a + b)

    return root(far + np.pi, far), root(far - np.pi, far)  # below and above the infeasible arc


def test_limited_folds_are_the_closed_forms_and_the_interval_passes_180(limited):
    lo_cf, hi_cf = fold_closed_form(PCL_T[LIMITED])  # (-131.77, -169.08) deg
    s = ClosedLoopSolver(limited, "acl_femur")
    branch = s.branch_interval()
    assert branch.lo.kind == "fold" and branch.hi.kind == "fold" and branch.circle
    lo_cf = lo_cf - 2 * np.pi if lo_cf > 0 else lo_cf
    assert branch.lo.value == pytest.approx(np.angle(np.exp(1j * lo_cf)), abs=1e-6 * DEG)
    assert branch.hi.value == pytest.approx(np.angle(np.exp(1j * hi_cf)) + 2 * np.pi, abs=1e-6 * DEG)
    assert branch.hi.value > np.pi  # through 180 deg: one interval, not two


@pytest.mark.parametrize("start", STARTS)
def test_limited_interval_is_the_same_from_every_start(limited, start):
    """Single values and ranges from every start, both directions: one interval, the same numbers, the
    reference pose (0 deg) never past a fold, every row the crossed assembly (closed form), values in the
    arc where the linkage does not close past the fold below extension."""
    expected = ClosedLoopSolver(limited, "acl_femur").branch_interval().bounds
    lo, hi = expected
    for values in ([start], np.linspace(start, 0.0, 13), np.linspace(0.0, start, 13), np.linspace(start, -start, 9)):
        values = np.asarray(values, dtype=float) * DEG
        try:
            res = sweep(limited, "acl_femur", values)
        except InfeasiblePoseError as e:  # a single value in the arc that does not close
            assert len(values) == 1
            assert_says(str(e), "every value lies past the fold at -131.771 deg")
            continue
        assert res.intervals == [expected]
        inside = (values >= lo) | (values + 2 * np.pi <= hi)
        assert np.array_equal(res.feasible, inside)
        assert not any(np.isin(0.0, f.past) for f in res.folds)
        assert all(f.kind == "fold" and f.value == lo for f in res.folds)
        assert (res.assembly == 1).all()
        assert pose_errors(res.motion, lambda v: four_bar_closed_form(v, PCL_T[LIMITED]))[0] < TOL_MM


def test_limited_cli_prints_one_interval_and_no_contradiction(tmp_path, capsys):
    out = tmp_path / "l"
    assert main(["sweep", str(LIMITED), "--driver", "acl_femur", "--start", "-180", "--stop", "180", "--step", "5",
                 "--out", str(out), "--no-figure"]) == 0
    cap = capsys.readouterr()
    assert_says(cap.out, "interval(s) [-131.77, 190.92] deg (passing 180 deg")
    (line,) = cap.err.strip().splitlines()
    assert_says(line, "7 value(s) past the fold at -131.77 deg: -165, -160, -155, -150, -145, -140, -135")
    summary = json.loads((out / "sweep.json").read_text())
    assert summary["interval_passes_180"] and not summary["whole_circle"]
    assert [e["kind"] for e in summary["interval_ends"]] == ["fold", "fold"]
    # -180 and 180 (= 180 - 360) both inside [-131.77, 190.92]: both have the same row
    rows = [ln.split(",") for ln in (out / "sweep.csv").read_text().splitlines() if not ln.startswith("#")]
    first, last = rows[1], rows[-1]
    assert float(first[1]) == -180.0 and float(last[1]) == 180.0
    a, b = np.array([float(x) for x in first[2:]]), np.array([float(x) for x in last[2:]])
    assert abs((a[0] - b[0] + 180.0) % 360.0 - 180.0) < 1e-9 and np.allclose(a[1:], b[1:], atol=1e-9)


# ---------------------------------------------------------------- joints' limits whichever coordinate drives
def test_hinge_swept_by_flexion_ends_at_the_joints_limit(tmp_path, capsys):
    mech = load_mechanism(HINGE)
    res = sweep(mech, "flexion", np.arange(-30.0, 151.0, 10.0) * DEG)
    (lo, hi), = res.intervals
    assert lo == pytest.approx(-0.1, abs=1e-10) and hi == pytest.approx(2.0, abs=1e-10)
    assert [f.joint for f in res.folds] == ["knee", "knee"] and all(f.kind == "limit" for f in res.folds)
    below, above = sorted(res.folds, key=lambda f: f.direction)
    assert np.allclose(below.past / DEG, [-30.0, -20.0, -10.0]) and np.allclose(above.past / DEG, np.arange(120, 151, 10))
    assert np.all((res.q[:, 0] >= -0.1) & (res.q[:, 0] <= 2.0))
    s = ClosedLoopSolver(mech, "flexion")
    assert s.solve(100 * DEG).q[0] == pytest.approx(100 * DEG, abs=1e-12)
    with pytest.raises(InfeasiblePoseError) as e:
        s.solve(120 * DEG)
    assert_says(str(e.value), "reached the limit of joint knee at 114.592 deg before 120 deg")
    assert main(["sweep", str(HINGE), "--driver", "flexion", "--start", "0", "--stop", "130", "--step", "10",
                 "--out", str(tmp_path / "h"), "--no-figure"]) == 0
    cap = capsys.readouterr()
    assert_says(cap.out, "interval(s) [-5.73, 114.59] deg")
    (line,) = cap.err.strip().splitlines()
    assert_says(line, "2 value(s) past the limit of joint knee at 114.59 deg: 120, 130")
    (past,) = json.loads((tmp_path / "h" / "sweep.json").read_text())["past_fold"]
    assert past["kind"] == "limit" and past["joint"] == "knee"
    assert past["values_deg"] == pytest.approx([120.0, 130.0], abs=1e-12)


# ---------------------------------------------------------------- a planar tibia with two distance closures
def planar_closed_form(theta):
    """Tibia origin [mm] at rotation ``theta`` [rad]: on the circle of radius |ACL| about ACL_f - R ACL_t and
    of radius |PCL| about PCL_f - R PCL_t, on the reference's side of the line between the centres."""
    r_acl, r_pcl = np.linalg.norm(ACL_F - ACL_T), np.linalg.norm(PCL_F - PCL_T[FOUR_BAR])

    def centres(th):
        return ACL_F - rot(th) @ ACL_T, PCL_F - rot(th) @ PCL_T[FOUR_BAR]

    c1, c2 = centres(0.0)
    side = np.sign(cross(c2 - c1, -c1))  # the reference origin (0, 0)
    c1, c2 = centres(theta)
    return two_circles(c1, r_acl, c2, r_pcl, side), theta


@pytest.mark.parametrize("start", np.arange(-180.0, 181.0, 30.0))
def test_planar_tibia_keeps_the_reference_assembly(start):
    mech = load_mechanism(PLANAR)
    for values in ([start], np.linspace(start, 0.0, 7), np.linspace(start, -start, 7)):
        res = sweep(mech, "rz", np.asarray(values) * DEG)
        assert res.feasible.all() and (res.assembly == 1).all() and res.path.branch.whole_circle
        e_p, e_r = pose_errors(res.motion, planar_closed_form)
        assert e_p < TOL_MM and e_r < 1e-10
