"""Closures, drivers and the NLP's expressions of them, against independent computations.

The CasADi expressions (kneeopt/nlp/expressions.py) are compared with the solver's terms
(Pinocchio and coal) at random configurations; the values with numpy by hand; driver
ranges, units and refusals with the file they come from."""

from __future__ import annotations

import casadi as ca
import numpy as np
import pytest
from helpers import SPHERICAL_URDF, random_configuration
from test_closures import MIXED

from kneeopt import geometry as sp
from kneeopt.errors import DriverRangeError, UnknownNameError
from kneeopt.geometry.symbolic import grood_suntay_from_pose as grood_suntay_expressions
from kneeopt.kinematics.closures import CoincidenceTerm, DistanceTerm, SpherePlaneTerm, closure_terms
from kneeopt.kinematics.drivers import (
    FlexionDriver,
    JointDriver,
    PointAngleDriver,
    available_drivers,
    make_driver,
)
from kneeopt.kinematics.state import BatchKinematics, Kinematics
from kneeopt.model import load_mechanism, parse_mechanism
from kneeopt.nlp.expressions import closure_expression, driver_expression, probe_length
from kneeopt.nlp.twin import CasadiTwin, Placement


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
        P = sp.pose_from(sp.matrix_from_grood_suntay(*v[:3]), v[3:])
        np.testing.assert_allclose(sp.grood_suntay_from_poses(P[None])[0], v, atol=1e-12)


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
        assert d.value(bk)[0] == pytest.approx(sp.grood_suntay_from_pose(T).alpha, abs=1e-12)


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


def test_joint_driver_expressions_units_and_values(rng):
    mech = parse_mechanism(LIMITS, "lim")
    twin = CasadiTwin(mech)
    qs = ca.SX.sym("q", twin.nq)
    frames = twin.placements(qs, twin.theta0())
    out = {n: driver_expression(mech, n, frames, qs, mech.pinocchio.joints) for n in ("r", "p", "free_r", "free_p")}
    assert {n: u for n, (_, u) in out.items()} == {"r": "rad", "p": "m", "free_r": "rad", "free_p": "m"}
    f = ca.Function("d", [qs], [e for e, _ in out.values()])
    q = rng.normal(size=twin.nq)
    np.testing.assert_array_equal([float(v) for v in f(q)], q)  # each joint's own coordinate, in file order


def test_sphere_plane_cache_follows_the_batch_not_its_id(rng):
    """A batch created where a freed one was may get its id() and its update count: the gap must
    still be its own (a cache keyed on id() returned the previous configuration's gap here)."""
    mech = mixed()
    term = next(t for t in closure_terms(mech) if t.name == "contact")
    kin = Kinematics(mech)
    n_local = np.array([0.1, 1, 0.2]) / np.linalg.norm([0.1, 1, 0.2])
    for _ in range(40):
        q = random_configuration(mech.model, rng, 1.0)
        bk = BatchKinematics(mech, term.frames, term.oriented)
        g = term.value(bk.update(q[None, :], jacobians=False))[0, 0]
        kin.update(q, jacobians=False)
        n = kin.placement("tibia")[:3, :3] @ n_local
        assert g == pytest.approx(n @ (kin.position("C1") - kin.position("P1")) - 0.025, abs=1e-12)
        del bk


def test_point_angle_driver_is_found_by_its_own_name():
    text = MIXED.replace('<driver name="ang"', '<driver name="zz" type="angle" vertex="T" point1="C1" point2="U"/>'
                         '<driver name="ang"')
    mech = parse_mechanism(text, "mixed")
    assert [d.name for d in mech.drivers] == ["zz", "ang"]
    d = make_driver(mech, "ang")
    assert (d.vertex, d.p1, d.p2) == ("F", "C1", "T")
    z = make_driver(mech, "zz")
    assert (z.vertex, z.p1, z.p2) == ("T", "C1", "U")
