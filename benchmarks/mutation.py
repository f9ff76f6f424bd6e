"""Mutation score of kneeopt: how many plausible one-line bugs fail a test.

Mutates a copy of the tree in a temporary folder (the working tree is never mutated) with
cosmic-ray's operators (``pip install -e ".[mutation]"``), over every module of the package,
and prints the score killed / (killed + survived + timeouts) with the surviving mutants
(file:line and diff).

    python benchmarks/mutation.py --sample 40 --seed 0      # a seeded sample over the whole package
    python benchmarks/mutation.py --map-tests tests/test_closures.py tests/test_coupling.py
    python benchmarks/mutation.py --map-tests all --build-map   # the full map: one suite run (long)
    python benchmarks/mutation.py --rev a196f88                 # the tree of a commit (its own tests)
    python benchmarks/mutation.py --modules kinematics/closures --sample 0 --jobs 2

Which tests judge a mutant comes from what the tests execute, not from a list kept by hand:
a *coverage map* records, for every line of ``kneeopt/``, the tests (pytest node ids) that
executed it, with each test's outcome and duration. A mutant runs the tests that execute its
line (fastest first, ``pytest -x``) and is killed when any of them fails; the failing test is
then run again without the mutant, and if it fails there too (a test upset by the machine, not by
the mutant) the mutant is *flaky*, listed apart and left out of the score. A line outside every
function (a module constant, a default in a class body) runs at import, before any test, so
its mutants run every mapped test that executes the module. A mutant whose line no mapped test
executes is *not covered*: with the full map (``--map-tests all``) it is a survivor and counted
as one; with a map of some test files only, it is listed apart, as the map cannot say whether
the rest of the suite runs it. Code that the tests run only in a child process (a CLI run with
``subprocess``, the OpenSim worker) is not in the map.

The map costs one run of its test files under coverage (the whole suite: about 40 min on 2
cores, and more under coverage). It is built once and cached in ``.mutation-map/``, keyed by
the contents of ``kneeopt/`` and ``tests/`` and the test files mapped; ``--build-map`` builds it
anew. Tests that fail or are skipped in the map's run judge no mutant.

Each mutant's tests run with a timeout of ``--timeout`` seconds plus three times their duration
in the map's run; a mutant that makes them hang counts as a timeout, which the score does not
count as killed. Only *plausible* operators are used (``PLAUSIBLE``: + - * / swapped,
comparisons flipped or loosened, a sign dropped, a condition negated, True/False, and/or, a
number moved by one, a loop skipped, break/continue); operators that write code nobody would
write (bit shifts, ``is`` for ``<``, ``~x``) are left out, as they only inflate the score.

The sample (``--sample``, ``--seed``) takes the mutants with the smallest keys, a mutant's key
being a hash of the seed, its file, the text of its line and its operator, so two trees with
the same code get the same sample, and a change in one module changes only that module's
mutants. ``EQUIVALENT`` lists mutants judged unable to change behaviour, with the reason; they
are reported apart and left out of the score. Set ``KNEEOPT_SHARED_DATA`` as for the suite.
"""

from __future__ import annotations

import argparse
import ast
import difflib
import hashlib
import json
import math
import os
import queue
import re
import shutil
import subprocess
import sys
import tempfile
import threading
import time
from collections.abc import Iterable
from dataclasses import dataclass, field
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
PACKAGE = "kneeopt"
MAP_DIR = ROOT / ".mutation-map"
#: environment variable naming the file the coverage-map plugin writes (set only for the map's run)
MAP_ENV = "KNEEOPT_MUTATION_MAP"

PLAUSIBLE = re.compile(
    r"core/("
    r"ReplaceBinaryOperator_(Add|Sub|Mul|Div)_(Add|Sub|Mul|Div)"
    r"|ReplaceComparisonOperator_(Eq|NotEq|Lt|LtE|Gt|GtE)_(Eq|NotEq|Lt|LtE|Gt|GtE)"
    r"|ReplaceUnaryOperator_USub_UAdd|ReplaceUnaryOperator_Delete_USub"
    r"|AddNot|ReplaceTrueWithFalse|ReplaceFalseWithTrue|ReplaceAndWithOr|ReplaceOrWithAnd"
    r"|ReplaceBreakWithContinue|ReplaceContinueWithBreak|NumberReplacer|ZeroIterationForLoop"
    r")$"
)

