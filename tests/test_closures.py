"""Closure residual and driver Jacobians against finite differences on the configuration manifold.

One contract test runs over every residual term and every driver kind.
"""

import numpy as np
import pinocchio as pin
import pytest
from helpers import SPHERICAL_URDF, fd_jacobian_on_manifold, random_configuration

from kneeopt.kinematics.closures import closure_terms
from kneeopt.kinematics.drivers import make_driver
from kneeopt.kinematics.state import BatchKinematics, Kinematics
from kneeopt.model import load_mechanism, parse_mechanism

MIXED = """<robot name="mixed">
  <link name="femur"/><link name="tibia"/><link name="pad"/>
  <joint name="free" type="floating"><parent link="femur"/><child link="tibia"/>
    <origin xyz="0.002 -0.05 0.001" rpy="0.1 -0.2 0.05"/></joint>
  <joint name="slide" type="prismatic"><parent link="tibia"/><child link="pad"/>
    <origin xyz="0 0.01 0" rpy="0 0.3 0"/><axis xyz="1 1 0"/></joint>
  <kneeopt fixed="femur" moving="tibia" femur="femur" tibia="tibia">
    <point name="C1" link="femur" xyz="0.01 -0.02 0.03"/>
    <point name="P1" link="tibia" xyz="0.004 0.002 -0.001"/>
    <point name="F" link="femur" xyz="0.01 0 0.005"/>
    <point name="T" link="pad" xyz="0.01 -0.03 0.002"/>
    <point name="U" link="tibia" xyz="-0.02 -0.01 0.01"/>
    <closure name="contact" type="sphere_plane" sphere="C1" plane_point="P1" radius="0.025" normal="0.1 1 0.2"/>
    <closure name="link" type="distance" point1="F" point2="T" length="0.06"/>
    <closure name="pair" type="coincident" point1="U" point2="T"/>
    <driver name="ang" type="angle" vertex="F" point1="C1" point2="T"/>
  </kneeopt></robot>"""


def mechanisms():
    return {"spherical": load_mechanism(SPHERICAL_URDF), "mixed": parse_mechanism(MIXED, "mixed")}


def _cases():
    out = []
    for mname, mech in mechanisms().items():
        for t in closure_terms(mech):
            out.append((mname, "term", t.name))
        for d in ("flexion",) + tuple(x.name for x in mech.drivers) + (("slide",) if mname == "mixed" else ()):
            out.append((mname, "driver", d))
    return out


@pytest.mark.parametrize("mname,kind,name", _cases())
def test_jacobian_matches_finite_differences(mname, kind, name, rng):
    mech = mechanisms()[mname]
    if kind == "term":
        obj = next(t for t in closure_terms(mech) if t.name == name)
    else:
        obj = make_driver(mech, name)
    bk = BatchKinematics(mech, obj.frames, obj.oriented)

    def f(q):
        return np.asarray(obj.value(bk.update(q[None, :], jacobians=False)))[0]

    for _ in range(5):
        q = random_configuration(mech.model, rng, 0.5)
        J = np.asarray(obj.jacobian(bk.update(q[None, :])))[0].reshape(-1, mech.model.nv)
        v_both, J_both = obj.value_and_jacobian(bk)
        assert np.allclose(np.asarray(v_both).reshape(-1), np.asarray(obj.value(bk)).reshape(-1), atol=1e-15)
        assert np.allclose(np.asarray(J_both)[0].reshape(J.shape), J, atol=1e-15)
        Jfd = fd_jacobian_on_manifold(f, mech.model, q).reshape(J.shape)
        assert np.allclose(J, Jfd, atol=1e-7 * max(1.0, np.abs(Jfd).max())), (name, J, Jfd)


def test_batch_equals_single_pose_kinematics(rng):
    mech = mechanisms()["mixed"]
    names = ["C1", "P1", "T", "tibia", "pad"]
    bk = BatchKinematics(mech, names, ["tibia", "pad"])
    kin = Kinematics(mech)
    Q = np.array([random_configuration(mech.model, rng) for _ in range(4)])
    bk.update(Q)
    for i, q in enumerate(Q):
        kin.update(q)
        for n in names:
            assert np.allclose(bk.position(n)[i], kin.position(n), atol=1e-15)
            assert np.allclose(bk.linear_jacobian(n)[i], kin.point_jacobian(n), atol=1e-15)
        assert np.allclose(bk.rotation("tibia")[i], kin.placement("tibia")[:3, :3])


def test_sphere_plane_gap_is_signed_distance(rng):
    """coal's signed distance equals n . (c - p) - r for a sphere and a plane, on both sides."""
    mech = mechanisms()["mixed"]
    term = next(t for t in closure_terms(mech) if t.name == "contact")
    bk = BatchKinematics(mech, term.frames, term.oriented)
    kin = Kinematics(mech)
    signs = set()
    for _ in range(20):
        q = random_configuration(mech.model, rng, 1.0)
        g = term.value(bk.update(q[None, :], jacobians=False))[0, 0]
        kin.update(q, jacobians=False)
        n = kin.placement("tibia")[:3, :3] @ np.array([0.1, 1, 0.2]) / np.linalg.norm([0.1, 1, 0.2])
        expected = n @ (kin.position("C1") - kin.position("P1")) - 0.025
        assert g == pytest.approx(expected, abs=1e-12)
        signs.add(np.sign(g))
    assert signs == {-1.0, 1.0}


def test_material_point_jacobian(rng):
    mech = mechanisms()["mixed"]
    bk = BatchKinematics(mech, [], ["tibia"])
    x_local = np.array([0.01, -0.02, 0.005])

    def world_point(q):
        bk.update(q[None, :], jacobians=False)
        return bk.rotation("tibia")[0] @ x_local + bk.position("tibia")[0]

    q = random_configuration(mech.model, rng)
    x = world_point(q)
    bk.update(q[None, :])
    J = bk.material_point_jacobian("tibia", x[None, :])[0]
    assert np.allclose(J, fd_jacobian_on_manifold(world_point, mech.model, q), atol=1e-8)
    assert pin.neutral(mech.model).shape == (mech.model.nq,)
