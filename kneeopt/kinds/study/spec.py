"""The file spec of problem kind 'study': a base problem of any kind and its variations.

File format (TOML; mm and degrees; paths relative to the file)::

    kind = "study"
    name = "..."                     # optional
    base = "ciszkiewicz2014_estimate20.toml"   # a problem file of any registered kind
    task = "sweep"                   # what one task does (below)
    seed = 2014                      # the study's seed; each task's seed is derived from it and the task id
    batch = 100                      # tasks per Parquet file of the task store (default 100)
    max_tasks = 100000               # the most tasks the design may make (default MAX_TASKS)

    [design]                         # the variations: one of the designs below
    kind = "saltelli"                # "saltelli" (Sobol indices, SALib), "monte_carlo", "grid", "subjects", "bootstrap"
    samples = 256                    # saltelli: N (N (2D + 2) tasks); monte_carlo, subjects, bootstrap: the count
    sd_mm = 1.0                      # saltelli, monte_carlo: N(0, sd) added to each parameter [mm]
    parameters = ["d11", ...]        # saltelli, monte_carlo: default the base's free parameters
    spread = 1.0                     # subjects: truths drawn uniformly in spread x the base's bounds
    [design.values]                  # grid: dotted keys of the base file and their values (cartesian product)
    "solver.tol" = [1e-8, 1e-12]

    [outputs]                        # sweep tasks
    flexion_deg = [30, 60]           # where the six anatomical quantities get Sobol indices
    objective_flexion_deg = [...]    # the poses of the objective sigma (Eq. 2.21-2.22; default: all)

Tasks (``task``):

- ``solve``: the base problem, with the design's values written over its TOML keys (``grid``),
  solved by its kind's own ``run``; the record holds the status, objective and parameters.
- ``sweep`` (base kind 'estimation'): the base mechanism with perturbed parameters solved at the
  reference's flexion values on one branch; the record holds the six anatomical Grood-Suntay
  quantities at every pose and sigma of Eq. 2.22 against the unperturbed motion.
- ``recovery`` (base kind 'estimation', design ``subjects``): a synthetic subject (true parameters
  drawn within the bounds, redrawn from the task's seed until the knee closes at every reference
  pose; its own motion as the reference), fitted from the base's initial set;
  the record holds the truths, the fitted values and the recovery errors.
- ``bootstrap`` (base kind 'knee4dof', design ``bootstrap``): the workspace's frames resampled
  with replacement; the insertion points adjusted to the prescribed lengths on the resample.

Refused when the file is read, before any task runs (each naming the file and the key): a base that
is a study (this study itself, or a cycle of studies: the chain of files is named); a design of more
than ``max_tasks`` tasks (counted from the design's numbers, before anything is allocated); outputs
at a flexion that is not one of the base's reference poses (the range and the poses are named);
a grid key the base's kind does not read (the closest valid key and the valid keys of its table
are named). A grid value the base's kind refuses is a failed task, recorded with its error.
"""

from __future__ import annotations

import copy
import hashlib
import math
import os
import warnings
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from ...errors import KneeoptWarning
from ...units import DEG
from ..registry import LoadedProblem, ProblemFileError, Table, closest_hint, load_problem_table, read_problem_table

TASKS = ("solve", "sweep", "recovery", "bootstrap")
DESIGNS = ("saltelli", "monte_carlo", "grid", "subjects", "bootstrap")
#: which designs each task accepts, and the base kind it needs (None: any)
TASK_DESIGNS = {"solve": ("grid",), "sweep": ("saltelli", "monte_carlo"), "recovery": ("subjects",),
                "bootstrap": ("bootstrap",)}
TASK_BASE_KIND = {"solve": None, "sweep": "estimation", "recovery": "estimation", "bootstrap": "knee4dof"}
#: the most tasks a study's design may make unless its file raises ``max_tasks``: a study's client holds
#: its task list and reads its whole task table into memory (a 10,000-task study peaked at 390 MB)
MAX_TASKS = 100_000
#: how close [deg] an output's flexion must be to a reference pose of the base
POSE_TOL_DEG = 1e-6
#: the longest chain of study files followed to name a cycle
MAX_CHAIN = 64


