"""The file spec of problem kind 'estimation' (seed 000 Eq. 2.23): reading and validating it.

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
    # sto = "shared:jam/dynamic_mri_passive_body_transformations.sto"   # ... or an OpenSim .sto of body
    # femur_body = "femur_distal_r"; tibia_body = "tibia_proximal_r"      #     transforms (ISB-like frames)
    # side = "right"                  # the measured knee (see reference_side); a mechanism of the other side is mirrored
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

import os
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ...errors import DataError, KneeoptError, UnknownNameError
from ...geometry.anatomy import Anatomy
from ...io.tables import column_index, number, numeric_column, read_table
from ...model import Mechanism, load_mechanism
from ...motion import GS_COLUMNS, Motion
from ...nlp.problem import FreeParameter, MultiStart, SolverOptions
from ...nlp.terms import GS_QUANTITIES, GroodSuntayTerm
from ...units import DEG, MM, from_display
from ..registry import ProblemFileError, Table
from ..settings import read_multistart, read_solver

#: the weights of the objective when the file gives none
DEFAULT_WEIGHTS = {"beta": 1.0, "gamma": 1.0, "px": 1.0, "py": 1.0, "pz": 1.0}

# --------------------------------------------------------------------------- tables of parameters and motions


def read_parameter_table(path: str | os.PathLike[str], column: str) -> dict[str, float]:
    """``{parameter: value}`` from a CSV with a ``parameter`` column and value columns (mm/deg).

    Lines starting with '#' are comments. Errors name the file, the row and the column.
    """
    header, rows = read_table(path, "parameter table")
    ip = column_index(path, header, "parameter", "parameter table")
    iv = column_index(path, header, column, "parameter table")
    return {r[ip].strip(): number(path, r, k, column, iv) for k, r in enumerate(rows)}


def read_reference_table(path: str | os.PathLike[str], columns: dict[str, str], fixed_frame: str = "tibia",
                         moving_frame: str = "femur", anatomy: Anatomy | None = None) -> Motion:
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


# --------------------------------------------------------------------------- the spec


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
    free: list[FreeParameter]
    weights: dict[str, float]
    normalise: str = "range"
    regularisation: float = 0.0
    translation_offset: str = "fixed"
    offset_bound_mm: float = 50.0
    options: SolverOptions = field(default_factory=SolverOptions)
    multistart: MultiStart = field(default_factory=MultiStart)
    compare: dict[str, float] | None = None
    compare_label: str = ""
    notes: dict[str, object] = field(default_factory=dict)

    def driver_values(self) -> np.ndarray:
        """Driver value per reference pose [SI]: the reference's anatomical alpha for 'flexion'/'alpha'
        (compared with the mechanism's anatomical alpha), else the motion's driver."""
        if self.driver in ("flexion", "alpha"):
            return self.reference.grood_suntay()[:, 0]
        if self.reference.driver is None:
            raise DataError(f"driver '{self.driver}' needs driver values in the reference motion; it has none")
        return self.reference.driver



@dataclass(frozen=True)
class ObjectiveSpec:
    """The ``[objective]`` table: weights w_i per Grood-Suntay quantity, normalisation, regularisation."""

    weights: dict[str, float]
    normalise: str
    regularisation: float


@dataclass(frozen=True)
class ReferenceSpec:
    """The ``[reference]`` table: the reference motion, the offset mode and bound, and notes for result.json."""

    motion: Motion
    translation_offset: str
    offset_bound_mm: float
    notes: dict[str, object]


# --------------------------------------------------------------------------- one function per table


def read_mechanism(t: Table, source: Path) -> Mechanism:
    """The mechanism the file names (key ``mechanism``), errors naming the key."""
    try:
        return load_mechanism(t.path_value("mechanism"))
    except KneeoptError as exc:
        raise ProblemFileError(f"{source}: key 'mechanism': {exc}") from None


def read_driver(t: Table, mech: Mechanism) -> str:
    """The driver (key ``driver``, default ``flexion``), one of the mechanism's."""
    from ...kinematics.drivers import available_drivers

    driver: str = t.get("driver", str, "flexion")
    if driver not in available_drivers(mech):
        t.fail("driver", f"unknown driver '{driver}'; valid: {', '.join(available_drivers(mech))}")
    return driver


def read_initial_values(parameters: Table, mech: Mechanism) -> Mechanism:
    """The mechanism with ``[parameters.initial_mm]`` applied (start values other than the file's)."""
    initial = parameters.table("initial_mm")
    initial.take_all()
    values_mm: dict[str, float] = {}
    for n in initial.keys():
        if n not in mech.parameters:
            initial.fail(n, f"unknown parameter '{n}'; valid: {', '.join(mech.parameter_names)}")
        values_mm[n] = initial.number(n)
    return mech.with_parameters(values_mm, display=True)


def _mirrored_bounds(t: Table, name: str, lo: float, hi: float, signs: dict[str, float | None] | None) -> tuple[float, float]:
    """Bounds written for the mechanism file's side, on its mirror (``signs``: :func:`parameter_signs`)."""
    if signs is None:
        return lo, hi
    s = signs[name]
    if s is None:
        t.fail(f"bounds_mm.{name}", f"the mechanism is mirrored to the reference's side and its mirror mixes '{name}' "
                                    f"with other coordinates: give plus_minus_mm instead")
    return (-hi, -lo) if s < 0 else (lo, hi)


def read_free_parameters(t: Table, mech: Mechanism, signs: dict[str, float | None] | None = None) -> list[FreeParameter]:
    """The ``[parameters]`` table's free parameters and bounds (``signs``: the mechanism is the mirror of the
    file's, and bounds given per parameter are the file's side's)."""
    names: list[str] = t.require("free", list)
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
    bounds_table = t.table("bounds_mm")
    bounds_table.take_all()
    for n in bounds_table.keys():
        if n not in names:
            bounds_table.fail(n, f"'{n}' is not a free parameter; free: {', '.join(names)}")
    out: list[FreeParameter] = []
    for n in names:
        p = mech.parameter(n)
        x0 = p.display_value
        if n in bounds_table.data:
            b = bounds_table.numbers(n)
            if len(b) != 2:
                bounds_table.fail(n, f"must be [lower, upper] in {p.display_unit}, got {b}")
            lo, hi = _mirrored_bounds(bounds_table, n, b[0], b[1], signs)
        elif pm is not None:
            lo, hi = x0 - pm, x0 + pm
        else:
            t.fail("bounds_mm", f"no bounds for '{n}': give plus_minus_mm or bounds_mm.{n}")
        key = f"bounds_mm.{n}" if n in bounds_table.data else "plus_minus_mm"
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
    bounds_table.done()
    return out


def _check_knee_sized(t: Table, key: str, path: Path, ref: Motion) -> None:
    """Refuse a reference whose femur-tibia translations are too long for a knee (mm read as m, or m as mm)."""
    from ...io.sto import MAX_KNEE_TRANSLATION_M

    if not len(ref):
        return
    dist = np.linalg.norm(ref.translations, axis=1)
    i = int(np.argmax(dist))
    if dist[i] > MAX_KNEE_TRANSLATION_M:
        t.fail(key, f"{path}: pose {i} puts the femur {dist[i]:.4g} m from the tibia, more than the "
                    f"{MAX_KNEE_TRANSLATION_M:g} m a knee allows; are the translations in the unit the "
                    f"columns say (mm in a motion CSV)?")


def _reference_motion(t: Table, mech: Mechanism) -> tuple[Motion, dict[str, object]]:
    notes: dict[str, object] = {}
    has_motion, has_table, has_sto = "motion" in t, "table" in t, "sto" in t
    if has_motion + has_table + has_sto != 1:
        t.fail("motion", "give exactly one of 'motion' (a motion CSV), 'table' (a CSV with [reference.columns]) or "
                         "'sto' (an OpenSim .sto of body transforms with femur_body and tibia_body)")
    femur_body: str = t.require("femur_body", str) if has_sto else ""
    tibia_body: str = t.require("tibia_body", str) if has_sto else ""
    try:
        if has_sto:
            path = t.path_value("sto")
            ref = _sto_reference(path, femur_body, tibia_body, mech)
        elif has_motion:
            path = t.path_value("motion")
            ref = Motion.from_csv(path)
        else:
            path = t.path_value("table")
            columns_table = t.table("columns", required=True)
            columns_table.take_all()
            cols: dict[str, str] = {}
            for k in columns_table.keys():
                cols[k] = columns_table.get(k, str)
            ref = read_reference_table(path, cols, mech.fixed_link, mech.moving_link, mech.anatomy)
            notes["reference_columns"] = cols
    except (DataError, UnknownNameError) as exc:
        key = "sto" if has_sto else "motion" if has_motion else "table"
        raise ProblemFileError(f"{t.source}: key '{t.key(key)}': {exc}") from None
    _check_knee_sized(t, "sto" if has_sto else "motion" if has_motion else "table", path, ref)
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
        idx: list[int] = []
        for a in want:
            j = int(np.argmin(np.abs(have - a)))
            if abs(have[j] - a) > 1e-6:
                t.fail("flexion_deg", f"no reference pose at {a:g} deg; the reference has "
                                      f"{', '.join(f'{h:.6g}' for h in have)} deg")
            idx.append(j)
        ref = ref.subset(idx)
    if len(ref) < 2:
        t.fail("flexion_deg", f"need at least 2 reference poses, have {len(ref)}")
    return ref, notes


def _sto_reference(path: Path, femur: str, tibia: str, mech: Mechanism) -> Motion:
    """``sto``: the femur body's pose in the tibia body's frame, frame by frame (both ISB-like frames of a knee of
    the mechanism's side), as an anatomical motion; keys ``femur_body`` and ``tibia_body``."""
    from ...io.sto import read_sto_motion

    m = read_sto_motion(path, tibia, femur)
    return Motion(m.poses, fixed_frame=tibia, moving_frame=femur, time=m.time,
                  meta={"source": str(path), "femur_body": femur, "tibia_body": tibia},
                  anatomy=Anatomy(femur, tibia, mech.anatomy.side if mech.anatomy is not None else "right"))


def reference_side(t: Table, mech: Mechanism) -> tuple[str | None, str]:
    """The side of the reference's knee and how it is known: the key ``side``; for an .sto, the ``_r`` / ``_l``
    ending both bodies' names share; for a motion CSV, its ``# side=`` line. None for anatomical values with no
    side (a table, a motion CSV without anatomy): they mean the same on either side. An .sto whose side is
    not known is taken to be the mechanism's ("assumed")."""
    from ...geometry import SIDES
    from ...model.mirror import side_of_bodies

    side = t.get("side", str, None, choices=list(SIDES))
    if side is not None:
        return side, "key 'reference.side'"
    if "sto" in t:
        bodies = [str(t.data.get(k, "")) for k in ("femur_body", "tibia_body")]
        body_side = side_of_bodies(*bodies)
        if body_side is not None:
            return body_side, f"the bodies {bodies[0]}, {bodies[1]}"
        assert mech.anatomy is not None  # Mechanism.__post_init__ sets it
        return mech.anatomy.side, "assumed"
    if "motion" in t:
        try:
            anatomy = Motion.from_csv(t.path_value("motion")).anatomy
        except KneeoptError:
            anatomy = None  # the reader of the reference says what is wrong with it
        if anatomy is not None and anatomy.declared:
            return anatomy.side, f"the '# side={anatomy.side}' line of the motion"
    return None, "anatomical values"


def mechanism_of_reference_side(t: Table, mech: Mechanism, source: Path) -> tuple[Mechanism, dict[str, float | None] | None]:
    """The mechanism, or its mirror (one warning line) where the reference is a knee of the other side, and
    then the signs of its parameters under the mirror (:func:`~kneeopt.model.mirror.parameter_signs`)."""
    import warnings

    from ...model import MirrorWarning, mechanism_for_side
    from ...model.mirror import parameter_signs

    side, how = reference_side(t, mech)
    if side is None:
        return mech, None
    if how == "assumed":
        warnings.warn(f"{source}: the reference .sto does not say which knee it is: its frames are taken to be a "
                      f"{side} knee's, the mechanism's; say so with [reference] side = \"right\" or \"left\"",
                      MirrorWarning, stacklevel=3)
        return mech, None
    try:
        mirrored = mechanism_for_side(mech, side, f"the reference ({how})")
    except KneeoptError as exc:
        raise ProblemFileError(f"{source}: key 'mechanism': the reference is a {side} knee and the mechanism cannot "
                               f"be mirrored: {exc}") from None
    return mirrored, (None if mirrored is mech else parameter_signs(mech))


def read_reference(t: Table, mech: Mechanism) -> ReferenceSpec:
    """The ``[reference]`` table: motion, poses used, translation offset (``fixed`` or ``free``) and its bound."""
    motion, notes = _reference_motion(t, mech)
    offset: str = t.get("translation_offset", str, "fixed", choices=["fixed", "free"])
    bound = t.number("offset_bound_mm", 50.0, minimum=0.0)
    t.done()
    return ReferenceSpec(motion, offset, bound, notes)


def read_objective(t: Table, driver: str) -> ObjectiveSpec:
    """The ``[objective]`` table; alpha may not weigh when the driver holds it."""
    normalise: str = t.get("normalise", str, "range", choices=["range", "none"])
    regularisation = t.number("regularisation", 0.0, minimum=0.0)
    weights_table = t.table("weights")
    weights_table.take_all()
    weights: dict[str, float] = {}
    for k in weights_table.keys():
        if k not in GS_QUANTITIES:
            weights_table.fail(k, f"unknown quantity; valid: {', '.join(GS_QUANTITIES)}")
        weights[k] = weights_table.number(k, minimum=0.0)
    if not weights_table.keys():
        weights = dict(DEFAULT_WEIGHTS)
    elif not any(w > 0 for w in weights.values()):
        t.fail("weights", "every weight is 0: the objective is 0 for any parameters and there is nothing to fit; "
                          "give at least one of " + ", ".join(GS_QUANTITIES) + " a positive weight")
    t.done()
    if driver in ("flexion", "alpha") and weights.get("alpha", 0.0) > 0:
        weights_table.fail("alpha", "alpha is held by the driver at the reference value; its weight must be 0")
    return ObjectiveSpec(weights, normalise, regularisation)


def read_compare(t: Table, source: Path,
                 signs: dict[str, float | None] | None = None) -> tuple[dict[str, float] | None, str]:
    """The optional ``[compare]`` table: a known parameter set ``{name: mm}`` (of the mechanism file's side:
    mirrored with ``signs`` where the mechanism is) and its label."""
    if "compare" not in t:
        return None, ""
    compare = t.table("compare")
    path = compare.path_value("table")
    column: str = compare.require("column", str)
    try:
        values = read_parameter_table(path, column)
    except DataError as exc:
        raise ProblemFileError(f"{source}: key 'compare.table': {exc}") from None
    compare.done()
    if signs is not None:
        mixed = [n for n in values if n in signs and signs[n] is None]
        if mixed:
            compare.fail("table", f"the mechanism is mirrored to the reference's side and its mirror mixes "
                                  f"{', '.join(mixed)} with other coordinates; the known set cannot be compared")
        values = {n: v * (signs.get(n) or 1.0) for n, v in values.items()}
    return values, f"{path.name}:{column} (mirrored)" if signs is not None else f"{path.name}:{column}"


def read_notes(t: Table) -> dict[str, str]:
    """The optional ``[notes]`` table: text copied into result.json."""
    notes = t.table("notes")
    notes.take_all()
    return {k: notes.get(k, str) for k in notes.keys()}


def load_estimation_table(t: Table, source: Path) -> EstimationSpec:
    """Read and validate an 'estimation' problem file (called by the registry), one table at a time."""
    name: str = t.get("name", str, Path(source).stem)
    mech = read_mechanism(t, source)
    driver = read_driver(t, mech)
    parameters = t.table("parameters", required=True)
    mech = read_initial_values(parameters, mech)
    reference_table = t.table("reference", required=True)
    mech, signs = mechanism_of_reference_side(reference_table, mech, source)
    free = read_free_parameters(parameters, mech, signs)
    reference = read_reference(reference_table, mech)
    objective = read_objective(t.table("objective"), driver)
    options = read_solver(t.table("solver"))
    multistart = read_multistart(t.table("multistart"))
    compare, label = read_compare(t, source, signs)
    notes: dict[str, object] = dict(reference.notes)
    notes.update(read_notes(t))
    parameters.done()
    # the Grood-Suntay term checks the reference ranges: surface its errors with the key
    try:
        GroodSuntayTerm(reference.motion, objective.weights, objective.normalise, reference.translation_offset,
                        reference.offset_bound_mm)
    except DataError as exc:
        raise ProblemFileError(f"{source}: key 'objective.weights': {exc}") from None
    return EstimationSpec(name, Path(source), mech, reference.motion, driver, free, objective.weights,
                          objective.normalise, objective.regularisation, reference.translation_offset,
                          reference.offset_bound_mm, options, multistart, compare, label, notes)
