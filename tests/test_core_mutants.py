"""Core values checked against independent computations, away from zero residual.

Written against the bugs a mutation run over the core finds: flipped signs, mm for m,
swapped weights, a skipped check, the last multi-start kept instead of the best. Every
expected value here is computed a second way (numpy, Pinocchio, by hand), never taken
from the code under test.
"""

from __future__ import annotations

import casadi as ca
import numpy as np
import pinocchio as pin
import pytest
from helpers import SPHERICAL_URDF, random_configuration
from test_closures import MIXED

from kneeopt.errors import DriverRangeError, KneeoptError, UnknownNameError
from kneeopt.kinematics import spatial as sp
from kneeopt.kinematics.closures import CoincidenceTerm, DistanceTerm, SpherePlaneTerm, closure_terms
from kneeopt.kinematics.drivers import (
    FlexionDriver,
    JointDriver,
    PointAngleDriver,
    available_drivers,
    make_driver,
)
from kneeopt.kinematics.solver import ClosedLoopSolver
from kneeopt.kinematics.state import BatchKinematics, Kinematics
from kneeopt.model import load_mechanism, parse_mechanism
from kneeopt.motion import Motion
from kneeopt.nlp import (
    FreeParameter,
    GroodSuntayTerm,
    PoseTerm,
    ProbeLengthTerm,
    Problem,
    RegularisationTerm,
    Sample,
    build_nlp,
)
from kneeopt.nlp import problem as nlp_problem
from kneeopt.nlp.expressions import closure_expression, driver_expression, grood_suntay_expressions, probe_length
from kneeopt.nlp.problem import MultiStart, solve_nlp
from kneeopt.nlp.twin import CasadiTwin, Placement
from kneeopt.units import DEG, MM


def mixed():
    return parse_mechanism(MIXED.replace("</kneeopt>", '<probe name="pr" point1="C1" point2="T"/></kneeopt>'), "mixed")


# --------------------------------------------------------------------------- NLP expressions against the solver


def _numeric_frames(twin, q, theta):
    """Placements of every frame at numeric ``q`` and ``theta`` (evaluated through an SX function)."""
    qs = ca.SX.sym("q", twin.nq)
    ts = ca.SX.sym("t", len(theta))
    frames = twin.placements(qs, ts)
    return qs, ts, frames


def test_closure_expressions_equal_solver_terms(rng):
    """Each closure's NLP expression (CasADi) equals the solver's term (Pinocchio, coal) to 1e-12 m."""
    mech = mixed()
    twin = CasadiTwin(mech)
    theta = twin.theta0()
    qs, ts, frames = _numeric_frames(twin, None, theta)
    exprs = [closure_expression(mech, c, frames, ts, twin.index) for c in mech.closures]
    f = ca.Function("c", [qs, ts], exprs)
    terms = closure_terms(mech)
    assert [type(t) for t in terms] == [SpherePlaneTerm, DistanceTerm, CoincidenceTerm]
    signs = set()
    for _ in range(30):
        q = random_configuration(mech.model, rng, 1.0)
        out = f(q, theta)
        for t, e in zip(terms, out):
            bk = BatchKinematics(mech, t.frames, t.oriented).update(q[None, :], jacobians=False)
            v = np.asarray(t.value(bk))[0]
            np.testing.assert_allclose(np.array(e).reshape(-1), v, rtol=0, atol=1e-12, err_msg=t.name)
        signs.add(np.sign(float(out[0])))
    assert signs == {-1.0, 1.0}  # the sphere-plane gap was compared on both sides of the plane


def test_closure_values_by_hand(rng):
    """Coincidence is p1 - p2, distance |p1 - p2| - L, sphere-plane n . (c - p) - r: in metres."""
    mech = mixed()
    kin = Kinematics(mech)
    terms = {t.name: t for t in closure_terms(mech)}
    n_local = np.array([0.1, 1, 0.2]) / np.linalg.norm([0.1, 1, 0.2])
    for _ in range(5):
        q = random_configuration(mech.model, rng, 0.8)
        kin.update(q, jacobians=False)
        P = {n: kin.position(n) for n in ("C1", "P1", "F", "T", "U")}
        bk = BatchKinematics(mech, ["C1", "P1", "F", "T", "U"], ["tibia"]).update(q[None, :], jacobians=False)
        np.testing.assert_allclose(terms["pair"].value(bk)[0], P["U"] - P["T"], atol=1e-15)
        assert terms["link"].value(bk)[0, 0] == pytest.approx(np.linalg.norm(P["F"] - P["T"]) - 0.06, abs=1e-14)
        v, _ = terms["link"].value_and_jacobian(bk.update(q[None, :]))
        assert v[0, 0] == pytest.approx(np.linalg.norm(P["F"] - P["T"]) - 0.06, abs=1e-14)
        n = kin.placement("tibia")[:3, :3] @ n_local
        assert terms["contact"].value(bk)[0, 0] == pytest.approx(n @ (P["C1"] - P["P1"]) - 0.025, abs=1e-12)
    assert terms["pair"].size == 3 and terms["link"].size == 1 and terms["contact"].size == 1


def test_distance_term_follows_its_length_parameter(rng):
    mech = mixed()
    longer = mech.with_parameters({"link": 0.07})
    q = random_configuration(mech.model, rng)
    a = DistanceTerm(mech.closures[1], mech)
    b = DistanceTerm(longer.closures[1], longer)
    bk = BatchKinematics(mech, a.frames).update(q[None, :], jacobians=False)
    assert a.value(bk)[0, 0] - b.value(bk)[0, 0] == pytest.approx(0.01, abs=1e-15)