@dataclass(frozen=True)
class Design:
    """The variations of a study (see the module docstring)."""

    kind: str
    samples: int = 0
    sd_mm: float = 1.0
    parameters: tuple[str, ...] = ()
    spread: float = 1.0
    values: dict[str, list[Any]] = field(default_factory=dict)


@dataclass(frozen=True)
class Execution:
    """Where the tasks run: ``workers`` = 0 serially in this process; ``scheduler`` an address of a
    running Dask scheduler; otherwise a LocalCluster of ``workers`` processes (None: this machine's cores)."""

    workers: int | None = None
    scheduler: str | None = None


@dataclass
class StudySpec:
    """A validated study file.

    Attributes
    ----------
    base : LoadedProblem
        The base problem, read and validated by its own kind.
    fingerprint : str
        sha256 of the study file and the base file: the task store refuses tasks of another study.
    """

    name: str
    source: Path
    base: LoadedProblem
    task: str
    seed: int
    batch: int
    design: Design
    flexion_deg: tuple[float, ...] = (30.0, 60.0)
    objective_flexion_deg: tuple[float, ...] | None = None
    fingerprint: str = ""
    notes: dict[str, str] = field(default_factory=dict)
    execution: Execution = field(default_factory=Execution)


def read_design(t: Table, task: str, base: LoadedProblem, max_tasks: int) -> Design:
    """The ``[design]`` table, checked against the task and the most tasks it may make."""
    kind = t.require("kind", str, choices=list(DESIGNS))
    if kind not in TASK_DESIGNS[task]:
        t.fail("kind", f"task '{task}' takes design {' or '.join(TASK_DESIGNS[task])}, not '{kind}'")
    samples = 0
    if kind != "grid":
        samples = t.integer("samples", minimum=1, maximum=None)
    sd = t.number("sd_mm", 1.0, minimum=0.0) if kind in ("saltelli", "monte_carlo") else 1.0
    if kind in ("saltelli", "monte_carlo") and sd <= 0:
        t.fail("sd_mm", "must be positive")
    params = read_parameters(t, base) if kind in ("saltelli", "monte_carlo") else ()
    spread = t.number("spread", 1.0, minimum=0.0, maximum=1.0) if kind == "subjects" else 1.0
    values = read_grid_values(t) if kind == "grid" else {}
    t.done()
    design = Design(kind, samples, sd, params, spread, values)
    check_task_count(t, design, max_tasks)
    if kind == "saltelli" and samples & (samples - 1):
        warnings.warn(f"{t.source}: key '{t.key('samples')}': Saltelli's N = {samples} is not a power of 2, which "
                      f"the balance of the Sobol' sequence needs; N = {1 << (samples.bit_length() - 1)} or "
                      f"{1 << samples.bit_length()} keeps it", KneeoptWarning, stacklevel=2)
    return design


def read_parameters(t: Table, base: LoadedProblem) -> tuple[str, ...]:
    """``parameters`` of a saltelli or monte_carlo design: the base's parameters, each once (default: its free ones)."""
    est: Any = base.spec
    names = t.get("parameters", list, [fp.name for fp in est.free])
    valid = est.mechanism.parameter_names
    for i, n in enumerate(names):
        if not isinstance(n, str) or n not in est.mechanism.parameters:
            hint = closest_hint(n, valid) if isinstance(n, str) else ""
            t.fail("parameters", f"entry {i} ({n!r}) is not a parameter{hint}; valid: {', '.join(valid)}")
    if len(set(names)) != len(names) or not names:
        t.fail("parameters", "list each parameter once, at least one")
    return tuple(names)


