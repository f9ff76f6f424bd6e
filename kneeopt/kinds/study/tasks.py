"""A study's tasks: made from the design on the client, run anywhere (a worker process or this one).

:func:`make_tasks` turns the design into a list of :class:`Task` (id and a small payload of
numbers); each task's random draws come from ``SeedSequence([study seed, task id])``, so a task is
the same wherever and whenever it runs. :func:`execute_task` runs one task in any process and
returns its record (a flat dict: ``task_id``, ``outcome`` 'done' or 'failed', ``status``,
``error``, ``worker``, ``time_s`` and the task's numbers); an exception inside a task becomes a
'failed' record naming the task, never a lost study. Per process, the study and everything that
is the same for every task (the base problem, the nominal motion, built NLPs) is made once
(:func:`study_context`, :mod:`.reuse`).
"""

from __future__ import annotations

import itertools
import os
import socket
import time
import traceback
import warnings
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, TypedDict

import numpy as np

from ...units import DEG, MM
from .reuse import reusable_nlp, solve_as, solve_with
from .spec import POSE_TOL_DEG, StudySpec, load_overridden

if TYPE_CHECKING:
    from ...model.mechanism import Mechanism
    from ...motion import Motion
    from ...nlp.problem import Problem
    from ..estimation.spec import EstimationSpec
    from ..knee4dof.spec import Knee4DofSpec

#: an array of floats
FloatArray = np.ndarray[Any, np.dtype[np.float64]]
BoolArray = np.ndarray[Any, np.dtype[np.bool_]]
#: a task's record: a flat row of the task store (numbers and text)
Record = dict[str, float | int | str]

GS_NAMES = ("alpha", "beta", "gamma", "px", "py", "pz")
GS_UNIT = {"alpha": "deg", "beta": "deg", "gamma": "deg", "px": "mm", "py": "mm", "pz": "mm"}


def deg_label(a: float) -> str:
    """An angle [deg] as a column label: 6 decimals at most, no '-0' (a reference's 0 deg may be -3e-12)."""
    return f"{round(float(a), 6) + 0.0:g}"


class Payload(TypedDict, total=False):
    """What a task varies (one key per design): ``delta_mm`` (saltelli, monte_carlo: one perturbation per
    design parameter [mm]), ``subject`` (subjects), ``counts`` (bootstrap: how often each frame is drawn),
    ``overrides`` (grid: dotted TOML keys and their values)."""

    delta_mm: list[float]
    subject: int
    counts: list[int]
    overrides: dict[str, object]


@dataclass(frozen=True)
class Task:
    """One task: ``id`` (0..n-1) and its payload (numbers and short strings only)."""

    id: int
    payload: Payload


def estimation_base(spec: StudySpec) -> EstimationSpec:
    """The study's base spec, of kind 'estimation' (the tasks sweep and recovery; checked when the study is read)."""
    from ..estimation.kind import estimation_spec_of

    return estimation_spec_of(spec.base)


def knee4dof_base(spec: StudySpec) -> Knee4DofSpec:
    """The study's base spec, of kind 'knee4dof' (the task bootstrap; checked when the study is read)."""
    from ..knee4dof.spec import Knee4DofSpec

    base = spec.base.spec
    if not isinstance(base, Knee4DofSpec):
        from ..registry import ProblemFileError

        raise ProblemFileError(f"{spec.base.source}: kind '{spec.base.kind.name}' is not 'knee4dof'")
    return base


def task_rng(spec: StudySpec, task_id: int) -> np.random.Generator:
    return np.random.default_rng(np.random.SeedSequence([spec.seed, task_id]))


# --------------------------------------------------------------------------- the design -> tasks


def saltelli_design(spec: StudySpec) -> tuple[dict[str, Any], FloatArray]:
    """SALib's problem and its Saltelli design (rows: N (2D + 2), perturbations in mm)."""
    from SALib.sample import sobol as sobol_sample

    d = spec.design
    problem: dict[str, Any] = {"num_vars": len(d.parameters), "names": list(d.parameters),
               "bounds": [[0.0, d.sd_mm]] * len(d.parameters), "dists": ["norm"] * len(d.parameters)}
    with warnings.catch_warnings():  # an N not a power of 2 is said once, when the study is read
        warnings.filterwarnings("ignore", message="The balance properties of Sobol", category=UserWarning)
        X = np.asarray(sobol_sample.sample(problem, d.samples, calc_second_order=True, seed=spec.seed),
                       dtype=np.float64)
    return problem, X


