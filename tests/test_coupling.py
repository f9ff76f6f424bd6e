"""The coupling closure: a joint coordinate equal to a function of another joint's coordinate.

Its numpy and CasADi forms and their derivatives are checked with every other kind in
``test_kind_contract.py``; here: the functions themselves (the natural cubic spline against
scipy), the file element (validation, export round trip), the solver and a sweep, and an NLP.
"""

from __future__ import annotations

import casadi as ca
import numpy as np
import pytest
from scipy.interpolate import CubicSpline

from kneeopt.errors import ModelError
from kneeopt.kinematics.closures import PiecewisePolynomial, coupling_function
from kneeopt.kinematics.solver import ClosedLoopSolver
from kneeopt.kinematics.sweep import sweep
from kneeopt.model import parse_mechanism
from kneeopt.model.urdf import mechanism_to_urdf
from kneeopt.nlp.problem import Problem, Sample, build_nlp, solve_nlp

X_KNOTS = (0.0, 0.3, 0.7, 1.2, 1.6, 2.1)
Y_KNOTS = (0.0, -0.002, -0.0035, -0.0041, -0.0038, -0.003)
POLY = (0.001, 0.004, -0.0015)

# flexion (knee, about -z of the femur: anatomical flexion +) carries two translations of the tibia
# that follow it: anterior-posterior (a natural cubic spline) and proximal-distal (a polynomial)
KNEE = f"""<robot name="coupled_knee">
  <link name="femur"/><link name="r"/><link name="s"/><link name="tibia"/>
  <joint name="knee" type="revolute"><parent link="femur"/><child link="r"/>
    <origin xyz="0 0 0" rpy="0 0 0"/><axis xyz="0 0 -1"/><limit lower="-0.2" upper="2.2"/></joint>
  <joint name="ap" type="prismatic"><parent link="r"/><child link="s"/>
    <origin xyz="0 0 0" rpy="0 0 0"/><axis xyz="1 0 0"/></joint>
  <joint name="pd" type="prismatic"><parent link="s"/><child link="tibia"/>
    <origin xyz="0 -0.02 0" rpy="0 0 0"/><axis xyz="0 1 0"/></joint>
  <kneeopt fixed="femur" moving="tibia" femur="femur" tibia="tibia">
    <closure name="ap_of_flexion" type="coupling" joint="ap" driver="knee" function="natural_cubic_spline"
             x="{' '.join(map(str, X_KNOTS))}" y="{' '.join(map(str, Y_KNOTS))}"/>
    <closure name="pd_of_flexion" type="coupling" joint="pd" driver="knee" function="polynomial"
             coefficients="{' '.join(map(str, POLY))}"/>
  </kneeopt></robot>"""


def _knee():
    return parse_mechanism(KNEE, "coupled_knee.urdf")


def _casadi(f, x):
    s = ca.SX.sym("x")
    e = f.casadi(s)
    F = ca.Function("f", [s], [e, ca.jacobian(e, s)])
    out = [F(v) for v in x]
    return np.array([float(a) for a, _ in out]), np.array([float(b) for _, b in out])


def test_natural_cubic_spline_equals_scipy(rng):
    ref = CubicSpline(X_KNOTS, Y_KNOTS, bc_type="natural")
    f = PiecewisePolynomial.natural_cubic_spline(X_KNOTS, Y_KNOTS)
    # inside, at the knots, and past both ends (the end pieces continue, as scipy extrapolates)
    x = np.concatenate([rng.uniform(-0.5, 2.6, 200), X_KNOTS])
    np.testing.assert_allclose(f(x), ref(x), rtol=0, atol=1e-15)
    np.testing.assert_allclose(f.derivative(x), ref(x, 1), rtol=0, atol=1e-13)
    v, d = _casadi(f, x)
    np.testing.assert_allclose(v, ref(x), rtol=0, atol=1e-15)
    np.testing.assert_allclose(d, ref(x, 1), rtol=0, atol=1e-13)


def test_two_knots_give_the_line():
    f = PiecewisePolynomial.natural_cubic_spline((0.0, 2.0), (1.0, 5.0))
    np.testing.assert_allclose(f(np.array([-1.0, 0.5, 3.0])), [-1.0, 2.0, 7.0], atol=1e-15)


@pytest.mark.parametrize("function,values,expected", [
    ("constant", (0.004,), lambda x: 0.004 + 0 * x),
    ("linear", (0.1, -2.0), lambda x: 0.1 - 2.0 * x),
    ("polynomial", POLY, lambda x: POLY[0] + POLY[1] * x + POLY[2] * x * x),
])
def test_polynomial_functions(function, values, expected, rng):
    f = coupling_function(function, values)
    x = rng.uniform(-3, 3, 50)
    np.testing.assert_allclose(f(x), expected(x), rtol=0, atol=1e-14)
    v, _ = _casadi(f, x)
    np.testing.assert_allclose(v, expected(x), rtol=0, atol=1e-14)