def read_grid_values(t: Table) -> dict[str, list[Any]]:
    """``[design.values]`` of a grid: dotted keys of the base file, each with a non-empty list of values."""
    vt = t.table("values", required=True)
    vt.take_all()
    values: dict[str, list[Any]] = {}
    for k in vt.keys():
        v = vt.get(k, list)
        if not v:
            vt.fail(k, "lists no value")
        values[k] = list(v)
    if not values:
        t.fail("values", "a grid needs at least one key and its values")
    return values


def task_count(design: Design) -> int:
    """How many tasks ``design`` makes, from its numbers alone (nothing allocated)."""
    if design.kind == "saltelli":
        return design.samples * (2 * len(design.parameters) + 2)
    if design.kind == "grid":
        return math.prod(len(v) for v in design.values.values())
    return design.samples


def check_task_count(t: Table, design: Design, max_tasks: int) -> None:
    """Refuse a design of more than ``max_tasks`` tasks, naming the key that makes them."""
    n = task_count(design)
    if n <= max_tasks:
        return
    if design.kind == "saltelli":
        d = len(design.parameters)
        how, key = f"N (2D + 2) = {design.samples} x {2 * d + 2} with D = {d} parameters", "samples"
    elif design.kind == "grid":
        how, key = " x ".join(str(len(v)) for v in design.values.values()) + " values", "values"
    else:
        how, key = "one per sample", "samples"
    default = " (the default)" if max_tasks == MAX_TASKS else ""
    t.fail(key, f"the design makes {n} tasks ({how}); a study makes at most max_tasks = {max_tasks}{default}; "
                f"take fewer, or raise max_tasks (a key at the top of the study file)")


def fingerprint(*paths: Path) -> str:
    h = hashlib.sha256()
    for p in paths:
        h.update(Path(p).read_bytes())
    return h.hexdigest()


# --------------------------------------------------------------------------- the base


def _same_file(p: Path) -> str:
    return os.path.normcase(str(Path(p).resolve()))


def study_chain(source: Path, base_path: Path) -> list[Path]:
    """The files from study ``source`` along each study's ``base``, ending at the first file that is not a
    study (or cannot be read), or at the first file met twice (a cycle)."""
    chain = [Path(os.path.normpath(source)), Path(os.path.normpath(base_path))]
    seen = {_same_file(source)}
    while len(chain) <= MAX_CHAIN and _same_file(chain[-1]) not in seen:
        seen.add(_same_file(chain[-1]))
        try:
            t = read_problem_table(chain[-1])
            if t.data.get("kind") != "study" or not isinstance(t.data.get("base"), str):
                break
            chain.append(Path(os.path.normpath(t.path_value("base"))))
        except (ProblemFileError, OSError):
            break
    return chain


def refuse_study_base(t: Table, source: Path, base_path: Path) -> None:
    """Refuse a base that is a study: this study itself, a cycle of studies (the chain named), or another study."""
    chain = study_chain(source, base_path)
    names = [_same_file(p) for p in chain]
    if names[-1] in names[:-1]:
        if len(chain) == 2:
            t.fail("base", f"is this study itself ({chain[1]}); a study's base is a problem, not a study")
        t.fail("base", "the studies' bases form a cycle: " + " -> ".join(map(str, chain))
               + "; a study's base is a problem, not another study")
    t.fail("base", f"{base_path} is a study; a study's base is a problem, not another study")


def read_base(t: Table, source: Path) -> tuple[LoadedProblem, Table]:
    """The study's base problem, loaded by its own kind, and its table (which keeps the keys its kind read)."""
    base_path = t.path_value("base")
    if not Path(base_path).is_file():
        t.fail("base", f"no problem file {base_path}")
    try:
        bt = read_problem_table(base_path)
    except ProblemFileError as exc:
        raise ProblemFileError(f"{source}: key 'base': {exc}") from None
    if bt.data.get("kind") == "study":
        refuse_study_base(t, source, base_path)
    try:
        return load_problem_table(bt), bt
    except ProblemFileError as exc:
        raise ProblemFileError(f"{source}: key 'base': {exc}") from None


