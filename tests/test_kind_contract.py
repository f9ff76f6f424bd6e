"""One contract over every registered closure and driver kind (as crocoddyl tests every cost
against its numerical twin).

For each kind of :data:`kneeopt.kinematics.closures.CLOSURE_TERMS` and
:data:`kneeopt.kinematics.drivers.DRIVER_KINDS`, on the kind's own example mechanism and on
the shared test mechanisms that use it, at seeded random configurations and random parameter
values:

- the numpy value (Pinocchio frames) equals the CasADi value (twin placements) to 1e-12;
- the numpy Jacobian equals the CasADi Jacobian (chart at dx = 0) to 1e-12, and both equal
  central finite differences on the manifold (``pin.integrate``) to 1e-6 relative;
- the CasADi derivative in the parameters equals central finite differences in each
  parameter of the numpy form (the mechanism rebuilt with the parameter moved).

A kind registered without an example that uses it fails here; a new kind is tested without
editing this file.
"""

from __future__ import annotations

import casadi as ca
import numpy as np
import pytest
from helpers import SPHERICAL_URDF, fd_jacobian_on_manifold, random_configuration

from kneeopt.kinematics.closures import CLOSURE_TERMS, closure_term
from kneeopt.kinematics.drivers import DRIVER_KINDS, make_driver
from kneeopt.kinematics.state import BatchKinematics
from kneeopt.model import load_mechanism, parse_mechanism
from kneeopt.model.kinds import CLOSURE_SPECS, DRIVER_SPECS
from kneeopt.model.urdf import mechanism_to_urdf
from kneeopt.nlp.twin import CasadiTwin

N_CONFIGURATIONS = 4
TOL_FORMS = 1e-12
TOL_FD = 1e-6

MIXED = """<robot name="mixed">
  <link name="femur"/><link name="tibia"/><link name="pad"/><link name="arm"/>
  <joint name="free" type="floating"><parent link="femur"/><child link="tibia"/>
    <origin xyz="0.002 -0.05 0.001" rpy="0.1 -0.2 0.05"/></joint>
  <joint name="slide" type="prismatic"><parent link="tibia"/><child link="pad"/>
    <origin xyz="0 0.01 0" rpy="0 0.3 0"/><axis xyz="1 1 0"/></joint>
  <joint name="swing" type="revolute"><parent link="femur"/><child link="arm"/>
    <origin xyz="0.01 0 0" rpy="0 0 0.2"/><axis xyz="0 0.3 1"/></joint>
  <kneeopt fixed="femur" moving="tibia" femur="femur" tibia="tibia">
    <bone link="femur" anterior="y" proximal="-x" lateral="z"/>
    <point name="C1" link="femur" xyz="0.01 -0.02 0.03"/>
    <point name="P1" link="tibia" xyz="0.004 0.002 -0.001"/>
    <point name="F" link="femur" xyz="0.01 0 0.005"/>
    <point name="T" link="pad" xyz="0.01 -0.03 0.002"/>
    <point name="U" link="tibia" xyz="-0.02 -0.01 0.01"/>
    <closure name="contact" type="sphere_plane" sphere="C1" plane_point="P1" radius="0.025" normal="0.1 1 0.2"/>
    <closure name="link" type="distance" point1="F" point2="T" length="0.06"/>
    <closure name="pair" type="coincident" point1="U" point2="T"/>
    <closure name="poly" type="coupling" joint="slide" driver="swing" function="polynomial"
             coefficients="0.001 -0.002 0.003 0.0005"/>
    <closure name="lin" type="coupling" joint="swing" driver="slide" function="linear" slope="4" intercept="0.1"/>
    <driver name="ang" type="angle" vertex="F" point1="C1" point2="T"/>
  </kneeopt></robot>"""


def _shared_mechanisms():
    return [load_mechanism(SPHERICAL_URDF), parse_mechanism(MIXED, "mixed")]


def _randomised(mech, rng):
    """The mechanism with every parameter moved at random (2 mm, 0.05 rad)."""
    return mech.with_parameters({n: p.value + (2e-3 if p.unit == "m" else 0.05) * rng.uniform(-1, 1)
                                 for n, p in mech.parameters.items()})


