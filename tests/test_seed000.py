"""The spherical knee of seed 000 (Ciszkiewicz and Knapczyk 2014): the numerical example of
section 2.5, the vector method against the Pinocchio solver, and the feasible interval of delta.

Two kinds of reference are used, and each test says which:
- the seed's printed numbers, at the precision the seed prints them;
- the vector method (Eq. 2.1-2.9), an independent closed form, to 1e-9 mm.
"""

import numpy as np
import pytest
from helpers import SPHERICAL_URDF, assert_loop_closed

from kneeopt.geometry import horn_absolute_orientation
from kneeopt.kinematics.solver import ClosedLoopSolver
from kneeopt.kinematics.sweep import sweep
from kneeopt.kinematics.vector_method import SphericalKneeGeometry, vector_method
from kneeopt.model import load_mechanism
from kneeopt.units import DEG, MM

# seed 000 section 2.5, delta = 60 deg
SEED_B1 = [-9.0, 20.8, 3.5]
SEED_B2 = [2.6, 19.5, -1.2]
SEED_BC = [-3.3, 19.1, -2.3]
SEED_BCF = [-3.4, 0.8, -0.1]
SEED_N = [[142.8, 0.3, -37.5, 42.4], [0.3, -45.9, -39.2, -30.1], [-37.5, -39.2, -127.9, 51.9], [42.4, -30.1, 51.9, 31.0]]
SEED_Q = [0.9524, -0.0293, -0.0670, 0.2961]
SEED_R = [[0.8157, -0.5601, -0.1450], [0.5679, 0.8229, 0.0162], [0.1102, -0.0956, 0.9893]]
SEED_P = [-0.1, 20.4, -1.7]
ANATOMICAL_SIGNS = (-1, 1)  # the sign choices of Eq. 2.1 that give the seed's example


@pytest.fixture(scope="module")
def mech():
    return load_mechanism(SPHERICAL_URDF)


@pytest.fixture(scope="module")
def at60(mech):
    res = sweep(mech, "delta", [60 * DEG])
    return res


def test_example_points_and_translation_match_the_seed_print(mech, at60):
    """Against the seed's print: b1, b2, the centroids and p to the 0.1 mm it prints."""
    b1 = at60.points["B1"][0] / MM
    b2 = at60.points["B2"][0] / MM
    assert np.abs(b1 - SEED_B1).max() <= 0.05 + 1e-9
    assert np.abs(b2 - SEED_B2).max() <= 0.05 + 1e-9
    bc = (b1 + b2 + at60.points["A3f"][0] / MM) / 3
    assert np.abs(bc - SEED_BC).max() <= 0.05
    bcf = np.mean([mech.point_xyz(n) for n in ("B1", "B2", "A3f")], axis=0) / MM
    assert np.abs(bcf - SEED_BCF).max() <= 0.05
    p = at60.motion.translations[0] / MM
    # the seed computed p = b_c - R b_c^f from its rounded centroids (Eq. 2.15); the exact p_z is -1.776 mm
    assert np.abs(p - SEED_P).max() <= 0.1
    assert at60.residual.max() < 1e-12


def test_seed_pipeline_reproduces_its_N_q_and_R(mech, at60):
    """Against the seed's print: the seed built N (Eq. 2.13) from b1, b2 rounded to 0.1 mm, as printed.

    Following that pipeline, N agrees to the print's 0.05 mm^2 and q and R to 2e-3. The exact
    solution of the seed's 20 parameters differs from the printed q by up to 1.1e-3 and from the
    printed R by up to 2.05e-3 (in r23): the seed rounded along the way.
    """
    b_rounded = np.round(np.array([at60.points["B1"][0], at60.points["B2"][0]]) / MM, 1)
    pts_t = np.vstack([b_rounded, mech.point_xyz("A3") / MM])
    pts_f = np.array([mech.point_xyz(n) for n in ("B1", "B2", "A3f")]) / MM
    h = horn_absolute_orientation(pts_t, pts_f)
    assert np.abs(h.N - SEED_N).max() <= 0.05 + 1e-9
    assert np.abs(h.q - SEED_Q).max() < 2e-3
    assert np.abs(h.R - SEED_R).max() < 2e-3
    exact = horn_absolute_orientation(
        np.vstack([at60.points["B1"][0], at60.points["B2"][0], mech.point_xyz("A3")]) / MM, pts_f)
    assert np.abs(exact.q - SEED_Q).max() < 2e-3
    assert np.abs(exact.R - at60.motion.rotations[0]).max() < 1e-12


def test_example_equals_the_vector_method_exactly(mech, at60):
    """Against the vector method: B1, B2, R and p to 1e-9 mm (and 1e-12 in R)."""
    vm = vector_method(SphericalKneeGeometry.from_mechanism(mech), [60 * DEG], ANATOMICAL_SIGNS)
    assert np.abs(vm.b1[0] - at60.points["B1"][0]).max() / MM < 1e-9
    assert np.abs(vm.b2[0] - at60.points["B2"][0]).max() / MM < 1e-9
    assert np.abs(vm.R[0] - at60.motion.rotations[0]).max() < 1e-12
    assert np.abs(vm.p[0] - at60.motion.translations[0]).max() / MM < 1e-9