# (module path, source line, mutated line), both stripped -> why the mutant cannot change behaviour
_ONE_COORD = ("no Pinocchio joint that kneeopt builds has one velocity and more (or fewer) than one coordinate "
              "(continuous joints are built with one), so the test gives the same answer")
EQUIVALENT: dict[tuple[str, str, str], str] = {
    ("kneeopt/kinematics/drivers.py",
     "joints = [n for n, js in mech.pinocchio.joints.items() if js.nv == 1 and js.nq == 1]",
     "joints = [n for n, js in mech.pinocchio.joints.items() if js.nv == 1 and js.nq >= 1]"): _ONE_COORD,
    ("kneeopt/kinematics/drivers.py",
     "joints = [n for n, js in mech.pinocchio.joints.items() if js.nv == 1 and js.nq == 1]",
     "joints = [n for n, js in mech.pinocchio.joints.items() if js.nv == 1 and js.nq <= 1]"): _ONE_COORD,
    ("kneeopt/nlp/expressions.py", "if js is not None and js.nq == 1 and js.nv == 1:",
     "if js is not None and js.nq == 1 and js.nv <= 1:"): _ONE_COORD,
    ("kneeopt/nlp/expressions.py", "if js is not None and js.nq == 1 and js.nv == 1:",
     "if js is not None and js.nq == 1 and js.nv >= 1:"): _ONE_COORD,
    ("kneeopt/nlp/expressions.py",
     "valid = [d.name for d in mech.drivers] + [n for n, s in pin_joints.items() if s.nq == 1 and s.nv == 1]",
     "valid = [d.name for d in mech.drivers] + [n for n, s in pin_joints.items() if s.nq == 1 or s.nv == 1]"):
        _ONE_COORD,
    ("kneeopt/nlp/expressions.py", 'if c.kind == "coincident":', 'if c.kind <= "coincident":'):
        "the loader admits only 'coincident' < 'distance' < 'sphere_plane', so <= picks the same kind",
    ("kneeopt/nlp/expressions.py", 'if c.kind == "distance":', 'if c.kind <= "distance":'):
        "past the coincident case only 'distance' and 'sphere_plane' remain, and only 'distance' is <= it",
    ("kneeopt/nlp/problem.py", 'pk = [k for k, v in enumerate(built.variables) if v.kind == "parameter"]',
     'pk = [k for k, v in enumerate(built.variables) if v.kind >= "parameter"]'):
        "the other kinds, 'auxiliary' and 'configuration', sort before 'parameter'",
    ("kneeopt/model/urdf.py", "unreachable = set(link_names) - {roots[0]} - {j.child for j in ordered}",
     "unreachable = set(link_names) - {roots[ -1]} - {j.child for j in ordered}"):
        "exactly one root is left at this point (checked just above), so roots[-1] is roots[0]",
    ("kneeopt/geometry/transforms.py", "A = np.asarray(poses_a, dtype=float).reshape(-1, 4, 4)",
     "A = np.asarray(poses_a, dtype=float).reshape(- 2, 4, 4)"):
        "numpy takes any negative size as the unknown dimension, as -1",
    ("kneeopt/geometry/transforms.py", "B = np.asarray(poses_b, dtype=float).reshape(-1, 4, 4)",
     "B = np.asarray(poses_b, dtype=float).reshape(- 2, 4, 4)"):
        "numpy takes any negative size as the unknown dimension, as -1",
    ("kneeopt/nlp/terms.py", "if not np.isfinite(z) or z <= 1e-12:", "if not np.isfinite(z) or z < 1e-12:"):
        "differs only for a reference range of exactly 1e-12 (deg or mm)",
    ("kneeopt/kinematics/drivers.py",
     "joints = [n for n, js in mech.pinocchio.joints.items() if js.nv == 1 and js.nq == 1]",
     "joints = [n for n, js in mech.pinocchio.joints.items() if js.nv == 1 or js.nq == 1]"): _ONE_COORD,
    ("kneeopt/kinematics/drivers.py", "if js is not None and js.nv == 1 and js.nq == 1:",
     "if js is not None and js.nv <= 1 and js.nq == 1:"): _ONE_COORD,
    ("kneeopt/kinematics/drivers.py", "angle = np.arctan2(s[:, 0], c[:, 0])", "angle = np.arctan2(s[:, -1], c[:, 0])"):
        "s has one column, so column -1 is column 0",
    ("kneeopt/kinematics/solver.py", "failed[idx[grow[idx] >= 4]] = True", "failed[idx[grow[idx] == 4]] = True"):
        "grow rises by one per iteration and a pose leaves the iteration when it reaches 4, so it never exceeds 4",
    ("kneeopt/kinematics/solver.py", "return Q[0], total, r[0]", "return Q[ -1], total, r[0]"):
        "Newton ran on one pose, so row -1 is row 0",
    ("kneeopt/geometry/rotations.py", "return float(angle) if angle.ndim == 0 else angle",
     "return float(angle) if angle.ndim <= 0 else angle"): "ndim is never negative",
    ("kneeopt/model/urdf.py", "kel = kn[0] if kn else None", "kel = kn[ -1] if kn else None"):
        "more than one <kneeopt> element is refused just above, so kn[-1] is kn[0]",
    ("kneeopt/model/urdf.py", "if np.linalg.norm(normal) < 1e-12:", "if np.linalg.norm(normal) <= 1e-12:"):
        "differs only for a normal of length exactly 1e-12",
    ("kneeopt/nlp/terms.py", 'if normalise == "range":', 'if normalise >= "range":'):
        "normalise is checked to be 'range' or 'none' above, and 'none' < 'range'",
    ("kneeopt/nlp/terms.py", "Rt = ca.DM(self.targets.poses[k, :3, :3])", "Rt = ca.DM(self.targets.poses[k, :3, : 4])"):
        "the extra column of Rt becomes an extra row of Rt^T R, which vee() does not read",
    ("kneeopt/kinematics/closures.py", "if n > 1:", "if n >= 1:"):
        "with two knots (n = 1) the system is 0 x 0: numpy solves it to an empty M[1:1], which changes nothing",
    ("kneeopt/motion.py", "have_angles = [c for c in GS_COLUMNS[:3] if c in col] if have_r else []",
     "have_angles = [c for c in GS_COLUMNS[: 4] if c in col] if have_r else []"):
        "the fourth column, px_mm, is read as a number in every row anyway, and the angle check loops over the "
        "three angle columns only",
    ("kneeopt/kinematics/vector_method.py", "ac = points_a - ca[:, None, :]", "ac = points_a + ca[:, None, :]"):
        "S sums bc (x) ac over the points and bc is centred, so a constant added to ac leaves S unchanged",
}