# --------------------------------------------------------------------------- outputs at the base's poses


def _deg(a: float) -> str:
    """An angle [deg] for a message: 6 decimals at most, no '-0' (a reference's 0 deg may be -3e-12)."""
    return f"{round(float(a), 6) + 0.0:g}"


def _poses_text(have: np.ndarray[Any, Any]) -> str:
    v = [_deg(a) for a in have]
    return ", ".join(v if len(v) <= 12 else v[:6] + ["..."] + v[-3:]) + " deg"


def check_poses(t: Table, key: str, wanted: tuple[float, ...], base: LoadedProblem) -> None:
    """Refuse an output flexion [deg] of key ``key`` that is not one of the base's reference poses."""
    from ..estimation.kind import estimation_spec_of

    have = np.asarray(estimation_spec_of(base).driver_values(), dtype=float) / DEG
    lo, hi = float(np.min(have)), float(np.max(have))
    for a in wanted:
        if a < lo - POSE_TOL_DEG or a > hi + POSE_TOL_DEG:
            t.fail(key, f"{a:g} deg is outside the range of the base's reference poses, {_deg(lo)}..{_deg(hi)} deg "
                        f"({base.source}: {_poses_text(have)})")
        if float(np.min(np.abs(have - a))) > POSE_TOL_DEG:
            t.fail(key, f"no reference pose at {a:g} deg; the base's poses ({base.source}): {_poses_text(have)}")


def read_outputs(t: Table, task: str, base: LoadedProblem) -> tuple[tuple[float, ...], tuple[float, ...] | None]:
    """``[outputs]`` (task sweep): flexion values [deg] of the indices and of the objective sigma, each a pose of
    the base's reference."""
    outputs = t.table("outputs")
    flex = tuple(outputs.numbers("flexion_deg", [30.0, 60.0]))
    obj = outputs.get("objective_flexion_deg", list, None)
    obj = tuple(outputs.numbers("objective_flexion_deg")) if obj is not None else None
    outputs.done()
    if outputs.keys() and task != "sweep":
        t.fail("outputs", f"only task 'sweep' has [outputs]; this study's task is '{task}'")
    if task == "sweep":
        check_poses(outputs, "flexion_deg", flex, base)
        if obj is not None:
            check_poses(outputs, "objective_flexion_deg", obj, base)
            if len({round(a / POSE_TOL_DEG) for a in obj}) < 2:
                outputs.fail("objective_flexion_deg", "sigma (Eq. 2.22) needs at least two poses (it divides by "
                                                      "each quantity's range over them)")
    return flex, obj


# --------------------------------------------------------------------------- grid keys


def apply_overrides(data: dict[str, Any], overrides: Mapping[str, object]) -> dict[str, Any]:
    """A deep copy of TOML ``data`` with dotted keys set (tables made as needed)."""
    out: dict[str, Any] = copy.deepcopy(data)
    for dotted, v in overrides.items():
        d = out
        parts = dotted.split(".")
        for p in parts[:-1]:
            d = d.setdefault(p, {})
        d[parts[-1]] = v
    return out


def load_overridden(base: LoadedProblem, overrides: Mapping[str, object]) -> object:
    """The base problem's spec with ``overrides`` (dotted keys) written over its file's keys, read by its kind."""
    t = read_problem_table(base.source)
    table = Table(apply_overrides(t.data, overrides), base.source)
    table.require("kind", str)
    spec = base.kind.load(table, base.source)
    table.done()
    return spec


def _where_key(root: Table, parts: list[str]) -> tuple[Table, int, str | None]:
    """Where the dotted key ``parts`` leads in ``root`` (as its kind read it): the deepest table on its way, the
    index of the first part not known there, and None (the key is known), 'value' (that part is a value, not a
    table) or 'unknown'."""
    node = root
    for i, part in enumerate(parts[:-1]):
        child = node.children.get(part)
        if child is None:
            if part in node.data and not isinstance(node.data[part], dict):
                return node, i, "value"
            return node, i, "unknown"
        node = child
    return node, len(parts) - 1, None if parts[-1] in node.valid_keys() else "unknown"


