"""Mutation score of kneeopt's core: how many plausible one-line bugs fail a test.

Runs cosmic-ray (``pip install -e ".[mutation]"``) over the core modules, each with the
tests that target it, on a copy of the tree in a temporary folder (the working tree is
never mutated), and prints the score killed / (killed + survived + timeouts) with the
surviving mutants (file:line and diff).

    python benchmarks/mutation.py                       # the working tree, seeded sample of 200
    python benchmarks/mutation.py --rev a196f88         # the tree of a commit (e.g. before a change)
    python benchmarks/mutation.py --sample 0            # every plausible mutant (long)
    python benchmarks/mutation.py --modules closures drivers --jobs 2

With ``--rev`` the copy, tests included, is that commit's tree; targeted test files it does
not have are left out of its runs. Each mutant runs its module's tests with ``pytest -x``
and a timeout (``--timeout``, 60 s); a mutant that makes them hang counts as a timeout,
which the score does not count as killed. Set ``KNEEOPT_SHARED_DATA`` as for the suite.

Scope (``CORE`` below): closures, drivers, the geometry (``kneeopt/geometry``: rotations, transforms, Grood-Suntay), the
NLP terms and expressions, the solver's guards (Newton's jump and divergence tests, the
continuation's step limit, the zig-zag test), the multi-start's choice and the loader's
refusals. Only *plausible* operators are used (``PLAUSIBLE``: + - * / swapped, comparisons
flipped or loosened, a sign dropped, a condition negated, True/False, and/or, a number
moved by one, a loop skipped, break/continue); operators that write code nobody would
write (bit shifts, ``is`` for ``<``, ``~x``) are left out, as they only inflate the score.

The sample is drawn per module with ``--seed``, in proportion to its number of mutants,
from the mutants sorted by file, position and operator, so that two trees with the same
core code get the same sample (a module whose code changed gets a different one). ``EQUIVALENT`` lists mutants judged unable to change
behaviour, with the reason; they are reported apart and left out of the score.
"""

from __future__ import annotations

import argparse
import ast
import json
import math
import os
import random
import re
import shutil
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

# name: (module path, functions to mutate (None: the whole module), targeted tests)
CORE = {
    "closures": ("kneeopt/kinematics/closures.py", None,
                 ["tests/test_closures.py", "tests/test_kinematics_values.py"]),
    "drivers": ("kneeopt/kinematics/drivers.py", None,
                ["tests/test_closures.py", "tests/test_kinematics_values.py"]),
    "rotations": ("kneeopt/geometry/rotations.py", None,
                  ["tests/test_geometry.py", "tests/test_geometry_values.py"]),
    "transforms": ("kneeopt/geometry/transforms.py", None,
                   ["tests/test_geometry.py", "tests/test_geometry_values.py"]),
    "grood_suntay": ("kneeopt/geometry/grood_suntay.py", None,
                     ["tests/test_geometry.py", "tests/test_geometry_values.py", "tests/test_anatomy.py"]),
    "terms": ("kneeopt/nlp/terms.py", None,
              ["tests/test_nlp_terms.py", "tests/test_nlp_values.py"]),
    "expressions": ("kneeopt/nlp/expressions.py", None,
                    ["tests/test_nlp_terms.py", "tests/test_twin.py", "tests/test_kinematics_values.py"]),
    "solver_guards": ("kneeopt/kinematics/solver.py",
                      ["ClosedLoopSolver.newton", "ClosedLoopSolver._advance", "_smooth_chain",
                       "ClosedLoopSolver.solve"],
                      ["tests/test_closures.py", "tests/test_rrpp_model.py", "tests/test_solver_guards.py"]),
    "multistart": ("kneeopt/nlp/problem.py", ["solve_nlp", "_count_distinct"],
                   ["tests/test_nlp_problem.py", "tests/test_nlp_values.py"]),
    "loader": ("kneeopt/model/urdf.py", ["parse_mechanism"],
               ["tests/test_model.py", "tests/test_loader_refusals.py"]),
}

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
}