# ---------------------------------------------------------------------------- the coverage map's pytest plugin
class _MapPlugin:
    """Records, per test, the lines of ``kneeopt/`` it executes (a coverage context per node id),
    its outcome and its duration; writes them as JSON at the end of the session."""

    def __init__(self, out: Path, tree: Path) -> None:
        import coverage

        self.out, self.tree = out, tree
        self.cov = coverage.Coverage(data_file=None, source=[str(tree / PACKAGE)], branch=False)
        self.outcomes: dict[str, str] = {}
        self.durations: dict[str, float] = {}
        self.cov.start()

    def pytest_runtest_protocol(self, item, nextitem):  # noqa: ARG002 (pytest's hook signature)
        self.cov.switch_context(item.nodeid)
        self.durations.setdefault(item.nodeid, 0.0)

    def pytest_runtest_logreport(self, report) -> None:
        self.durations[report.nodeid] = self.durations.get(report.nodeid, 0.0) + report.duration
        if report.failed:
            self.outcomes[report.nodeid] = "failed"
        elif report.skipped:
            self.outcomes.setdefault(report.nodeid, "skipped")
        elif report.when == "call":
            self.outcomes.setdefault(report.nodeid, "passed")

    def pytest_sessionfinish(self, session) -> None:  # noqa: ARG002
        self.cov.stop()
        data = self.cov.get_data()
        lines: dict[str, dict[str, list[str]]] = {}
        for f in data.measured_files():
            rel = Path(f).resolve().relative_to(self.tree.resolve()).as_posix()
            by_line = data.contexts_by_lineno(f)
            lines[rel] = {str(ln): sorted(c for c in ctxs if c) for ln, ctxs in by_line.items()}
        self.out.write_text(json.dumps({"outcomes": self.outcomes, "durations": self.durations, "lines": lines}))


