"""The zoo: published knee mechanisms shipped with kneeopt, one catalogue entry each.

Each model is a mechanism file in ``urdf/`` with its published numbers typed in ``data/`` and one
catalogue file ``data/zoo_<name>.toml`` (found through :mod:`kneeopt.paths`, installed or in the
checkout)::

    name = "feikes2003"                       # = the file's <name>
    title = "Feikes, O'Connor and Zavatsky 2003: ..."
    citation = "J Biomech 36:125-129"
    urdf = "feikes2003.urdf"                  # a file of urdf/
    data = ["feikes2003_points.csv"]          # files of data/: the typed numbers ([] when a published
                                              # model file holds them, as for OpenSim's knees)
    driver_range_deg = [0.0, 120.0]           # the range of the driver the model is swept over [deg]
    notes = "..."
    # optional:
    driver = "flexion"                        # the driver of that range (default: flexion)
    assembles = true                          # false: a published set with no real pose (listed, never swept)

Keys are validated as problem files are: an unknown or missing key, a wrong type, a file that is
not there is a :class:`~kneeopt.kinds.registry.ProblemFileError` naming the catalogue file and
the key. Degrees of freedom and the number of closures are computed from the mechanism file.
"""

from __future__ import annotations

import tomllib
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import numpy.typing as npt

from .errors import DataError, InfeasiblePoseError, KneeoptError
from .files import read_text
from .kinds.registry import ProblemFileError, Table
from .model import Mechanism, load_mechanism
from .motion import Motion
from .paths import project_data_file, project_data_files, project_urdf_file

FloatArray = npt.NDArray[np.float64]

#: the catalogue files' names: ``zoo_<name>.toml`` in data/
CATALOGUE_PATTERN = "zoo_*.toml"


@dataclass(frozen=True)
class ZooModel:
    """One catalogue entry (see the module docstring); paths resolved, ranges in degrees."""

    name: str
    title: str
    citation: str
    urdf: Path
    data: tuple[Path, ...]
    driver_range_deg: tuple[float, float]
    notes: str
    source: Path
    driver: str = "flexion"
    assembles: bool = True

    def mechanism(self) -> Mechanism:
        """The mechanism file, loaded."""
        return load_mechanism(self.urdf)

    def summary(self) -> ZooSummary:
        """Degrees of freedom and closures, from the mechanism file."""
        return summarise(self.mechanism())


@dataclass(frozen=True)
class ZooSummary:
    """What the mechanism file gives: tree coordinates, closures and their equations, and the
    degrees of freedom they leave (``nv - equations``: Gruebler's count, exact where the
    closures are independent, as the zoo's tests check at an assembled pose)."""

    nv: int
    closures: int
    equations: int
    kinds: tuple[str, ...] = field(default=())

    @property
    def dof(self) -> int:
        return self.nv - self.equations


def summarise(mech: Mechanism) -> ZooSummary:
    """:class:`ZooSummary` of a mechanism."""
    kinds = tuple(sorted({c.kind for c in mech.closures}))
    return ZooSummary(int(mech.model.nv), len(mech.closures), sum(c.size for c in mech.closures), kinds)


# --------------------------------------------------------------------------- the catalogue


