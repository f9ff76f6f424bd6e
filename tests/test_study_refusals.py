"""Studies refuse when read what they cannot run: each refusal names the file and the key, and comes before
any task runs (no output folder, no task store)."""

from __future__ import annotations

import tracemalloc
from pathlib import Path

import pytest

import kneeopt
from kneeopt.kinds.registry import ProblemFileError, load_problem
from kneeopt.kinds.study import spec as study_spec
from kneeopt.kinds.study.spec import MAX_TASKS, task_count

ROOT = Path(__file__).resolve().parents[1]
E20 = ROOT / "problems" / "ciszkiewicz2014_estimate20.toml"
E18 = ROOT / "problems" / "ciszkiewicz2014_estimate18.toml"
SYN = ROOT / "problems" / "arredondo2019_synthetic.toml"


def study(base: Path | str, task: str = "sweep", design: str = 'kind = "monte_carlo"\nsamples = 2',
          top: str = "", extra: str = "") -> str:
    return f'kind = "study"\nbase = "{base}"\ntask = "{task}"\n{top}\n[design]\n{design}\n{extra}'


def grid(values: str, base: Path = E18) -> str:
    return study(base, "solve", 'kind = "grid"', extra=f"[design.values]\n{values}\n")


def write(tmp: Path, name: str, text: str) -> Path:
    p = tmp / name
    p.write_text(text)
    return p


def refused(path: Path, tmp: Path, *expect: str) -> str:
    """Solve the study ``path``: refused with a ProblemFileError naming the file and each of ``expect``, before
    any output folder (and so any task store) exists."""
    out = tmp / "out"
    with pytest.raises(ProblemFileError) as info:
        kneeopt.solve(path, out)
    msg = str(info.value)
    assert msg.startswith(f"{path}: key '"), msg
    for s in expect:
        assert s in msg, (s, msg)
    assert not out.exists() and not (out / "tasks").exists()
    return msg


# ---------------------------------------------------------------------------------------------- the base


def test_a_study_that_is_its_own_base(tmp_path):
    p = write(tmp_path, "self.toml", study("self.toml"))
    refused(p, tmp_path, "key 'base'", "this study itself", "self.toml")


def test_its_own_base_spelt_another_way(tmp_path):
    (tmp_path / "sub").mkdir()
    (tmp_path / "link.toml").symlink_to(tmp_path / "self.toml")
    p = write(tmp_path, "self.toml", study("./sub/../link.toml"))
    refused(p, tmp_path, "key 'base'", "this study itself")


def test_two_studies_naming_each_other(tmp_path):
    a = write(tmp_path, "a.toml", study("b.toml"))
    write(tmp_path, "b.toml", study("a.toml"))
    msg = refused(a, tmp_path, "key 'base'", "cycle")
    assert f"{tmp_path / 'a.toml'} -> {tmp_path / 'b.toml'} -> {tmp_path / 'a.toml'}" in msg


def test_a_cycle_further_along(tmp_path):
    a = write(tmp_path, "a.toml", study("b.toml"))
    write(tmp_path, "b.toml", study("c.toml"))
    write(tmp_path, "c.toml", study("b.toml"))
    msg = refused(a, tmp_path, "cycle")
    assert " -> ".join(str(tmp_path / n) for n in ("a.toml", "b.toml", "c.toml", "b.toml")) in msg


def test_a_base_that_is_another_study(tmp_path):
    a = write(tmp_path, "a.toml", study("b.toml"))
    write(tmp_path, "b.toml", study(E20))
    refused(a, tmp_path, "key 'base'", f"{tmp_path / 'b.toml'} is a study", "not another study")


# ---------------------------------------------------------------------------------------------- outputs


@pytest.mark.parametrize("outputs, key, words", [
    ("flexion_deg = [30, 100]", "outputs.flexion_deg", ["100 deg is outside", "0..80 deg"]),
    ("flexion_deg = [-10]", "outputs.flexion_deg", ["-10 deg is outside", "0..80 deg"]),
    ("flexion_deg = [35]", "outputs.flexion_deg", ["no reference pose at 35 deg", "0, 10, 20"]),
    ("objective_flexion_deg = [20, 90]", "outputs.objective_flexion_deg", ["90 deg is outside"]),
    ("objective_flexion_deg = [30]", "outputs.objective_flexion_deg", ["at least two poses"]),
    ("objective_flexion_deg = []", "outputs.objective_flexion_deg", ["at least two poses"]),
])
def test_outputs_off_the_base_poses(tmp_path, outputs, key, words):
    p = write(tmp_path, "s.toml", study(E20, extra=f"[outputs]\n{outputs}\n"))
    refused(p, tmp_path, f"key '{key}'", *words)