def _configurations(mech, rng):
    return np.array([random_configuration(mech.model, rng) for _ in range(N_CONFIGURATIONS)])


def _casadi_forms(mech, build):
    """``f(q, theta) -> (value, d value / d dx at dx = 0, d value / d theta)`` of ``build(frames, theta, index, q)``."""
    twin = CasadiTwin(mech)
    q = ca.SX.sym("q", twin.nq)
    dx = ca.SX.sym("dx", twin.nv)
    th = ca.SX.sym("theta", len(twin.parameter_names))
    qc = twin.chart(q, dx)
    e = ca.vec(build(twin.placements(qc, th), th, twin.index, qc))
    e0 = ca.substitute(e, dx, ca.SX.zeros(twin.nv))
    Jdx = ca.substitute(ca.jacobian(e, dx), dx, ca.SX.zeros(twin.nv))
    f = ca.Function("forms", [q, th], [e0, Jdx, ca.jacobian(e0, th)])
    return f, twin


def _check(mech, make, build, rng, label):
    """The contract for one closure or driver: ``make(mech)`` its numpy object, ``build`` its CasADi form."""
    obj = make(mech)
    Q = _configurations(mech, rng)
    bk = BatchKinematics(mech, obj.frames, obj.oriented)
    value, jac = obj.value_and_jacobian(bk.update(Q, jacobians=True))
    value = np.asarray(value).reshape(len(Q), -1)
    assert value.shape[1] == getattr(obj, "size", 1), f"{label}: {value.shape[1]} rows"
    jac = np.asarray(jac).reshape(len(Q), value.shape[1], -1)
    f, twin = _casadi_forms(mech, build)
    theta = twin.theta0()
    bk1 = BatchKinematics(mech, obj.frames, obj.oriented)

    def numpy_value(q, m=mech, o=obj, b=bk1):
        return np.asarray(o.value(b.update(q[None, :], jacobians=False))).reshape(-1)

    for i, q in enumerate(Q):
        e, Jdx, Jth = (np.array(a) for a in f(q, theta))
        np.testing.assert_allclose(value[i], e.reshape(-1), rtol=0, atol=TOL_FORMS, err_msg=f"{label}: value")
        np.testing.assert_allclose(jac[i], Jdx, rtol=0, atol=TOL_FORMS * max(1.0, np.abs(Jdx).max()),
                                   err_msg=f"{label}: numpy and CasADi Jacobians")
        J_fd = fd_jacobian_on_manifold(numpy_value, mech.model, q)
        scale = max(1.0, np.abs(J_fd).max())
        np.testing.assert_allclose(jac[i], J_fd, rtol=0, atol=TOL_FD * scale, err_msg=f"{label}: Jacobian vs FD")
    # parameters: the CasADi derivative against FD of the numpy form in each parameter (first configuration)
    q = Q[0]
    Jth = np.array(f(q, theta)[2])
    h = 1e-6
    for k, name in enumerate(twin.parameter_names):
        v = mech.value(name)
        mp, mm = mech.with_parameters({name: v + h}), mech.with_parameters({name: v - h})
        op, om = make(mp), make(mm)
        vp = np.asarray(op.value(BatchKinematics(mp, op.frames, op.oriented).update(q[None, :], jacobians=False)))
        vm = np.asarray(om.value(BatchKinematics(mm, om.frames, om.oriented).update(q[None, :], jacobians=False)))
        d_fd = (vp - vm).reshape(-1) / (2 * h)
        np.testing.assert_allclose(Jth[:, k], d_fd, rtol=0, atol=TOL_FD * max(1.0, np.abs(d_fd).max()),
                                   err_msg=f"{label}: d/d {name}")


def test_every_closure_kind_has_a_spec_and_an_example():
    assert set(CLOSURE_TERMS) == set(CLOSURE_SPECS), "a closure kind is registered on one side only"
    for kind, cls in CLOSURE_TERMS.items():
        mech = parse_mechanism(cls.example, f"{kind} example")
        assert any(c.kind == kind for c in mech.closures), f"the example of '{kind}' has no closure of that kind"