def test_driver_and_probe_expressions_equal_solver_drivers(rng):
    mech = mixed()
    twin = CasadiTwin(mech)
    theta = twin.theta0()
    qs, ts, frames = _numeric_frames(twin, None, theta)
    names = ["ang", "slide", "flexion"]
    exprs, units = [], []
    for n in names:
        e, u = driver_expression(mech, n, frames, qs, mech.pinocchio.joints)
        exprs.append(e)
        units.append(u)
    assert units == ["rad", "m", "rad"]
    exprs.append(probe_length(mech, "pr", frames))
    f = ca.Function("d", [qs, ts], exprs)
    kin = Kinematics(mech)
    with pytest.raises(UnknownNameError):
        driver_expression(mech, "nope", frames, qs, mech.pinocchio.joints)
    for _ in range(10):
        q = random_configuration(mech.model, rng, 1.0)
        out = [float(v) for v in f(q, theta)]
        for n, v in zip(names, out[:3]):
            d = make_driver(mech, n)
            bk = BatchKinematics(mech, d.frames, d.oriented).update(q[None, :], jacobians=False)
            assert v == pytest.approx(float(d.value(bk)[0]), abs=1e-12), n
        kin.update(q, jacobians=False)
        assert out[3] == pytest.approx(np.linalg.norm(kin.position("C1") - kin.position("T")), abs=1e-14)


def test_grood_suntay_expressions_equal_numpy(rng):
    x = ca.SX.sym("x", 6)
    R = ca.SX.zeros(3, 3)
    a, b, g = x[0], x[1], x[2]
    # the seed's Eq. 2.16 written symbolically, so that the decomposition is checked, not assumed
    M = [[ca.cos(a) * ca.cos(g) + ca.sin(a) * ca.sin(b) * ca.sin(g), -ca.sin(a) * ca.cos(g) + ca.cos(a) * ca.sin(b) * ca.sin(g), -ca.cos(b) * ca.sin(g)],
         [ca.sin(a) * ca.cos(b), ca.cos(a) * ca.cos(b), ca.sin(b)],
         [ca.cos(a) * ca.sin(g) - ca.sin(a) * ca.sin(b) * ca.cos(g), -ca.sin(a) * ca.sin(g) - ca.cos(a) * ca.sin(b) * ca.cos(g), ca.cos(b) * ca.cos(g)]]
    for i in range(3):
        for j in range(3):
            R[i, j] = M[i][j]
    T = Placement(R, x[3:])
    gs = grood_suntay_expressions(T)
    f = ca.Function("gs", [x], [gs[k] for k in ("alpha", "beta", "gamma", "px", "py", "pz")])
    for _ in range(20):
        v = np.concatenate([rng.uniform(-2.5, 2.5, 1), rng.uniform(-1.2, 1.2, 1), rng.uniform(-2.5, 2.5, 1),
                            rng.normal(scale=0.05, size=3)])
        out = np.array([float(o) for o in f(v)])
        np.testing.assert_allclose(out, v, atol=1e-12)
        P = sp.grood_suntay_pose(*v[:3], v[3:])
        np.testing.assert_allclose(sp.grood_suntay_array(P[None])[0], v, atol=1e-12)


# --------------------------------------------------------------------------- drivers


def test_point_angle_driver_by_hand(rng):
    mech = mixed()
    d = make_driver(mech, "ang")
    assert isinstance(d, PointAngleDriver) and d.range == (0.0, np.pi) and d.unit == "rad"
    kin = Kinematics(mech)
    for _ in range(10):
        q = random_configuration(mech.model, rng, 1.0)
        kin.update(q, jacobians=False)
        u = kin.position("C1") - kin.position("F")
        w = kin.position("T") - kin.position("F")
        expected = np.arccos(u @ w / np.linalg.norm(u) / np.linalg.norm(w))
        bk = BatchKinematics(mech, d.frames).update(q[None, :])
        assert d.value(bk)[0] == pytest.approx(expected, abs=1e-12)
        assert d.value_and_jacobian(bk)[0][0] == pytest.approx(expected, abs=1e-12)


def test_flexion_driver_is_grood_suntay_alpha(rng):
    mech = load_mechanism(SPHERICAL_URDF)
    d = make_driver(mech, "flexion")
    assert isinstance(d, FlexionDriver) and make_driver(mech, "alpha").name == "alpha"
    kin = Kinematics(mech)
    for _ in range(10):
        q = random_configuration(mech.model, rng, 1.0)
        T = kin.update(q, jacobians=False).relative_pose()
        bk = BatchKinematics(mech, (), d.oriented).update(q[None, :], jacobians=False)
        assert d.value(bk)[0] == pytest.approx(sp.grood_suntay(T).alpha, abs=1e-12)


LIMITS = """<robot name="lim">
  <link name="a"/><link name="b"/><link name="c"/><link name="d"/><link name="e"/>
  <joint name="r" type="revolute"><parent link="a"/><child link="b"/><axis xyz="0 0 1"/>
    <limit lower="-0.5" upper="1.25"/></joint>
  <joint name="p" type="prismatic"><parent link="b"/><child link="c"/><axis xyz="1 0 0"/>
    <limit lower="-0.002" upper="0.003"/></joint>
  <joint name="free_r" type="revolute"><parent link="c"/><child link="d"/><axis xyz="0 1 0"/></joint>
  <joint name="free_p" type="prismatic"><parent link="d"/><child link="e"/><axis xyz="0 1 0"/></joint>
  <kneeopt fixed="a" moving="e"/>
</robot>"""


def test_joint_driver_ranges_and_units():
    mech = parse_mechanism(LIMITS, "lim")
    r, p, fr, fp = (make_driver(mech, n) for n in ("r", "p", "free_r", "free_p"))
    assert all(isinstance(x, JointDriver) for x in (r, p, fr, fp))
    assert r.range == (-0.5, 1.25) and r.unit == "rad"
    assert p.range == (-0.002, 0.003) and p.unit == "m"
    assert fr.range == (-np.pi, np.pi) and fr.unit == "rad"
    assert fp.range == (-np.inf, np.inf) and fp.unit == "m"
    assert available_drivers(mech) == ["r", "p", "free_r", "free_p", "flexion", "alpha"]
    bk = BatchKinematics(mech, ()).update(np.array([[0.1, 0.002, -0.3, 0.004]]))
    assert r.value(bk)[0] == 0.1 and p.value(bk)[0] == 0.002 and fp.value(bk)[0] == 0.004
    J = np.asarray(p.jacobian(bk))
    assert J.shape == (1, 4) and J[0].tolist() == [0.0, 1.0, 0.0, 0.0]