def _mutated_line(diff: str) -> str:
    plus = [ln[1:] for ln in (diff or "").splitlines() if ln.startswith("+") and not ln.startswith("+++")]
    return plus[0].strip() if plus else ""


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


def function_lines(path: Path, names) -> list[tuple[int, int]]:
    """Line ranges of the named functions (``Class.method`` or ``function``) of a module."""
    tree = ast.parse(path.read_text())
    found = {}
    for node in tree.body:
        if isinstance(node, ast.FunctionDef):
            found[node.name] = (node.lineno, node.end_lineno)
        elif isinstance(node, ast.ClassDef):
            for sub in node.body:
                if isinstance(sub, ast.FunctionDef):
                    found[f"{node.name}.{sub.name}"] = (sub.lineno, sub.end_lineno)
    missing = [n for n in names if n not in found]
    if missing:
        sys.exit(f"mutation: {path}: no function {', '.join(missing)}")
    return [found[n] for n in names]


def test_env(tree: Path) -> dict:
    env = dict(os.environ)
    env["PYTHONPATH"] = str(tree) + (os.pathsep + env["PYTHONPATH"] if env.get("PYTHONPATH") else "")
    if "KNEEOPT_SHARED_DATA" not in env and (ROOT.parent / "shared" / "data").is_dir():
        env["KNEEOPT_SHARED_DATA"] = str(ROOT.parent / "shared" / "data")
    env["MPLBACKEND"] = "Agg"
    env.setdefault("OMP_NUM_THREADS", "1")  # one core per mutant run
    env.setdefault("OPENBLAS_NUM_THREADS", "1")
    env["PYTHONDONTWRITEBYTECODE"] = "1"
    return env


def test_command(tests) -> str:
    return (f"{sys.executable} -m pytest -x -q -p no:cacheprovider --hypothesis-seed=0 "
            f"-o addopts='' {' '.join(tests)}")


def candidates(tree: Path, name: str, timeout: float):
    """Create the cosmic-ray session of one module in ``tree``; return (config, db, plausible specs)."""
    from cosmic_ray.work_db import WorkDB, use_db

    path, funcs, tests = CORE[name]
    tests = [t for t in tests if (tree / t).exists()]
    cfg = tree / f"cr-{name}.toml"
    db = tree / f"cr-{name}.sqlite"
    cfg.write_text(
        "[cosmic-ray]\n"
        f'module-path = "{path}"\n'
        f"timeout = {timeout}\n"
        "excluded-modules = []\n"
        f'test-command = "{test_command(tests)}"\n'
        "[cosmic-ray.distributor]\n"
        'name = "local"\n'
    )
    _sh(["cosmic-ray", "init", cfg.name, db.name], tree)
    ranges = function_lines(tree / path, funcs) if funcs else None
    keep = []
    with use_db(str(db), WorkDB.Mode.open) as wdb:
        for item in wdb.work_items:
            m = item.mutations[0]
            line = m.start_pos[0]
            if not PLAUSIBLE.match(m.operator_name):
                continue
            if ranges is not None and not any(a <= line <= b for a, b in ranges):
                continue
            keep.append((str(m.module_path), m.start_pos, m.end_pos, m.operator_name, m.occurrence, item.job_id))
    keep.sort()
    return cfg, db, tests, keep


def restrict(db: Path, chosen_jobs: set) -> None:
    """Mark every work item of the session outside ``chosen_jobs`` as skipped."""
    from cosmic_ray.work_db import WorkDB, use_db
    from cosmic_ray.work_item import WorkerOutcome, WorkResult

    with use_db(str(db), WorkDB.Mode.open) as wdb:
        skip = [it.job_id for it in wdb.work_items if it.job_id not in chosen_jobs]
        wdb.set_multiple_results(skip, WorkResult(worker_outcome=WorkerOutcome.SKIPPED))