def pytest_configure(config) -> None:
    """Registers :class:`_MapPlugin` when this module is loaded with ``-p mutation`` for the map's run."""
    out = os.environ.get(MAP_ENV)
    if out:
        config.pluginmanager.register(_MapPlugin(Path(out), Path.cwd()), "kneeopt-mutation-map")


# ---------------------------------------------------------------------------- trees and hashes
def _sh(cmd, cwd, env=None, timeout=None, check=True):
    p = subprocess.run(cmd, cwd=cwd, env=env, timeout=timeout, capture_output=True, text=True)
    if check and p.returncode != 0:
        sys.exit(f"mutation: {' '.join(map(str, cmd))} failed in {cwd}:\n{p.stdout[-2000:]}{p.stderr[-2000:]}")
    return p


def copy_tree(dest: Path, rev: str | None) -> None:
    """The working tree's tracked and untracked (not ignored) files, or the tree of ``rev``, into ``dest``."""
    dest.mkdir(parents=True)
    if rev:
        arch = subprocess.run(["git", "-C", str(ROOT), "archive", rev], capture_output=True, check=True).stdout
        subprocess.run(["tar", "-x", "-C", str(dest)], input=arch, check=True)
        return
    files = _sh(["git", "ls-files", "-co", "--exclude-standard"], ROOT).stdout.split()
    for f in files:
        src = ROOT / f
        if src.is_file():
            (dest / f).parent.mkdir(parents=True, exist_ok=True)
            shutil.copy2(src, dest / f)


def tree_key(tree: Path, map_tests: list[str]) -> str:
    """Hash of the contents of ``kneeopt/`` and ``tests/`` in ``tree`` and of the test files mapped."""
    h = hashlib.sha256(" ".join(map_tests).encode())
    for top in (PACKAGE, "tests"):
        for p in sorted((tree / top).rglob("*")):
            if p.is_file() and "__pycache__" not in p.parts:
                h.update(p.relative_to(tree).as_posix().encode())
                h.update(hashlib.sha256(p.read_bytes()).digest())
    return h.hexdigest()[:20]


def test_env(tree: Path) -> dict:
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join([str(tree), str(tree / "benchmarks")]
                                        + ([env["PYTHONPATH"]] if env.get("PYTHONPATH") else []))
    if "KNEEOPT_SHARED_DATA" not in env and (ROOT.parent / "shared" / "data").is_dir():
        env["KNEEOPT_SHARED_DATA"] = str(ROOT.parent / "shared" / "data")
    env["MPLBACKEND"] = "Agg"
    env.setdefault("OMP_NUM_THREADS", "1")  # one core per mutant run
    env.setdefault("OPENBLAS_NUM_THREADS", "1")
    env["PYTHONDONTWRITEBYTECODE"] = "1"
    env.pop(MAP_ENV, None)
    return env