def test_driver_check_bounds_and_message():
    mech = parse_mechanism(LIMITS, "lim")
    r, p = make_driver(mech, "r"), make_driver(mech, "p")
    for v in (-0.5, 1.25, 0.0, -0.5 - 1e-13, 1.25 + 1e-13):
        r.check(v)  # inside, or within the 1e-12 rounding allowance
    for v in (-0.5 - 1e-9, 1.25 + 1e-9, np.nan, np.inf):
        with pytest.raises(DriverRangeError):
            r.check(v)
    with pytest.raises(DriverRangeError, match=r"value 4 mm is outside its range \[-2, 3\] mm"):
        p.check(0.004)
    with pytest.raises(DriverRangeError, match=r"value 90 deg is outside its range \[-28.6479, 71.6197\] deg"):
        r.check(np.pi / 2)
    with pytest.raises(UnknownNameError, match="nope"):
        make_driver(mech, "nope")


# --------------------------------------------------------------------------- geometry


def test_se3_helpers_against_pinocchio(rng):
    for _ in range(10):
        M = pin.SE3.Random()
        T = M.homogeneous
        np.testing.assert_allclose(sp.inverse_pose(T), M.inverse().homogeneous, atol=1e-14)
        stack = np.array([T, T @ T])
        np.testing.assert_allclose(sp.inverse_pose(stack)[1], np.linalg.inv(T @ T), atol=1e-12)
        x = rng.normal(size=(4, 3))
        np.testing.assert_allclose(sp.transform_points(T, x), (M.rotation @ x.T).T + M.translation, atol=1e-14)
        w, v = rng.normal(size=3), rng.normal(size=3)
        np.testing.assert_allclose(sp.skew(w) @ v, np.cross(w, v), atol=1e-15)
        rpy = rng.uniform(-3, 3, 3) * np.array([1, 0.5, 1])
        np.testing.assert_allclose(sp.rpy_to_matrix(rpy), pin.rpy.rpyToMatrix(*rpy), atol=1e-14)
        np.testing.assert_allclose(sp.matrix_to_rpy(sp.rpy_to_matrix(rpy)), rpy, atol=1e-12)
        axis, angle = rng.normal(size=3), rng.uniform(-3, 3)
        np.testing.assert_allclose(sp.axis_angle_to_matrix(axis * 7.0, angle),
                                   pin.exp3(axis / np.linalg.norm(axis) * angle), atol=1e-14)
        qv = rng.normal(size=4)
        qv /= np.linalg.norm(qv)
        np.testing.assert_allclose(sp.quaternion_to_matrix(qv),
                                   pin.Quaternion(qv[0], qv[1], qv[2], qv[3]).matrix(), atol=1e-14)
    T = sp.make_pose(np.eye(3)[[1, 2, 0]], [1.0, 2.0, 3.0])
    assert T[3].tolist() == [0, 0, 0, 1] and T[:3, 3].tolist() == [1, 2, 3] and T[0, 1] == 1.0
    assert sp.make_pose().tolist() == np.eye(4).tolist()


def test_matrix_to_rpy_gimbal_lock():
    for pitch in (np.pi / 2, -np.pi / 2):
        R = sp.rpy_to_matrix([0.3, pitch, 0.2])
        rpy = sp.matrix_to_rpy(R)
        assert rpy[0] == 0.0 and rpy[1] == pytest.approx(pitch, abs=1e-12)
        np.testing.assert_allclose(sp.rpy_to_matrix(rpy), R, atol=1e-12)


def test_rotation_angle_against_log3(rng):
    angles = np.concatenate([[1e-9, 1e-5, 0.3, 2.0, np.pi - 1e-7], rng.uniform(0, np.pi, 10)])
    Rs = []
    for a in angles:
        axis = rng.normal(size=3)
        R = sp.axis_angle_to_matrix(axis, a)
        Rs.append(R)
        assert sp.rotation_angle(R) == pytest.approx(a, rel=1e-9, abs=1e-14)
    np.testing.assert_allclose(sp.rotation_angle(np.array(Rs)), angles, rtol=1e-9, atol=1e-14)
    assert isinstance(sp.rotation_angle(np.eye(3)), float) and sp.rotation_angle(np.eye(3)) == 0.0


def test_horn_recovers_a_transform_and_reports_rms(rng):
    R = pin.exp3(rng.normal(size=3))
    p = rng.normal(scale=0.05, size=3)
    b = rng.normal(scale=0.03, size=(8, 3))
    a = b @ R.T + p
    h = sp.horn_absolute_orientation(a, b)
    np.testing.assert_allclose(h.R, R, atol=1e-12)
    np.testing.assert_allclose(h.p, p, atol=1e-12)
    assert h.q[0] >= 0 and h.rms < 1e-12
    np.testing.assert_allclose(h.T, sp.make_pose(R, p), atol=1e-12)
    np.testing.assert_allclose(h.centroid_a, a.mean(0)) and np.testing.assert_allclose(h.centroid_b, b.mean(0))
    noisy = a + rng.normal(scale=1e-3, size=a.shape)
    h2 = sp.horn_absolute_orientation(noisy, b)
    rms = np.sqrt(np.mean(np.sum((b @ h2.R.T + h2.p - noisy) ** 2, axis=1)))
    assert h2.rms == pytest.approx(rms, rel=1e-12) and h2.rms > 1e-4
    # the least-squares optimum: any nearby rotation does worse
    for _ in range(5):
        Rp = h2.R @ pin.exp3(rng.normal(scale=1e-3, size=3))
        pp = noisy.mean(0) - Rp @ b.mean(0)
        assert np.sqrt(np.mean(np.sum((b @ Rp.T + pp - noisy) ** 2, axis=1))) > h2.rms
    with pytest.raises(ValueError):
        sp.horn_absolute_orientation(a[:2], b[:2])
    with pytest.raises(ValueError):
        sp.horn_absolute_orientation(a, b[:5])


