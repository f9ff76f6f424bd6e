"""A corpus of damaged and adversarial study files, each run through the CLI in-process.

Every case is ``kneeopt solve STUDY.toml --out DIR --workers 0``. A case is either refused (exit 1, one
stderr line ``kneeopt solve: error: ...`` naming the study file and the key, no traceback, no output folder:
refused when read, before any task ran) or, where the damage leaves a valid study, run to the right answer
(exit 0 and the task table of the undamaged study, to 1e-12).
"""

from __future__ import annotations

import signal
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pytest
from helpers import assert_one_error_line

from kneeopt.cli import main
from kneeopt.kinds.registry import load_problem
from kneeopt.kinds.study.store import TaskStore

ROOT = Path(__file__).resolve().parents[1]
E20 = ROOT / "problems" / "ciszkiewicz2014_estimate20.toml"
E18 = ROOT / "problems" / "ciszkiewicz2014_estimate18.toml"
SYN = ROOT / "problems" / "arredondo2019_synthetic.toml"
BINARY = bytes(range(256)) * 4


def study(base: str | Path = E20, *, task: str = "sweep", design: str = 'kind = "monte_carlo"\nsamples = 2',
          top: str = "", extra: str = "") -> str:
    return f'kind = "study"\nbase = "{base}"\ntask = "{task}"\nseed = 3\n{top}\n[design]\n{design}\n{extra}'


def grid(values: str, base: Path = E18) -> str:
    return study(base, task="solve", design='kind = "grid"', extra=f"[design.values]\n{values}\n")


def outputs(text: str) -> str:
    return study(extra=f"[outputs]\n{text}\n")


#: the undamaged study of the harmless cases
CLEAN = outputs("flexion_deg = [30, 60]")


@dataclass
class Case:
    cid: str
    text: str | Callable[[Path], str]   # the study file, or a function of the case's folder making its files
    expect: tuple[str, ...] = ()         # substrings of the error line besides the file name
    harmless: bool = False


CASES: list[Case] = []


def refused(cid: str, text, *expect: str) -> None:
    CASES.append(Case(cid, text, expect))


def harmless(cid: str, text) -> None:
    CASES.append(Case(cid, text, harmless=True))


def in_dir(**files: str | bytes) -> Callable[[Path], str]:
    """Files beside the study (name -> content); the study is the file named 'study'."""
    def make(tmp: Path) -> str:
        for name, content in files.items():
            if name == "study":
                continue
            p = tmp / f"{name}.toml" if name != "dir" else tmp / "a_dir"
            if name == "dir":
                p.mkdir()
            elif isinstance(content, bytes):
                p.write_bytes(content)
            else:
                p.write_text(content)
        text = files["study"]
        assert isinstance(text, str)
        return text
    return make


# ---------------------------------------------------------------------------------------------- the base
refused("base_itself", study("c_base_itself.toml"), "key 'base'", "this study itself")
refused("base_itself_other_spelling", lambda tmp: (tmp / "sub").mkdir() or study("./sub/../c_base_itself_other_spelling.toml"),
        "key 'base'", "this study itself")
refused("base_two_studies_naming_each_other", in_dir(study=study("b.toml"), b=study("c_base_two_studies_naming_each_other.toml")),
        "key 'base'", "cycle", "b.toml -> ")
refused("base_cycle_further_along", in_dir(study=study("b.toml"), b=study("c.toml"), c=study("b.toml")),
        "key 'base'", "cycle", "b.toml -> ", "c.toml -> ")
refused("base_another_study", in_dir(study=study("b.toml"), b=study(E20)), "key 'base'", "is a study")
refused("base_missing", study("nothing.toml"), "key 'base'", "no problem file")
refused("base_a_folder", in_dir(study=study("a_dir"), dir=""), "key 'base'", "no problem file")
refused("base_binary", in_dir(study=study("b.toml"), b=BINARY), "key 'base'")
refused("base_no_kind", in_dir(study=study("b.toml"), b='name = "x"\n'), "key 'base'", "key 'kind'")
refused("base_damaged", in_dir(study=study("b.toml"), b=E20.read_text().replace("[solver]", "[solver]\ncolour = 1")
                                                                     .replace('"../', f'"{ROOT}/')),
        "key 'base'", "colour")
refused("base_not_text", 'kind = "study"\nbase = 3\ntask = "sweep"\n[design]\nkind = "monte_carlo"\nsamples = 2\n',
        "key 'base'")
# ---------------------------------------------------------------------------------------------- outputs
refused("outputs_beyond_the_range", outputs("flexion_deg = [30, 100]"), "key 'outputs.flexion_deg'", "100 deg is outside",
        "0..80 deg")
refused("outputs_below_the_range", outputs("flexion_deg = [-5]"), "key 'outputs.flexion_deg'", "-5 deg is outside")
refused("outputs_between_poses", outputs("flexion_deg = [35]"), "key 'outputs.flexion_deg'", "no reference pose at 35 deg")
refused("outputs_objective_beyond", outputs("objective_flexion_deg = [20, 30, 120]"),
        "key 'outputs.objective_flexion_deg'", "120 deg is outside")
