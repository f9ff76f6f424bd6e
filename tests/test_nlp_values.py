"""NLP objectives, weights and normalisation at non-zero residual; the multi-start's choice; the 4-DoF box in mm.

Every expected objective is computed with numpy from the poses (seed 000 Eq. 2.21-2.23,
the pose and length terms' definitions), never read from the problem under test."""

from __future__ import annotations

import casadi as ca
import numpy as np
import pinocchio as pin
import pytest
from helpers import SPHERICAL_URDF

from kneeopt import geometry as sp
from kneeopt.errors import KneeoptError, UnknownNameError
from kneeopt.kinematics.solver import ClosedLoopSolver
from kneeopt.kinematics.state import Kinematics
from kneeopt.model import parse_mechanism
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
from kneeopt.nlp.problem import MultiStart, solve_nlp
from kneeopt.nlp.twin import Placement
from kneeopt.units import DEG, MM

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
    gs = sp.grood_suntay_from_poses(poses)
    gs2 = gs + np.column_stack([rng.normal(scale=2 * DEG, size=(len(gs), 3)), rng.normal(scale=1.5 * MM, size=(len(gs), 3))])
    return gs, gs2, np.array([sp.pose_from(sp.matrix_from_grood_suntay(*g[:3]), g[3:]) for g in gs2])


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
    from kneeopt.kinds.knee4dof.model import insertion_parameters
    from kneeopt.kinds.knee4dof.nlp import adjustment_problem, core_mechanism, solve_adjustment
    from kneeopt.kinds.knee4dof.synthetic import synthetic_workspace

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
    """The parts of a build context a Grood-Suntay term reads: every frame at the identity."""

    def __init__(self, knee):
        self.mech = knee[0]
        self.n_samples = len(knee[1])

    def pose(self, i):
        return grood_suntay_placement()

    def frames(self, i):
        return {name: grood_suntay_placement() for name in (self.mech.fixed_link, self.mech.moving_link)}

    def data(self, name, value):
        return ca.DM(value)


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


def test_terms_on_a_subset_of_samples(knee, rng):
    mech, alphas, Q, poses, lengths = knee
    sub = [1, 3]
    gs, gs2, ref_poses = _perturbed_reference(poses[sub], rng)
    ref = Motion(ref_poses, alphas[sub], "flexion", "rad", "tibia", "femur")
    b = _built(knee, GroodSuntayTerm(ref, {"gamma": 2.0, "py": 1.0}, normalise="none", samples=sub))
    expected = 2.0 / 2 * np.sum(((gs[:, 2] - gs2[:, 2]) / DEG) ** 2) + 1.0 / 2 * np.sum(((gs[:, 4] - gs2[:, 4]) / MM) ** 2)
    assert b.objective(b.x0) == pytest.approx(expected, rel=1e-9)
    target = lengths[sub] + np.array([1.0, -0.5]) * MM
    b = _built(knee, ProbeLengthTerm("x", target, samples=sub))
    assert b.objective(b.x0) == pytest.approx(1.25, rel=1e-9)
    shifted = poses[sub].copy()
    shifted[:, :3, 3] += np.array([0.0, 0.0, 2.0]) * MM
    b = _built(knee, PoseTerm(Motion(shifted, alphas[sub], "flexion", "rad", "tibia", "femur"), samples=sub))
    assert b.objective(b.x0) == pytest.approx(2 * 2.0 ** 2, rel=1e-9)
    # the pose of other frames: the femur in the tibia's frame is the inverse
    inv = np.array([np.linalg.inv(T) for T in poses])
    b = _built(knee, PoseTerm(Motion(inv, alphas, "flexion", "rad", mech.moving_link, mech.fixed_link),
                              fixed=mech.moving_link, moving=mech.fixed_link))
    assert b.objective(b.x0) < 1e-20
    b = _built(knee, PoseTerm(Motion(inv, alphas, "flexion", "rad", mech.moving_link, mech.fixed_link)))
    assert b.objective(b.x0) > 1.0


def test_multistart_with_ipopt_returns_its_best_start(knee):
    """Not mocked: the solution is the solved start with the least objective, and its x reproduces it."""
    mech, alphas, Q, poses, lengths = knee
    free = [FreeParameter(n, mech.value(n) - 6 * MM, mech.value(n) + 6 * MM) for n in ("a2_x", "a2_y", "a2_z")]
    target = lengths + np.linspace(-3, 3, len(lengths)) * MM  # not reachable exactly
    prob = Problem(mech, [Sample(q, free=False) for q in Q], free, [ProbeLengthTerm("x", target)], closures=False,
                   multistart=MultiStart(starts=4, seed=11))
    b = build_nlp(prob)
    sol = solve_nlp(b)
    solved = [s for s in sol.starts if s.status == "solved"]
    assert len(sol.starts) == 5 and solved
    best = min(solved, key=lambda s: s.objective)
    assert sol.objective == best.objective and sol.iterations == best.iterations
    assert sol.parameters == pytest.approx(best.parameters, abs=1e-15)
    assert b.objective(sol.x) == pytest.approx(sol.objective, rel=1e-9, abs=1e-15)


def test_pose_term_default_weights_and_length_checks(knee, rng):
    mech, alphas, Q, poses, lengths = knee
    targets = poses.copy()
    for i in range(len(targets)):
        targets[i, :3, :3] = targets[i, :3, :3] @ pin.exp3(rng.normal(scale=1 * DEG, size=3))
        targets[i, :3, 3] += rng.normal(scale=1 * MM, size=3)
    b = _built(knee, PoseTerm(Motion(targets, alphas, "flexion", "rad", "tibia", "femur")))
    expected = 0.0
    for T, Tt in zip(poses, targets):
        A = Tt[:3, :3].T @ T[:3, :3]
        er = np.array([A[2, 1] - A[1, 2], A[0, 2] - A[2, 0], A[1, 0] - A[0, 1]]) / 2 / DEG
        expected += np.sum(er ** 2) + np.sum(((T[:3, 3] - Tt[:3, 3]) / MM) ** 2)  # 1 per deg, 1 per mm
    assert b.objective(b.x0) == pytest.approx(expected, rel=1e-9)
    with pytest.raises(KneeoptError, match="7 lengths for 5 samples"):
        _built(knee, ProbeLengthTerm("x", np.full(7, 0.03)))
    with pytest.raises(KneeoptError, match="7 target poses for 5 samples"):
        _built(knee, PoseTerm(Motion(np.repeat(poses[:1], 7, 0), np.zeros(7), "flexion", "rad", "tibia", "femur")))
