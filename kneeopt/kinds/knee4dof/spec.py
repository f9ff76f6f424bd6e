"""The file spec of problem kind 'knee4dof': reading and validating it, one function per table.

File format (TOML, mm and degrees; paths relative to the file, or ``shared:REL``)::

    kind = "knee4dof"
    name = "..."                                 # optional
    mechanism = "../urdf/arredondo2019_rrpp_4sps.urdf"   # a 4-DoF knee of seed 001

    [workspace]
    format = "sto"                               # or "csv" (a motion CSV), or "synthetic"
    file = "shared:..."                          # sto and csv
    poses = 21                                   # synthetic: number of poses
    fixed_body = "femur_r"; moving_body = "tibia_r"   # sto: the two bodies
    pattern_offset_mm = [0, 0, 0]                # sto: the pattern in the moving body's frame
    flexion = "theta1"                           # or "jam" (the .sto's own convention), "driver" (the CSV's)
    flexion_offset_deg = 0
    side = "right"                               # the measured knee (default: see workspace_side)

    [placement]
    method = "fit"                               # Eq. 6.10-6.15; or "given"
    reference = 0                                # fit: a pose index, or "min_flexion"
    planar_limit = 0.5                           # fit: PlacementWarning above this out-of-plane ratio
    # given: femur_xyz_mm, femur_rpy_deg, pattern_xyz_mm, pattern_rpy_deg (3 numbers each)

    [closest]
    w_rot_per_deg = 1.0; w_pos_per_mm = 1.0; sequential_axis = "x"   # or "z"

    [adjustment]
    prescribed = "table_6_5"                     # or "workspace_columns" (a CSV's <LIG>_length_mm)
    bound_mm = 20; regularisation = 0.0; weight_per_mm = 1.0

    [solver]                                     # kneeopt.kinds.settings (default tol 1e-10)
    [multistart]                                 # per-ligament starts (Appendix C's convexity check)
    [notes]                                      # text copied into result.json
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from ...model import Mechanism

from ...errors import KneeoptError
from ...geometry import SIDES
from ...nlp.problem import MultiStart, SolverOptions
from ..registry import ProblemFileError, Table
from ..settings import read_multistart, read_solver
from .model import LIGAMENTS

WORKSPACE_FORMATS = ("sto", "csv", "synthetic")
FLEXION_SOURCES = ("jam", "theta1", "driver")
PRESCRIBED = ("table_6_5", "workspace_columns")
#: the kind's own solver defaults (the shared reader's keys)
SOLVER_DEFAULTS = SolverOptions(tol=1e-10)


@dataclass(frozen=True)
class WorkspaceSpec:
    """The ``[workspace]`` table: where the measured poses come from and how flexion is read."""

    format: str
    file: Path | None = None
    poses: int = 21
    fixed_body: str = ""
    moving_body: str = ""
    pattern_offset_mm: tuple[float, ...] = (0.0, 0.0, 0.0)
    flexion: str = "theta1"
    flexion_offset_deg: float = 0.0
    side: str | None = None


@dataclass(frozen=True)
class PlacementSpec:
    """The ``[placement]`` table: fitted in the workspace (Eq. 6.10-6.15) or given."""

    method: str
    reference: int | str = 0
    planar_limit: float = 0.5
    femur_xyz_mm: tuple[float, ...] = ()
    femur_rpy_deg: tuple[float, ...] = ()
    pattern_xyz_mm: tuple[float, ...] = ()
    pattern_rpy_deg: tuple[float, ...] = ()


@dataclass(frozen=True)
class ClosestSpec:
    """The ``[closest]`` table: the closest-pose NLP's weights and the sequential procedure's axis."""

    w_rot_per_deg: float = 1.0
    w_pos_per_mm: float = 1.0
    sequential_axis: str = "x"


@dataclass(frozen=True)
class AdjustmentSpec:
    """The ``[adjustment]`` table: prescribed lengths, the box around the start points, weights."""

    prescribed: str = "table_6_5"
    bound_mm: float = 20.0
    regularisation: float = 0.0
    weight_per_mm: float = 1.0


@dataclass
class Knee4DofSpec:
    """A 'knee4dof' problem file, validated (see the module docstring for the keys)."""

    name: str
    source: Path
    mechanism: Mechanism
    workspace: WorkspaceSpec
    placement: PlacementSpec
    closest: ClosestSpec
    adjustment: AdjustmentSpec
    options: SolverOptions
    multistart: MultiStart
    notes: dict[str, str] = field(default_factory=dict)


def read_mechanism(t: Table, source: Path) -> Mechanism:
    """The mechanism (key ``mechanism``): a 4-DoF knee of seed 001 with its RRPP chain and insertion points."""
    from ...model import load_mechanism

    try:
        mech = load_mechanism(t.path_value("mechanism"))
    except KneeoptError as exc:
        raise ProblemFileError(f"{source}: key 'mechanism': {exc}") from None
    names = [q.name for q in mech.points]
    missing = [p for lig in LIGAMENTS for p in (f"A_{lig}", f"B_{lig}") if p not in names]
    if missing or "theta1_origin_y" not in mech.parameters:
        t.fail("mechanism", f"not a 4-DoF knee of seed 001 (needs the RRPP chain and points A_<lig>, B_<lig>); "
                            f"missing: {', '.join(missing) or 'theta1'}")
    return mech


def read_workspace(t: Table) -> WorkspaceSpec:
    """The ``[workspace]`` table."""
    fmt: str = t.require("format", str, choices=WORKSPACE_FORMATS)
    spec = WorkspaceSpec(fmt)
    if fmt == "synthetic":
        spec = replace(spec, poses=t.integer("poses", 21, minimum=3, maximum=100_000))
    else:
        spec = replace(spec, file=t.path_value("file"))
    if fmt == "sto":
        spec = replace(spec, fixed_body=t.require("fixed_body", str), moving_body=t.require("moving_body", str))
        offset = t.numbers("pattern_offset_mm", [0.0, 0.0, 0.0])
        if len(offset) != 3:
            t.fail("pattern_offset_mm", "must hold 3 numbers (x, y, z in the moving body's frame, mm)")
        spec = replace(spec, pattern_offset_mm=tuple(offset))
    spec = replace(spec, flexion=t.get("flexion", str, "theta1", choices=FLEXION_SOURCES),
                   flexion_offset_deg=t.number("flexion_offset_deg", 0.0),
                   side=t.get("side", str, None, choices=list(SIDES)))
    t.done()
    return spec


def workspace_side(ws: WorkspaceSpec, mech: Mechanism) -> tuple[str, str]:
    """The side of the measured knee and how it is known: the key ``side``; for an .sto, the ``_r`` / ``_l``
    ending both bodies' names share (OpenSim's naming); for a CSV, its ``# side=`` line; a synthetic workspace
    is the thesis's knee, a left one. Otherwise the mechanism's side, said to be assumed."""
    if ws.side is not None:
        return ws.side, "key 'workspace.side'"
    if ws.format == "synthetic":
        return "left", "a synthetic workspace of the thesis's (left) knee"
    if ws.format == "sto":
        from ...model.mirror import side_of_bodies

        body_side = side_of_bodies(ws.fixed_body, ws.moving_body)
        if body_side is not None:
            return body_side, f"the bodies {ws.fixed_body}, {ws.moving_body}"
    elif ws.file is not None:
        from ...motion import Motion

        try:
            anatomy = Motion.from_csv(ws.file).anatomy
        except KneeoptError:
            anatomy = None  # the workspace reader says what is wrong with the file
        if anatomy is not None and anatomy.declared:
            return anatomy.side, f"the '# side={anatomy.side}' line of {ws.file}"
    assert mech.anatomy is not None  # Mechanism.__post_init__ sets it
    return mech.anatomy.side, "assumed"


def read_placement(t: Table) -> PlacementSpec:
    """The ``[placement]`` table."""
    method: str = t.require("method", str, choices=["fit", "given"])
    if method == "fit":
        ref: int | str = t.get("reference", (int, str), 0)
        if isinstance(ref, str) and ref != "min_flexion":
            t.fail("reference", f"'{ref}' is not valid; valid: a pose index or 'min_flexion'")
        spec = PlacementSpec(method, reference=ref, planar_limit=t.number("planar_limit", 0.5, minimum=0.0))
    else:
        given = [_three_numbers(t, k) for k in ("femur_xyz_mm", "femur_rpy_deg", "pattern_xyz_mm", "pattern_rpy_deg")]
        spec = PlacementSpec(method, femur_xyz_mm=given[0], femur_rpy_deg=given[1], pattern_xyz_mm=given[2],
                             pattern_rpy_deg=given[3])
    t.done()
    return spec


def _three_numbers(t: Table, k: str) -> tuple[float, ...]:
    v = t.numbers(k)
    if len(v) != 3:
        t.fail(k, "must hold 3 numbers")
    return tuple(v)


def read_closest(t: Table) -> ClosestSpec:
    """The ``[closest]`` table."""
    spec = ClosestSpec(t.number("w_rot_per_deg", 1.0, minimum=0.0), t.number("w_pos_per_mm", 1.0, minimum=0.0),
                       t.get("sequential_axis", str, "x", choices=["x", "z"]))
    if spec.w_rot_per_deg == 0 and spec.w_pos_per_mm == 0:
        t.fail("w_rot_per_deg", "w_rot_per_deg and w_pos_per_mm are both 0: the closest pose has nothing to fit")
    t.done()
    return spec


def read_adjustment(t: Table, workspace: WorkspaceSpec) -> AdjustmentSpec:
    """The ``[adjustment]`` table; length columns need a CSV workspace."""
    spec = AdjustmentSpec(t.get("prescribed", str, "table_6_5", choices=PRESCRIBED),
                          t.number("bound_mm", 20.0, minimum=0.0), t.number("regularisation", 0.0, minimum=0.0),
                          t.number("weight_per_mm", 1.0, minimum=0.0))
    for k in ("bound_mm", "weight_per_mm"):
        if getattr(spec, k) <= 0:
            t.fail(k, f"{getattr(spec, k):g} leaves the adjustment nothing to fit; give a positive number")
    if spec.prescribed == "workspace_columns" and workspace.format == "sto":
        t.fail("prescribed", "an .sto workspace has no length columns; use 'table_6_5'")
    t.done()
    return spec


def mechanism_of_workspace_side(mech: Mechanism, ws: WorkspaceSpec, source: Path) -> Mechanism:
    """The mechanism, or its mirror (one warning line) where the workspace is a knee of the other side;
    a workspace whose side is not known is taken to be the mechanism's, with one warning line."""
    import warnings

    from ...model import MirrorWarning, mechanism_for_side

    side, how = workspace_side(ws, mech)
    if how == "assumed":
        warnings.warn(f"{source}: the workspace does not say which knee it is: taken to be the mechanism's "
                      f"({side}); say so with [workspace] side = \"right\" or \"left\"", MirrorWarning, stacklevel=3)
        return mech
    what = f"the workspace ({how})"
    try:
        return mechanism_for_side(mech, side, what)
    except KneeoptError as exc:
        raise ProblemFileError(f"{source}: key 'mechanism': {what} is a {side} knee and the mechanism cannot be "
                               f"mirrored: {exc}") from None


def load_knee4dof_table(t: Table, source: Path) -> Knee4DofSpec:
    """Read and validate a 'knee4dof' problem file (called by the registry), one table at a time."""
    name: str = t.get("name", str, Path(source).stem)
    mech = read_mechanism(t, source)
    workspace = read_workspace(t.table("workspace", required=True))
    mech = mechanism_of_workspace_side(mech, workspace, source)
    placement = read_placement(t.table("placement", required=True))
    closest = read_closest(t.table("closest"))
    adjustment = read_adjustment(t.table("adjustment"), workspace)
    options = read_solver(t.table("solver"), SOLVER_DEFAULTS)
    multistart = read_multistart(t.table("multistart"))
    notes = t.table("notes")
    notes.take_all()
    return Knee4DofSpec(name, Path(source), mech, workspace, placement, closest, adjustment, options, multistart,
                        {k: notes.get(k, str) for k in notes.keys()})