refused("outputs_objective_one_pose", outputs("objective_flexion_deg = [30, 30]"),
        "key 'outputs.objective_flexion_deg'", "two poses")
refused("outputs_not_numbers", outputs('flexion_deg = ["30"]'), "key 'outputs.flexion_deg'", "not a number")
refused("outputs_nan", outputs("flexion_deg = [nan]"), "key 'outputs.flexion_deg'", "finite")
refused("outputs_unknown_key", outputs("flexion = [30]"), "key 'outputs.flexion'", "did you mean 'flexion_deg'")
refused("outputs_for_recovery", study(task="recovery", design='kind = "subjects"\nsamples = 2',
                                      extra="[outputs]\nflexion_deg = [30]\n"), "key 'outputs'", "only task 'sweep'")
# ---------------------------------------------------------------------------------------------- grid keys
refused("grid_unknown_key", grid('"solver.tolerance" = [1e-8, 1e-10]'), "key 'design.values'", '"solver.tolerance"',
        "did you mean 'solver.tol'")
refused("grid_unknown_table", grid('"solvr.tol" = [1e-8]'), "key 'design.values'", '"solvr.tol"', "did you mean 'solver.tol'")
refused("grid_key_under_a_value", grid('"solver.tol.x" = [1]'), "key 'design.values'", "'solver.tol' is a value")
refused("grid_the_kind", grid('"kind" = ["knee4dof"]'), "key 'design.values'", "cannot change the kind")
refused("grid_empty_part", grid('"solver." = [1]'), "key 'design.values'", "empty part")
refused("grid_unknown_quantity", grid('"objective.weights.alpah" = [1.0]'), "key 'design.values'", "unknown quantity")
refused("grid_unknown_parameter", grid('"parameters.initial_mm.d99" = [1.0]'), "key 'design.values'",
        '"parameters.initial_mm.d99"', "unknown parameter 'd99'")
refused("grid_no_value", grid('"solver.tol" = []'), "key 'design.values.solver.tol'", "no value")
refused("grid_value_not_a_list", grid('"solver.tol" = 1e-8'), "key 'design.values.solver.tol'", "must be list")
refused("grid_no_key", study(E18, task="solve", design='kind = "grid"\n[design.values]'), "key 'design.values'",
        "at least one key")
refused("grid_too_large", grid("\n".join(f'"solver.{k}" = [{", ".join(map(str, range(60)))}]'
                                        for k in ("max_iter", "print_level", "tol"))),
        "key 'design.values'", "makes 216000 tasks", "60 x 60 x 60")
# ---------------------------------------------------------------------------------------------- the design
refused("samples_1e7_saltelli", study(design='kind = "saltelli"\nsamples = 10000000'), "key 'design.samples'",
        "makes 420000000 tasks", "max_tasks = 100000")
refused("samples_1e7_monte_carlo", study(design='kind = "monte_carlo"\nsamples = 10000000'), "key 'design.samples'",
        "makes 10000000 tasks")
refused("samples_1e7_bootstrap", study(SYN, task="bootstrap", design='kind = "bootstrap"\nsamples = 10000000'),
        "key 'design.samples'", "makes 10000000 tasks")
refused("samples_1e7_subjects", study(task="recovery", design='kind = "subjects"\nsamples = 10000000'),
        "key 'design.samples'", "makes 10000000 tasks")
refused("samples_largest_toml_integer", study(design='kind = "monte_carlo"\nsamples = 9223372036854775807'),
        "key 'design.samples'", "makes 9223372036854775807 tasks")
refused("samples_zero", study(design='kind = "monte_carlo"\nsamples = 0'), "key 'design.samples'", "below the minimum")
refused("samples_fraction", study(design='kind = "monte_carlo"\nsamples = 2.5'), "key 'design.samples'", "whole number")
refused("samples_text", study(design='kind = "monte_carlo"\nsamples = "2"'), "key 'design.samples'", "must be")
refused("max_tasks_below_the_design", study(top="max_tasks = 1"), "key 'design.samples'", "max_tasks = 1;")
refused("max_tasks_zero", study(top="max_tasks = 0"), "key 'max_tasks'", "below the minimum")
refused("max_tasks_text", study(top='max_tasks = "many"'), "key 'max_tasks'")
refused("design_missing", f'kind = "study"\nbase = "{E20}"\ntask = "sweep"\n', "key 'design'", "missing")
refused("design_unknown_kind", study(design='kind = "latin"\nsamples = 2'), "key 'design.kind'", "saltelli")
refused("design_not_for_the_task", study(design='kind = "grid"\n[design.values]\n"solver.tol" = [1e-8]'),
        "key 'design.kind'", "takes design saltelli or monte_carlo")
refused("task_unknown", study(task="fit"), "key 'task'", "sweep")
refused("task_needs_another_base", study(task="bootstrap", design='kind = "bootstrap"\nsamples = 2'), "key 'task'",
        "'knee4dof'")