def test_grood_suntay_round_trip_and_vectorised(rng):
    for _ in range(20):
        al, be, ga = rng.uniform(-3, 3), rng.uniform(-1.5, 1.5), rng.uniform(-3, 3)
        R = sp.grood_suntay_matrix(al, be, ga)
        np.testing.assert_allclose(R @ R.T, np.eye(3), atol=1e-14)
        assert np.linalg.det(R) == pytest.approx(1.0, abs=1e-14)
        np.testing.assert_allclose(sp.grood_suntay_angles(R), (al, be, ga), atol=1e-12)
        p = rng.normal(size=3)
        g = sp.grood_suntay(sp.grood_suntay_pose(al, be, ga, p))
        np.testing.assert_allclose([g.alpha, g.beta, g.gamma], [al, be, ga], atol=1e-12)
        np.testing.assert_allclose(g.p, p)
    # alpha is flexion about the fixed frame's z: Rz(alpha) with beta = gamma = 0 (seed 000 Eq. 2.16)
    assert sp.grood_suntay_matrix(0.4, 0, 0)[1].tolist() == pytest.approx([np.sin(0.4), np.cos(0.4), 0.0])


def test_axis_angles_and_distances_by_hand(rng):
    A = np.array([pin.SE3.Random().homogeneous for _ in range(5)])
    B = np.array([pin.SE3.Random().homogeneous for _ in range(5)])
    ang, dist = sp.axis_angles_and_distances(A, B)
    for i in range(5):
        for k in range(3):
            c = np.clip(A[i, :3, k] @ B[i, :3, k], -1, 1)
            assert ang[i, k] == pytest.approx(np.arccos(c), abs=1e-7)
        assert dist[i] == pytest.approx(np.linalg.norm(A[i, :3, 3] - B[i, :3, 3]), abs=1e-15)


# --------------------------------------------------------------------------- NLP terms at non-zero residual


@pytest.fixture(scope="module")
def knee():
    text = SPHERICAL_URDF.read_text()
    text = text.replace("</kneeopt>", '<probe name="x" point1="A2" point2="B1"/></kneeopt>')
    mech = parse_mechanism(text, "knee_with_probe")
    alphas = np.arange(0, 61, 15) * DEG
    path = ClosedLoopSolver(mech, "flexion").track(alphas, find_intervals=False)
    Q = np.array([s.q for s in path.solutions])
    kin = Kinematics(mech)
    poses = np.array([kin.update(q, False).relative_pose() for q in Q])
    lengths = np.array([kin.update(q, False).probe_length("x") for q in Q])
    return mech, alphas, Q, poses, lengths


def _built(knee, term, free=()):
    mech, alphas, Q, _, _ = knee
    fps = [FreeParameter(n, mech.value(n) - 5 * MM, mech.value(n) + 5 * MM) for n in free]
    return build_nlp(Problem(mech, [Sample(q, a) for q, a in zip(Q, alphas)], fps, [term], driver="flexion"))


def _perturbed_reference(poses, rng):
    """The model's poses with Grood-Suntay angles and translations moved by a few deg and mm."""
    gs = sp.grood_suntay_array(poses)
    gs2 = gs + np.column_stack([rng.normal(scale=2 * DEG, size=(len(gs), 3)), rng.normal(scale=1.5 * MM, size=(len(gs), 3))])
    return gs, gs2, np.array([sp.grood_suntay_pose(*g[:3], g[3:]) for g in gs2])


def test_grood_suntay_objective_by_hand(knee, rng):
    mech, alphas, Q, poses, _ = knee
    gs, gs2, ref_poses = _perturbed_reference(poses, rng)
    ref = Motion(ref_poses, alphas, "flexion", "rad", "tibia", "femur")
    weights = {"alpha": 0.5, "beta": 1.0, "gamma": 2.0, "px": 3.0, "py": 0.25, "pz": 4.0}
    scale = np.array([DEG, DEG, DEG, MM, MM, MM])
    n = len(alphas)
    for normalise in ("range", "none"):
        term = GroodSuntayTerm(ref, weights, normalise=normalise)
        b = _built(knee, term)
        expected = 0.0
        for j, k in enumerate(("alpha", "beta", "gamma", "px", "py", "pz")):
            xs, xr = gs[:, j] / scale[j], gs2[:, j] / scale[j]
            z = (xr.max() - xr.min()) if normalise == "range" else 1.0
            expected += weights[k] / (n * z * z) * np.sum((xs - xr) ** 2)
            assert term.ranges[k] == pytest.approx(z, rel=1e-12)
        assert expected > 1e-3
        assert b.objective(b.x0) == pytest.approx(expected, rel=1e-9)
        rms = b.rms_errors(b.x0)
        for j, k in enumerate(("alpha", "beta", "gamma", "px", "py", "pz")):
            e = gs[:, j] / scale[j] - gs2[:, j] / scale[j]
            assert rms[f"grood_suntay.{k}"]["value"] == pytest.approx(np.sqrt(np.mean(e * e)), rel=1e-9)
            assert rms[f"grood_suntay.{k}"]["max"] == pytest.approx(np.abs(e).max(), rel=1e-9)
            assert rms[f"grood_suntay.{k}"]["unit"] == ("deg" if j < 3 else "mm")


def test_grood_suntay_term_refuses_bad_input(knee):
    mech, alphas, Q, poses, _ = knee
    ref = Motion(poses, alphas, "flexion", "rad", "tibia", "femur")
    with pytest.raises(UnknownNameError):
        GroodSuntayTerm(ref, {"delta": 1})
    with pytest.raises(UnknownNameError):
        GroodSuntayTerm(ref, {"beta": 1}, normalise="max")
    with pytest.raises(UnknownNameError):
        GroodSuntayTerm(ref, {"beta": 1}, translation_offset="loose")
    const = np.repeat(poses[:1], len(poses), axis=0)
    with pytest.raises(KneeoptError, match="z_px is zero"):
        GroodSuntayTerm(Motion(const, alphas, "flexion", "rad", "tibia", "femur"), {"px": 1})
    GroodSuntayTerm(Motion(const, alphas, "flexion", "rad", "tibia", "femur"), {"px": 1}, normalise="none")
    t = GroodSuntayTerm(ref, {"beta": 1, "gamma": 0})
    assert t.weights == {"beta": 1.0}
    with pytest.raises(KneeoptError, match="poses for"):
        _built(knee, GroodSuntayTerm(Motion(poses[:3], alphas[:3], "flexion", "rad", "tibia", "femur"), {"beta": 1}))