PYTEST = [sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider", "--hypothesis-seed=0", "-o", "addopts="]


# ---------------------------------------------------------------------------- the map
@dataclass
class CoverageMap:
    """Which tests (node ids) execute each line of the package, and each test's outcome and duration [s]."""

    lines: dict[str, dict[int, list[str]]]
    outcomes: dict[str, str]
    durations: dict[str, float]
    tests: list[str]
    full: bool

    def passing(self, ids: Iterable[str]) -> list[str]:
        """The tests of ``ids`` that passed in the map's run, fastest first."""
        ok = {i for i in ids if self.outcomes.get(i) == "passed"}
        return sorted(ok, key=lambda i: (self.durations.get(i, 0.0), i))

    def module_tests(self, path: str) -> set[str]:
        return {t for ts in self.lines.get(path, {}).values() for t in ts}


def resolve_map_tests(tree: Path, names: list[str]) -> list[str]:
    if names == ["all"]:
        return sorted(p.relative_to(tree).as_posix() for p in (tree / "tests").glob("test_*.py"))
    missing = [n for n in names if not (tree / n).is_file()]
    if missing:
        sys.exit(f"mutation: no test file {', '.join(missing)} in the tree")
    return sorted(names)


def load_or_build_map(tree: Path, map_tests: list[str], full: bool, rebuild: bool) -> tuple[CoverageMap, float]:
    """The cached map of ``tree`` for ``map_tests``, or a new one (one run of those tests under coverage).

    Returns the map and the seconds spent building it (0 when cached)."""
    MAP_DIR.mkdir(exist_ok=True)
    cache = MAP_DIR / f"map-{tree_key(tree, map_tests)}.json"
    spent = 0.0
    if rebuild or not cache.is_file():
        t0 = time.perf_counter()
        print(f"mutation: building the coverage map from {len(map_tests)} test file(s) (cached in {cache})",
              flush=True)
        env = test_env(tree)
        tmp = cache.with_suffix(".part")
        env[MAP_ENV] = str(tmp)
        p = subprocess.run(PYTEST + ["-p", "mutation", *map_tests], cwd=tree, env=env, capture_output=True, text=True)
        if not tmp.is_file():
            sys.exit(f"mutation: the map's test run wrote no map (exit {p.returncode}):\n{p.stdout[-3000:]}"
                     f"{p.stderr[-3000:]}")
        tmp.replace(cache)
        spent = time.perf_counter() - t0
    raw = json.loads(cache.read_text())
    lines = {f: {int(k): v for k, v in d.items()} for f, d in raw["lines"].items()}
    cmap = CoverageMap(lines, raw["outcomes"], raw["durations"], map_tests, full)
    bad = sorted(t for t, o in cmap.outcomes.items() if o == "failed")
    if bad:
        print(f"mutation: {len(bad)} test(s) fail without any mutant and judge none: {', '.join(bad[:10])}"
              f"{' ...' if len(bad) > 10 else ''}")
    return cmap, spent


# ---------------------------------------------------------------------------- mutants
@dataclass
class Mutant:
    path: str  # relative to the tree
    line: int
    operator: str
    occurrence: int
    source: str  # the line, stripped
    key: str = ""
    mutated: str = ""
    diff: str = ""
    tests: list[str] = field(default_factory=list)
    note: str = ""


def plausible_operators():
    import cosmic_ray.plugins

    for name in cosmic_ray.plugins.operator_names():
        if PLAUSIBLE.match(name):
            cls = cosmic_ray.plugins.get_operator(name)
            if not cls.arguments():
                yield name, cls()


def module_files(tree: Path, patterns: list[str]) -> list[str]:
    files = sorted(p.relative_to(tree).as_posix() for p in (tree / PACKAGE).rglob("*.py"))
    if patterns:
        files = [f for f in files if any(pat in f for pat in patterns)]
    return files


def enumerate_mutants(tree: Path, rel: str, seed: int, operators) -> list[Mutant]:
    """Every plausible mutant of one module, each with its sampling key."""
    from cosmic_ray.ast import ast_nodes, get_ast_from_path

    src = (tree / rel).read_text().splitlines()
    module_ast = get_ast_from_path(tree / rel)
    out: list[Mutant] = []
    seen: dict[tuple[str, str], int] = {}
    nodes = list(ast_nodes(module_ast))
    for name, op in operators:
        occurrence = 0
        for node in nodes:
            for start, _end in op.mutation_positions(node):
                line = start[0]
                text = src[line - 1].strip() if line <= len(src) else ""
                k = seen.get((name, text), 0)
                seen[(name, text)] = k + 1
                key = hashlib.sha256(f"{seed}:{rel}:{text}:{name}:{k}".encode()).hexdigest()
                out.append(Mutant(rel, line, name, occurrence, text, key))
                occurrence += 1
    return out


def function_body_lines(path: Path) -> set[int]:
    """Lines inside a function body (run by the tests that call it, not at import)."""
    inside: set[int] = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef, ast.Lambda)):
            body = node.body if isinstance(node.body, list) else [node.body]
            for stmt in body:
                inside.update(range(stmt.lineno, (stmt.end_lineno or stmt.lineno) + 1))
    return inside


