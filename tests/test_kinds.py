"""Problem kinds in their own rooms: discovery, the shared [solver]/[multistart] reader, typed results,
one entry point, and an NLP layer that knows no kind."""

from __future__ import annotations

import ast
import json
from pathlib import Path

import numpy as np
import pytest

import kneeopt
from kneeopt.cli import main
from kneeopt.kinds.estimation import EstimationResult, load_estimation, solve_estimation
from kneeopt.kinds.registry import ProblemFileError, kind_modules, load_problem, registered_kinds
from kneeopt.kinds.settings import read_multistart, read_solver
from kneeopt.nlp.problem import MultiStart, SolverOptions

ROOT = Path(__file__).resolve().parents[1]
E20 = ROOT / "problems" / "ciszkiewicz2014_estimate20.toml"
SYN = ROOT / "problems" / "arredondo2019_synthetic.toml"


def _copy(tmp_path, src: Path, old: str, new: str, name: str = "problem.toml") -> Path:
    """A copy of a shipped problem file next to its own folders, with ``old`` replaced by ``new``."""
    text = src.read_text()
    assert old in text
    p = tmp_path / "problems" / name
    p.parent.mkdir(exist_ok=True)
    for d in ("urdf", "data"):
        if not (tmp_path / d).exists():
            (tmp_path / d).symlink_to(ROOT / d)
    p.write_text(text.replace(old, new, 1))
    return p


def _without_times(doc):
    if isinstance(doc, dict):
        return {k: _without_times(v) for k, v in doc.items() if not k.endswith("time_s")}
    if isinstance(doc, list):
        return [_without_times(v) for v in doc]
    return doc


def test_every_room_with_a_kind_module_is_registered():
    assert kind_modules() == ["kneeopt.kinds.estimation.kind", "kneeopt.kinds.knee4dof.kind", "kneeopt.kinds.markers.kind",
                              "kneeopt.kinds.study.kind", "kneeopt.kinds.subject.kind"]
    assert registered_kinds() == ["estimation", "knee4dof", "markers", "study", "subject"]


def test_nlp_layer_imports_no_kind_and_names_no_knee():
    """The generic layer imports nothing of kneeopt.kinds, and no module of it names the 4-DoF knee."""
    for path in sorted((ROOT / "kneeopt" / "nlp").glob("*.py")):
        tree = ast.parse(path.read_text())
        for node in ast.walk(tree):
            if isinstance(node, ast.ImportFrom):
                mod = "." * node.level + (node.module or "")
                assert "kinds" not in mod and "knee4dof" not in mod and "estimation" not in mod, (path.name, mod)
        assert "knee4dof" not in path.read_text().lower(), path.name


def test_kinds_import_no_view_and_no_face():
    for path in sorted((ROOT / "kneeopt" / "kinds").rglob("*.py")):
        text = path.read_text()
        for word in ("viz", "commands", "matplotlib", "meshcat", "kneeopt.api", "from ...api"):
            assert f"import {word}" not in text and f".{word} import" not in text, (path, word)


def test_one_solver_reader_with_each_kinds_defaults():
    est, k4 = load_problem(E20).spec, load_problem(SYN).spec
    assert est.options == SolverOptions(max_iter=500, tol=1e-12)
    # the 4-DoF kind's default tolerance is its own; the keys it reads are the shared ones
    assert k4.options.tol == 1e-16 and k4.options.max_iter == 3000
    assert k4.options.extra == {"mu_strategy": "adaptive", "nlp_scaling_method": "none"}
    assert est.multistart == MultiStart() and k4.multistart == MultiStart()


@pytest.mark.parametrize("src,anchor", [(E20, "tol = 1e-12"), (SYN, "tol = 1e-16")])
def test_both_kinds_refuse_the_same_solver_keys(tmp_path, src, anchor):
    p = _copy(tmp_path, src, anchor, anchor + "\nmax_iterations = 5")
    with pytest.raises(ProblemFileError, match=r"solver\.max_iterations.*unknown key; valid here: "
                                               r"constr_viol_tol, hessian, max_iter, mu_strategy, "
                                               r"nlp_scaling_method, print_level, tol"):
        load_problem(p)


def test_estimation_reads_the_ipopt_options_the_4dof_kind_reads(tmp_path):
    p = _copy(tmp_path, E20, "tol = 1e-12", 'tol = 1e-12\nmu_strategy = "adaptive"')
    assert load_problem(p).spec.options.extra == {"mu_strategy": "adaptive"}
    bad = _copy(tmp_path, E20, "tol = 1e-12", 'tol = 1e-12\nmu_strategy = "fast"', "bad.toml")
    with pytest.raises(ProblemFileError, match=r"solver\.mu_strategy.*'fast' is not valid; valid: monotone, adaptive"):
        load_problem(bad)


def test_reader_defaults_come_from_the_caller():
    from kneeopt.kinds.registry import Table

    t = Table({"tol": 1e-6}, Path("x.toml"), "solver")
    o = read_solver(t, SolverOptions(tol=1e-10, max_iter=7))
    assert (o.tol, o.max_iter) == (1e-6, 7)
    m = read_multistart(Table({"starts": 3}, Path("x.toml"), "multistart"), MultiStart(seed=9))
    assert (m.starts, m.seed) == (3, 9)
    with pytest.raises(ProblemFileError, match=r"x.toml: key 'multistart.spread': 2 is above the maximum 1"):
        read_multistart(Table({"spread": 2}, Path("x.toml"), "multistart"))