def _all_keys(t: Table) -> list[str]:
    out = [t.key(k) for k in t.valid_keys()]
    for c in t.children.values():
        out += _all_keys(c)
    return out


def _names_key(message: str, parts: list[str]) -> bool:
    """Whether the kind's refusal ``message`` is about the dotted key ``parts`` (or a table on its way) being unknown."""
    return any(f"key '{'.'.join(parts[:i])}': unknown key" in message for i in range(1, len(parts) + 1))


def _trial_refusal(base: LoadedProblem, key: str, value: object) -> str | None:
    """Why the base's kind refuses its file with ``key`` set to ``value``, or None (it reads it)."""
    try:
        load_overridden(base, {key: value})
    except ProblemFileError as exc:
        return str(exc)
    return None


def check_grid_keys(t: Table, values: dict[str, list[Any]], base: LoadedProblem, base_table: Table) -> None:
    """Refuse a grid key the base's kind does not read, naming the closest valid key and its table's keys.

    A key the base's reading did not meet (one read only for some values of other keys, or a new entry of a
    table of names) is tried: the base read with that key set to its first value. The kind's refusal of the key
    itself refuses it; one of a value of a key the kind reads is the task's failure, recorded with its error."""
    where = f"the base {base.source} (kind '{base.kind.name}')"
    for k in values:
        parts = k.split(".")
        if k == "kind":
            t.fail("values", f"\"kind\": a grid cannot change the kind of {where}")
        if not all(p.strip() for p in parts):
            t.fail("values", f"\"{k}\" is not a dotted key of {where} (an empty part)")
        node, i, why = _where_key(base_table, parts)
        if why is None:
            continue
        if why == "value":
            t.fail("values", f"\"{k}\": '{'.'.join(parts[:i + 1])}' is a value in {where}, not a table")
        refusal = _trial_refusal(base, k, values[k][0])
        if refusal is None:
            continue
        if _names_key(refusal, parts):
            valid = node.valid_keys()
            table_name = f"[{node.path}]" if node.path else "the top level"
            t.fail("values", f"\"{k}\" is not a key of {where}{closest_hint(k, _all_keys(base_table))}; "
                             f"valid in {table_name}: {', '.join(valid) if valid else '(none)'}")
        own = f"key '{k}': "
        if own in refusal:
            t.fail("values", f"\"{k}\" of {where}: {refusal.split(own, 1)[1]}")


# --------------------------------------------------------------------------- the study file


def load_study_table(t: Table, source: Path) -> StudySpec:
    """Read and validate a 'study' file (called by the registry)."""
    name = t.get("name", str, Path(source).stem)
    base, base_table = read_base(t, Path(source))
    task = t.require("task", str, choices=list(TASKS))
    need = TASK_BASE_KIND[task]
    if need is not None and base.kind.name != need:
        t.fail("task", f"task '{task}' needs a base of kind '{need}'; {base.source} is '{base.kind.name}'")
    seed = t.integer("seed", 0, minimum=0)
    batch = t.integer("batch", 100, minimum=1, maximum=100_000)
    max_tasks = t.integer("max_tasks", MAX_TASKS, minimum=1, maximum=None)
    dt = t.table("design", required=True)
    design = read_design(dt, task, base, max_tasks)
    flex, obj = read_outputs(t, task, base)
    if design.kind == "grid":
        check_grid_keys(dt, design.values, base, base_table)
    notes = t.table("notes")
    notes.take_all()
    return StudySpec(name, Path(source), base, task, seed, batch, design, flex, obj,
                     fingerprint(Path(source), Path(base.source)), {k: notes.get(k, str) for k in notes.keys()})