def judges(cmap: CoverageMap, tree: Path, m: Mutant, body_cache: dict[str, set[int]]) -> list[str]:
    """The passing mapped tests that execute the mutant's line (every test of the module for an import-time line)."""
    if m.path not in body_cache:
        body_cache[m.path] = function_body_lines(tree / m.path)
    if m.line in body_cache[m.path]:
        return cmap.passing(cmap.lines.get(m.path, {}).get(m.line, []))
    return cmap.passing(cmap.module_tests(m.path))


def mutated_source(tree: Path, m: Mutant, operators: dict) -> str | None:
    from cosmic_ray.mutating import mutate_code

    original = (tree / m.path).read_text()
    code = mutate_code(original, operators[m.operator], m.occurrence)
    if code is None:
        return None
    diff = [ln for ln in difflib.unified_diff(original.splitlines(), code.splitlines(), lineterm="", n=0)
            if ln.startswith(("+", "-")) and not ln.startswith(("+++", "---"))]
    m.diff = "\n".join(diff)
    plus = [ln[1:] for ln in diff if ln.startswith("+")]
    m.mutated = plus[0].strip() if plus else ""
    return code


def run_mutant(tree: Path, m: Mutant, code: str, slack: float, cmap: CoverageMap) -> str:
    """'killed', 'survived', 'timeout', 'flaky' (the failing test fails without the mutant too) or
    'incompetent' (the mutant does not compile, or no test ran)."""
    try:
        compile(code, m.path, "exec")
    except SyntaxError as exc:
        m.note = f"does not compile: {exc}"
        return "incompetent"
    target = tree / m.path
    original = target.read_text()
    limit = slack + 3.0 * sum(cmap.durations.get(t, 0.0) for t in m.tests)
    try:
        target.write_text(code)
        try:
            p = subprocess.run(PYTEST + ["-x", *m.tests], cwd=tree, env=test_env(tree), capture_output=True,
                               text=True, timeout=limit)
        except subprocess.TimeoutExpired:
            return "timeout"
    finally:
        target.write_text(original)
    if p.returncode == 0:
        return "survived"
    if p.returncode == 1:  # a test failed: unless it fails without the mutant too (then the machine, not the mutant)
        failed = re.findall(r"^FAILED (\S+)", p.stdout, flags=re.M)
        m.note = f"failed: {failed[0]}" if failed else ""
        if failed and failed[0] in m.tests:
            again = subprocess.run(PYTEST + [failed[0]], cwd=tree, env=test_env(tree), capture_output=True, text=True,
                                   timeout=limit)
            if again.returncode != 0:
                m.note += " (fails without the mutant too)"
                return "flaky"
        return "killed"
    if p.returncode in (2, 3):  # a test module no longer imports, or pytest itself broke
        return "killed"
    if p.returncode == 4 and "found no collectors" in p.stdout + p.stderr:
        return "killed"  # a test module that collected in the map's run no longer does: the mutant broke its import
    m.note = f"pytest exit {p.returncode}: {(p.stdout + p.stderr).strip()[-300:]}"
    return "incompetent"