def test_outputs_at_the_base_poses_are_read():
    lp = load_problem(ROOT / "problems" / "ciszkiewicz2014_monte_carlo.toml")
    assert lp.spec.flexion_deg == (30.0, 60.0) and lp.spec.objective_flexion_deg == (20, 30, 40, 50, 60, 70)


# ---------------------------------------------------------------------------------------------- grid keys


@pytest.mark.parametrize("values, words", [
    ('"solver.tolerance" = [1e-8, 1e-10]', ['"solver.tolerance"', "did you mean 'solver.tol'", "valid in [solver]",
                                           "max_iter"]),
    ('"solvr.tol" = [1e-8]', ['"solvr.tol"', "did you mean 'solver.tol'", "valid in the top level", "mechanism"]),
    ('"solver.tol.x" = [1]', ['"solver.tol.x"', "'solver.tol' is a value", "not a table"]),
    ('"kind" = ["study"]', ["cannot change the kind"]),
    ('"solver..tol" = [1e-8]', ["an empty part"]),
    ('"objective.weights.alpah" = [1.0]', ['"objective.weights.alpah"', "unknown quantity", "alpha"]),
])
def test_grid_keys_the_base_does_not_read(tmp_path, values, words):
    p = write(tmp_path, "g.toml", grid(values))
    refused(p, tmp_path, "key 'design.values'", *words)


def test_a_grid_key_the_base_file_lacks_but_its_kind_reads_is_taken(tmp_path):
    """'solver.print_level' is absent from the base file, 'parameters.bounds_mm.d11' a new entry of a table of names:
    both are read by the kind, so the study loads; a refused value is left to its task."""
    p = write(tmp_path, "g.toml", grid('"solver.print_level" = [0]\n"parameters.bounds_mm.d11" = [[33.0, 40.0]]\n'
                                       '"solver.hessian" = ["exact", "bogus"]'))
    spec = load_problem(p).spec
    assert list(spec.design.values) == ["solver.print_level", "parameters.bounds_mm.d11", "solver.hessian"]


# ---------------------------------------------------------------------------------------------- the design


def test_the_task_count_is_the_designs_arithmetic():
    d = study_spec.Design("saltelli", samples=64, parameters=tuple(f"p{i}" for i in range(20)))
    assert task_count(d) == 64 * 42
    assert task_count(study_spec.Design("grid", values={"a": [1, 2, 3], "b": [1, 2]})) == 6
    assert task_count(study_spec.Design("bootstrap", samples=7)) == 7


@pytest.mark.parametrize("design, key, n", [
    ('kind = "saltelli"\nsamples = 10000000', "design.samples", 420_000_000),
    ('kind = "monte_carlo"\nsamples = 10000000', "design.samples", 10_000_000),
    ('kind = "monte_carlo"\nsamples = 1000000000000000', "design.samples", 10**15),
    ('kind = "monte_carlo"\nsamples = 100001', "design.samples", MAX_TASKS + 1),
])
def test_too_many_tasks_refused_before_anything_is_made(tmp_path, design, key, n):
    p = write(tmp_path, "big.toml", study(E20, design=design))
    tracemalloc.start()
    try:
        msg = refused(p, tmp_path, f"key '{key}'", f"makes {n} tasks", f"max_tasks = {MAX_TASKS}")
        _, peak = tracemalloc.get_traced_memory()
    finally:
        tracemalloc.stop()
    assert "raise max_tasks" in msg
    assert peak < 100e6, peak   # reading the study and its base, not the task table


def test_a_grid_too_large(tmp_path):
    many = ", ".join(str(i) for i in range(100))
    values = "\n".join(f'"solver.{k}" = [{many}]' for k in ("max_iter", "print_level", "tol"))
    p = write(tmp_path, "g.toml", grid(values))
    refused(p, tmp_path, "key 'design.values'", "makes 1000000 tasks", "100 x 100 x 100")