def make_tasks(spec: StudySpec) -> list[Task]:
    """The study's tasks, in id order (deterministic for the study's seed)."""
    d = spec.design
    if d.kind == "saltelli":
        _, X = saltelli_design(spec)
        return [Task(i, {"delta_mm": [float(v) for v in row]}) for i, row in enumerate(X)]
    if d.kind == "monte_carlo":
        return [Task(i, {"delta_mm": [float(v) for v in task_rng(spec, i).normal(0.0, d.sd_mm, len(d.parameters))]})
                for i in range(d.samples)]
    if d.kind == "subjects":
        return [Task(i, {"subject": i}) for i in range(d.samples)]
    if d.kind == "bootstrap":
        n = bootstrap_frames(spec)
        return [Task(i, {"counts": [int(c) for c in np.bincount(task_rng(spec, i).integers(0, n, n), minlength=n)]})
                for i in range(d.samples)]
    keys = list(d.values)
    return [Task(i, {"overrides": dict(zip(keys, combo))})
            for i, combo in enumerate(itertools.product(*(d.values[k] for k in keys)))]


#: draws of a synthetic subject before giving up: a subject is a knee that closes at every reference pose
MAX_SUBJECT_DRAWS = 100


def subject_truth(spec: StudySpec, rng: np.random.Generator) -> dict[str, float]:
    """One draw of a synthetic subject's true parameters [mm]: uniform in ``spread`` times the base's bounds
    around the base's initial values (the published set perturbed within the bounds)."""
    base = estimation_base(spec)
    mech = base.mechanism
    out: dict[str, float] = {}
    for fp in base.free:
        p = mech.parameter(fp.name)
        scale = MM if p.unit == "m" else DEG
        x0 = p.value
        lo, hi = x0 + spec.design.spread * (fp.lower - x0), x0 + spec.design.spread * (fp.upper - x0)
        out[fp.name] = float(rng.uniform(lo, hi) / scale)
    return out


def closing_subject(spec: StudySpec, task_id: int) -> tuple[dict[str, float], Motion, int]:
    """Subject ``task_id``: the first draw (of its own seed) whose knee closes at every reference pose, its
    motion at the reference's flexion values, and how many draws that took."""
    from ...errors import InfeasiblePoseError

    base = estimation_base(spec)
    rng = task_rng(spec, task_id)
    for k in range(1, MAX_SUBJECT_DRAWS + 1):
        truth = subject_truth(spec, rng)
        try:
            ref, ok = motion_of(base.mechanism.with_parameters(truth, display=True), base)
        except InfeasiblePoseError:
            continue
        if ok.all():
            return truth, ref, k
    raise InfeasiblePoseError(f"subject {task_id}: none of {MAX_SUBJECT_DRAWS} draws closes at every reference pose")


def bootstrap_frames(spec: StudySpec) -> int:
    """How many workspace frames a bootstrap resamples (the base knee4dof problem's)."""
    return int(len(study_context(spec).bootstrap().goals))


# --------------------------------------------------------------------------- per-process context

_CONTEXTS: dict[str, StudyContext] = {}


class StudyContext:
    """What every task of a study shares in one process, made once (lazily)."""

    def __init__(self, spec: StudySpec):
        self.spec = spec
        self._nominal: tuple[FloatArray, BoolArray] | None = None
        self._bootstrap: Knee4dofStages | None = None

    # ---- sweep
    def nominal(self) -> tuple[FloatArray, BoolArray]:
        """The base mechanism's own Grood-Suntay values (n, 6) [deg, mm] at the reference's driver values."""
        if self._nominal is None:
            base = estimation_base(self.spec)
            self._nominal = motion_values(base.mechanism, base)
        return self._nominal

    # ---- bootstrap
    def bootstrap(self) -> Knee4dofStages:
        if self._bootstrap is None:
            self._bootstrap = knee4dof_stages(knee4dof_base(self.spec))
        return self._bootstrap