def results(db: Path):
    from cosmic_ray.work_db import WorkDB, use_db
    from cosmic_ray.work_item import WorkerOutcome

    out = []
    with use_db(str(db), WorkDB.Mode.open) as wdb:
        for item, res in wdb.completed_work_items:
            if res.worker_outcome == WorkerOutcome.SKIPPED:
                continue
            out.append((item.mutations[0], res))
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--sample", type=int, default=200, help="mutants to run, drawn per module (0: all)")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--modules", nargs="*", default=list(CORE), choices=list(CORE))
    ap.add_argument("--rev", default=None, help="mutate the tree of this commit instead of the working tree")
    ap.add_argument("--timeout", type=float, default=60.0, help="per-mutant test timeout [s]")
    ap.add_argument("--jobs", type=int, default=1, help="mutants run at once (one tree copy each)")
    ap.add_argument("--json", default=None, help="write the results to this file")
    ap.add_argument("--keep", action="store_true", help="keep the temporary trees")
    args = ap.parse_args(argv)
    try:
        import cosmic_ray  # noqa: F401
    except ImportError:
        sys.exit('mutation: cosmic-ray is not installed; pip install -e ".[mutation]"')

    t0 = time.perf_counter()
    work = Path(tempfile.mkdtemp(prefix="kneeopt-mutation-"))
    trees = [work / f"tree{j}" for j in range(max(1, args.jobs))]
    for t in trees:
        copy_tree(t, args.rev)
    env = test_env(trees[0])
    where = _sh([sys.executable, "-c", "import kneeopt; print(kneeopt.__file__)"], trees[0], env).stdout.strip()
    if not where.startswith(str(trees[0])):
        sys.exit(f"mutation: the tests would import kneeopt from {where}, not from the copy")
    label = args.rev or "working tree"
    print(f"mutation: cosmic-ray over {label}, copies in {work}")

    # candidates and the sample, from the first copy (the others hold the same code)
    per_module = {}
    for name in args.modules:
        cfg, db, tests, keep = candidates(trees[0], name, args.timeout)
        if not tests:
            sys.exit(f"mutation: no test file of {name} exists in {label}")
        per_module[name] = (tests, keep)
        # baseline: the targeted tests pass on the unmutated copy
        p = subprocess.run(test_command(tests), shell=True, cwd=trees[0], env=env, capture_output=True, text=True)
        if p.returncode != 0:
            sys.exit(f"mutation: the targeted tests of {name} fail before any mutation:\n{p.stdout[-3000:]}")
    total = sum(len(k) for _, k in per_module.values())
    chosen = {}
    for name, (_, keep) in per_module.items():
        n = len(keep) if args.sample <= 0 or args.sample >= total else max(1, round(args.sample * len(keep) / total))
        rng = random.Random(f"{args.seed}:{name}")  # one stream per module: a change elsewhere leaves its sample alone
        idx = sorted(rng.sample(range(len(keep)), min(n, len(keep))))
        chosen[name] = [keep[i] for i in idx]
    print(f"mutation: {total} plausible mutants in {len(per_module)} modules; sample of "
          f"{sum(len(c) for c in chosen.values())} (seed {args.seed})")

    # split each module's sample among the copies; each copy gets its own sessions
    sessions = [[] for _ in trees]
    for name in args.modules:
        specs = chosen[name]
        for j, t in enumerate(trees):
            part = specs[j::len(trees)]
            if not part:
                continue
            if j == 0:
                cfg, db = t / f"cr-{name}.toml", t / f"cr-{name}.sqlite"
                keyed = {(s[0], s[3], s[4]): s[5] for s in part}
                restrict(db, set(keyed.values()))
            else:
                cfg, db, _, keep = candidates(t, name, args.timeout)
                want = {(s[0], s[3], s[4]) for s in part}
                restrict(db, {k[5] for k in keep if (k[0], k[3], k[4]) in want})
            sessions[j].append((name, cfg, db))

    def run_copy(j):
        for _name, cfg, db in sessions[j]:
            subprocess.run(["cosmic-ray", "exec", cfg.name, db.name], cwd=trees[j], env=test_env(trees[j]),
                           capture_output=True, text=True)

    threads = [threading.Thread(target=run_copy, args=(j,)) for j in range(len(trees))]
    for th in threads:
        th.start()
    for th in threads:
        th.join()

    rows, survivors, equivalent, report = [], [], [], {"rev": label, "seed": args.seed, "modules": {}}
    tot = {"killed": 0, "survived": 0, "timeout": 0, "incompetent": 0, "equivalent": 0}
    for name in args.modules:
        c = dict.fromkeys(tot, 0)
        for j in range(len(trees)):
            for nm, _cfg, db in sessions[j]:
                if nm != name:
                    continue
                src = (trees[j] / CORE[name][0]).read_text().splitlines()
                for m, res in results(db):
                    line = m.start_pos[0]
                    text = src[line - 1].strip()
                    eq = EQUIVALENT.get((CORE[name][0], text, _mutated_line(res.diff)))
                    if eq:
                        c["equivalent"] += 1
                        equivalent.append({"file": CORE[name][0], "line": line, "mutant": _mutated_line(res.diff),
                                           "reason": eq})
                        continue
                    if res.test_outcome is None or res.test_outcome == "incompetent":
                        c["incompetent"] += 1
                    elif res.test_outcome == "survived":
                        c["survived"] += 1
                        survivors.append({"module": name, "file": CORE[name][0], "line": line, "timeout": False,
                                          "operator": m.operator_name, "source": text, "diff": res.diff or ""})
                    elif (res.output or "").strip() == "timeout":
                        c["timeout"] += 1
                        survivors.append({"module": name, "file": CORE[name][0], "line": line, "timeout": True,
                                          "operator": m.operator_name, "source": text, "diff": res.diff or ""})
                    else:
                        c["killed"] += 1
        for k in tot:
            tot[k] += c[k]
        scored = c["killed"] + c["survived"] + c["timeout"]
        rows.append((name, scored, c))
        report["modules"][name] = c

    def pct(k, n):
        return f"{100.0 * k / n:5.1f} %" if n else "   - "

    print(f"\n{'module':15s} {'run':>5s} {'killed':>7s} {'survived':>9s} {'timeout':>8s} {'incomp.':>8s} {'equiv.':>7s}  score")
    for name, n, c in rows:
        print(f"{name:15s} {n:5d} {c['killed']:7d} {c['survived']:9d} {c['timeout']:8d} {c['incompetent']:8d} "
              f"{c['equivalent']:7d}  {pct(c['killed'], n)}")
    n = tot["killed"] + tot["survived"] + tot["timeout"]
    print(f"{'total':15s} {n:5d} {tot['killed']:7d} {tot['survived']:9d} {tot['timeout']:8d} {tot['incompetent']:8d} "
          f"{tot['equivalent']:7d}  {pct(tot['killed'], n)}")
    print("(score = killed / (killed + survived + timeouts); a timeout is not counted as killed; "
          "incompetent mutants, which do not import, and those judged equivalent are left out)")
    if survivors:
        print(f"\nsurviving and timed-out mutants ({len(survivors)}):")
        for s in sorted(survivors, key=lambda s: (s["file"], s["line"])):
            print(f"\n{s['file']}:{s['line']}  {s['operator']}{'  (timeout)' if s['timeout'] else ''}")
            diff = [ln for ln in s["diff"].splitlines() if ln.startswith(("+", "-")) and not ln.startswith(("+++", "---"))]
            print("\n".join("    " + ln for ln in diff) or "    " + s["source"])
    if equivalent:
        print(f"\nleft out as equivalent ({len(equivalent)}):")
        for e in sorted(equivalent, key=lambda e: (e["file"], e["line"])):
            print(f"  {e['file']}:{e['line']}  {e['mutant']}\n      {e['reason']}")
    print(f"\nwall time {time.perf_counter() - t0:.0f} s")
    report.update(total=tot, score=(tot["killed"] / n if n else math.nan), survivors=survivors, equivalent=equivalent)
    if args.json:
        Path(args.json).write_text(json.dumps(report, indent=1))
    if not args.keep:
        shutil.rmtree(work, ignore_errors=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