def _read_entry(path: Path) -> ZooModel:
    try:
        data = tomllib.loads(read_text(path, "zoo catalogue file", ProblemFileError, "a catalogue file (TOML)"))
    except tomllib.TOMLDecodeError as exc:
        raise ProblemFileError(f"{path}: not valid TOML ({exc})") from None
    t = Table(data, path)
    name = t.require("name", str)
    expected = path.stem.removeprefix("zoo_")
    if name != expected:
        t.fail("name", f"'{name}' must be the file's own name '{expected}' (zoo_<name>.toml)")
    title = t.require("title", str)
    citation = t.require("citation", str)
    urdf_name = t.require("urdf", str)
    try:
        urdf = project_urdf_file(urdf_name)
    except KneeoptError as exc:
        t.fail("urdf", str(exc))
    # empty for a model whose numbers came in a published model file (OpenSim's knees: the citation names it)
    data_names = t.require("data", list)
    files = []
    for i, d in enumerate(data_names):
        if not isinstance(d, str):
            t.fail("data", f"entry {i} ({d!r}) is not a file name")
        try:
            files.append(project_data_file(d))
        except KneeoptError as exc:
            t.fail("data", str(exc))
    rng = t.numbers("driver_range_deg")
    if len(rng) != 2 or not rng[0] < rng[1]:
        t.fail("driver_range_deg", f"must be [lower, upper] with lower < upper [deg], got {rng}")
    notes = t.require("notes", str)
    driver = t.get("driver", str, "flexion")
    assembles = t.get("assembles", bool, True)
    t.done()
    return ZooModel(name, title, citation, urdf, tuple(files), (float(rng[0]), float(rng[1])), notes, path,
                    driver, assembles)


def catalogue() -> dict[str, ZooModel]:
    """Every catalogue entry ``{name: ZooModel}``, sorted by name (each file validated)."""
    models = [_read_entry(p) for p in project_data_files(CATALOGUE_PATTERN)]
    return {m.name: m for m in sorted(models, key=lambda m: m.name)}


def zoo_model(name: str) -> ZooModel:
    """The catalogue entry called ``name``; an unknown name lists the valid ones."""
    from .errors import UnknownNameError

    models = catalogue()
    if name not in models:
        raise UnknownNameError("zoo model", name, list(models))
    return models[name]


# --------------------------------------------------------------------------- a set that does not assemble


@dataclass(frozen=True)
class LeastSquaresAssembly:
    """The pose that comes closest to closing every closure, when none closes them all.

    ``residual`` (m,) the closures' residuals there [m]; ``q`` the configuration; ``starts`` how many
    starts were tried and ``spread`` the minima's largest RMS over the starts (a measure of how sure the
    minimum is)."""

    q: FloatArray
    residual: FloatArray
    starts: int
    spread_rms: float

    @property
    def rms(self) -> float:
        return float(np.sqrt(np.mean(self.residual ** 2)))

    @property
    def largest(self) -> float:
        return float(np.abs(self.residual).max())


def least_squares_assembly(mech: Mechanism, starts: int = 20, seed: int = 0, spread_rad: float = 0.6,
                           spread_m: float = 0.01, iterations: int = 200) -> LeastSquaresAssembly:
    """Minimise the sum of squared closure residuals over the configuration (Levenberg-Marquardt on the
    manifold: steps through ``pin.integrate``), from the reference configuration and ``starts - 1``
    random ones around it (rotations up to ``spread_rad``, translations up to ``spread_m``).

    Residuals are in metres (a sphere-on-plane gap, a fibre's length error, a coincident pair's offset)."""
    import pinocchio as pin

    from .kinematics.solver import ClosedLoopSolver

    solver = ClosedLoopSolver(mech)
    model = solver.model
    rng = np.random.default_rng(seed)
    q_ref = solver.q_reference.copy()
    best: tuple[float, FloatArray, FloatArray] | None = None
    finals = []
    for k in range(max(1, starts)):
        if k == 0:
            q = q_ref.copy()
        else:
            dv = np.zeros(model.nv)
            dv[:] = rng.uniform(-1.0, 1.0, model.nv)
            dv *= np.where(np.arange(model.nv) % 6 < 3, spread_m, spread_rad) if model.nv % 6 == 0 else spread_rad
            q = pin.integrate(model, q_ref, dv)
        lam = 1e-6
        r, J = solver.evaluate(q[None])
        r, J = r[0, : solver.m], J[0, : solver.m]
        cost = float(r @ r)
        for _ in range(iterations):
            A = J.T @ J
            g = J.T @ r
            step = -np.linalg.solve(A + lam * (np.diag(np.diag(A)) + 1e-12 * np.eye(len(g))), g)
            q_new = pin.integrate(model, q, step)
            r_new, J_new = solver.evaluate(q_new[None])
            r_new, J_new = r_new[0, : solver.m], J_new[0, : solver.m]
            c_new = float(r_new @ r_new)
            if c_new < cost:
                done = cost - c_new < 1e-15 * max(cost, 1e-30) or np.abs(step).max() < 1e-14
                q, r, J, cost, lam = q_new, r_new, J_new, c_new, max(lam / 3.0, 1e-12)
                if done:
                    break
            else:
                lam *= 4.0
                if lam > 1e12:
                    break
        finals.append(np.sqrt(cost / len(r)))
        if best is None or cost < best[0]:
            best = (cost, q.copy(), r.copy())
    assert best is not None
    return LeastSquaresAssembly(best[1], best[2], max(1, starts), float(np.ptp(finals)) if len(finals) > 1 else 0.0)