def study_context(spec: StudySpec) -> StudyContext:
    ctx = _CONTEXTS.get(spec.fingerprint)
    if ctx is None:
        ctx = _CONTEXTS[spec.fingerprint] = StudyContext(spec)
    return ctx


def _context_of(study: StudySpec | str, fingerprint: str) -> StudyContext:
    ctx = _CONTEXTS.get(fingerprint)
    if ctx is not None:
        return ctx
    if isinstance(study, StudySpec):
        return study_context(study)
    from ...errors import DataError
    from ..registry import load_problem

    spec = load_problem(study).spec
    if not isinstance(spec, StudySpec):
        raise DataError(f"{study}: not a study file")
    if spec.fingerprint != fingerprint:
        raise DataError(f"{study}: the study file (or its base) changed while the study ran; its tasks are "
                        f"of the earlier version")
    return study_context(spec)


# --------------------------------------------------------------------------- the tasks


def motion_of(mech: Mechanism, base: EstimationSpec) -> tuple[Motion, BoolArray]:
    """The motion (:class:`~kneeopt.motion.Motion`) of ``mech`` at the estimation spec ``base``'s driver values,
    on one branch, and which poses have a real solution."""
    from ...kinematics.state import Kinematics
    from ...motion import Motion
    from ..estimation.kind import initial_configurations

    values = base.driver_values()
    Q, ok = initial_configurations(mech, base.driver, values)
    kin = Kinematics(mech)
    poses = np.array([kin.update(q, jacobians=False).relative_pose() for q in Q])
    return (Motion(poses, values, base.driver, "rad", mech.fixed_link, mech.moving_link, anatomy=mech.anatomy),
            np.asarray(ok, dtype=bool))


def motion_values(mech: Mechanism, base: EstimationSpec) -> tuple[FloatArray, BoolArray]:
    """Grood-Suntay values (n, 6) [deg, mm] of ``mech`` at the estimation spec ``base``'s driver values,
    on one branch, and which poses have a real solution (NaN rows where not)."""
    motion, ok = motion_of(mech, base)
    gs = motion.grood_suntay()
    out = np.asarray(np.column_stack([gs[:, :3] / DEG, gs[:, 3:] / MM]), dtype=np.float64)
    out[~ok] = np.nan
    return out, ok


def _flexion_index(base: EstimationSpec, flexion_deg: tuple[float, ...] | list[float]) -> list[int]:
    from ...errors import DataError

    have = base.driver_values() / DEG
    idx = []
    for a in flexion_deg:
        k = int(np.argmin(np.abs(have - a)))
        if abs(have[k] - a) > POSE_TOL_DEG:
            raise DataError(f"no reference pose at {a:g} deg; the base has {', '.join(f'{h:.6g}' for h in have)} deg")
        idx.append(k)
    return idx


def sigma_percent(values: FloatArray, target: FloatArray, weights: Mapping[str, float], rows: list[int]) -> float:
    """Eq. 2.22: ``100 sum_x w_x Delta_x`` with Eq. 2.21's ``Delta_x`` over ``rows``, ``z_x`` the target's range."""
    total = 0.0
    for k, w in weights.items():
        j = GS_NAMES.index(k)
        t, v = target[rows, j], values[rows, j]
        z = float(np.nanmax(t) - np.nanmin(t))
        total += w * float(np.sum((v - t) ** 2)) / (len(rows) * z * z)
    return 100.0 * total


def run_sweep(ctx: StudyContext, payload: Payload) -> Record:
    spec, base = ctx.spec, estimation_base(ctx.spec)
    mech = base.mechanism
    names = spec.design.parameters
    from ...errors import InfeasiblePoseError

    values = {n: mech.parameter(n).display_value + d for n, d in zip(names, payload["delta_mm"])}
    flex = base.driver_values() / DEG
    try:
        gs, ok = motion_values(mech.with_parameters(values, display=True), base)
    except InfeasiblePoseError:  # a perturbed knee that closes nowhere on the range is a result, not a failure
        gs, ok = np.full((len(flex), 6), np.nan), np.zeros(len(flex), dtype=bool)
    nominal, _ = ctx.nominal()
    rec: Record = {f"delta_{n}_mm": float(d) for n, d in zip(names, payload["delta_mm"])}
    for i, a in enumerate(flex):
        for j, q in enumerate(GS_NAMES):
            rec[f"{q}_{GS_UNIT[q]}@{deg_label(a)}"] = float(gs[i, j])
    rows = (list(range(len(flex))) if spec.objective_flexion_deg is None
            else _flexion_index(base, spec.objective_flexion_deg))
    weights = {k: w for k, w in base.weights.items() if w > 0}
    rec["feasible_poses"] = int(ok.sum())
    rec["closes_objective_poses"] = float(ok[rows].all())
    for a in spec.flexion_deg:
        rec[f"closes@{deg_label(a)}"] = float(ok[_flexion_index(base, [a])[0]])
    rec["sigma_percent"] = sigma_percent(gs, nominal, weights, rows) if ok[rows].all() else float("nan")
    lost = [f"{deg_label(a)}" for a, o in zip(flex, ok) if not o]
    status = "solved" if ok.all() else "no real solution at alpha = " + ", ".join(lost) + " deg"
    return {"status": status, **rec}


