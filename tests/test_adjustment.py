"""Insertion-point adjustment (seed 001 section 6.5): IPOPT on the NLP layer, Gauss-Newton baseline, convexity."""

from __future__ import annotations

import numpy as np
import pytest

from kneeopt.kinds.knee4dof.dh import rrpp_poses
from kneeopt.kinds.knee4dof.ligaments import all_lengths, gauss_newton_adjust, length_residuals
from kneeopt.kinds.knee4dof.model import LIGAMENTS, RADIUS, table_6_5, table_6_6
from kneeopt.kinds.knee4dof.nlp import core_mechanism, solve_adjustment
from kneeopt.kinds.knee4dof.synthetic import synthetic_workspace
from kneeopt.nlp.problem import MultiStart, SolverOptions
from kneeopt.units import MM


@pytest.fixture(scope="module")
def sw():
    return synthetic_workspace()


def test_length_jacobian_matches_finite_differences(sw, rng):
    T = rrpp_poses(sw.q, RADIUS)
    u = np.concatenate([sw.truth.femur["ACL"], sw.truth.tibia["ACL"]]) + rng.normal(scale=1e-3, size=6)
    d, J = length_residuals(u, T, sw.lengths["ACL"])
    h = 1e-7
    Jfd = np.column_stack([(length_residuals(u + h * e, T, sw.lengths["ACL"])[0]
                            - length_residuals(u - h * e, T, sw.lengths["ACL"])[0]) / (2 * h) for e in np.eye(6)])
    np.testing.assert_allclose(J, Jfd, atol=1e-7)


def test_gauss_newton_recovers_synthetic_lengths(sw):
    T = rrpp_poses(sw.q, RADIUS)
    start = table_6_6()
    for lig in ("ACL", "MCL"):
        g = gauss_newton_adjust(T, sw.lengths[lig], start.femur[lig], start.tibia[lig])
        assert g.rms < 1e-9 * MM, lig


def test_ipopt_recovers_synthetic_lengths(sw):
    core = core_mechanism()  # Table 6.6 points: the truth is a few mm away
    opts = SolverOptions(tol=1e-16, max_iter=3000, extra={"mu_strategy": "adaptive", "nlp_scaling_method": "none"})
    ins, sol = solve_adjustment(core, sw.q, sw.lengths, options=opts)
    L = all_lengths(rrpp_poses(sw.q, RADIUS), ins)
    for lig in LIGAMENTS:
        assert np.sqrt(np.mean((L[lig] - sw.lengths[lig]) ** 2)) < 1e-6 * MM, lig
        assert np.all(np.abs(ins.femur[lig] - table_6_6().femur[lig]) <= 20 * MM + 1e-12)


def test_appendix_c_convexity_claim(sw, rng):
    """Appendix C says E(u) is convex. A midpoint test refutes it for the function, and a seeded
    multi-start in a 20 mm box finds two local minima with different objectives, which a convex
    function on a box cannot have."""
    T = rrpp_poses(sw.q, RADIUS)
    L = sw.lengths["PCL"]
    u0 = np.concatenate([table_6_6().femur["PCL"], table_6_6().tibia["PCL"]])

    def E(u):
        d, _ = length_residuals(u, T, L)
        return float(d @ d)

    violations = 0
    for _ in range(200):
        u1, u2 = u0 + rng.uniform(-0.02, 0.02, (2, 6))
        if E(0.5 * (u1 + u2)) > 0.5 * (E(u1) + E(u2)) + 1e-15:
            violations += 1
    assert violations > 0  # not convex
    # the prescribed curve of Table 6.5 (not reachable exactly): IPOPT converges from every start
    Lp = table_6_5().length("PCL", sw.flexion)
    _, sol = solve_adjustment(core_mechanism(), sw.q, {"PCL": Lp}, multistart=MultiStart(starts=8, seed=7, tol_mm=1e-2),
                              options=SolverOptions(tol=1e-10))
    objs = [s.objective for s in sol.starts if s.status == "solved"]
    assert len(objs) >= 6
    assert sol.distinct_minima >= 2 and max(objs) - min(objs) > 1e-4 * max(objs)
