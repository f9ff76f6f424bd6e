"""The CasADi twin against Pinocchio: placements and frame Jacobians, and Jacobians against finite differences."""

from __future__ import annotations

import casadi as ca
import numpy as np
import pinocchio as pin
import pytest

from kneeopt.model import load_mechanism, parse_mechanism
from kneeopt.nlp.twin import CasadiTwin

ROOT = __import__("pathlib").Path(__file__).resolve().parents[1]

# every joint type, rpy origins, a pivot and fixed joints
CHAIN = """<?xml version="1.0"?>
<robot name="chain">
  <link name="base"/><link name="l1"/><link name="l2"/><link name="l3"/><link name="l4"/><link name="l5"/><link name="l6"/>
  <joint name="j1" type="revolute"><parent link="base"/><child link="l1"/>
    <origin xyz="0.01 0.02 0.03" rpy="0.1 -0.2 0.3"/><axis xyz="0 0 1"/><limit lower="-3" upper="3"/></joint>
  <joint name="j2" type="prismatic"><parent link="l1"/><child link="l2"/>
    <origin xyz="0.0 -0.04 0.01" rpy="0.3 0.1 -0.4"/><axis xyz="0.6 0 0.8"/><limit lower="-1" upper="1"/></joint>
  <joint name="j3" type="fixed"><parent link="l2"/><child link="l3"/><origin xyz="0.02 0.01 -0.01" rpy="-0.5 0.2 0.1"/></joint>
  <joint name="j4" type="spherical"><parent link="l3"/><child link="l4"/><pivot parent_point="P3" child_point="P4"/></joint>
  <joint name="j5" type="continuous"><parent link="l4"/><child link="l5"/><origin xyz="0.03 0 0" rpy="0 0.4 0"/><axis xyz="1 1 0"/></joint>
  <joint name="j6" type="floating"><parent link="l5"/><child link="l6"/><origin xyz="0.01 0.02 0.0" rpy="0.2 0.2 0.2"/></joint>
  <kneeopt fixed="base" moving="l6" femur="l6" tibia="base">
    <point name="P3" link="l3" xyz="0.01 -0.02 0.03"/>
    <point name="P4" link="l4" xyz="-0.01 0.005 0.002"/>
    <point name="P6" link="l6" xyz="0.02 0.03 -0.01"/>
  </kneeopt>
</robot>"""


def mechanisms():
    return [load_mechanism(ROOT / "urdf" / "ciszkiewicz2014_spherical.urdf"), parse_mechanism(CHAIN, "chain")]


def _pin_at(mech, q):
    model = mech.pinocchio.model
    data = model.createData()
    pin.computeJointJacobians(model, data, q)
    pin.updateFramePlacements(model, data)
    return model, data


@pytest.mark.parametrize("k", [0, 1])
def test_placements_and_jacobians_equal_pinocchio(k, rng):
    base = mechanisms()[k]
    twin = CasadiTwin(base)
    fP = {f: twin.placement_function(f) for f in twin.frame_names}
    fJ = {f: twin.frame_jacobian_function(f) for f in twin.frame_names}
    for _ in range(5):
        theta = twin.theta0() + rng.normal(scale=0.01, size=len(twin.parameter_names))
        mech = base.with_parameter_vector(twin.parameter_names, theta)
        q = pin.randomConfiguration(mech.pinocchio.model, -np.ones(mech.pinocchio.model.nq), np.ones(mech.pinocchio.model.nq))
        model, data = _pin_at(mech, q)
        for f in twin.frame_names:
            fid = mech.pinocchio.frame_ids[f]
            R, p = fP[f](q, theta)
            assert np.abs(np.array(R) - data.oMf[fid].rotation).max() < 1e-12
            assert np.abs(np.array(p).ravel() - data.oMf[fid].translation).max() < 1e-12
            J = np.array(fJ[f](q, theta))
            Jp = pin.getFrameJacobian(model, data, fid, pin.ReferenceFrame.LOCAL_WORLD_ALIGNED)
            assert np.abs(J - Jp).max() < 1e-12, f


@pytest.mark.parametrize("k", [0, 1])
def test_jacobians_match_finite_differences_on_the_manifold(k, rng):
    mech = mechanisms()[k]
    twin = CasadiTwin(mech)
    theta = twin.theta0()
    model = mech.pinocchio.model
    q = pin.randomConfiguration(model, -np.ones(model.nq), np.ones(model.nq))
    h = 1e-6
    for f in twin.frame_names:
        J = np.array(twin.frame_jacobian_function(f)(q, theta))
        P = twin.placement_function(f)
        R0, p0 = (np.array(a) for a in P(q, theta))
        for a in range(model.nv):
            e = np.zeros(model.nv)
            e[a] = h
            Rp, pp = (np.array(x) for x in P(pin.integrate(model, q, e), theta))
            Rm, pm = (np.array(x) for x in P(pin.integrate(model, q, -e), theta))
            assert np.allclose((pp - pm).ravel() / (2 * h), J[:3, a], atol=1e-7)
            dR = (Rp - Rm) / (2 * h) @ R0.T
            w = np.array([dR[2, 1] - dR[1, 2], dR[0, 2] - dR[2, 0], dR[1, 0] - dR[0, 1]]) / 2
            assert np.allclose(w, J[3:, a], atol=1e-7)


def test_parameter_derivatives_match_finite_differences(rng):
    mech = mechanisms()[1]
    twin = CasadiTwin(mech)
    q = pin.randomConfiguration(mech.pinocchio.model, -np.ones(mech.pinocchio.model.nq), np.ones(mech.pinocchio.model.nq))
    th = ca.SX.sym("th", len(twin.parameter_names))
    p = twin.placements(ca.DM(q), th)["P6"].p
    J = ca.Function("J", [th], [ca.jacobian(p, th)])
    theta = twin.theta0()
    Ja = np.array(J(theta))
    h = 1e-7
    for i in range(len(theta)):
        d = np.zeros_like(theta)
        d[i] = h
        plus = base_pos(mech, twin.parameter_names, theta + d, q)
        minus = base_pos(mech, twin.parameter_names, theta - d, q)
        assert np.allclose((plus - minus) / (2 * h), Ja[:, i], atol=1e-6)


def base_pos(mech, names, theta, q):
    m = mech.with_parameter_vector(names, theta)
    model = m.pinocchio.model
    data = model.createData()
    pin.framesForwardKinematics(model, data, q)
    return data.oMf[m.pinocchio.frame_ids["P6"]].translation.copy()


def test_chart_agrees_with_integrate_to_first_order(rng):
    mech = mechanisms()[1]
    twin = CasadiTwin(mech)
    model = mech.pinocchio.model
    q = pin.randomConfiguration(model, -np.ones(model.nq), np.ones(model.nq))
    chart = twin.configuration_function()
    for h in (1e-3, 1e-4):
        v = rng.normal(size=model.nv) * h
        qc = np.array(chart(q, v)).ravel()
        qi = pin.integrate(model, q, v)
        assert np.linalg.norm(pin.difference(model, qi, qc)) < 10 * h * h