def test_grood_suntay_free_offset_enters_in_mm(knee, rng):
    mech, alphas, Q, poses, _ = knee
    shift = np.array([2.0, -3.0, 1.0]) * MM
    ref_poses = poses.copy()
    ref_poses[:, :3, 3] -= shift  # the reference is given relative to another origin
    ref = Motion(ref_poses, alphas, "flexion", "rad", "tibia", "femur")
    term = GroodSuntayTerm(ref, {"px": 1, "py": 1, "pz": 1}, normalise="none", translation_offset="free",
                           offset_bound_mm=7.0)
    b = _built(knee, term)
    names = [v.name for v in b.variables]
    k = [names.index(f"grood_suntay.offset_{c}") for c in "xyz"]
    assert all(b.variables[i].lower == -7.0 and b.variables[i].upper == 7.0 and b.variables[i].unit == "mm" for i in k)
    assert b.objective(b.x0) == pytest.approx(np.sum((shift / MM) ** 2), rel=1e-9)
    x = b.x0.copy()
    x[k] = shift / MM
    assert b.objective(x) < 1e-18
    x[k[0]] += 0.5  # half a millimetre off in x
    assert b.objective(x) == pytest.approx(0.25, rel=1e-9)
    assert b.auxiliary(x)["grood_suntay.offset_x"] == pytest.approx(2.5)


def test_pose_term_objective_by_hand(knee, rng):
    mech, alphas, Q, poses, _ = knee
    targets = poses.copy()
    for i in range(len(targets)):
        targets[i, :3, :3] = targets[i, :3, :3] @ pin.exp3(rng.normal(scale=2 * DEG, size=3))
        targets[i, :3, 3] += rng.normal(scale=2 * MM, size=3)
    w_rot, w_pos = np.array([1.0, 2.0, 3.0]), np.array([0.5, 1.5, 4.0])
    term = PoseTerm(Motion(targets, alphas, "flexion", "rad", "tibia", "femur"), w_rot=w_rot, w_pos=w_pos)
    b = _built(knee, term)
    expected, er_all = 0.0, []
    for T, Tt in zip(poses, targets):
        A = Tt[:3, :3].T @ T[:3, :3]
        S = (A - A.T) / 2
        er = np.array([S[2, 1], S[0, 2], S[1, 0]]) / DEG
        ep = (T[:3, 3] - Tt[:3, 3]) / MM
        expected += np.sum((w_rot * er) ** 2) + np.sum((w_pos * ep) ** 2)
        er_all.append(er)
    assert expected > 1.0
    assert b.objective(b.x0) == pytest.approx(expected, rel=1e-9)
    er_all = np.concatenate(er_all)
    assert b.rms_errors(b.x0)["pose.rotation"]["value"] == pytest.approx(np.sqrt(np.mean(er_all ** 2)), rel=1e-9)
    with pytest.raises(KneeoptError, match="target poses"):
        _built(knee, PoseTerm(Motion(targets[:2], alphas[:2], "flexion", "rad", "tibia", "femur")))


def test_probe_and_regularisation_objectives_by_hand(knee):
    mech, alphas, Q, poses, lengths = knee
    target = lengths + np.array([1.0, -2.0, 0.5, 3.0, -1.0]) * MM
    b = _built(knee, ProbeLengthTerm("x", target, weight=2.5))
    assert b.objective(b.x0) == pytest.approx(2.5 ** 2 * np.sum(((lengths - target) / MM) ** 2), rel=1e-9)
    assert b.rms_errors(b.x0)["probe_x.length"]["value"] == pytest.approx(np.sqrt(np.mean(((lengths - target) / MM) ** 2)), rel=1e-9)
    with pytest.raises(KneeoptError, match="not finite"):
        ProbeLengthTerm("x", [0.01, np.nan])
    with pytest.raises(KneeoptError, match="lengths for"):
        _built(knee, ProbeLengthTerm("x", target[:2]))
    # regularisation: sqrt(w) per mm of deviation of each free parameter (d11 is an angle: per deg)
    free = ("a2_y", "b1f_x")
    b = _built(knee, RegularisationTerm(0.3), free=free)
    x = b.start_point({"a2_y": mech.value("a2_y") + 2 * MM, "b1f_x": mech.value("b1f_x") - 1 * MM})
    assert b.objective(x) == pytest.approx(0.3 * (2.0 ** 2 + 1.0 ** 2), rel=1e-9)
    b = _built(knee, RegularisationTerm(0.3, names=["b1f_x"]), free=free)
    assert b.objective(x) == pytest.approx(0.3 * 1.0, rel=1e-9)


# --------------------------------------------------------------------------- multi-start


class _Fake:
    """Stands in for IPOPT: start k returns the k-th (objective, status); records the start points."""

    def __init__(self, outcomes):
        self.outcomes, self.x0s = outcomes, []

    def __call__(self, built, x0):
        k = len(self.x0s)
        self.x0s.append(np.array(x0, dtype=float))
        f, status = self.outcomes[k]
        x = np.array(x0, dtype=float)
        return x, float(f), status, 10 + k, 0.01


def _adjust_like(knee):
    mech, alphas, Q, poses, lengths = knee
    free = [FreeParameter("a2_x", mech.value("a2_x") - 4 * MM, mech.value("a2_x") + 2 * MM),
            FreeParameter("a2_y", mech.value("a2_y") - 1 * MM, mech.value("a2_y") + 3 * MM)]
    return mech, free, lengths