def test_translation_offset_is_a_field_of_the_result(tmp_path):
    """With a free offset, the typed result holds the three fitted offset variables; fixed: None."""
    p = _copy(tmp_path, E20, 'flexion_deg = [0, 10, 20, 30, 40, 50, 60, 70, 80]',
              'flexion_deg = [0, 10, 20, 30, 40, 50, 60, 70, 80]\ntranslation_offset = "free"\noffset_bound_mm = 3')
    res = solve_estimation(load_estimation(p))
    assert isinstance(res, EstimationResult) and res.status == "solved"
    aux = res.solution.auxiliary
    assert sorted(aux) == ["grood_suntay.offset_x", "grood_suntay.offset_y", "grood_suntay.offset_z"]
    np.testing.assert_array_equal(res.translation_offset_mm, [aux[f"grood_suntay.offset_{a}"] for a in "xyz"])
    assert np.all(np.abs(res.translation_offset_mm) <= 3 + 1e-9)
    fixed = solve_estimation(load_estimation(E20))
    assert fixed.translation_offset_mm is None
    # the typed fields are what result.json holds
    assert fixed.compare is not None and fixed.compare.label == "ciszkiewicz2014_parameters.csv:estimated20_mm"
    assert fixed.inside_bounds and set(fixed.parameters_mm) == set(fixed.bounds_mm)


def test_api_and_cli_write_the_same_result(tmp_path):
    """``kneeopt solve`` calls :func:`kneeopt.solve`: the same files, the same result.json but for timings."""
    api = kneeopt.solve(E20, tmp_path / "api")
    assert api.success and isinstance(api.result, EstimationResult)
    assert main(["solve", str(E20), "--out", str(tmp_path / "cli"), "--quiet"]) == 0
    names = sorted(p.name for p in (tmp_path / "api").iterdir())
    assert names == sorted(p.name for p in (tmp_path / "cli").iterdir())
    assert {"fit.png", "fitted.urdf", "motion.csv", "result.json"} <= set(names)
    a, c = (json.loads((tmp_path / d / "result.json").read_text()) for d in ("api", "cli"))
    assert _without_times(a) == _without_times(c)
    assert a["parameters"] == api.result.parameters_mm
    assert [str(f) for f in api.files] == [str(tmp_path / "api" / Path(f).name) for f in api.files]


def test_knee4dof_result_is_typed_and_its_writer_matches_it(tmp_path):
    from kneeopt.kinds.knee4dof.kind import Knee4dofResult

    rep = kneeopt.solve(SYN, tmp_path / "k4")
    assert rep.success
    res = rep.result
    assert isinstance(res, Knee4dofResult)
    doc = json.loads((tmp_path / "k4" / "result.json").read_text())
    assert doc["samples"] == len(res.goals) == len(res.flexion)
    np.testing.assert_allclose(doc["flexion_deg"], np.degrees(res.flexion), rtol=0, atol=1e-12)
    for lig, v in doc["ligaments"].items():
        np.testing.assert_allclose(v["femur_point_mm"], res.adjusted.femur[lig] * 1e3, rtol=0, atol=1e-12)
    assert doc["pose_error"]["nlp"]["worse_than_sequential_at"] == res.nlp_worse_than_sequential_at
    assert {"adjustment.png", "pose_error.png", "closest_poses.csv"} <= {p.name for p in (tmp_path / "k4").iterdir()}


def test_table_reads_typed_values_and_gives_an_absent_key_its_default():
    from kneeopt.kinds.registry import Table

    t = Table({"a": 2, "b": [1, 2.5], "c": "d.csv"}, Path("/p/x.toml"), "s")
    assert t.number("gone", None) is None and t.integer("gone", 5) == 5
    assert t.numbers("gone", [0.0]) == [0.0] and t.path_value("gone", None) is None
    a = t.number("a")
    assert a == 2.0 and isinstance(a, float) and t.integer("a", 7) == 2
    assert t.numbers("b") == [1.0, 2.5] and t.path_value("c") == Path("/p/d.csv")
    t.done()  # every key given was read
    with pytest.raises(ProblemFileError, match=r"x.toml: key 's.gone': missing"):
        t.number("gone")
    with pytest.raises(ProblemFileError, match=r"key 's.c': must be int or float, got str"):
        t.integer("c", 1)


def test_sensitivity_reads_the_problem_file_as_solve_does(tmp_path, monkeypatch):
    """``kneeopt sensitivity`` reads the file through the registry and runs :func:`kneeopt.api.sensitivity`."""
    import kneeopt.api
    from kneeopt.errors import DataError
    from kneeopt.kinds.registry import LoadedProblem

    with pytest.raises(ProblemFileError, match=r"arredondo2019_synthetic.toml: kind 'knee4dof' is not 'estimation'"):
        kneeopt.api.sensitivity(SYN, tmp_path / "s")
    assert not (tmp_path / "s").exists()
    seen = []

    def fake(problem, out_dir=None, **kw):
        seen.append((problem, kw))
        raise DataError("stopped here")

    monkeypatch.setattr(kneeopt.api, "sensitivity", fake)
    assert main(["sensitivity", str(E20), "--delta-mm", "0.5", "--out", str(tmp_path / "s")]) == 1
    (problem, kw), = seen
    assert isinstance(problem, LoadedProblem) and problem.kind.name == "estimation" and problem.source == E20
    assert kw["delta_mm"] == 0.5 and kw["against_nominal"] is False
