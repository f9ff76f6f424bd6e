"""Problem kind 'estimation': fit a mechanism's parameters to a reference motion (seed 000 Eq. 2.23).

The objective is the seed's Eq. 2.21-2.23 (Grood-Suntay errors normalised by the reference
ranges, weights w_i) with feasibility as hard constraints instead of a penalty: one free
configuration per reference pose, the closures at every sample, the driver (default: the
Grood-Suntay flexion alpha) at the reference's value. An optional regularisation pulls the
parameters toward their initial values.

File format (TOML, mm and degrees; paths relative to the file, or ``shared:REL`` for the real
data folder)::

    kind = "estimation"
    name = "..."                      # optional
    mechanism = "../urdf/ciszkiewicz2014_spherical.urdf"
    driver = "flexion"                # optional; a driver of the mechanism

    [reference]
    motion = "../data/ciszkiewicz2014_reference20.csv"   # a motion CSV (kneeopt sweep output) ...
    # table = "shared:walker1988/walker1988_polynomials_evaluated.csv"  # ... or any CSV table
    # [reference.columns]             # with its columns mapped (missing translations are 0)
    # alpha_deg = "flexion_deg"; beta_deg = "..."; gamma_deg = "..."; px_mm = "..."; py_mm = "..."; pz_mm = "..."
    flexion_deg = [0, 10, 20]         # optional: the reference poses to use, by alpha
    translation_offset = "fixed"      # or "free": fit a constant offset of the reference origin
    offset_bound_mm = 50

    [parameters]
    free = ["d11", "a1_x", ...]
    plus_minus_mm = 5                 # bounds around the initial value ...
    [parameters.bounds_mm]            # ... or per parameter
    d11 = [31.6, 41.6]
    [parameters.initial_mm]           # optional start values other than the mechanism file's
    a1_x = 17.8

    [objective]
    normalise = "range"               # z_x of Eq. 2.21, or "none"
    regularisation = 0.0              # weight per mm^2 of parameter change
    [objective.weights]               # w_i of Eq. 2.22-2.23; missing quantities weigh 0
    beta = 1.0
    gamma = 1.0
    px = 1.0
    py = 1.0
    pz = 1.0

    [compare]                         # optional: report the distance to a known parameter set
    table = "../data/ciszkiewicz2014_parameters.csv"
    column = "estimated20_mm"

    [solver]                          # optional IPOPT settings
    max_iter = 500
    tol = 1e-12
    hessian = "exact"                 # or "limited-memory"
    print_level = 0

    [multistart]                      # optional
    starts = 0
    seed = 0
    spread = 1.0
    tol_mm = 0.001

Outputs of ``kneeopt solve FILE --out DIR``: ``result.json``, ``fitted.urdf``, ``motion.csv``
(the fitted motion with the reference in extra columns) and ``fit.png`` (seed Fig. 5).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ...errors import DataError, InfeasiblePoseError, KneeoptError
from ...io.tables import column_index, number, numeric_column, read_table
from ...model import Mechanism, load_mechanism
from ...motion import GS_COLUMNS, Motion
from ...nlp.problem import (
    FreeParameter,
    IpoptOptionError,
    MultiStart,
    NLPSolution,
    Problem,
    Sample,
    SolverOptions,
    build_nlp,
    solve_nlp,
)
from ...nlp.terms import GS_QUANTITIES, GroodSuntayTerm, RegularisationTerm
from ...units import DEG, MM, from_display, to_display
from ..registry import ProblemFileError, ProblemKind, RunReport, Table, register_kind

# --------------------------------------------------------------------------- tables of parameters


def read_parameter_table(path, column: str) -> dict[str, float]:
    """``{parameter: value}`` from a CSV with a ``parameter`` column and value columns (mm/deg).

    Lines starting with '#' are comments. Errors name the file, the row and the column.
    """
    header, rows = read_table(path, "parameter table")
    ip = column_index(path, header, "parameter", "parameter table")
    iv = column_index(path, header, column, "parameter table")
    return {r[ip].strip(): number(path, r, k, column, iv) for k, r in enumerate(rows)}


def read_reference_table(path, columns: dict[str, str], fixed_frame="tibia", moving_frame="femur",
                         anatomy=None) -> Motion:
    """A motion from any CSV table whose columns map to ``alpha_deg, beta_deg, gamma_deg, px_mm,
    py_mm, pz_mm`` (``columns``: our name -> the table's column; missing translations are 0,
    missing angles are refused). NaN or text in a used cell is an error naming row and column.
    With ``anatomy`` (the mechanism's) the values are anatomical and the motion carries it."""
    path = Path(path)
    header, rows = read_table(path, "reference table")
    if not rows:
        raise DataError(f"{path}: no data rows")
    for ours, theirs in columns.items():
        if ours not in GS_COLUMNS:
            raise DataError(f"reference column '{ours}' is not known; valid: {', '.join(GS_COLUMNS)}")
        if theirs not in header:
            raise DataError(f"{path}: no column '{theirs}' (for {ours}); columns: {', '.join(header)}")
    for need in ("alpha_deg", "beta_deg", "gamma_deg"):
        if need not in columns:
            raise DataError(f"reference table {path}: map the column for {need}")
    vals = {c: np.zeros(len(rows)) for c in GS_COLUMNS}
    for ours, theirs in columns.items():
        vals[ours] = numeric_column(path, header, rows, theirs, "reference table")
    ang = np.column_stack([vals[c] for c in GS_COLUMNS[:3]]) * DEG
    p = np.column_stack([vals[c] for c in GS_COLUMNS[3:]]) * MM
    return Motion.from_grood_suntay(ang, p, fixed_frame=fixed_frame, moving_frame=moving_frame,
                                    meta={"source": str(path), "columns": dict(columns)}, anatomy=anatomy)


# --------------------------------------------------------------------------- the problem


@dataclass
class EstimationSpec:
    """A validated estimation problem (see the module docstring for the file format).

    ``mechanism`` already holds the initial parameter values; bounds are SI.
    """

    name: str
    source: Path | None
    mechanism: Mechanism
    reference: Motion
    driver: str
    free: list
    weights: dict
    normalise: str = "range"
    regularisation: float = 0.0
    translation_offset: str = "fixed"
    offset_bound_mm: float = 50.0
    options: SolverOptions = field(default_factory=SolverOptions)
    multistart: MultiStart = field(default_factory=MultiStart)
    compare: dict | None = None
    compare_label: str = ""
    notes: dict = field(default_factory=dict)

    def driver_values(self) -> np.ndarray:
        """Driver value per reference pose [SI]: the reference's anatomical alpha for 'flexion'/'alpha'
        (compared with the mechanism's anatomical alpha), else the motion's driver."""
        if self.driver in ("flexion", "alpha"):
            return self.reference.grood_suntay()[:, 0]
        if self.reference.driver is None:
            raise DataError(f"driver '{self.driver}' needs driver values in the reference motion; it has none")
        return self.reference.driver


def initial_configurations(mech: Mechanism, driver: str, values) -> tuple[np.ndarray, np.ndarray]:
    """Configurations (n, nq) at driver ``values`` [SI] tracked along one branch from the
    reference configuration, and which of them had a real solution; an infeasible value takes
    the configuration of the nearest feasible one as its guess."""
    from ...kinematics.solver import ClosedLoopSolver

    solver = ClosedLoopSolver(mech, driver)
    values = np.asarray(values, dtype=float)
    order = np.argsort(values)
    path = solver.track(values[order], find_intervals=False)
    Q = np.tile(mech.pinocchio.neutral(), (len(values), 1))
    ok = np.zeros(len(values), dtype=bool)
    sols = path.solutions
    good = [k for k, s in enumerate(sols) if s is not None]
    if not good:
        raise InfeasiblePoseError(f"the initial mechanism has no real solution at any of the {len(values)} samples "
                                  f"of driver '{driver}'")
    for k, i in enumerate(order):
        s = sols[k] if sols[k] is not None else sols[min(good, key=lambda g: abs(g - k))]
        Q[i] = s.q
        ok[i] = sols[k] is not None
    return Q, ok


def estimation_problem(spec: EstimationSpec) -> Problem:
    """The :class:`~kneeopt.nlp.problem.Problem` of an estimation spec."""
    values = spec.driver_values()
    Q, _ = initial_configurations(spec.mechanism, spec.driver, values)
    samples = [Sample(Q[i], float(values[i]), True, f"{to_display(values[i], 'rad'):.6g} deg") for i in range(len(values))]
    terms = [GroodSuntayTerm(spec.reference, spec.weights, spec.normalise, spec.translation_offset, spec.offset_bound_mm)]
    if spec.regularisation > 0:
        terms.append(RegularisationTerm(spec.regularisation))
    return Problem(spec.mechanism, samples, list(spec.free), terms, driver=spec.driver, options=spec.options,
                   multistart=spec.multistart, name=spec.name)


@dataclass
class EstimationResult:
    """A solved estimation: the NLP solution, the fitted motion and the result dictionary."""

    spec: EstimationSpec
    solution: NLPSolution
    fitted_motion: Motion
    result: dict


def fitted_motion(spec: EstimationSpec, sol: NLPSolution) -> Motion:
    """The fitted mechanism's poses ``T_fixed_moving`` at the solution's configurations."""
    from ...kinematics.state import Kinematics

    kin = Kinematics(sol.mechanism)
    poses = np.array([kin.update(q, jacobians=False).relative_pose() for q in sol.configurations])
    mech = spec.mechanism
    return Motion(poses, spec.driver_values(), spec.driver, "rad", mech.fixed_link, mech.moving_link, anatomy=mech.anatomy)


def solve_estimation(spec: EstimationSpec, progress=None) -> EstimationResult:
    """Build and solve an estimation problem (Python API of ``kneeopt solve``)."""
    problem = estimation_problem(spec)
    built = build_nlp(problem)
    sol = solve_nlp(built, progress=progress)
    motion = fitted_motion(spec, sol)
    return EstimationResult(spec, sol, motion, result_dict(spec, sol))


def _mm(mech: Mechanism, d: dict) -> dict:
    return {k: to_display(v, mech.parameter(k).unit) for k, v in d.items()}


def result_dict(spec: EstimationSpec, sol: NLPSolution) -> dict:
    """The content of ``result.json``."""
    mech = spec.mechanism
    free = [fp.name for fp in spec.free]
    bounds = {fp.name: [to_display(fp.lower, mech.parameter(fp.name).unit), to_display(fp.upper, mech.parameter(fp.name).unit)]
              for fp in spec.free}
    params = _mm(mech, sol.parameters)
    inside = all(bounds[n][0] - 1e-9 <= params[n] <= bounds[n][1] + 1e-9 for n in free)
    out = {
        "kind": "estimation",
        "name": spec.name,
        "problem_file": None if spec.source is None else str(spec.source),
        "status": sol.status,
        "objective": sol.objective,
        "iterations": sol.iterations,
        "solve_time_s": sol.solve_time_s,
        "build_time_s": sol.build_time_s,
        "constraint_violation": sol.constraint_violation,
        "constraint_violation_unit": "mm (closures), rad (driver)",
        "parameters": params,
        "initial_parameters": _mm(mech, sol.initial_parameters),
        "bounds": bounds,
        "parameter_unit": "mm",
        "inside_bounds": inside,
        "rms_errors": sol.rms_errors,
        "samples": len(spec.reference),
        "driver": spec.driver,
        "driver_values_deg": [float(v / DEG) for v in spec.driver_values()],
        "weights": spec.weights,
        "normalise": spec.normalise,
        "regularisation": spec.regularisation,
        "auxiliary": sol.auxiliary,
        "multistart": {
            "starts": len(sol.starts),
            "distinct_minima": sol.distinct_minima,
            "runs": [{"index": s.index, "status": s.status, "objective": s.objective, "iterations": s.iterations,
                      "solve_time_s": s.solve_time_s} for s in sol.starts],
        },
    }
    if spec.compare:
        d = {n: params[n] - spec.compare[n] for n in free if n in spec.compare}
        out["distance_from_compare"] = {
            "label": spec.compare_label,
            "max_abs_mm": float(max(abs(v) for v in d.values())) if d else 0.0,
            "rms_mm": float(np.sqrt(np.mean([v * v for v in d.values()]))) if d else 0.0,
            "per_parameter_mm": d,
        }
    out.update(spec.notes)
    return out


def write_estimation(res: EstimationResult, out_dir) -> list[Path]:
    """Write ``result.json`` (always) and, when solved, ``fitted.urdf`` and ``motion.csv``.

    Every file is written atomically; after a failed solve only ``result.json`` (with the
    failure status and the last iterate) is written, and stale fit files (and ``fit.png``,
    which the views draw, :mod:`kneeopt.viz.problem_figures`) are removed.
    """
    from ...io.files import atomic_write_json
    from ...model import save_mechanism

    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    files = []
    if res.solution.success:
        files.append(save_mechanism(res.solution.mechanism, out / "fitted.urdf"))
        ref_gs = res.spec.reference.grood_suntay()
        extra = {f"reference_{c}": ref_gs[:, k] / (DEG if k < 3 else MM) for k, c in enumerate(GS_COLUMNS)}
        files.append(res.fitted_motion.to_csv(out / "motion.csv", extra_columns=extra))
    else:
        for stale in ("fitted.urdf", "motion.csv", "fit.png"):
            (out / stale).unlink(missing_ok=True)
    files.append(atomic_write_json(out / "result.json", res.result))
    return files


def translation_offset_mm(res: EstimationResult):
    """The fitted constant translation offset (3,) [mm] of the Grood-Suntay term, or None."""
    aux = res.solution.auxiliary
    keys = {k[-1]: v for k, v in aux.items() if k.endswith((".offset_x", ".offset_y", ".offset_z"))}
    if not keys:
        return None
    return np.array([keys.get(a, 0.0) for a in "xyz"])


# --------------------------------------------------------------------------- the TOML kind


def _free_parameters(t: Table, mech: Mechanism) -> list[FreeParameter]:
    names = t.require("free", list)
    valid = mech.parameter_names
    if not names:
        t.fail("free", "is empty: a fit with no free parameter has nothing to fit; list parameters, e.g. \"d11\"")
    for i, n in enumerate(names):
        if not isinstance(n, str):
            t.fail("free", f"entry {i} ({n!r}) is not a parameter name")
        if n not in valid:
            t.fail("free", f"unknown parameter '{n}'; valid: {', '.join(valid)}")
    if len(set(names)) != len(names):
        dup = next(n for n in names if names.count(n) > 1)
        t.fail("free", f"parameter '{dup}' is listed twice")
    pm = t.number("plus_minus_mm", None, minimum=0.0)
    if pm is not None and pm <= 0:
        t.fail("plus_minus_mm", f"{pm:g} gives bounds of zero width: nothing to fit; give a positive half-width in mm")
    bt = t.table("bounds_mm")
    bt.take_all()
    for n in bt.keys():
        if n not in names:
            bt.fail(n, f"'{n}' is not a free parameter; free: {', '.join(names)}")
    out = []
    for n in names:
        p = mech.parameter(n)
        x0 = p.display_value
        if n in bt.data:
            b = bt.numbers(n)
            if len(b) != 2:
                bt.fail(n, f"must be [lower, upper] in {p.display_unit}, got {b}")
            lo, hi = b
        elif pm is not None:
            lo, hi = x0 - pm, x0 + pm
        else:
            t.fail("bounds_mm", f"no bounds for '{n}': give plus_minus_mm or bounds_mm.{n}")
        key = f"bounds_mm.{n}" if n in bt.data else "plus_minus_mm"
        if lo > hi:
            t.fail(key, f"lower bound {lo:g} is above upper bound {hi:g} {p.display_unit} for '{n}'")
        if lo == hi:
            t.fail(key, f"bounds [{lo:g}, {hi:g}] {p.display_unit} of '{n}' have zero width: the parameter is not free; "
                        f"remove it from 'free' or widen its bounds")
        if x0 < lo - 1e-12:
            t.fail(key, f"lower bound {lo:g} {p.display_unit} of '{n}' is above its initial value {x0:g} {p.display_unit}")
        if x0 > hi + 1e-12:
            t.fail(key, f"upper bound {hi:g} {p.display_unit} of '{n}' is below its initial value {x0:g} {p.display_unit}")
        out.append(FreeParameter(n, from_display(lo, p.unit), from_display(hi, p.unit)))
    t.done()
    bt.done()
    return out


def _reference(t: Table, mech: Mechanism) -> tuple[Motion, dict]:
    notes = {}
    has_motion, has_table = "motion" in t, "table" in t
    if has_motion == has_table:
        t.fail("motion", "give exactly one of 'motion' (a motion CSV) or 'table' (a CSV with [reference.columns])")
    try:
        if has_motion:
            path = t.path_value("motion")
            ref = Motion.from_csv(path)
        else:
            path = t.path_value("table")
            ct = t.table("columns", required=True)
            ct.take_all()
            cols = {}
            for k in ct.keys():
                cols[k] = ct.get(k, str)
            ref = read_reference_table(path, cols, mech.fixed_link, mech.moving_link, mech.anatomy)
            notes["reference_columns"] = cols
    except DataError as exc:
        raise ProblemFileError(f"{t.source}: key '{t.key('motion' if has_motion else 'table')}': {exc}") from None
    notes["reference_file"] = str(path)
    if "flexion_deg" in t:
        want = t.numbers("flexion_deg")
        if len(want) < 2:
            t.fail("flexion_deg", f"lists {len(want)} pose(s); a fit needs at least 2 reference poses (or leave the key "
                                  f"out to use every pose)")
        dup = next((a for k, a in enumerate(want) if a in want[:k]), None)
        if dup is not None:
            t.fail("flexion_deg", f"{dup:g} deg is listed twice")
        have = ref.grood_suntay()[:, 0] / DEG
        idx = []
        for a in want:
            k = int(np.argmin(np.abs(have - a)))
            if abs(have[k] - a) > 1e-6:
                t.fail("flexion_deg", f"no reference pose at {a:g} deg; the reference has "
                                      f"{', '.join(f'{h:.6g}' for h in have)} deg")
            idx.append(k)
        ref = ref.subset(idx)
    if len(ref) < 2:
        t.fail("flexion_deg", f"need at least 2 reference poses, have {len(ref)}")
    return ref, notes


def load_estimation_table(t: Table, source: Path) -> EstimationSpec:
    """Read and validate an 'estimation' problem file (called by the registry)."""
    name = t.get("name", str, Path(source).stem)
    mpath = t.path_value("mechanism")
    try:
        mech = load_mechanism(mpath)
    except KneeoptError as exc:
        raise ProblemFileError(f"{source}: key 'mechanism': {exc}") from None
    driver = t.get("driver", str, "flexion")
    from ...kinematics.drivers import available_drivers

    if driver not in available_drivers(mech):
        t.fail("driver", f"unknown driver '{driver}'; valid: {', '.join(available_drivers(mech))}")
    pt = t.table("parameters", required=True)
    it = pt.table("initial_mm")
    it.take_all()
    init = {}
    for n in it.keys():
        if n not in mech.parameters:
            it.fail(n, f"unknown parameter '{n}'; valid: {', '.join(mech.parameter_names)}")
        init[n] = it.number(n)
    mech = mech.with_parameters(init, display=True)
    free = _free_parameters(pt, mech)
    rt = t.table("reference", required=True)
    ref, notes = _reference(rt, mech)
    offset = rt.get("translation_offset", str, "fixed", choices=["fixed", "free"])
    obound = rt.number("offset_bound_mm", 50.0, minimum=0.0)
    rt.done()
    ot = t.table("objective")
    normalise = ot.get("normalise", str, "range", choices=["range", "none"])
    reg = ot.number("regularisation", 0.0, minimum=0.0)
    wt = ot.table("weights")
    wt.take_all()
    weights = {}
    for k in wt.keys():
        if k not in GS_QUANTITIES:
            wt.fail(k, f"unknown quantity; valid: {', '.join(GS_QUANTITIES)}")
        weights[k] = wt.number(k, minimum=0.0)
    if not wt.keys():
        weights = {k: 1.0 for k in ("beta", "gamma", "px", "py", "pz")}
    elif not any(w > 0 for w in weights.values()):
        ot.fail("weights", "every weight is 0: the objective is 0 for any parameters and there is nothing to fit; "
                           "give at least one of " + ", ".join(GS_QUANTITIES) + " a positive weight")
    ot.done()
    if driver in ("flexion", "alpha") and weights.get("alpha", 0.0) > 0:
        wt.fail("alpha", "alpha is held by the driver at the reference value; its weight must be 0")
    st = t.table("solver")
    d = SolverOptions()
    options = SolverOptions(
        max_iter=st.integer("max_iter", d.max_iter, minimum=0),
        tol=st.number("tol", d.tol, minimum=0.0),
        constr_viol_tol=st.number("constr_viol_tol", d.constr_viol_tol, minimum=0.0),
        hessian=st.get("hessian", str, d.hessian, choices=["exact", "limited-memory"]),
        print_level=st.integer("print_level", d.print_level, minimum=0, maximum=12),
    )
    st.done()
    mt = t.table("multistart")
    dm = MultiStart()
    ms = MultiStart(starts=mt.integer("starts", dm.starts, minimum=0, maximum=100_000),
                    seed=mt.integer("seed", dm.seed, minimum=0),
                    spread=mt.number("spread", dm.spread, minimum=0.0, maximum=1.0),
                    tol_mm=mt.number("tol_mm", dm.tol_mm, minimum=0.0))
    mt.done()
    compare, label = None, ""
    if "compare" in t:
        ct = t.table("compare")
        cpath = ct.path_value("table")
        col = ct.require("column", str)
        try:
            compare = read_parameter_table(cpath, col)
        except DataError as exc:
            raise ProblemFileError(f"{source}: key 'compare.table': {exc}") from None
        label = f"{Path(cpath).name}:{col}"
        ct.done()
    nt = t.table("notes")
    nt.take_all()
    for k in nt.keys():
        notes[k] = nt.get(k, str)
    pt.done()
    spec = EstimationSpec(name, Path(source), mech, ref, driver, free, weights, normalise, reg, offset, obound,
                          options, ms, compare, label, notes)
    # the Grood-Suntay term checks the reference ranges: surface its errors with the key
    try:
        GroodSuntayTerm(ref, weights, normalise, offset, obound)
    except DataError as exc:
        raise ProblemFileError(f"{source}: key 'objective.weights': {exc}") from None
    return spec


class EstimationKind(ProblemKind):
    """'estimation': parameters of a mechanism fitted to a reference motion."""

    name = "estimation"

    def load(self, table: Table, source: Path) -> EstimationSpec:
        return load_estimation_table(table, source)

    def run(self, spec: EstimationSpec, out_dir: Path, progress=None) -> RunReport:
        try:
            res = solve_estimation(spec, progress=progress)
        except IpoptOptionError as exc:
            raise IpoptOptionError(f"{spec.source}: [solver]: {exc}") from None
        files = write_estimation(res, out_dir)
        r = res.result
        lines = [f"status: {r['status']}", f"objective: {r['objective']:.6g}", f"iterations: {r['iterations']}",
                 f"solve time: {r['solve_time_s']:.3f} s (build {r['build_time_s']:.3f} s)",
                 f"starts: {r['multistart']['starts']}, distinct minima: {r['multistart']['distinct_minima']}"]
        for k, v in r["rms_errors"].items():
            lines.append(f"rms {k}: {v['value']:.4g} {v['unit']}")
        if "distance_from_compare" in r:
            dc = r["distance_from_compare"]
            lines.append(f"distance from {dc['label']}: max {dc['max_abs_mm']:.3f} mm, rms {dc['rms_mm']:.3f} mm")
        return RunReport(r["status"], files, lines, res)


register_kind(EstimationKind())


def load_estimation(path) -> EstimationSpec:
    """Read an 'estimation' problem file (Python API)."""
    from ..registry import load_problem

    lp = load_problem(path)
    if lp.kind.name != "estimation":
        raise ProblemFileError(f"{path}: kind '{lp.kind.name}' is not 'estimation'")
    return lp.spec


def estimate(path, out_dir=None, progress=None) -> EstimationResult:
    """Solve an estimation problem file; with ``out_dir``, write its result files there too
    (the figure comes with :func:`kneeopt.solve`)."""
    spec = load_estimation(path)
    res = solve_estimation(spec, progress=progress)
    if out_dir is not None:
        write_estimation(res, out_dir)
    return res


__all__ = ["EstimationKind", "EstimationResult", "EstimationSpec", "estimate", "estimation_problem", "fitted_motion",
           "initial_configurations", "load_estimation", "read_parameter_table", "read_reference_table",
           "result_dict", "solve_estimation", "translation_offset_mm", "write_estimation"]