def test_export_round_trip():
    mech = _knee()
    again = parse_mechanism(mechanism_to_urdf(mech), "again.urdf")
    assert mech.same_as(again) == []
    c = again.closure("ap_of_flexion")
    assert (c.kind, c.joint, c.driver, c.function) == ("coupling", "ap", "knee", "natural_cubic_spline")
    assert c.values == X_KNOTS + Y_KNOTS
    for fn, attrs in (("linear", 'slope="2.5" intercept="-0.25"'), ("constant", 'value="0.003"')):
        text = KNEE.replace('function="polynomial"', f'function="{fn}" {attrs}').replace(
            f'coefficients="{" ".join(map(str, POLY))}"', "")
        m = parse_mechanism(text, "k.urdf")
        assert m.same_as(parse_mechanism(mechanism_to_urdf(m), "k2.urdf")) == []


@pytest.mark.parametrize("old,new,message", [
    ('joint="pd" driver="knee"', 'joint="nope" driver="knee"', "joint='nope' is not a joint; joints: knee, ap, pd"),
    ('joint="pd" driver="knee"', 'joint="knee" driver="knee"', "joint and driver are both 'knee'"),
    ('function="polynomial"', 'function="cubic"', "function 'cubic' is not supported; valid: constant, linear"),
    ('coefficients="', 'coeffs="', "missing attribute 'coefficients'"),
    ('x="0.0 0.3', 'x="0.3 0.0', "the knots x must be strictly increasing"),
    ('x="0.0 0.3', 'x="0.3', "x has 5 knots and y 6"),
    ('x="0.0 0.3', 'x="0.0 0.3 oops', "is not a list of numbers"),
])
def test_coupling_errors_name_the_element(old, new, message):
    with pytest.raises(ModelError) as e:
        parse_mechanism(KNEE.replace(old, new, 1), "bad.urdf")
    assert message in str(e.value)
    assert "bad.urdf" in str(e.value) and "<closure name=" in str(e.value)


def test_coupling_needs_one_coordinate_joints():
    text = KNEE.replace('name="pd" type="prismatic"', 'name="pd" type="spherical"').replace(
        '<axis xyz="0 1 0"/>', "")
    with pytest.raises(ModelError, match="joint='pd' is a spherical joint; a coupling needs a one-coordinate joint"):
        parse_mechanism(text, "bad.urdf")


@pytest.mark.parametrize("driver", ["knee", "flexion"])
def test_sweep_gives_the_translations_as_functions_of_flexion(driver):
    mech = _knee()
    values = np.linspace(-0.1, 2.1, 23)
    res = sweep(mech, driver, values)
    assert res.feasible.all()
    js = mech.pinocchio.joints
    knee, ap, pd = (res.q[:, js[n].idx_q] for n in ("knee", "ap", "pd"))
    np.testing.assert_allclose(knee, values, rtol=0, atol=1e-12)  # flexion is the knee angle here
    flexion = res.motion.grood_suntay()[:, 0]
    np.testing.assert_allclose(flexion, values, rtol=0, atol=1e-12)
    spline = CubicSpline(X_KNOTS, Y_KNOTS, bc_type="natural")
    np.testing.assert_allclose(ap, spline(flexion), rtol=0, atol=1e-13)
    np.testing.assert_allclose(pd, np.polyval(POLY[::-1], flexion), rtol=0, atol=1e-13)
    # and the tibia is where the coordinates put it
    T = res.motion.poses
    np.testing.assert_allclose(T[:, :3, 3], np.einsum("nij,nj->ni", T[:, :3, :3],
                               np.column_stack([ap, pd - 0.02, 0 * ap])), rtol=0, atol=1e-15)


def test_solver_counts_one_equation_per_coupling():
    solver = ClosedLoopSolver(_knee(), "flexion")
    assert solver.m == 2
    sol = solver.solve(0.9)
    assert abs(sol.q[solver.mech.pinocchio.joints["ap"].idx_q] - CubicSpline(X_KNOTS, Y_KNOTS, bc_type="natural")(0.9)) < 1e-13


def test_nlp_holds_the_couplings():
    mech = _knee()
    problem = Problem(mech, [Sample(mech.pinocchio.neutral(), driver_value=1.3)], [], [], driver="flexion")
    sol = solve_nlp(build_nlp(problem))
    q = sol.configurations[0]
    js = mech.pinocchio.joints
    assert abs(q[js["knee"].idx_q] - 1.3) < 1e-9
    assert abs(q[js["ap"].idx_q] - CubicSpline(X_KNOTS, Y_KNOTS, bc_type="natural")(1.3)) < 1e-10
    assert abs(q[js["pd"].idx_q] - np.polyval(POLY[::-1], 1.3)) < 1e-10


def test_export_keeps_every_digit_of_the_data():
    y = tuple(float(v) for v in np.array(Y_KNOTS) + 1e-3 / 3)  # 17 significant digits
    text = KNEE.replace(f'y="{" ".join(map(str, Y_KNOTS))}"', f'y="{" ".join(repr(v) for v in y)}"')
    mech = parse_mechanism(text, "k.urdf")
    assert mech.closure("ap_of_flexion").values[len(X_KNOTS):] == y
    assert mech.same_as(parse_mechanism(mechanism_to_urdf(mech), "k2.urdf")) == []