# ---------------------------------------------------------------------------- main
def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--sample", type=int, default=200, help="mutants to run, over the whole package (0: all)")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--modules", nargs="*", default=[],
                    help="only modules whose path contains one of these (default: every module of kneeopt/)")
    ap.add_argument("--map-tests", nargs="+", default=["all"],
                    help="test files the coverage map is built from ('all': every tests/test_*.py, the full map)")
    ap.add_argument("--build-map", action="store_true", help="build the coverage map anew even when cached")
    ap.add_argument("--rev", default=None, help="mutate the tree of this commit instead of the working tree")
    ap.add_argument("--timeout", type=float, default=60.0,
                    help="per-mutant slack [s] added to three times its tests' duration in the map's run")
    ap.add_argument("--jobs", type=int, default=1, help="mutants run at once (one tree copy each)")
    ap.add_argument("--json", default=None, help="write the results to this file")
    ap.add_argument("--keep", action="store_true", help="keep the temporary trees")
    args = ap.parse_args(argv)
    try:
        import cosmic_ray  # noqa: F401
        import coverage  # noqa: F401
    except ImportError:
        sys.exit('mutation: cosmic-ray and coverage are not installed; pip install -e ".[mutation]"')

    t0 = time.perf_counter()
    work = Path(tempfile.mkdtemp(prefix="kneeopt-mutation-"))
    trees = [work / f"tree{j}" for j in range(max(1, args.jobs))]
    for t in trees:
        copy_tree(t, args.rev)
    for t in trees:  # the map plugin and the script of this run, whatever the tree's own benchmarks hold
        (t / "benchmarks").mkdir(exist_ok=True)
        shutil.copy2(Path(__file__), t / "benchmarks" / "mutation.py")
    env = test_env(trees[0])
    where = _sh([sys.executable, "-c", "import kneeopt; print(kneeopt.__file__)"], trees[0], env).stdout.strip()
    if not where.startswith(str(trees[0])):
        sys.exit(f"mutation: the tests would import kneeopt from {where}, not from the copy")
    label = args.rev or "working tree"
    print(f"mutation: over {label}, copies in {work}", flush=True)

    map_tests = resolve_map_tests(trees[0], args.map_tests)
    full = args.map_tests == ["all"]
    cmap, map_s = load_or_build_map(trees[0], map_tests, full, args.build_map)
    if map_s:
        print(f"mutation: coverage map built in {map_s:.0f} s", flush=True)

    operators = list(plausible_operators())
    ops = dict(operators)
    everything: list[Mutant] = []
    for rel in module_files(trees[0], args.modules):
        everything.extend(enumerate_mutants(trees[0], rel, args.seed, operators))
    everything.sort(key=lambda m: m.key)
    chosen = everything if args.sample <= 0 else everything[: args.sample]
    chosen.sort(key=lambda m: (m.path, m.line, m.operator, m.occurrence))
    print(f"mutation: {len(everything)} plausible mutants in {len(module_files(trees[0], args.modules))} modules; "
          f"sample of {len(chosen)} (seed {args.seed}); map of {len(map_tests)} test file(s)"
          f"{' (the whole suite)' if full else ': ' + ' '.join(map_tests)}", flush=True)

    outcome: dict[int, str] = {}
    equivalent: dict[int, str] = {}
    todo: queue.Queue[int] = queue.Queue()
    body_cache: dict[str, set[int]] = {}
    codes: dict[int, str] = {}
    for i, m in enumerate(chosen):
        code = mutated_source(trees[0], m, ops)
        if code is None:
            outcome[i] = "incompetent"
            continue
        eq = EQUIVALENT.get((m.path, m.source, m.mutated))
        if eq:
            equivalent[i] = eq
            continue
        m.tests = judges(cmap, trees[0], m, body_cache)
        if not m.tests:
            outcome[i] = "uncovered"
            continue
        codes[i] = code
        todo.put(i)

    lock = threading.Lock()

    def worker(tree: Path) -> None:
        while True:
            try:
                i = todo.get_nowait()
            except queue.Empty:
                return
            res = run_mutant(tree, chosen[i], codes[i], args.timeout, cmap)
            with lock:
                outcome[i] = res
                m = chosen[i]
                print(f"  {res:11s} {m.path}:{m.line}  {m.mutated[:90]}  ({len(m.tests)} tests)", flush=True)

    threads = [threading.Thread(target=worker, args=(t,)) for t in trees]
    for th in threads:
        th.start()
    for th in threads:
        th.join()

    kinds = ["killed", "survived", "timeout", "uncovered", "incompetent", "flaky"]
    per: dict[str, dict[str, int]] = {}
    for i, m in enumerate(chosen):
        c = per.setdefault(m.path, dict.fromkeys(kinds + ["equivalent"], 0))
        c["equivalent" if i in equivalent else outcome[i]] += 1
    tot = dict.fromkeys(kinds + ["equivalent"], 0)
    for c in per.values():
        for k in tot:
            tot[k] += c[k]

    def scored(c: dict[str, int]) -> int:
        return c["killed"] + c["survived"] + c["timeout"] + (c["uncovered"] if full else 0)

    def pct(k: int, n: int) -> str:
        return f"{100.0 * k / n:5.1f} %" if n else "   - "

    head = ["run", "killed", "survived", "timeout", "uncov.", "incomp.", "flaky", "equiv."]
    print(f"\n{'module':42s} " + " ".join(f"{h:>8s}" for h in head) + "  score")
    for path in sorted(per):
        c = per[path]
        n = scored(c)
        vals = [n] + [c[k] for k in kinds] + [c["equivalent"]]
        print(f"{path[len(PACKAGE) + 1:]:42s} " + " ".join(f"{v:8d}" for v in vals) + f"  {pct(c['killed'], n)}")
    n = scored(tot)
    vals = [n] + [tot[k] for k in kinds] + [tot["equivalent"]]
    print(f"{'total':42s} " + " ".join(f"{v:8d}" for v in vals) + f"  {pct(tot['killed'], n)}")
    print("(score = killed / (killed + survived + timeouts" + (" + not covered" if full else "") + "); a timeout is "
          "not counted as killed; mutants that do not compile or run no test (incomp.), those whose failing test "
          "fails without them too (flaky) and those judged equivalent are left out" + ("" if full else "; so are the mutants no test of this map executes (uncov.), as the map "
                                             "holds only some test files"))
    if not full and n:
        covered_or_not = n + tot["uncovered"]
        print(f"(counting the not-covered mutants as survivors: {tot['killed']} / {covered_or_not} = "
              f"{pct(tot['killed'], covered_or_not).strip()})")
    alive = [i for i in range(len(chosen)) if outcome.get(i) in ("survived", "timeout", "uncovered", "flaky")]
    if alive:
        print(f"\nsurviving, timed-out, not-covered and flaky mutants ({len(alive)}):")
        for i in alive:
            m = chosen[i]
            print(f"\n{m.path}:{m.line}  {m.operator}  ({outcome[i]}, {len(m.tests)} tests){'  ' + m.note if m.note else ''}")
            print("\n".join("    " + ln for ln in m.diff.splitlines()) or "    " + m.source)
    if equivalent:
        print(f"\nleft out as equivalent ({len(equivalent)}):")
        for i, why in equivalent.items():
            print(f"  {chosen[i].path}:{chosen[i].line}  {chosen[i].mutated}\n      {why}")
    wall = time.perf_counter() - t0
    print(f"\nwall time {wall:.0f} s (coverage map {map_s:.0f} s)")
    if args.json:
        report = {"rev": label, "seed": args.seed, "sample": args.sample, "map_tests": map_tests, "full_map": full,
                  "total": tot, "score": (tot["killed"] / n if n else math.nan), "per_module": per,
                  "wall_s": wall, "map_s": map_s,
                  "mutants": [{"file": m.path, "line": m.line, "operator": m.operator, "mutant": m.mutated,
                               "outcome": "equivalent" if i in equivalent else outcome[i], "tests": len(m.tests),
                               "diff": m.diff, "note": m.note} for i, m in enumerate(chosen)]}
        Path(args.json).write_text(json.dumps(report, indent=1))
    if not args.keep:
        shutil.rmtree(work, ignore_errors=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