@pytest.mark.parametrize("outcomes,best", [
    ([(5.0, "solved"), (1.0, "solved"), (3.0, "solved")], 1),
    ([(5.0, "solved"), (0.5, "maximum iterations exceeded"), (3.0, "solved"), (4.0, "solved")], 2),
    ([(2.0, "solved"), (7.0, "solved"), (9.0, "solved")], 0),
    ([(6.0, "infeasible"), (4.0, "infeasible"), (8.0, "infeasible")], 1),
])
def test_multistart_keeps_the_best_solved_start(knee, monkeypatch, outcomes, best):
    mech, free, lengths = _adjust_like(knee)
    prob = Problem(mech, [Sample(q, free=False) for q in knee[2]], free, [ProbeLengthTerm("x", lengths)],
                   closures=False, multistart=MultiStart(starts=len(outcomes) - 1, seed=3, spread=0.5))
    b = build_nlp(prob)
    fake = _Fake(outcomes)
    monkeypatch.setattr(nlp_problem, "_run", fake)
    sol = solve_nlp(b)
    assert len(fake.x0s) == len(outcomes) == len(sol.starts)
    assert sol.objective == outcomes[best][0] and sol.iterations == 10 + best
    np.testing.assert_array_equal(sol.x, fake.x0s[best])
    assert sol.status == ("solved" if outcomes[best][1] == "solved" else outcomes[best][1])
    assert sol.solve_time_s == pytest.approx(0.01 * len(outcomes))
    np.testing.assert_array_equal(fake.x0s[0], b.x0)
    # later starts: drawn inside spread x the box around the initial value, in the NLP's units
    pk = [k for k, v in enumerate(b.variables) if v.kind == "parameter"]
    for x0 in fake.x0s[1:]:
        for k in pk:
            v = b.variables[k]
            lo, hi = v.initial + 0.5 * (v.lower - v.initial), v.initial + 0.5 * (v.upper - v.initial)
            assert lo <= x0[k] <= hi
        assert not np.allclose(x0[pk], b.x0[pk])
    if len(outcomes) > 2:
        assert not np.allclose(fake.x0s[1][pk], fake.x0s[2][pk])


def test_multistart_draws_cover_the_box_and_are_seeded(knee, monkeypatch):
    mech, free, lengths = _adjust_like(knee)

    def draws(seed, spread=1.0):
        prob = Problem(mech, [Sample(q, free=False) for q in knee[2]], free, [ProbeLengthTerm("x", lengths)],
                       closures=False, multistart=MultiStart(starts=60, seed=seed, spread=spread))
        b = build_nlp(prob)
        fake = _Fake([(1.0, "solved")] * 61)
        monkeypatch.setattr(nlp_problem, "_run", fake)
        solve_nlp(b)
        pk = [k for k, v in enumerate(b.variables) if v.kind == "parameter"]
        return b, pk, np.array([x[pk] for x in fake.x0s[1:]])

    b, pk, X = draws(5)
    _, _, X2 = draws(5)
    _, _, X3 = draws(6)
    np.testing.assert_array_equal(X, X2)
    assert not np.allclose(X, X3)
    lo = np.array([b.variables[k].lower for k in pk])
    hi = np.array([b.variables[k].upper for k in pk])
    assert np.all(X >= lo) and np.all(X <= hi)
    # the whole box is used, not only one side of the initial value
    assert np.all(X.min(0) < lo + 0.2 * (hi - lo)) and np.all(X.max(0) > hi - 0.2 * (hi - lo))


def test_distinct_minima_count(knee, monkeypatch):
    mech, free, lengths = _adjust_like(knee)
    prob = Problem(mech, [Sample(q, free=False) for q in knee[2]], free, [ProbeLengthTerm("x", lengths)],
                   closures=False, multistart=MultiStart(starts=3, seed=0, tol_mm=1e-3, tol_objective=1e-6))
    b = build_nlp(prob)
    pk = [k for k, v in enumerate(b.variables) if v.kind == "parameter"]
    xs = [b.x0.copy() for _ in range(4)]
    xs[1][pk[0]] += 0.5e-3  # within tol_mm of start 0
    xs[2][pk[1]] += 2e-3   # beyond it
    xs[3][pk[0]] += 0.2e-3
    fs = [1.0, 1.0 + 1e-7, 1.0, 1.5]  # start 3: same point, another objective
    assert nlp_problem._count_distinct(xs, fs, pk, prob.multistart) == 3
    assert nlp_problem._count_distinct(xs[:2], fs[:2], pk, prob.multistart) == 1
    assert nlp_problem._count_distinct([], [], pk, prob.multistart) == 0
    # failed starts are not minima
    fake = _Fake([(1.0, "solved"), (1.0, "solved"), (0.2, "infeasible"), (1.0, "solved")])
    monkeypatch.setattr(nlp_problem, "_run", fake)
    sol = solve_nlp(b)
    assert sol.distinct_minima == 3 and sol.objective == 1.0


# --------------------------------------------------------------------------- the 4-DoF adjustment's box in mm


def test_adjustment_box_is_in_millimetres():
    from kneeopt.knee4dof.synthetic import synthetic_workspace
    from kneeopt.nlp.knee4dof import adjustment_problem, core_mechanism, insertion_parameters, solve_adjustment

    sw = synthetic_workspace()
    core = core_mechanism()
    prob = adjustment_problem(core, sw.q, {"ACL": sw.lengths["ACL"]}, bound_mm=1.5)
    fa, fb = insertion_parameters("ACL")
    assert sorted(fp.name for fp in prob.free_parameters) == sorted(fa + fb)
    for fp in prob.free_parameters:
        assert fp.upper - core.value(fp.name) == pytest.approx(1.5e-3, abs=1e-15)
        assert core.value(fp.name) - fp.lower == pytest.approx(1.5e-3, abs=1e-15)
    # the synthetic truth is a few mm from the start: a 1.5 mm box holds the solution on its edge
    ins, sol = solve_adjustment(core, sw.q, {"ACL": sw.lengths["ACL"]}, bound_mm=1.5)
    moves = np.array([sol.parameters[n] - core.value(n) for n in fa + fb])
    assert np.all(np.abs(moves) <= 1.5e-3 + 1e-9)
    assert np.abs(moves).max() == pytest.approx(1.5e-3, abs=1e-7)


# --------------------------------------------------------------------------- the loader's refusals


BASE = """<robot name="t">
  <link name="femur"/><link name="tibia"/>
  <joint name="knee" type="revolute"><parent link="femur"/><child link="tibia"/><axis xyz="0 0 2"/>{limit}</joint>
  <kneeopt fixed="femur" moving="tibia">
    <point name="A" link="femur" xyz="0.01 0 0"/><point name="B" link="tibia" xyz="0 0.02 0"/>
    <point name="C" link="tibia" xyz="0 0 0.03"/>
    {extra}
  </kneeopt></robot>"""


def doc(limit="", extra=""):
    return BASE.format(limit=limit, extra=extra)