def _vm_interval(geom, signs):
    """The interval of delta where the vector method's discriminants are non-negative, by bisection."""
    grid = np.arange(0.0, 180.0, 0.5) * DEG
    ok = vector_method(geom, grid, signs).valid
    idx = np.flatnonzero(ok)
    ends = []
    for inside, outside in ((grid[idx[0]], grid[idx[0] - 1]), (grid[idx[-1]], grid[idx[-1] + 1])):
        for _ in range(60):
            mid = 0.5 * (inside + outside)
            if vector_method(geom, [mid], signs).valid[0]:
                inside = mid
            else:
                outside = mid
        ends.append(inside)
    return ends


def test_vector_method_and_solver_agree_over_the_whole_feasible_interval(mech):
    """Against the vector method: B1 and B2 to 1e-9 mm at 400 values across the feasible interval,
    and the interval's ends (where a discriminant D_k of Eq. 2.1 reaches zero) to 1e-6 deg."""
    geom = SphericalKneeGeometry.from_mechanism(mech)
    lo, hi = _vm_interval(geom, ANATOMICAL_SIGNS)
    # The branch is the seed's, assembled at 60 deg; from there the sweep runs to each end, where the
    # branch folds (two assemblies merge, so a start at the fold would not say which one). The samples
    # reach to 1e-4 rad (0.006 deg) of each fold: the interval's ends are known to 0.01 deg, and closer
    # to a fold its ill-conditioning turns the 1e-13 m closure tolerance into more than 1e-9 mm in B2.
    start = ClosedLoopSolver(mech, "delta").solve(60 * DEG).q
    for values in (np.linspace(60 * DEG, hi - 1e-4, 200), np.linspace(60 * DEG, lo + 1e-4, 200)):
        res = sweep(mech, "delta", values, q_start=start)
        assert res.feasible.all()
        vm = vector_method(geom, values, ANATOMICAL_SIGNS)
        assert np.abs(vm.b1 - res.points["B1"]).max() / MM < 1e-9
        assert np.abs(vm.b2 - res.points["B2"]).max() / MM < 1e-9
        assert res.residual.max() < 1e-12
    assert len(res.intervals) == 1
    (slo, shi), = res.intervals
    # the issue asks for 0.01 deg; pseudo-arclength continuation to the fold gives far better
    assert abs(slo - lo) / DEG < 1e-6
    assert abs(shi - hi) / DEG < 1e-6


def test_values_beyond_the_fold_get_no_row(mech):
    res = sweep(mech, "delta", np.arange(40.0, 90.0, 2.0) * DEG)
    lo, hi = res.intervals[0]
    inside = (res.requested >= lo) & (res.requested <= hi)
    assert np.array_equal(res.feasible, inside)
    assert len(res.motion) == inside.sum()
    assert np.all(np.isfinite(res.motion.poses))


@pytest.mark.parametrize("signs", [(1, 1), (1, -1), (-1, 1), (-1, -1)])
def test_every_sign_choice_closes_the_loops(mech, signs):
    """Each sign choice of Eq. 2.1 is a real assembly: the solver, started there, stays there."""
    geom = SphericalKneeGeometry.from_mechanism(mech)
    vm = vector_method(geom, [60 * DEG], signs)
    assert np.isclose(np.linalg.norm(vm.b1[0] - geom.a1), geom.d11)
    assert np.isclose(np.linalg.norm(vm.b2[0] - geom.a2), geom.d22)
    # a configuration from the vector method's pose: R is the spherical joint's rotation
    import pinocchio as pin

    q0 = pin.SE3ToXYZQUAT(pin.SE3(vm.R[0], np.zeros(3)))[3:]
    solver = ClosedLoopSolver(mech, "delta")
    assert_loop_closed(solver, q0, 1e-12)
    sol = solver.solve(60 * DEG, q0)
    assert sol.iterations <= 1
    kin_b1 = sweep(mech, "delta", [60 * DEG], q_start=sol.q, find_intervals=False).points["B1"][0]
    assert np.abs(kin_b1 - vm.b1[0]).max() < 1e-12


def test_flexion_driver_reproduces_the_delta_sweep(mech):
    """The same motion driven by Grood-Suntay flexion instead of delta."""
    by_delta = sweep(mech, "delta", np.linspace(55, 75, 11) * DEG, find_intervals=False)
    alphas = by_delta.motion.grood_suntay()[:, 0]
    by_alpha = sweep(mech, "flexion", alphas, find_intervals=False)
    assert by_alpha.feasible.all()
    assert np.abs(by_alpha.motion.poses - by_delta.motion.poses).max() < 1e-10


def test_newton_needs_about_one_iteration_a_pose(mech):
    res = sweep(mech, "delta", np.linspace(50, 80, 600) * DEG, find_intervals=False)
    assert res.iterations.mean() < 2.5