def test_max_tasks_raises_and_lowers_the_most(tmp_path):
    low = write(tmp_path, "low.toml", study(E20, top="max_tasks = 2", design='kind = "monte_carlo"\nsamples = 3'))
    refused(low, tmp_path, "key 'design.samples'", "makes 3 tasks", "max_tasks = 2;")
    high = write(tmp_path, "high.toml", study(E20, top=f"max_tasks = {MAX_TASKS + 1}",
                                              design=f'kind = "monte_carlo"\nsamples = {MAX_TASKS + 1}'))
    assert load_problem(high).spec.design.samples == MAX_TASKS + 1
    bad = write(tmp_path, "bad.toml", study(E20, top="max_tasks = 0"))
    refused(bad, tmp_path, "key 'max_tasks'")


# ---------------------------------------------------------------------------------------------- the distribution


@pytest.mark.parametrize("design, key, words", [
    ('kind = "monte_carlo"\nsamples = 2\nsd = 1.0', "design.sd", ["unknown key", "sd_mm", "did you mean 'sd_mm'"]),
    ('kind = "saltelli"\nsamples = 2\nparameter = ["d11"]', "design.parameter",
     ["unknown key", "did you mean 'parameters'"]),
    ('kind = "monte_carlo"\nsamples = 2\nparameters = ["d1l"]', "design.parameters",
     ["'d1l'", "did you mean 'd11'", "valid: "]),
    ('kind = "monte_carlo"\nsamples = 2\nspread = 0.5', "design.spread", ["unknown key", "kind, parameters, samples, sd_mm"]),
])
def test_unknown_keys_of_a_distribution(tmp_path, design, key, words):
    p = write(tmp_path, "d.toml", study(E20, design=design))
    refused(p, tmp_path, f"key '{key}'", *words)


def test_a_worker_reading_the_study_by_its_path_refuses_the_same(tmp_path):
    """Workers of a cluster read the study by its path: a cycle is refused there too, not a recursion."""
    from kneeopt.kinds.study.tasks import Task, execute_task

    a = write(tmp_path, "a.toml", study("b.toml"))
    write(tmp_path, "b.toml", study("a.toml"))
    rec = execute_task(str(a), "0" * 64, Task(0, {"delta_mm": [0.0]}))
    assert rec["outcome"] == "failed" and "ProblemFileError" in rec["error"] and "cycle" in rec["error"]


def test_grid_values_the_base_refuses_fail_their_tasks_and_the_status_names_the_first(tmp_path):
    """A value (not a key) the base's kind refuses is each task's failure, recorded; when every task failed the
    study's status gives the first error, not only the count."""
    p = write(tmp_path, "g.toml", grid('"mechanism" = ["nothing.urdf", "none.urdf"]'))
    res = kneeopt.solve(p, tmp_path / "out")
    t = res.result.table
    assert list(t["outcome"]) == ["failed", "failed"]
    assert "nothing.urdf" in t["error"][0] and "none.urdf" in t["error"][1]
    assert res.status.startswith("all 2 tasks failed (the first: task 0: ProblemFileError: ")
    assert "key 'mechanism'" in res.status and "nothing.urdf" in res.status


def test_a_saltelli_n_not_a_power_of_two_is_said_once_when_read(tmp_path):
    import warnings

    from kneeopt.errors import KneeoptWarning

    p = write(tmp_path, "s3.toml", study(E20, design='kind = "saltelli"\nsamples = 3\nparameters = ["d11"]'))
    with pytest.warns(KneeoptWarning, match=r"key 'design.samples': Saltelli's N = 3 is not a power of 2.*N = 2 or 4"):
        spec = load_problem(p).spec
    from kneeopt.kinds.study.tasks import make_tasks

    with warnings.catch_warnings():
        warnings.simplefilter("error")          # SALib's own warning is not repeated when the tasks are made
        assert len(make_tasks(spec)) == 3 * 4
    p4 = write(tmp_path, "s4.toml", study(E20, design='kind = "saltelli"\nsamples = 4\nparameters = ["d11"]'))
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        load_problem(p4)