@pytest.mark.parametrize("limit,extra,message", [
    ('<limit lower="0.5" upper="0.2"/>', "", "lower=0.5 is above upper=0.2"),
    ("", '<driver name="knee" vertex="A" point1="B" point2="C"/>', "name 'knee' is already used"),
    ("", '<probe name="p" point1="A" point2="B"/><driver name="p" vertex="A" point1="B" point2="C"/>',
     "name 'p' is already used"),
    ("", '<closure name="c" type="distance" point1="A" point2="B" length="0.02"/>'
         '<driver name="c" vertex="A" point1="B" point2="C"/>', "name 'c' is already used"),
    ("", '<closure name="c" type="distance" point1="A" point2="B" length="0.02"/>'
         '<probe name="c" point1="A" point2="B"/>', "name 'c' is already used"),
    ("", '<closure name="c" type="distance" point1="A" point2="B" length="0.02"/>'
         '<closure name="c" type="coincident" point1="A" point2="B"/>', "closure name 'c' is defined twice"),
    ("", '<closure name="c" type="distance" point1="A" point2="B" length="0"/>', "length=0.0 must be positive"),
    ("", '<closure name="c" type="distance" point1="A" point2="B" length="-0.01"/>', "must be positive"),
    ("", '<closure name="c" type="sphere_plane" sphere="A" plane_point="B" radius="0" normal="0 1 0"/>',
     "radius=0.0 must be positive"),
    ("", '<closure name="c" type="sphere_plane" sphere="A" plane_point="B" radius="0.01" normal="0 0 0"/>',
     "normal must not be zero"),
    ("", '<closure name="c" type="hinge" point1="A" point2="B"/>', "closure type 'hinge' is not supported"),
    ("", '<closure name="c" type="coincident" point1="A" point2="Z"/>', "point2='Z' is not a point"),
    ("", '<point name="A" link="tibia" xyz="0 0 0"/>', "point name 'A' is already used by a point"),
    ("", '<point name="tibia" link="tibia" xyz="0 0 0"/>', "point name 'tibia' is already used by a link"),
    ("", '<point name="D" link="fibula" xyz="0 0 0"/>', "link 'fibula' does not exist"),
    ("", '<driver name="d" type="distance" vertex="A" point1="B" point2="C"/>', "driver type 'distance'"),
    ("", "<ligament/>", "unknown element <ligament>"),
])
def test_loader_refuses(limit, extra, message):
    with pytest.raises(KneeoptError, match=message.replace("(", r"\(").replace("[", r"\[")):
        parse_mechanism(doc(limit, extra), "bad.urdf")


def test_loader_refuses_structure_errors():
    ok = doc()
    cases = {
        ok.replace('<joint name="knee" type="revolute">', '<joint name="knee" type="screw">'): "joint type 'screw'",
        ok.replace('<axis xyz="0 0 2"/>', '<axis xyz="0 0 0"/>'): "axis must not be zero",
        ok.replace('<child link="tibia"/>', '<child link="tibai"/>'): "child link 'tibai' does not exist",
        ok.replace('<link name="tibia"/>', '<link name="tibia"/><link name="tibia"/>'): "link 'tibia' is defined twice",
        ok.replace("</joint>", '</joint><joint name="knee" type="fixed"><parent link="femur"/><child link="tibia"/></joint>'):
            "joint 'knee' is defined twice",
        ok.replace('moving="tibia"', 'moving="femur"'): "fixed and moving links must differ",
        ok.replace('moving="tibia"', 'moving="patella"'): "moving link 'patella' does not exist",
        ok.replace("<robot", "<robt").replace("</robot>", "</robt>"): "expected <robot>",
        ok.replace("</kneeopt>", '</kneeopt><kneeopt/>'): "only one <kneeopt>",
    }
    for text, message in cases.items():
        with pytest.raises(KneeoptError, match=message):
            parse_mechanism(text, "bad.urdf")


def test_loader_keeps_limits_and_normalises_vectors():
    m = parse_mechanism(doc('<limit lower="-0.25" upper="1.5"/>',
                            '<closure name="s" type="sphere_plane" sphere="A" plane_point="B" radius="0.01" normal="0 3 4"/>'
                            '<closure name="l" type="distance" point1="A" point2="B" length="0.02"/>'
                            '<probe name="pb" point1="A" point2="C"/>'
                            '<driver name="d" vertex="A" point1="B" point2="C"/>'), "ok.urdf")
    j = m.joint("knee")
    assert (j.lower, j.upper) == (-0.25, 1.5) and j.axis == (0.0, 0.0, 1.0)
    assert make_driver(m, "knee").range == (-0.25, 1.5)
    s = m.closures[0]
    assert s.normal == pytest.approx((0.0, 0.6, 0.8)) and m.value(s.radius) == 0.01
    assert m.value(m.closures[1].length) == 0.02 and [c.kind for c in m.closures] == ["sphere_plane", "distance"]
    assert [p.name for p in m.probes] == ["pb"] and [d.name for d in m.drivers] == ["d"]
    assert m.point_xyz("B").tolist() == [0.0, 0.02, 0.0]
    one_sided = parse_mechanism(doc('<limit lower="-0.25"/>'), "ok.urdf").joint("knee")
    assert one_sided.lower == -0.25 and one_sided.upper is None
    equal = parse_mechanism(doc('<limit lower="0.3" upper="0.3"/>'), "ok.urdf").joint("knee")
    assert equal.lower == equal.upper == 0.3
    # the moving link defaults to the only other link
    no_kn = parse_mechanism(doc().split("<kneeopt")[0] + "</robot>", "ok.urdf")
    assert no_kn.fixed_link == "femur" and no_kn.moving_link == "tibia"


def test_loader_defaults_of_origin_and_axis():
    m = parse_mechanism(BASE.replace('<axis xyz="0 0 2"/>', '<origin rpy="0.1 0.2 0.3"/>').format(limit="", extra=""),
                        "ok.urdf")
    assert m.joint("knee").axis == (1.0, 0.0, 0.0)  # URDF's default axis
    assert [m.value(f"knee_origin_{k}") for k in ("x", "y", "z")] == [0.0, 0.0, 0.0]
    assert [m.value(f"knee_origin_{k}") for k in ("roll", "pitch", "yaw")] == [0.1, 0.2, 0.3]
    m = parse_mechanism(BASE.replace('<axis xyz="0 0 2"/>', '<origin xyz="0.01 0.02 0.03"/>').format(limit="", extra=""),
                        "ok.urdf")
    assert [m.value(f"knee_origin_{k}") for k in ("roll", "pitch", "yaw")] == [0.0, 0.0, 0.0]
    assert [m.value(f"knee_origin_{k}") for k in ("x", "y", "z")] == [0.01, 0.02, 0.03]