def recovery_problem(base: EstimationSpec) -> Problem:
    from ..estimation.kind import estimation_problem

    return estimation_problem(base)


def run_recovery(ctx: StudyContext, payload: Payload) -> Record:
    """Fit a synthetic subject from the base's initial set: the built NLP of the base, new reference data."""
    spec, base = ctx.spec, estimation_base(ctx.spec)
    from dataclasses import replace

    truth, ref, draws = closing_subject(spec, int(payload["subject"]))
    built = reusable_nlp(f"{spec.fingerprint}:estimation", lambda: recovery_problem(base))
    # the subject's own estimation problem (its motion the reference, normalised by its own ranges), solved
    # on the base's build: the answer of a fresh build of that problem
    sol = solve_as(built, recovery_problem(replace(base, reference=ref)))
    mech = base.mechanism
    rec: Record = {"objective": float(sol.objective), "iterations": int(sol.iterations), "draws": draws,
                 "solve_time_s": float(sol.solve_time_s), "constraint_violation": float(sol.constraint_violation)}
    for fp in base.free:
        p = mech.parameter(fp.name)
        fitted = sol.parameters[fp.name] / (MM if p.unit == "m" else DEG)
        rec[f"true_{fp.name}_mm"] = truth[fp.name]
        rec[f"fitted_{fp.name}_mm"] = float(fitted)
        rec[f"error_{fp.name}_mm"] = float(fitted - truth[fp.name])
    return {"status": sol.status, **rec}


# ---- bootstrap of the 4-DoF adjustment


@dataclass(frozen=True)
class Knee4dofStages:
    """The base knee4dof problem up to its adjustment: goals, reached configurations, prescribed lengths."""

    goals: FloatArray
    q: FloatArray
    flexion: FloatArray
    prescribed: dict[str, np.ndarray[Any, Any]]
    core: Mechanism


def knee4dof_stages(base: Knee4DofSpec) -> Knee4dofStages:
    """Run the base knee4dof problem's stages before the adjustment (its own functions, once per process)."""
    from ..knee4dof.kind import (
        closest_poses,
        flexion_per_pose,
        place_in_workspace,
        prescribed_lengths,
        read_workspace_poses,
    )
    from ..knee4dof.model import insertions_of
    from ..knee4dof.nlp import core_mechanism

    ws = read_workspace_poses(base)
    goals, _ = place_in_workspace(base, ws)
    core = core_mechanism(insertions_of(base.mechanism), radius=base.mechanism.value("theta1_origin_y"))
    _, nlp, _ = closest_poses(base, core, goals)
    flexion = flexion_per_pose(base, ws, nlp.q)
    return Knee4dofStages(goals, nlp.q, flexion, prescribed_lengths(base, ws, flexion), core)


def bootstrap_problem(base: Knee4DofSpec, st: Knee4dofStages) -> Problem:
    """The base's adjustment NLP over every frame, each frame's residual weighted by sqrt(count) (data)."""
    from ...nlp.terms import ProbeLengthTerm
    from ..knee4dof.nlp import adjustment_problem
    from .terms import CountedProbeLengthTerm

    adj = base.adjustment
    problem = adjustment_problem(st.core, st.q, st.prescribed, bound_mm=adj.bound_mm, regularisation=adj.regularisation,
                                 weight=adj.weight_per_mm, options=base.options)
    problem.terms = [CountedProbeLengthTerm.of(t) if isinstance(t, ProbeLengthTerm) else t for t in problem.terms]
    return problem


