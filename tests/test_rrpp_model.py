"""The RRPP+4-SPS knee of seed 001: forward kinematics, DH chain, ligaments at full extension, mobility."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

from kneeopt.kinds.knee4dof.dh import dh_chain, rrpp_dh_rows, rrpp_inverse, rrpp_pose, rrpp_poses
from kneeopt.kinds.knee4dof.model import (
    LIGAMENTS,
    RADIUS,
    RRPP_JOINTS,
    assemble,
    insertions_of,
    knee4dof_urdf,
    rrpp_indices,
    table_6_5,
    table_6_6,
)
from kneeopt.kinematics.mobility import mobility
from kneeopt.kinematics.solver import ClosedLoopSolver
from kneeopt.kinematics.state import Kinematics
from kneeopt.model import load_mechanism, parse_mechanism
from kneeopt.units import MM

ROOT = Path(__file__).resolve().parents[1]

RRPP = ROOT / "urdf" / "arredondo2019_rrpp_4sps.urdf"
FREE = ROOT / "urdf" / "arredondo2019_free_tibia.urdf"


@pytest.fixture(scope="module")
def mech():
    return load_mechanism(RRPP)


@pytest.fixture(scope="module")
def free():
    return load_mechanism(FREE)


def random_rrpp(rng, n):
    return np.column_stack([rng.uniform(-0.3, 1.5, n), rng.uniform(-0.6, 0.6, n),
                            rng.uniform(-0.02, 0.02, n), rng.uniform(-0.02, 0.02, n)])


def test_shipped_files_are_the_generated_ones(mech, free):
    for path, flag in ((RRPP, False), (FREE, True)):
        gen = parse_mechanism(knee4dof_urdf(free_tibia=flag), source="generated")
        assert not load_mechanism(path).same_as(gen, tol=0.0)
    assert [j for j in RRPP_JOINTS if j in mech.pinocchio.joints] == list(RRPP_JOINTS)
    assert [p.name for p in mech.probes] == list(LIGAMENTS)


def test_pinocchio_fk_equals_eq_6_8_6_9(mech, rng):
    k = Kinematics(mech)
    idx = rrpp_indices(mech)
    for qr in random_rrpp(rng, 50):
        q = mech.pinocchio.neutral()
        q[idx] = qr
        T = k.update(q, jacobians=False).relative_pose()
        np.testing.assert_allclose(T, rrpp_pose(*qr, RADIUS), rtol=0, atol=1e-12)


def test_dh_chain_of_eq_6_6_equals_eq_6_8_6_9(rng):
    for qr in random_rrpp(rng, 20):
        a, b = rng.uniform(-0.05, 0.05, 2)  # the prismatic bodies' offsets cancel
        np.testing.assert_allclose(dh_chain(rrpp_dh_rows(*qr, RADIUS, a, b)), rrpp_pose(*qr, RADIUS), atol=1e-12)
    np.testing.assert_allclose(rrpp_pose(0, 0, 0, 0, RADIUS), np.array(
        [[1, 0, 0, 0], [0, 1, 0, 2 * RADIUS], [0, 0, 1, 0], [0, 0, 0, 1]]), atol=0)


def test_inverse_recovers_configuration(rng):
    Q = random_rrpp(rng, 30)
    for q, T in zip(Q, rrpp_poses(Q, RADIUS)):
        np.testing.assert_allclose(rrpp_inverse(T, RADIUS), q, atol=1e-12)


def test_table_6_6_lengths_at_full_extension_are_table_6_5_constants(mech):
    k = Kinematics(mech).update(mech.pinocchio.neutral(), jacobians=False)
    curves = table_6_5()
    for lig in LIGAMENTS:
        L = k.probe_length(lig)
        assert abs(L - curves.length(lig, 0.0)) < 1.0 * MM, lig
    ins = insertions_of(mech)
    ref = table_6_6()
    for lig in LIGAMENTS:
        np.testing.assert_allclose(ins.femur[lig], ref.femur[lig], atol=1e-15)


def assembled(mech, qr):
    q0 = assemble(mech, qr)
    hold = dict(zip(RRPP_JOINTS, qr))
    return ClosedLoopSolver(mech, hold=hold).solve(None, q0)


def test_mobility_is_4_active_plus_4_passive(mech, free, rng):
    for qr in [np.zeros(4), *random_rrpp(rng, 3)]:
        sol = assembled(mech, qr)
        assert sol.residual < 1e-12
        assert ClosedLoopSolver(mech).closure_residual(assemble(mech, qr))[0] < 1e-15
        m = mobility(mech, sol.q)
        assert (m.nv, m.closure_rank, m.total, m.active, m.passive) == (20, 12, 8, 4, 4)
    m = mobility(free, free.pinocchio.neutral())
    assert (m.nv, m.closure_rank, m.total, m.active, m.passive) == (22, 14, 8, 4, 4)


def test_ligament_chains_assemble_to_probe_lengths(mech, rng):
    k = Kinematics(mech)
    for qr in random_rrpp(rng, 3):
        sol = assembled(mech, qr)
        k.update(sol.q, jacobians=False)
        for lig in LIGAMENTS:
            L0 = mech.value(f"{lig.lower()}_end_x")
            js = mech.pinocchio.joints[f"{lig}_length"]
            assert abs(L0 + sol.q[js.idx_q] - k.probe_length(lig)) < 1e-12


def test_free_tibia_has_the_same_motion(mech, free, rng):
    """Every RRPP pose satisfies the sphere-plane closures, and every assembled free-tibia pose is an RRPP pose."""
    ks = ClosedLoopSolver(free)
    kin = Kinematics(free)
    fj = free.pinocchio.joints["tibia_free"]
    for qr in random_rrpp(rng, 10):
        T = rrpp_pose(*qr, RADIUS)
        q = free.pinocchio.neutral()
        T0 = np.eye(4)
        T0[1, 3] = 2 * RADIUS  # the floating joint's origin: full extension
        M = pin.SE3(np.linalg.inv(T0) @ T)
        q[fj.idx_q:fj.idx_q + 7] = pin.SE3ToXYZQUAT(M)
        r, _ = ks.evaluate(q[None, :], jacobian=False)
        assert np.abs(r[0, :2]).max() < 1e-12  # medial, lateral
        # perturb off the manifold on the tangent space and project back with the closures
        v = np.zeros(free.model.nv)
        v[fj.idx_v:fj.idx_v + 6] = rng.normal(scale=0.02, size=6)
        sol = ks.solve(None, pin.integrate(free.model, q, v))
        Tf = kin.update(sol.q, jacobians=False).relative_pose()
        back = rrpp_pose(*rrpp_inverse(Tf, RADIUS), RADIUS)
        np.testing.assert_allclose(back, Tf, atol=1e-12)


def test_undetermined_knee_coordinates_stay_put_in_a_sweep(mech):
    """Driven by theta1 alone, the knee's other coordinates are free: the ligament chains follow the
    tibia and theta2, p1, p2 keep their reference (or held) values, exactly."""
    from kneeopt.kinematics.sweep import sweep

    js = mech.pinocchio.joints
    for hold, p1 in ((None, 0.0), ({"p1": 0.002}, 0.002)):
        res = sweep(mech, "theta1", np.radians(np.arange(0.0, 91.0, 15.0)), hold=hold, find_intervals=False)
        assert res.feasible.all() and res.residual.max() < 1e-12
        assert np.allclose(res.q[:, js["theta1"].idx_q], np.radians(np.arange(0.0, 91.0, 15.0)), atol=1e-12)
        assert np.abs(res.q[:, js["theta2"].idx_q]).max() < 1e-12
        assert np.abs(res.q[:, js["p2"].idx_q]).max() < 1e-12
        assert np.abs(res.q[:, js["p1"].idx_q] - p1).max() < 1e-12


def test_feasible_interval_of_a_multi_dof_driver_is_its_joint_range(mech):
    """theta1 of the 4-DoF knee: the ligament chains follow everywhere, so the interval is the joint's limits."""
    from kneeopt.kinematics.sweep import sweep

    res = sweep(mech, "theta1", np.radians([0.0, 30.0]))
    j = mech.joint("theta1")
    assert res.intervals == [[pytest.approx(j.lower), pytest.approx(j.upper)]]