# --------------------------------------------------------------------------- side by side


#: the Grood-Suntay quantities of the comparison, with their units
COMPARE_QUANTITIES = ("beta_deg", "gamma_deg", "px_mm", "py_mm", "pz_mm")

#: translations are compared as changes from their value at this flexion [deg] (within every curve's range)
TRANSLATION_ORIGIN_DEG = 30.0


@dataclass(frozen=True)
class ComparisonCurve:
    """One model's or one data set's anatomical Grood-Suntay angles and translations against flexion.

    ``values`` {quantity: (n,) array} in deg and mm (NaN where the source gives none); ``kind`` is
    ``model`` (a zoo mechanism, swept), ``reference`` (published curves) or ``measured`` (in-vivo frames,
    in their recorded order)."""

    label: str
    kind: str
    source: str
    flexion_deg: FloatArray
    values: dict[str, FloatArray]

    def relative(self, quantity: str) -> FloatArray:
        """A translation minus its value at :data:`TRANSLATION_ORIGIN_DEG` (interpolated) [mm]."""
        v = self.values[quantity]
        if not quantity.endswith("_mm"):
            return v
        order = np.argsort(self.flexion_deg)
        x, y = self.flexion_deg[order], v[order]
        if not (x[0] <= TRANSLATION_ORIGIN_DEG <= x[-1]) or np.isnan(y).all():
            return np.full_like(v, np.nan)
        return v - float(np.interp(TRANSLATION_ORIGIN_DEG, x, y))


def _curve_from_motion(label: str, kind: str, source: str, motion: Motion) -> ComparisonCurve:
    gs = motion.grood_suntay()
    vals = {"beta_deg": np.degrees(gs[:, 1]), "gamma_deg": np.degrees(gs[:, 2]),
            "px_mm": gs[:, 3] * 1e3, "py_mm": gs[:, 4] * 1e3, "pz_mm": gs[:, 5] * 1e3}
    return ComparisonCurve(label, kind, source, np.degrees(gs[:, 0]), vals)


def model_curve(model: ZooModel, step_deg: float = 2.0) -> tuple[ComparisonCurve, float, Motion]:
    """A zoo model swept along its driver over its range: its curve, the largest closure residual [m]
    and the swept motion. Every value of the range must solve (an error names those that do not)."""
    from .kinematics.sweep import sweep

    if not model.assembles:
        raise DataError(f"{model.source}: zoo model '{model.name}' does not assemble (assembles = false): "
                        f"it has no motion to compare")
    lo, hi = model.driver_range_deg
    n = int(round((hi - lo) / step_deg))
    values = np.radians(np.linspace(lo, hi, n + 1))
    result = sweep(model.mechanism(), model.driver, values)
    if not result.feasible.all():
        bad = np.degrees(result.requested[~result.feasible])
        raise InfeasiblePoseError(f"{model.source}: zoo model '{model.name}' has no pose at {model.driver} = "
                                  f"{', '.join(f'{b:g}' for b in bad[:5])} deg of its range "
                                  f"[{lo:g}, {hi:g}] deg")
    return (_curve_from_motion(model.name, "model", f"{model.title}, {model.citation}", result.motion),
            float(result.residual.max()), result.motion)