refused("seed_negative", study().replace("seed = 3", "seed = -1"), "key 'seed'")
refused("batch_zero", study(top="batch = 0"), "key 'batch'")
refused("top_unknown_key", study(top="colour = 1"), "key 'colour'", "unknown key")
refused("notes_not_text", study(extra="[notes]\nwhy = 3\n"), "key 'notes.why'", "must be str")
# ---------------------------------------------------------------------------------------------- the distribution
refused("sd_zero", study(design='kind = "monte_carlo"\nsamples = 2\nsd_mm = 0'), "key 'design.sd_mm'", "positive")
refused("sd_negative", study(design='kind = "monte_carlo"\nsamples = 2\nsd_mm = -1'), "key 'design.sd_mm'")
refused("sd_infinite", study(design='kind = "monte_carlo"\nsamples = 2\nsd_mm = inf'), "key 'design.sd_mm'", "finite")
refused("sd_unknown_key", study(design='kind = "monte_carlo"\nsamples = 2\nsd = 1.0'), "key 'design.sd'",
        "did you mean 'sd_mm'")
refused("distribution_spread_for_monte_carlo", study(design='kind = "monte_carlo"\nsamples = 2\nspread = 0.5'),
        "key 'design.spread'", "unknown key")
refused("parameters_misspelt", study(design='kind = "monte_carlo"\nsamples = 2\nparameters = ["d1l"]'),
        "key 'design.parameters'", "did you mean 'd11'")
refused("parameters_empty", study(design='kind = "monte_carlo"\nsamples = 2\nparameters = []'), "key 'design.parameters'")
refused("parameters_twice", study(design='kind = "monte_carlo"\nsamples = 2\nparameters = ["d11", "d11"]'),
        "key 'design.parameters'", "once")
refused("parameters_not_names", study(design='kind = "monte_carlo"\nsamples = 2\nparameters = [11]'),
        "key 'design.parameters'")
refused("spread_beyond_the_bounds", study(task="recovery", design='kind = "subjects"\nsamples = 2\nspread = 2'),
        "key 'design.spread'", "above the maximum")
# ---------------------------------------------------------------------------------------------- harmless
harmless("outputs_a_hair_off_a_pose", outputs("flexion_deg = [30.0000000001, 60]"))
harmless("base_spelt_another_way", CLEAN.replace(f'"{E20}"', f'"{E20.parent}/../problems/./{E20.name}"'))
harmless("max_tasks_raised", outputs("flexion_deg = [30, 60]").replace("seed = 3", "seed = 3\nmax_tasks = 10000000"))
harmless("max_tasks_exactly_the_design", outputs("flexion_deg = [30, 60]").replace("seed = 3", "seed = 3\nmax_tasks = 2"))


# ---------------------------------------------------------------------------------------------- the runner


class Hang(Exception):
    pass


def _alarm(signum, frame):  # pragma: no cover - only when a case hangs
    raise Hang("the case ran for more than 120 s")


def run_study(path: Path, out: Path, capsys) -> tuple[int, str, str]:
    old = signal.signal(signal.SIGALRM, _alarm)
    signal.alarm(120)
    try:
        try:
            code = main(["solve", str(path), "--out", str(out), "--workers", "0", "--quiet"])
        except SystemExit as exc:
            code = exc.code
    finally:
        signal.alarm(0)
        signal.signal(signal.SIGALRM, old)
    o, e = capsys.readouterr()
    return code, o, e


def task_numbers(path: Path, out: Path) -> dict[str, np.ndarray]:
    table = TaskStore(out, "", load_problem(path).spec.fingerprint).read()
    return {k: v for k, v in table.items() if v.dtype != object and k not in ("time_s", "solve_time_s")}


@pytest.fixture(scope="module")
def clean_tasks(tmp_path_factory) -> dict[str, np.ndarray]:
    tmp = tmp_path_factory.mktemp("clean")
    path = tmp / "clean.toml"
    path.write_text(CLEAN)
    assert main(["solve", str(path), "--out", str(tmp / "out"), "--workers", "0", "--quiet"]) == 0
    return task_numbers(path, tmp / "out")


@pytest.mark.parametrize("c", CASES, ids=[c.cid for c in CASES])
def test_damaged_study(c: Case, tmp_path, capsys, request):
    path = tmp_path / f"c_{c.cid}.toml"
    text = c.text(tmp_path) if callable(c.text) else c.text
    path.write_text(text)
    out = tmp_path / "out"
    code, o, err = run_study(path, out, capsys)
    assert "Traceback" not in err
    if c.harmless:
        assert code == 0, err
        got, want = task_numbers(path, out), request.getfixturevalue("clean_tasks")
        assert got.keys() == want.keys() and len(got["task_id"]) == 2
        for k in want:
            f = np.isfinite(want[k])
            assert (np.isfinite(got[k]) == f).all() and np.allclose(got[k][f], want[k][f], rtol=0, atol=1e-12), k
        return
    line = assert_one_error_line("solve", code, o, err, c.expect, warnings=False)
    assert line.startswith(f"kneeopt solve: error: {path}: "), line
    assert not out.exists(), "refused after the output folder was made"


def test_corpus_size():
    assert len(CASES) >= 25 and len({c.cid for c in CASES}) == len(CASES)
    assert sum(c.harmless for c in CASES) >= 3