def test_loader_refuses_negative_radius_and_an_unnamed_moving_link():
    with pytest.raises(KneeoptError, match="radius=-0.01 must be positive"):
        parse_mechanism(doc(extra='<closure name="c" type="sphere_plane" sphere="A" plane_point="B" radius="-0.01" '
                                  'normal="0 1 0"/>'), "bad.urdf")
    three = doc().split("<kneeopt")[0].replace('<link name="tibia"/>', '<link name="tibia"/><link name="pad"/>')
    three = three.replace("</joint>", '</joint><joint name="s" type="fixed"><parent link="tibia"/><child link="pad"/></joint>')
    with pytest.raises(KneeoptError, match="say which link moves"):
        parse_mechanism(three + "</robot>", "bad.urdf")


def test_unknown_driver_lists_only_one_coordinate_joints():
    mech = mixed()  # a floating joint 'free' (7 coordinates) and a prismatic 'slide'
    twin = CasadiTwin(mech)
    qs = ca.SX.sym("q", twin.nq)
    frames = twin.placements(qs, twin.theta0())
    with pytest.raises(UnknownNameError) as e:
        driver_expression(mech, "nope", frames, qs, mech.pinocchio.joints)
    valid = str(e.value).split("valid: ")[1].split(", ")
    assert valid == ["ang", "slide", "flexion", "alpha"] == available_drivers(mech)
    with pytest.raises(UnknownNameError):
        make_driver(mech, "free")


def test_terms_defaults_and_empty_residuals(knee):
    mech, alphas, Q, poses, lengths = knee
    target = lengths + 1.0 * MM
    b = _built(knee, ProbeLengthTerm("x", target))
    assert b.objective(b.x0) == pytest.approx(len(lengths) * 1.0, rel=1e-9)  # default weight 1 per mm
    ref = Motion(poses, alphas, "flexion", "rad", "tibia", "femur")
    b = _built(knee, GroodSuntayTerm(ref, {"beta": 1.0, "px": 1.0}))  # fixed offset: no extra variable
    assert [v.kind for v in b.variables].count("auxiliary") == 0
    assert set(b.rms_errors(b.x0)) == {"grood_suntay.beta", "grood_suntay.px"}
    empty = _built(knee, GroodSuntayTerm(ref, {"beta": 0.0}))
    assert empty.objective(empty.x0) == 0.0 and empty.rms_errors(empty.x0) == {}

    class Ctx:
        free_names: list = []

    for out in (RegularisationTerm(1.0).build(Ctx()), GroodSuntayTerm(ref, {}).build(_FakeCtx(knee))):
        assert out.residual.shape == (0, 1)


class _FakeCtx:
    def __init__(self, knee):
        self.n_samples = len(knee[1])

    def pose(self, i):
        return grood_suntay_placement()


def grood_suntay_placement():
    return Placement(ca.SX.eye(3), ca.SX.zeros(3, 1))


def test_regularisation_of_an_angle_is_per_degree(knee):
    mech = knee[0]
    b = _built(knee, RegularisationTerm(2.0), free=("a2_y",))
    assert b.rms_errors(b.x0)["regularisation.deviation"]["unit"] == "mm"
    roll = mech.value("knee_origin_roll")
    for extra, unit in (((), "deg"), ((FreeParameter("a2_y", mech.value("a2_y") - MM, mech.value("a2_y") + MM),), "mm or deg")):
        fps = [FreeParameter("knee_origin_roll", roll - 5 * DEG, roll + 5 * DEG), *extra]
        b = build_nlp(Problem(mech, [Sample(q, a) for q, a in zip(knee[2], knee[1])], fps, [RegularisationTerm(2.0)],
                              driver="flexion"))
        x = b.start_point({"knee_origin_roll": roll + 1.5 * DEG})
        assert b.objective(x) == pytest.approx(2.0 * 1.5 ** 2, rel=1e-9)  # 1.5 deg, not 1.5 deg in mm
        assert b.rms_errors(x)["regularisation.deviation"]["unit"] == unit


def test_multistart_progress_counts_every_start(knee, monkeypatch):
    mech, free, lengths = _adjust_like(knee)
    prob = Problem(mech, [Sample(q, free=False) for q in knee[2]], free, [ProbeLengthTerm("x", lengths)],
                   closures=False, multistart=MultiStart(starts=2, seed=0))
    b = build_nlp(prob)
    monkeypatch.setattr(nlp_problem, "_run", _Fake([(1.0, "solved")] * 3))
    calls = []
    solve_nlp(b, progress=lambda done, total: calls.append((done, total)))
    assert calls == [(1, 3), (2, 3), (3, 3)]


@pytest.mark.parametrize("vertex,p1,p2", [("P1", "T", "C1"), ("T", "C1", "U"), ("C1", "U", "T")])
def test_point_angle_jacobian_with_every_point_moving(vertex, p1, p2, rng):
    """The vertex and both arms on different links, so that each of the three gradients counts."""
    from helpers import fd_jacobian_on_manifold

    text = MIXED.replace("</kneeopt>", f'<driver name="ang2" type="angle" vertex="{vertex}" point1="{p1}" point2="{p2}"/></kneeopt>')
    mech = parse_mechanism(text, "mixed")
    d = make_driver(mech, "ang2")
    bk = BatchKinematics(mech, d.frames)

    def f(q):
        return d.value(bk.update(q[None, :], jacobians=False))

    for _ in range(5):
        q = random_configuration(mech.model, rng, 0.5)
        J = np.asarray(d.jacobian(bk.update(q[None, :])))[0]
        Jfd = fd_jacobian_on_manifold(f, mech.model, q).reshape(-1)
        assert np.abs(Jfd).max() > 0.05
        np.testing.assert_allclose(J, Jfd, atol=1e-7 * np.abs(Jfd).max())
