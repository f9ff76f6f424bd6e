"""The NLP layer: build/inspect, solve, gradients against finite differences, problem files, failures."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import numpy as np
import pytest

from kneeopt.cli import main
from kneeopt.errors import DataError
from kneeopt.kinds.estimation import estimation_problem, load_estimation, read_parameter_table, solve_estimation
from kneeopt.kinds.registry import ProblemFileError, registered_kinds
from kneeopt.nlp.problem import MultiStart, build_nlp, solve_nlp

ROOT = Path(__file__).resolve().parents[1]
E20 = ROOT / "problems" / "ciszkiewicz2014_estimate20.toml"
E18 = ROOT / "problems" / "ciszkiewicz2014_estimate18.toml"


@pytest.fixture(scope="module")
def spec20():
    return load_estimation(E20)


@pytest.fixture(scope="module")
def built20(spec20):
    return build_nlp(estimation_problem(spec20))


def test_build_is_inspectable(built20):
    b = built20
    assert b.n_variables == 20 + 9 * 3
    assert b.n_constraints == 9 * 3  # two distance closures and the flexion driver per sample
    S = b.jacobian_sparsity()
    assert S.shape == (27, 47)
    # a sample's constraints touch only its own configuration and the parameters
    conf = [k for k, v in enumerate(b.variables) if v.kind == "configuration"]
    rows0 = S[:3].toarray()
    assert not rows0[:, conf[3:]].any() and rows0[:, conf[:3]].any()
    assert "d11" in b.summary()
    assert np.all(b.lbx <= b.x0) and np.all(b.x0 <= b.ubx)


def test_gradient_and_constraint_jacobian_match_finite_differences(built20, rng):
    b = built20
    x = b.x0 + rng.normal(scale=0.05, size=b.n_variables)
    g = np.array(b.function("grad_f")(x)).ravel()
    J = np.array(b.function("jac_g")(x))
    h = 1e-6
    for i in rng.choice(b.n_variables, 12, replace=False):
        e = np.zeros(b.n_variables)
        e[i] = h
        fd = (b.objective(x + e) - b.objective(x - e)) / (2 * h)
        assert abs(fd - g[i]) <= 1e-6 * max(1.0, abs(g[i]))
        gp = np.array(b.function("g")(x + e)).ravel()
        gm = np.array(b.function("g")(x - e)).ravel()
        assert np.allclose((gp - gm) / (2 * h), J[:, i], atol=1e-6)


@pytest.mark.parametrize("path", [E20, E18])
def test_shipped_estimations_solve(path):
    spec = load_estimation(path)
    res = solve_estimation(spec)
    sol = res.solution
    assert sol.status == "solved"
    assert sol.objective < 1e-8
    assert res.inside_bounds
    assert sol.constraint_violation < 1e-8
    for name, v in res.parameters_mm.items():
        lo, hi = res.bounds_mm[name]
        assert lo - 1e-9 <= v <= hi + 1e-9
    # the fitted motion reproduces the reference: the kinematics agree with Pinocchio's assembly
    gs = res.fitted_motion.grood_suntay() - spec.reference.grood_suntay()
    assert np.abs(gs[:, 1:3]).max() < 1e-6 and np.abs(gs[:, 3:]).max() < 1e-8
    if path == E18:  # a1_z and b1f_z are not free
        assert "a1_z" not in sol.parameters and "b1f_z" not in sol.parameters


def test_identifiable_centre_is_recovered(spec20):
    """A3 and A3f are fixed by the motion (the spherical pair's centre): the fit finds the published values."""
    res = solve_estimation(spec20)
    pub = read_parameter_table(ROOT / "data" / "ciszkiewicz2014_parameters.csv", "estimated20_mm")
    for n in ("a3_x", "a3_y", "a3_z", "a3f_x", "a3f_y", "a3f_z"):
        assert abs(res.parameters_mm[n] - pub[n]) < 1e-6


def test_multistart_reports_minima(spec20):
    problem = estimation_problem(spec20)
    problem.multistart = MultiStart(starts=2, seed=3, spread=0.3)
    sol = solve_nlp(build_nlp(problem))
    assert len(sol.starts) == 3
    assert 1 <= sol.distinct_minima <= 3


def test_registry_lists_estimation():
    assert "estimation" in registered_kinds()


def _write(tmp_path, text, name="p.toml"):
    (tmp_path / "data").mkdir(exist_ok=True)
    p = tmp_path / "problems"
    p.mkdir(exist_ok=True)
    shutil.copy(ROOT / "data" / "ciszkiewicz2014_reference20.csv", tmp_path / "data" / "ref.csv")
    (tmp_path / "urdf").mkdir(exist_ok=True)
    shutil.copy(ROOT / "urdf" / "ciszkiewicz2014_spherical.urdf", tmp_path / "urdf" / "m.urdf")
    f = p / name
    f.write_text(text)
    return f


BASE = """kind = "estimation"
mechanism = "../urdf/m.urdf"
[reference]
motion = "../data/ref.csv"
[parameters]
free = FREE
plus_minus_mm = 5
BOUNDS
[solver]
max_iter = MAXITER
"""


def _problem(free='["d11", "a1_x"]', bounds="", maxiter=200):
    return BASE.replace("FREE", free).replace("BOUNDS", bounds).replace("MAXITER", str(maxiter))


def test_unknown_parameter_is_named(tmp_path):
    f = _write(tmp_path, _problem('["d11", "a9_x"]'))
    with pytest.raises(ProblemFileError, match=r"parameters.free.*unknown parameter 'a9_x'; valid: .*a1_x"):
        load_estimation(f)


def test_bound_below_initial_value_is_named(tmp_path):
    f = _write(tmp_path, _problem(bounds="[parameters.bounds_mm]\nd11 = [37.0, 40.0]"))
    with pytest.raises(ProblemFileError, match=r"bounds_mm.d11.*lower bound 37 mm of 'd11' is above its initial value 36.6"):
        load_estimation(f)


def test_unknown_key_is_refused(tmp_path):
    f = _write(tmp_path, _problem() + "[objective]\nnormalize = 'range'\n")
    with pytest.raises(ProblemFileError, match=r"objective.normalize.*unknown key; valid here: .*normalise"):
        load_estimation(f)


def test_reference_with_nan_is_named(tmp_path):
    f = _write(tmp_path, _problem())
    ref = tmp_path / "data" / "ref.csv"
    lines = ref.read_text().splitlines()
    header = [ln for ln in lines if not ln.startswith("#")][0].split(",")
    k = next(i for i, ln in enumerate(lines) if ln.startswith("3,"))
    cells = lines[k].split(",")
    cells[header.index("beta_deg")] = "nan"
    cells[header.index("r11")] = "nan"
    lines[k] = ",".join(cells)
    ref.write_text("\n".join(lines) + "\n")
    with pytest.raises(DataError, match=r"ref.csv: row 5, column r11: value is nan"):
        load_estimation(f)


def test_cli_solve_writes_outputs(tmp_path):
    out = tmp_path / "out"
    assert main(["solve", str(E20), "--out", str(out), "--quiet"]) == 0
    r = json.loads((out / "result.json").read_text())
    for key in ("status", "objective", "iterations", "solve_time_s", "parameters", "initial_parameters", "rms_errors"):
        assert key in r
    assert r["status"] == "solved" and r["objective"] < 1e-8
    assert r["rms_errors"]["grood_suntay.beta"]["unit"] == "deg"
    assert r["rms_errors"]["grood_suntay.px"]["unit"] == "mm"
    for f in ("fitted.urdf", "motion.csv", "fit.png"):
        assert (out / f).stat().st_size > 0
    from kneeopt.model import load_mechanism
    from kneeopt.motion import Motion

    m = load_mechanism(out / "fitted.urdf")
    assert abs(m.parameter("d11").display_value - r["parameters"]["d11"]) < 1e-9
    assert len(Motion.from_csv(out / "motion.csv")) == 9


def test_ipopt_failure_exits_1_without_fit_files(tmp_path, capsys):
    f = _write(tmp_path, _problem(maxiter=1))
    out = tmp_path / "out"
    assert main(["solve", str(f), "--out", str(out), "--quiet"]) == 1
    r = json.loads((out / "failed" / "result.json").read_text())["run_result"]
    assert r["status"] != "solved" and "maximum iterations" in r["status"]
    assert sorted(p.name for p in out.iterdir()) == ["failed"]
    assert sorted(p.name for p in (out / "failed").iterdir()) == ["kneeopt-manifest.json", "result.json"]
    assert "the solve failed" in capsys.readouterr().err


def test_walker_problem(shared_data, tmp_path):
    spec = load_estimation(ROOT / "problems" / "ciszkiewicz2014_walker1988.toml")
    spec.multistart = MultiStart()
    res = solve_estimation(spec)
    assert res.solution.status == "solved"
    assert res.inside_bounds
    rms = res.solution.rms_errors
    assert set(rms) == {"grood_suntay.beta", "grood_suntay.gamma", "grood_suntay.px", "grood_suntay.py"}
    assert all(np.isfinite(v["value"]) for v in rms.values())