def walker1988_curve(path: Path) -> ComparisonCurve:
    """The Walker et al. (1988) polynomials evaluated every 5 deg (shared data): varus = adduction(+), internal
    rotation(+), anterior and superior translation of the femur relative to the tibia from full extension;
    no medio-lateral translation (NaN)."""
    from .io.tables import numeric_column, read_table

    header, rows = read_table(path, "Walker 1988 table")
    needed = ("flexion_deg", "varus_adduction_deg", "internal_rotation_deg",
              "anterior_translation_mm_femur_rel_tibia", "superior_translation_mm_femur_rel_tibia")
    col = {c: numeric_column(path, header, rows, c, "Walker 1988 table") for c in needed}
    flex = col["flexion_deg"]
    vals = {"beta_deg": col["varus_adduction_deg"], "gamma_deg": col["internal_rotation_deg"],
            "px_mm": col["anterior_translation_mm_femur_rel_tibia"],
            "py_mm": col["superior_translation_mm_femur_rel_tibia"], "pz_mm": np.full(len(flex), np.nan)}
    return ComparisonCurve("walker1988", "reference", "Walker et al. 1988 passive motion polynomials", flex, vals)


def mri_curve(path: Path) -> ComparisonCurve:
    """The in-vivo dynamic MRI knee (shared data, OpenSim .sto): ``femur_distal_r`` in ``tibia_proximal_r``,
    both ISB-like frames of a right knee (x anterior, y proximal, z lateral)."""
    from .geometry import Anatomy
    from .io.sto import read_sto_motion

    m = read_sto_motion(path, "tibia_proximal_r", "femur_distal_r")
    motion = Motion(m.poses, fixed_frame=m.fixed_frame, moving_frame=m.moving_frame, time=m.time,
                    anatomy=Anatomy("femur_distal_r", "tibia_proximal_r", "right"))
    return _curve_from_motion("mri_in_vivo", "measured", "in-vivo dynamic MRI of one knee (JAM)", motion)


def comparison_csv_text(curves: list[ComparisonCurve]) -> str:
    """The curves as one long-format CSV (a '#' header line says what the columns are)."""
    header, rows = comparison_table(curves)
    lines = ["# anatomical Grood-Suntay angles [deg] and translations [mm] of the femur relative to the tibia against "
             f"flexion; *_from{int(TRANSLATION_ORIGIN_DEG)}_mm: the translation minus its value at "
             f"{TRANSLATION_ORIGIN_DEG:g} deg (interpolated); nan: not given by the source",
             ",".join(header)]
    for r in rows:
        lines.append(",".join(v if isinstance(v, str) else f"{v:.6g}" for v in r))
    return "\n".join(lines) + "\n"


def comparison_table(curves: list[ComparisonCurve]) -> tuple[list[str], list[list[object]]]:
    """Long-format rows: label, kind, flexion, each quantity, each translation relative to 30 deg."""
    header = ["label", "kind", "flexion_deg", *COMPARE_QUANTITIES,
              *(f"{q[:-3]}_from{int(TRANSLATION_ORIGIN_DEG)}_mm" for q in COMPARE_QUANTITIES if q.endswith("_mm"))]
    rows: list[list[object]] = []
    for c in curves:
        rel = {q: c.relative(q) for q in COMPARE_QUANTITIES if q.endswith("_mm")}
        for i, a in enumerate(c.flexion_deg):
            rows.append([c.label, c.kind, float(a), *(float(c.values[q][i]) for q in COMPARE_QUANTITIES),
                         *(float(rel[q][i]) for q in rel)])
    return header, rows