@pytest.mark.parametrize("kind", sorted(CLOSURE_TERMS))
def test_closure_kind_file_round_trip(kind, rng):
    """The spec writes back what it read: the example, with random parameter values, through the exporter."""
    mech = _randomised(parse_mechanism(CLOSURE_TERMS[kind].example, f"{kind} example"), rng)
    again = parse_mechanism(mechanism_to_urdf(mech), "again")
    assert mech.same_as(again) == []
    for c in mech.closures:
        assert closure_term(c, mech).size == c.size


@pytest.mark.parametrize("kind", sorted(CLOSURE_TERMS))
def test_closure_kind_contract(kind, rng):
    mechs = [parse_mechanism(CLOSURE_TERMS[kind].example, f"{kind} example")] + _shared_mechanisms()
    checked = 0
    for mech0 in mechs:
        for c in mech0.closures:
            if c.kind != kind:
                continue
            mech = _randomised(mech0, rng)
            cl = mech.closure(c.name)
            _check(mech, lambda m, cl=cl: closure_term(cl, m),
                   lambda frames, th, index, q, cl=cl, m=mech: closure_term(cl, m).expression(frames, th, index, q),
                   rng, f"{mech.name}:{c.name} ({kind})")
            checked += 1
    assert checked >= 1


def test_every_driver_kind_has_an_example():
    assert DRIVER_KINDS, "no driver kinds registered"
    assert set(DRIVER_SPECS) <= {c.kind for c in DRIVER_KINDS}, "a <driver type> has no behaviour class"
    for cls in DRIVER_KINDS:
        text, name = cls.example
        mech = parse_mechanism(text, f"{cls.kind} example")
        assert type(make_driver(mech, name)) is cls


@pytest.mark.parametrize("kind", [c.kind for c in DRIVER_KINDS])
def test_driver_kind_contract(kind, rng):
    cls = next(c for c in DRIVER_KINDS if c.kind == kind)
    text, name = cls.example
    cases = [(parse_mechanism(text, f"{kind} example"), name)]
    for mech in _shared_mechanisms():
        cases += [(mech, n) for n in cls.names(mech)]
    for mech0, dname in cases:
        mech = _randomised(mech0, rng)
        d = make_driver(mech, dname)
        assert type(d) is cls
        _check(mech, lambda m, n=dname: make_driver(m, n),
               lambda frames, th, index, q, d=d: d.expression(frames, q), rng, f"{mech.name}:{dname} ({kind})")


def test_flexion_is_one_formula_everywhere(rng):
    """The flexion driver (numpy, CasADi), the Grood-Suntay alpha of the NLP terms and that of
    motions (:meth:`kneeopt.geometry.Anatomy.grood_suntay`) agree, with non-identity bone axes."""
    from kneeopt.geometry.symbolic import anatomical_grood_suntay
    from kneeopt.kinematics.drivers import FlexionDriver
    from kneeopt.kinematics.state import Kinematics

    text, name = FlexionDriver.example
    mech = _randomised(parse_mechanism(text, "flexion example"), rng)
    assert not mech.anatomy.is_identity("tibia")
    d = make_driver(mech, name)
    Q = _configurations(mech, rng)
    numpy_alpha = d.value(BatchKinematics(mech, d.frames, d.oriented).update(Q, jacobians=False))
    kin = Kinematics(mech)
    poses = np.array([kin.update(q, jacobians=False).relative_pose() for q in Q])
    motion_alpha = mech.anatomy.grood_suntay(poses, mech.fixed_link, mech.moving_link)[:, 0]
    twin = CasadiTwin(mech)
    q = ca.SX.sym("q", twin.nq)
    frames = twin.placements(q, twin.theta0())
    f = ca.Function("a", [q], [d.expression(frames, q), anatomical_grood_suntay(frames, mech.anatomy)["alpha"]])
    for i, qi in enumerate(Q):
        a_driver, a_terms = (float(v) for v in f(qi))
        assert abs(a_driver - numpy_alpha[i]) < 1e-12
        assert abs(a_terms - numpy_alpha[i]) < 1e-12
        assert abs(motion_alpha[i] - numpy_alpha[i]) < 1e-12
    assert np.ptp(numpy_alpha) > 0.1  # the configurations move the knee