def run_bootstrap(ctx: StudyContext, payload: Payload) -> Record:
    from ..knee4dof.model import LIGAMENTS

    spec, base = ctx.spec, knee4dof_base(ctx.spec)
    st = ctx.bootstrap()
    counts = np.asarray(payload["counts"], dtype=float)
    built = reusable_nlp(f"{spec.fingerprint}:adjustment", lambda: bootstrap_problem(base, st))
    data = {f"{lig}.sqrt_counts": np.sqrt(counts) for lig in LIGAMENTS if f"{lig}.sqrt_counts" in built.data_names}
    sol = solve_with(built, data)
    m = sol.mechanism
    rec: Record = {"objective": float(sol.objective), "iterations": int(sol.iterations),
                   "solve_time_s": float(sol.solve_time_s), "frames_drawn": int(np.count_nonzero(counts))}
    for lig in LIGAMENTS:
        for side, pt in (("femur", f"A_{lig}"), ("tibia", f"B_{lig}")):
            xyz = m.point_xyz(pt) / MM
            for a, v in zip("xyz", xyz):
                rec[f"{lig}_{side}_{a}_mm"] = float(v)
        e = sol.rms_errors.get(f"{lig}.length")
        rec[f"{lig}_rms_mm"] = float(e["value"]) if e else float("nan")
    status = "solved" if sol.status in ("solved", "solved to acceptable level") else sol.status
    return {"status": status, **rec}


# ---- any problem, solved by its kind


def run_solve(ctx: StudyContext, payload: Payload) -> Record:
    """The base problem with ``overrides`` written over its keys, loaded and run by its own kind."""
    import json
    import tempfile
    from pathlib import Path

    base = ctx.spec.base
    spec = load_overridden(base, payload["overrides"])
    with tempfile.TemporaryDirectory(prefix="kneeopt-task-") as tmp:
        report = base.kind.run(spec, Path(tmp))
        doc = json.loads((Path(tmp) / "result.json").read_text(encoding="utf-8"))
    rec: Record = {f"set_{k}": str(v) for k, v in payload["overrides"].items()}
    for k in ("objective", "iterations", "solve_time_s", "constraint_violation"):
        if isinstance(doc.get(k), (int, float)):
            rec[k] = float(doc[k])
    for k, v in (doc.get("parameters") or {}).items():
        if isinstance(v, (int, float)):
            rec[f"parameter_{k}_mm"] = float(v)
    return {"status": report.status, **rec}


RUNNERS: dict[str, Callable[[StudyContext, Payload], Record]] = {"sweep": run_sweep, "recovery": run_recovery, "bootstrap": run_bootstrap, "solve": run_solve}


def worker_name() -> str:
    """The Dask worker's address, or 'local' and the process id."""
    try:
        from distributed import get_worker

        return str(get_worker().address)
    except (ImportError, ValueError):
        return f"local:{socket.gethostname()}:{os.getpid()}"


def execute_task(study: StudySpec | str, fingerprint: str, task: Task) -> Record:
    """Run one task (in any process) and return its record; an exception gives a 'failed' record."""
    t0 = time.perf_counter()
    rec: Record = {"task_id": int(task.id)}
    try:
        ctx = _context_of(study, fingerprint)
        out = RUNNERS[ctx.spec.task](ctx, task.payload)
        rec.update(outcome="done", error="", **out)
    except Exception as exc:  # a task's failure is recorded, the study goes on
        tb = traceback.extract_tb(exc.__traceback__)
        where = f" ({tb[-1].filename.rsplit('/', 1)[-1]}:{tb[-1].lineno})" if tb else ""
        rec.update(outcome="failed", status="failed", error=f"task {task.id}: {type(exc).__name__}: {exc}{where}")
    rec["worker"] = worker_name()
    rec["time_s"] = time.perf_counter() - t0
    return rec


def execute_tasks(study: StudySpec | str, fingerprint: str, tasks: list[Task]) -> list[Record]:
    """Run a chunk of tasks one after the other (one Dask task for several short ones) and return their records."""
    return [execute_task(study, fingerprint, t) for t in tasks]
