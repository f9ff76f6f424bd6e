"""The constrained least-squares frame solver (``kneeopt.nlp.lsq``) against IPOPT, the reference: the same answers on
the synthetic walk and on the three JAM legs, the same reports (skipped frames, closures), failures reported."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from kneeopt.errors import DataError, KneeoptError
from kneeopt.io.markers import MarkerTrial
from kneeopt.kinds.markers.mko import FrameSolver, TrialFit, fit_trial, initial_configuration, marker_residual
from kneeopt.kinds.markers.synthetic import knee_grood_suntay, synthetic_leg, synthetic_trial
from kneeopt.nlp import MarkerTerm, Problem, Sample, SolverOptions, build_nlp
from kneeopt.nlp.lsq import ConstrainedLeastSquares

ROOT = Path(__file__).resolve().parents[1]
SPHERICAL = ROOT / "urdf" / "ciszkiewicz2014_spherical.urdf"
JAM = {"hinge": "jam_lenhart2015_overground_hinge", "spherical": "jam_lenhart2015_overground_spherical",
       "4-DoF": "jam_lenhart2015_overground_4dof"}

#: what "the same answer" means
MARKER_RMS_MM = 1e-6
KNEE_ANGLE_DEG = 1e-6
CLOSURE_MM = 1e-9


def fit_both(leg, knee, cal, trial, ms, frames, options=None) -> tuple[TrialFit, TrialFit]:
    return tuple(fit_trial(leg, knee, cal, trial, ms, frames, options, frame_solver=s)  # type: ignore[return-value]
                 for s in ("ipopt", "least_squares"))


def assert_same_answers(leg, ipopt: TrialFit, lsq: TrialFit) -> None:
    """Per frame: the same status, marker RMS within MARKER_RMS_MM, knee angles (Grood-Suntay) within
    KNEE_ANGLE_DEG, closure residuals within CLOSURE_MM."""
    assert ipopt.status == lsq.status
    assert lsq.labels == ipopt.labels and np.array_equal(lsq.frames, ipopt.frames)
    ok = ipopt.solved
    assert ok.any()
    rms = [np.sqrt(np.nanmean(f.marker_mm[ok] ** 2, axis=1)) for f in (ipopt, lsq)]
    assert np.abs(rms[0] - rms[1]).max() < MARKER_RMS_MM
    np.testing.assert_array_equal(np.isnan(ipopt.marker_mm), np.isnan(lsq.marker_mm))
    gs = [knee_grood_suntay(leg, f.configurations[ok]) for f in (ipopt, lsq)]
    assert np.degrees(np.abs(gs[0][:, :3] - gs[1][:, :3])).max() < KNEE_ANGLE_DEG
    assert np.abs(ipopt.closure_mm[ok] - lsq.closure_mm[ok]).max() < CLOSURE_MM
    assert np.isnan(lsq.closure_mm[~ok]).all() and np.isnan(ipopt.closure_mm[~ok]).all()


def test_same_answers_on_the_synthetic_walk():
    truth = synthetic_leg(SPHERICAL.read_text(), "true_knee")
    _, trial = synthetic_trial(truth, 60, noise_mm=1.0, artefact=True, seed=0)
    ipopt, lsq = fit_both(truth.leg, truth.knee, truth.calibration, trial, truth.marker_set, np.arange(0, 60, 3))
    assert lsq.solved.all()
    assert_same_answers(truth.leg, ipopt, lsq)
    assert np.nanmax(lsq.closure_mm) < 1e-9


def test_same_skipped_frames_with_gaps():
    truth = synthetic_leg(SPHERICAL.read_text(), "true_knee")
    _, trial = synthetic_trial(truth, 12, noise_mm=1.0, artefact=False, seed=3)
    P = trial.positions.copy()
    thigh = truth.marker_set.segments()[truth.calibration.geometry.links[1]]  # four markers, three needed
    P[4, trial.labels.index(thigh[0])] = np.nan  # one marker missing: the frame is still fitted
    P[7, [trial.labels.index(m) for m in thigh[:2]]] = np.nan  # the thigh short of markers: skipped
    gappy = MarkerTrial(trial.labels, P, trial.rate_hz, trial.time_s, "gappy")
    ipopt, lsq = fit_both(truth.leg, truth.knee, truth.calibration, gappy, truth.marker_set, None)
    assert lsq.status[7].startswith("skipped:") and lsq.status.count("solved") == 11
    assert np.isnan(lsq.marker_mm[4, trial.labels.index(thigh[0])])
    assert_same_answers(truth.leg, ipopt, lsq)


def test_a_frame_not_converged_is_reported_never_passed_on():
    truth = synthetic_leg(SPHERICAL.read_text(), "true_knee")
    _, trial = synthetic_trial(truth, 6, noise_mm=1.0, artefact=True, seed=1)
    fit = fit_trial(truth.leg, truth.knee, truth.calibration, trial, truth.marker_set,
                    options=SolverOptions(max_iter=1), frame_solver="least_squares")
    assert not fit.solved.any()
    assert set(fit.status) == {"maximum iterations exceeded"}
    assert (fit.iterations == 1).all()


def test_least_squares_derivatives_match_finite_differences(rng):
    truth = synthetic_leg(SPHERICAL.read_text(), "true_knee")
    _, trial = synthetic_trial(truth, 1, noise_mm=1.0, artefact=False, seed=2)
    labels = list(trial.labels)
    q0 = initial_configuration(truth.leg, truth.knee, truth.calibration, trial.positions[0], labels)
    built = build_nlp(Problem(truth.leg, [Sample(q0)], [], [MarkerTerm(labels, trial.positions)], closures=True))
    ls = ConstrainedLeastSquares(built, marker_residual(built))
    assert ls.m > 0 and ls.n_r == 3 * len(labels)
    x = rng.normal(scale=0.02, size=ls.n)
    lam = rng.normal(size=ls.m)
    pt = ls.evaluate(x, built.p_values, lam)
    assert pt.f == pytest.approx(built.objective(x), rel=1e-14)
    import casadi as ca

    residual = ca.Function("r", [built.x, built.p], [marker_residual(built)])
    r = np.array(residual(x, built.p_values), dtype=float).reshape(-1)
    assert float(r @ r) == pytest.approx(pt.f, rel=1e-12)
    h = 1e-6
    J_r = np.zeros((ls.n_r, ls.n))
    H_c = np.zeros((ls.n, ls.n))
    for k in range(ls.n):
        e = np.zeros(ls.n)
        e[k] = h
        a, b = ls.evaluate(x + e, built.p_values, lam), ls.evaluate(x - e, built.p_values, lam)
        assert (a.f - b.f) / (2 * h) == pytest.approx(pt.grad[k], rel=1e-6, abs=1e-6 * np.abs(pt.grad).max())
        np.testing.assert_allclose((a.g - b.g) / (2 * h), pt.J[:, k], atol=1e-6 * max(np.abs(pt.J).max(), 1.0))
        np.testing.assert_allclose((a.grad + a.J.T @ lam - b.grad - b.J.T @ lam) / (2 * h), pt.H[:, k],
                                   atol=1e-6 * np.abs(pt.H).max())
        H_c[:, k] = (a.J.T @ lam - b.J.T @ lam) / (2 * h)
        J_r[:, k] = (np.array(residual(x + e, built.p_values)).reshape(-1)
                     - np.array(residual(x - e, built.p_values)).reshape(-1)) / (2 * h)
    np.testing.assert_allclose(ls.gauss_newton(pt), 2 * J_r.T @ J_r + H_c, atol=1e-6 * np.abs(pt.H).max())


def test_least_squares_refuses_a_constraint_with_a_range():
    truth = synthetic_leg(SPHERICAL.read_text(), "true_knee")
    _, trial = synthetic_trial(truth, 1, noise_mm=1.0, artefact=False, seed=2)
    labels = list(trial.labels)
    q0 = initial_configuration(truth.leg, truth.knee, truth.calibration, trial.positions[0], labels)
    built = build_nlp(Problem(truth.leg, [Sample(q0)], [], [MarkerTerm(labels, trial.positions)], closures=True))
    built.lbg = built.lbg - 1.0
    with pytest.raises(DataError, match="equality constraints only"):
        ConstrainedLeastSquares(built)
    with pytest.raises(KneeoptError, match="least_squares"):
        FrameSolver(built, "gauss")


def jam_leg(name):
    from kneeopt.kinds.markers.calibrate import calibrate
    from kneeopt.kinds.markers.kind import build_leg, load_knee, read_trials
    from kneeopt.kinds.registry import load_problem

    spec = load_problem(ROOT / "problems" / f"{name}.toml").spec
    trial, static = read_trials(spec)
    text, knee = load_knee(spec)
    cal = calibrate(static, spec.marker_set, knee, spec.static_frames)
    _, leg = build_leg(text, knee, cal, name)
    return spec, trial, knee, cal, leg


def reduced_gradients(leg, trial, ms, fit: TrialFit) -> np.ndarray:
    """Per solved frame, the largest entry of the objective's gradient projected on the constraints' tangent
    space at the fitted configuration [objective per rad or m]."""
    weights = np.array([m.weight for m in ms.markers if m.name in trial.labels])
    P = trial.subset(fit.labels).positions
    term = MarkerTerm(fit.labels, P[:1], weights[None])
    built = build_nlp(Problem(leg, [Sample(fit.configurations[0])], [], [term], closures=True))
    ls = ConstrainedLeastSquares(built)
    out = []
    for i in np.flatnonzero(fit.solved):
        f = fit.frames[i]
        built.set_data(term.frame_data(P[f:f + 1], weights[None]))
        built.set_initial({"s0": fit.configurations[i]})
        pt = ls.evaluate(np.zeros(ls.n), built.p_values, np.zeros(ls.m))
        Z = np.linalg.qr(pt.J.T, mode="complete")[0][:, ls.m:] if ls.m else np.eye(ls.n)
        out.append(float(np.abs(Z.T @ pt.grad).max()))
    return np.array(out)


@pytest.mark.shared_data
@pytest.mark.parametrize("label", list(JAM))
def test_same_answers_on_the_jam_legs(shared_data, label):
    spec, trial, knee, cal, leg = jam_leg(JAM[label])
    frames = np.arange(0, trial.n_frames, 26)[:20]  # 20 frames over the walk: steps of 0.13 s between them
    ipopt, lsq = fit_both(leg, knee, cal, trial, spec.marker_set, frames, spec.solver)
    assert lsq.solved.all()
    assert_same_answers(leg, ipopt, lsq)
    # where the two differ at all, the least-squares answer is the more stationary: its reduced gradient
    # (the objective's gradient along the constraints, at the answer) is no larger than IPOPT's
    grad = [reduced_gradients(leg, trial, spec.marker_set, f) for f in (ipopt, lsq)]
    assert grad[1].max() < 1e-6 and (grad[1] <= np.maximum(grad[0], 1e-6)).all()


@pytest.mark.shared_data
def test_the_spec_chooses_the_frame_solver(shared_data, tmp_path):
    from kneeopt.kinds.registry import load_problem

    text = (ROOT / "problems" / "jam_lenhart2015_overground_hinge.toml").read_text()
    text = text.replace('"../data/', f'"{ROOT / "data"}/')
    default = tmp_path / "default.toml"
    default.write_text(text)
    assert load_problem(default).spec.frame_solver == "least_squares"
    reference = tmp_path / "ipopt.toml"
    reference.write_text(text + '\n[mko]\nsolver = "ipopt"\n')
    assert load_problem(reference).spec.frame_solver == "ipopt"
    bad = tmp_path / "bad.toml"
    bad.write_text(text + '\n[mko]\nsolver = "newton"\n')
    with pytest.raises(KneeoptError, match="ipopt"):
        load_problem(bad)


def test_compiled_functions_equal_casadi_and_are_cached(tmp_path, monkeypatch, rng):
    import casadi as ca

    from kneeopt.nlp import compiled

    if compiled.compiler() is None:
        pytest.skip("no C compiler")
    monkeypatch.setenv("KNEEOPT_CACHE", str(tmp_path))
    x = ca.SX.sym("x", 3)
    fn = ca.Function("small", [x], [ca.vertcat(ca.sin(x[0]) * x[1], ca.sumsqr(x), ca.exp(x[2]))])
    fns, why = compiled.compiled_functions([fn], "test_small")
    assert fns is not None and why == ""
    lib = compiled.library_path([fn], "test_small")
    assert lib.is_file() and lib.parent == tmp_path
    v = rng.normal(size=3)
    np.testing.assert_allclose(np.array(fns[0](v)), np.array(fn(v)), rtol=1e-15, atol=1e-15)
    stamp = lib.stat().st_mtime_ns
    again, _ = compiled.compiled_functions([fn], "test_small")
    assert again is not None and lib.stat().st_mtime_ns == stamp  # from the cache, not compiled again


def test_without_a_compiler_the_frame_solver_says_so_and_answers_the_same(tmp_path, monkeypatch):
    monkeypatch.setenv("KNEEOPT_CACHE", str(tmp_path))  # an empty cache: the library must be compiled
    monkeypatch.setenv("CC", str(tmp_path / "no_such_compiler"))
    truth = synthetic_leg(SPHERICAL.read_text(), "true_knee")
    _, trial = synthetic_trial(truth, 4, noise_mm=1.0, artefact=True, seed=4)
    with pytest.warns(RuntimeWarning, match="no C compiler found"):
        fallback = fit_trial(truth.leg, truth.knee, truth.calibration, trial, truth.marker_set,
                             frame_solver="least_squares", compile=True)
    plain = fit_trial(truth.leg, truth.knee, truth.calibration, trial, truth.marker_set, frame_solver="least_squares",
                      compile=False)
    assert fallback.solved.all()
    np.testing.assert_array_equal(fallback.configurations, plain.configurations)


def test_an_open_closure_is_never_passed_on_as_solved(rng):
    from kneeopt.kinds.markers.mko import CLOSURE_TOL_MM
    from kneeopt.nlp.lsq import LeastSquaresOptions

    truth = synthetic_leg(SPHERICAL.read_text(), "true_knee")
    _, trial = synthetic_trial(truth, 1, noise_mm=1.0, artefact=False, seed=5)
    labels = list(trial.labels)
    q0 = initial_configuration(truth.leg, truth.knee, truth.calibration, trial.positions[0], labels)
    built = build_nlp(Problem(truth.leg, [Sample(q0)], [], [MarkerTerm(labels, trial.positions)], closures=True))
    solver = FrameSolver(built, "least_squares")
    status, _, _, closure = solver.solve(q0)
    assert status == "solved" and closure < 1e-9
    # a solver told to stop at once, from a start off the closures: its 'solved' is not believed
    solver._lsq.options = LeastSquaresOptions(step_tol=1e3, restore_tol=1e9)
    q_off = q0.copy()
    js = truth.leg.pinocchio.joints["knee"]  # the spherical pair: turning it opens the ligaments' closures
    turned = q_off[js.idx_q:js.idx_q + 4] + np.array([0.2, 0.0, 0.0, 0.0])
    q_off[js.idx_q:js.idx_q + 4] = turned / np.linalg.norm(turned)
    status, _, _, closure = solver.solve(q_off)
    assert closure > CLOSURE_TOL_MM and status.startswith("closure residual")
