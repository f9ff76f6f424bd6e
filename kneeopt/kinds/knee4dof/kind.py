"""Problem kind 'knee4dof': the 4-DoF knee of seed 001 in a measured workspace.

Stages, one function each, composed by :func:`run_knee4dof`: :func:`read_workspace_poses`,
:func:`place_in_workspace` (Eq. 6.10-6.15), :func:`closest_poses` (the sequential procedure and
the NLP, 6.3.2), :func:`flexion_per_pose`, :func:`prescribed_lengths` (Table 6.5 or the
workspace's columns), :func:`adjust_insertions` (IPOPT, 6.5), :func:`gauss_newton_baseline`
(the thesis's own method), :func:`starts_per_ligament` (Appendix C's convexity claim). The typed
:class:`Knee4dofResult` is written by :func:`result_json` and :func:`write_knee4dof`; its figures
are drawn by :func:`kneeopt.viz.problem_figures.knee4dof_figures`. The file format is in :mod:`.spec`.
"""

from __future__ import annotations

import os
import time
import warnings
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np

from ...geometry.anatomy import Anatomy
from ...model import Mechanism
from ...motion import Motion
from ...nlp.problem import MultiStart, NLPSolution
from ...units import DEG, MM
from ..registry import ProblemFileError, ProblemKind, Progress, RunReport, Table, register_kind
from ..settings import solver_options_of
from .closest import PoseErrors, pose_errors, sequential_closest
from .dh import rrpp_poses
from .ligaments import GaussNewtonResult, all_lengths, gauss_newton_adjust
from .model import LIGAMENTS, Insertions, insertions_of, table_6_5
from .nlp import core_mechanism, pose_term_cost, solve_adjustment, solve_closest_pose
from .spec import Knee4DofSpec, load_knee4dof_table

# --------------------------------------------------------------------------- the typed result


@dataclass(frozen=True)
class WorkspacePoses:
    """The measured workspace: ``T_A_pattern`` (n, 4, 4) [m], measured flexion (n,) [rad] or None,
    length columns ``{lig: (n,) [m]}`` or None, and notes for result.json."""

    poses: np.ndarray
    flexion: np.ndarray | None
    length_columns: dict[str, np.ndarray] | None
    notes: dict[str, object]


@dataclass(frozen=True)
class ClosestPoseMethod:
    """One method's closest reachable poses: ``q`` (n, 4) (theta1, theta2 [rad], p1, p2 [m]), the poses
    ``T_femur_tibia`` (n, 4, 4) [m], their errors against the goals, and the NLP's cost per pose (n,)."""

    q: np.ndarray
    poses: np.ndarray
    errors: PoseErrors
    cost: np.ndarray


@dataclass(frozen=True)
class LigamentStarts:
    """The multi-start of one ligament's adjustment alone."""

    starts: int
    solved: int
    distinct_minima: int
    objective_min: float | None
    objective_max: float | None


@dataclass
class Knee4dofResult:
    """A run of a 'knee4dof' problem.

    Attributes
    ----------
    spec : Knee4DofSpec
    status : str
        'solved' or the failure in words.
    goals : (n, 4, 4) array
        Goal poses ``T_femur_tibia`` [m] after placement.
    placement : dict
        How the model was placed (mm, deg), as written to result.json.
    sequential, nlp : ClosestPoseMethod
        The thesis's sequential procedure and the NLP.
    nlp_worse_than_sequential_at : list[int]
        Poses where the NLP's cost exceeds the sequential start's.
    pose_solution, adjustment_solution : NLPSolution
    flexion : (n,) array [rad]
    prescribed : dict[str, (n,) array]
        Prescribed lengths L* [m] per ligament.
    start, adjusted : Insertions
        Insertion points before and after the IPOPT adjustment.
    lengths_before, lengths_after, lengths_gauss_newton : dict[str, (n,) array]
        Ligament lengths [m] along the reached poses.
    gauss_newton : dict[str, GaussNewtonResult]
    gauss_newton_time_s : float
    starts_per_ligament : dict[str, LigamentStarts]
        Empty without ``[multistart]``.
    workspace_notes : dict
    """

    spec: Knee4DofSpec
    status: str
    goals: np.ndarray
    placement: dict[str, object]
    sequential: ClosestPoseMethod
    nlp: ClosestPoseMethod
    nlp_worse_than_sequential_at: list[int]
    pose_solution: NLPSolution
    flexion: np.ndarray
    prescribed: dict[str, np.ndarray]
    start: Insertions
    adjusted: Insertions
    adjustment_solution: NLPSolution
    lengths_before: dict[str, np.ndarray]
    lengths_after: dict[str, np.ndarray]
    gauss_newton: dict[str, GaussNewtonResult]
    lengths_gauss_newton: dict[str, np.ndarray]
    gauss_newton_time_s: float
    starts_per_ligament: dict[str, LigamentStarts]
    workspace_notes: dict[str, object]

    @property
    def anatomy(self) -> Anatomy | None:
        return self.spec.mechanism.anatomy

    def reached_motion(self) -> Motion:
        """The NLP's reached poses ``T_femur_tibia`` with flexion as driver."""
        an = self.anatomy
        return Motion(self.nlp.poses, driver=self.flexion, driver_name="flexion", driver_unit="rad",
                      fixed_frame=an.femur if an else "femur", moving_frame=an.tibia if an else "tibia", anatomy=an)


# --------------------------------------------------------------------------- stages


def _jam_flexion(poses: np.ndarray) -> np.ndarray:
    """Flexion [rad] of ``T_femur_tibia`` by the JAM knee convention R = Rz(-flexion) Rx(add) Ry(rot)."""
    flexion: np.ndarray = -np.arctan2(-poses[:, 0, 1], poses[:, 1, 1])
    return flexion


def _read_length_columns(path: Path) -> dict[str, np.ndarray]:
    """The ``<LIG>_length_mm`` columns of a workspace table [m] (prescribed = 'workspace_columns')."""
    from ...io.tables import numeric_column, read_table

    header, rows = read_table(path, "workspace table")
    return {lig: numeric_column(path, header, rows, f"{lig}_length_mm", "workspace table (prescribed = "
                                "'workspace_columns')") * MM for lig in LIGAMENTS}


def read_workspace_poses(spec: Knee4DofSpec) -> WorkspacePoses:
    """The workspace poses ``T_A_pattern``: generated, from a motion CSV, or from an OpenSim .sto."""
    from ...io.sto import read_sto_motion
    from .placement import pattern_poses
    from .synthetic import synthetic_workspace

    ws = spec.workspace
    if ws.format == "synthetic":
        sw = synthetic_workspace(ws.poses)
        return WorkspacePoses(sw.workspace.poses, sw.flexion, sw.lengths, {"generated": "kneeopt.kinds.knee4dof.synthetic"})
    if ws.file is None:  # the spec reader requires 'file' for the 'csv' and 'sto' formats
        raise ProblemFileError(f"{spec.source}: key 'workspace.file': missing")
    if ws.format == "csv":
        m = Motion.from_csv(ws.file)
        cols = _read_length_columns(ws.file) if spec.adjustment.prescribed == "workspace_columns" else None
        return WorkspacePoses(m.poses, m.driver, cols, {"file": str(ws.file)})
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        m = read_sto_motion(ws.file, ws.fixed_body, ws.moving_body)
    for w in caught:
        warnings.warn(w.message, w.category, stacklevel=2)
    notes: dict[str, object] = {"file": str(ws.file), "warnings": [str(w.message) for w in caught]}
    return WorkspacePoses(pattern_poses(m.poses, np.array(ws.pattern_offset_mm) * MM), _jam_flexion(m.poses), None, notes)


def place_in_workspace(spec: Knee4DofSpec, workspace: WorkspacePoses) -> tuple[np.ndarray, dict[str, object]]:
    """Goal poses ``T_femur_tibia`` (n, 4, 4) of the workspace and the placement (display units)."""
    pl = spec.placement
    info: dict[str, object] = {"method": pl.method}
    W = workspace.poses
    if pl.method == "fit":
        from .placement import place_model

        ref = pl.reference
        if ref == "min_flexion":
            if workspace.flexion is None:
                raise ProblemFileError(f"{spec.source}: key 'placement.reference': 'min_flexion' needs a measured "
                                       f"flexion (an .sto workspace or a CSV with driver_deg)")
            ref = int(np.argmin(workspace.flexion))
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            placed = place_model(W, spec.mechanism.value("theta1_origin_y"), reference=int(ref),
                                 limits={"planar": pl.planar_limit})
        for w in caught:
            warnings.warn(w.message, w.category, stacklevel=2)
        info.update(placed.to_display())
        return placed.goals(W), info
    from ...geometry import inverse_pose
    from .synthetic import pose_from_display

    T_A_femur = pose_from_display(list(pl.femur_xyz_mm), list(pl.femur_rpy_deg))
    T_tibia_pattern = pose_from_display(list(pl.pattern_xyz_mm), list(pl.pattern_rpy_deg))
    info.update({"T_A_femur": T_A_femur.tolist(), "T_tibia_pattern": T_tibia_pattern.tolist()})
    goals: np.ndarray = inverse_pose(T_A_femur) @ W @ inverse_pose(T_tibia_pattern)
    return goals, info


def closest_poses(spec: Knee4DofSpec, core: Mechanism,
                  goals: np.ndarray) -> tuple[ClosestPoseMethod, ClosestPoseMethod, NLPSolution]:
    """The closest reachable poses by the sequential procedure and by the NLP started from it:
    ``(sequential, nlp, NLPSolution)``."""
    r = spec.mechanism.value("theta1_origin_y")
    wr, wp = spec.closest.w_rot_per_deg, spec.closest.w_pos_per_mm
    seq = sequential_closest(goals, r, axis=spec.closest.sequential_axis)
    q_nlp: np.ndarray
    sol: NLPSolution
    q_nlp, sol = solve_closest_pose(core, goals, seq.q, wr, wp, spec.options)
    T_nlp = rrpp_poses(q_nlp, r)
    sequential = ClosestPoseMethod(seq.q, seq.poses, pose_errors(seq.poses, goals), pose_term_cost(seq.poses, goals, wr, wp))
    nlp = ClosestPoseMethod(q_nlp, T_nlp, pose_errors(T_nlp, goals), pose_term_cost(T_nlp, goals, wr, wp))
    return sequential, nlp, sol


def flexion_per_pose(spec: Knee4DofSpec, workspace: WorkspacePoses, q_nlp: np.ndarray) -> np.ndarray:
    """Flexion [rad] per pose: the reached theta1, or the workspace's measured flexion, plus the offset."""
    src = spec.workspace.flexion
    offset = spec.workspace.flexion_offset_deg * DEG
    if src == "theta1":
        return np.asarray(q_nlp[:, 0] + offset, float)
    if workspace.flexion is None:
        raise ProblemFileError(f"{spec.source}: key 'workspace.flexion': '{src}' needs a measured flexion")
    return np.asarray(workspace.flexion + offset, float)


def prescribed_lengths(spec: Knee4DofSpec, workspace: WorkspacePoses, flexion: np.ndarray) -> dict[str, np.ndarray]:
    """Prescribed lengths L* [m] per ligament: the workspace's columns, or Table 6.5 at ``flexion``."""
    if spec.adjustment.prescribed == "workspace_columns":
        if workspace.length_columns is None:
            raise ProblemFileError(f"{spec.source}: key 'adjustment.prescribed': the workspace has no "
                                   f"<LIG>_length_mm columns; use 'table_6_5'")
        return workspace.length_columns
    curves = table_6_5()
    return {lig: curves.length(lig, flexion) for lig in LIGAMENTS}


def adjust_insertions(spec: Knee4DofSpec, core: Mechanism, q: np.ndarray, prescribed: dict[str, np.ndarray],
                      multistart: MultiStart | None = None) -> tuple[Insertions, NLPSolution]:
    """IPOPT's adjustment of the insertion points of the ligaments in ``prescribed`` (one NLP)."""
    adj = spec.adjustment
    adjusted: tuple[Insertions, NLPSolution] = solve_adjustment(core, q, prescribed, bound_mm=adj.bound_mm, regularisation=adj.regularisation,
                            weight=adj.weight_per_mm, options=spec.options, multistart=multistart)
    return adjusted


def gauss_newton_baseline(poses: np.ndarray, prescribed: dict[str, np.ndarray],
                          start: Insertions) -> tuple[dict[str, GaussNewtonResult], float]:
    """The thesis's Gauss-Newton (unbounded) per ligament, and its wall time [s]."""
    t0 = time.perf_counter()
    gn = {lig: gauss_newton_adjust(poses, prescribed[lig], start.femur[lig], start.tibia[lig]) for lig in LIGAMENTS}
    return gn, time.perf_counter() - t0


def starts_per_ligament(spec: Knee4DofSpec, core: Mechanism, q: np.ndarray,
                        prescribed: dict[str, np.ndarray]) -> dict[str, LigamentStarts]:
    """Each ligament's adjustment alone from ``[multistart]`` starts (empty without starts)."""
    out: dict[str, LigamentStarts] = {}
    if spec.multistart.starts <= 0:
        return out
    for lig in LIGAMENTS:
        _, s = adjust_insertions(spec, core, q, {lig: prescribed[lig]}, multistart=spec.multistart)
        objs = [st.objective for st in s.starts if st.status == "solved"]
        out[lig] = LigamentStarts(len(s.starts), len(objs), s.distinct_minima, float(min(objs)) if objs else None,
                                  float(max(objs)) if objs else None)
    return out


def overall_status(pose_sol: NLPSolution, adj_sol: NLPSolution, worse_at: list[int]) -> str:
    """'solved' when both NLPs succeeded. A closest-pose NLP whose start is already exact (cost ~ 0) stops
    with 'search direction becomes too small': that is success when no pose got worse than its start."""
    pose_ok = pose_sol.success or (not worse_at and pose_sol.status in ("search direction becomes too small",
                                                                        "solved to acceptable level"))
    adj_ok = adj_sol.success or adj_sol.status == "solved to acceptable level"
    if pose_ok and adj_ok:
        return "solved"
    return pose_sol.status if not pose_ok else adj_sol.status


def run_knee4dof(spec: Knee4DofSpec, progress: Progress | None = None) -> Knee4dofResult:
    """The whole pipeline, one stage after another (see the module docstring)."""
    workspace = read_workspace_poses(spec)
    goals, placement = place_in_workspace(spec, workspace)
    start = insertions_of(spec.mechanism)
    core: Mechanism = core_mechanism(start, radius=spec.mechanism.value("theta1_origin_y"))
    sequential, nlp, pose_sol = closest_poses(spec, core, goals)
    worse_at = [int(i) for i in np.flatnonzero(nlp.cost > sequential.cost * (1 + 1e-9) + 1e-12)]
    if progress:
        progress(1, 3)
    flexion = flexion_per_pose(spec, workspace, nlp.q)
    prescribed = prescribed_lengths(spec, workspace, flexion)
    adjusted, adj_sol = adjust_insertions(spec, core, nlp.q, prescribed)
    if progress:
        progress(2, 3)
    gn, gn_time = gauss_newton_baseline(nlp.poses, prescribed, start)
    starts = starts_per_ligament(spec, core, nlp.q, prescribed)
    if progress:
        progress(3, 3)
    gn_points = Insertions({k: gn[k].femur_point for k in LIGAMENTS}, {k: gn[k].tibia_point for k in LIGAMENTS})
    return Knee4dofResult(
        spec=spec, status=overall_status(pose_sol, adj_sol, worse_at), goals=goals, placement=placement,
        sequential=sequential, nlp=nlp, nlp_worse_than_sequential_at=worse_at, pose_solution=pose_sol, flexion=flexion,
        prescribed=prescribed, start=start, adjusted=adjusted, adjustment_solution=adj_sol,
        lengths_before=all_lengths(nlp.poses, start), lengths_after=all_lengths(nlp.poses, adjusted), gauss_newton=gn,
        lengths_gauss_newton=all_lengths(nlp.poses, gn_points), gauss_newton_time_s=gn_time,
        starts_per_ligament=starts, workspace_notes=workspace.notes)


# --------------------------------------------------------------------------- the writer


def _rms_mm(a: np.ndarray, b: np.ndarray) -> float:
    return float(np.sqrt(np.mean((a - b) ** 2)) / MM)


def _ligament_json(res: Knee4dofResult, lig: str) -> dict[str, object]:
    gn = res.gauss_newton[lig]
    return {
        "rms_before_mm": _rms_mm(res.lengths_before[lig], res.prescribed[lig]),
        "rms_after_mm": _rms_mm(res.lengths_after[lig], res.prescribed[lig]),
        "femur_point_mm": (res.adjusted.femur[lig] / MM).tolist(),
        "tibia_point_mm": (res.adjusted.tibia[lig] / MM).tolist(),
        "start_femur_point_mm": (res.start.femur[lig] / MM).tolist(),
        "start_tibia_point_mm": (res.start.tibia[lig] / MM).tolist(),
        "gauss_newton": {"rms_mm": gn.rms / MM, "iterations": gn.iterations, "converged": gn.converged,
                         "femur_point_mm": (gn.femur_point / MM).tolist(), "tibia_point_mm": (gn.tibia_point / MM).tolist()},
    }


def _pose_error_json(res: Knee4dofResult) -> dict[str, dict[str, object]]:
    out: dict[str, dict[str, object]] = {
        m: dict(method.errors.summary(), nlp_metric_total=float(method.cost.sum()))
        for m, method in (("sequential", res.sequential), ("nlp", res.nlp))}
    out["nlp"]["worse_than_sequential_at"] = list(res.nlp_worse_than_sequential_at)
    out["weights"] = {"w_rot_per_deg": res.spec.closest.w_rot_per_deg, "w_pos_per_mm": res.spec.closest.w_pos_per_mm,
                      "rotation_error": "vee(R_goal^T R - R^T R_goal) / 2 [deg], tibia frame",
                      "position_error": "origin difference [mm], femur frame"}
    return out


def result_json(res: Knee4dofResult) -> dict[str, object]:
    """The content of ``result.json``."""
    spec, sp, sa = res.spec, res.pose_solution, res.adjustment_solution
    out: dict[str, object] = {
        "kind": "knee4dof", "name": spec.name, "problem_file": str(spec.source), "status": res.status,
        "objective": sa.objective, "iterations": sa.iterations,
        "solve_time_s": sp.solve_time_s + sa.solve_time_s,
        "build_time_s": sp.build_time_s + sa.build_time_s,
        "constraint_violation": max(sp.constraint_violation, sa.constraint_violation),
        "parameters": {k: v / MM for k, v in sa.parameters.items()},
        "initial_parameters": {k: v / MM for k, v in sa.initial_parameters.items()},
        "parameter_unit": "mm", "rms_errors": sa.rms_errors, "samples": len(res.goals),
        "closest_pose_nlp": {"status": sp.status, "objective": sp.objective, "iterations": sp.iterations,
                             "solve_time_s": sp.solve_time_s, "build_time_s": sp.build_time_s},
        "adjustment_nlp": {"status": sa.status, "objective": sa.objective, "iterations": sa.iterations,
                           "solve_time_s": sa.solve_time_s, "build_time_s": sa.build_time_s,
                           "bound_mm": spec.adjustment.bound_mm, "regularisation": spec.adjustment.regularisation},
        "gauss_newton_time_s": res.gauss_newton_time_s,
        "pose_error": _pose_error_json(res), "ligaments": {lig: _ligament_json(res, lig) for lig in LIGAMENTS},
        "placement": res.placement, "flexion_source": spec.workspace.flexion,
        "flexion_deg": (res.flexion / DEG).tolist(), "prescribed": spec.adjustment.prescribed,
        "workspace": res.workspace_notes, "notes": spec.notes,
    }
    if res.starts_per_ligament:
        out["convexity"] = {lig: asdict(s) for lig, s in res.starts_per_ligament.items()}
    return out


def _closest_poses_csv(res: Knee4dofResult) -> str:
    import csv
    import io

    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    head = ["pose", "flexion_deg"]
    for m in ("sequential", "nlp"):
        head += [f"{m}_theta1_deg", f"{m}_theta2_deg", f"{m}_p1_mm", f"{m}_p2_mm", f"{m}_angle_x_deg",
                 f"{m}_angle_y_deg", f"{m}_angle_z_deg", f"{m}_distance_mm", f"{m}_nlp_metric"]
    w.writerow(head)
    for i in range(len(res.goals)):
        row: list[int | str] = [i, f"{res.flexion[i] / DEG:.10g}"]
        for method in (res.sequential, res.nlp):
            q, e = method.q, method.errors
            row += [f"{q[i, 0] / DEG:.12g}", f"{q[i, 1] / DEG:.12g}", f"{q[i, 2] / MM:.12g}", f"{q[i, 3] / MM:.12g}"]
            row += [f"{v / DEG:.6e}" for v in e.axis_angle[i]] + [f"{e.distance[i] / MM:.6e}", f"{method.cost[i]:.6e}"]
        w.writerow(row)
    return buf.getvalue()


def _ligament_lengths_csv(res: Knee4dofResult) -> str:
    import csv
    import io

    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    columns = (("before", res.lengths_before), ("prescribed", res.prescribed), ("after", res.lengths_after),
               ("gauss_newton", res.lengths_gauss_newton))
    w.writerow(["pose", "flexion_deg"] + [f"{lig}_{k}_mm" for lig in LIGAMENTS for k, _ in columns])
    for i in range(len(res.goals)):
        row: list[int | str] = [i, f"{res.flexion[i] / DEG:.10g}"]
        for lig in LIGAMENTS:
            row += [f"{lengths[lig][i] / MM:.12g}" for _, lengths in columns]
        w.writerow(row)
    return buf.getvalue()


def write_knee4dof(res: Knee4dofResult, out_dir: str | os.PathLike[str]) -> list[Path]:
    """Write ``result.json``, ``closest_poses.csv``, ``ligament_lengths.csv`` and ``reached_motion.csv``
    (the figures are views: :func:`kneeopt.viz.problem_figures.knee4dof_figures`)."""
    from ...files import atomic_write_json, atomic_write_text

    out = Path(out_dir)
    return [atomic_write_json(out / "result.json", result_json(res)),
            atomic_write_text(out / "closest_poses.csv", _closest_poses_csv(res)),
            atomic_write_text(out / "ligament_lengths.csv", _ligament_lengths_csv(res)),
            res.reached_motion().to_csv(out / "reached_motion.csv")]


def _g(v: float | None) -> str:
    return "n/a" if v is None else f"{v:.6g}"


def summary_lines(res: Knee4dofResult) -> list[str]:
    """The terminal summary of ``kneeopt solve``."""
    lines = [f"status: {res.status}", f"poses: {len(res.goals)}"]
    for m, method in (("sequential", res.sequential), ("nlp", res.nlp)):
        e = method.errors.summary()
        lines.append(f"pose error {m}: max angle {e['max_angle_deg']:.4g} deg, mean {e['mean_angle_deg']:.4g} deg, "
                     f"max distance {e['max_distance_mm']:.4g} mm, mean {e['mean_distance_mm']:.4g} mm")
    for lig in LIGAMENTS:
        before = _rms_mm(res.lengths_before[lig], res.prescribed[lig])
        after = _rms_mm(res.lengths_after[lig], res.prescribed[lig])
        lines.append(f"{lig}: rms before {before:.4g} mm, after {after:.4g} mm "
                     f"(Gauss-Newton {res.gauss_newton[lig].rms / MM:.4g} mm)")
    sa = res.adjustment_solution
    lines.append(f"adjustment: IPOPT {sa.solve_time_s:.3f} s (build {sa.build_time_s:.3f} s), "
                 f"Gauss-Newton {res.gauss_newton_time_s:.3f} s")
    for lig, c in res.starts_per_ligament.items():
        lines.append(f"multi-start {lig}: {c.solved}/{c.starts} solved, {c.distinct_minima} distinct minima, "
                     f"objective {_g(c.objective_min)} .. {_g(c.objective_max)}")
    return lines


# --------------------------------------------------------------------------- the kind


class Knee4DofKind(ProblemKind[Knee4DofSpec]):
    """'knee4dof': the 4-DoF knee of seed 001 in a workspace, closest poses, ligament lengths, adjustment."""

    name = "knee4dof"

    def load(self, table: Table, source: Path) -> Knee4DofSpec:
        return load_knee4dof_table(table, source)

    def run(self, spec: Knee4DofSpec, out_dir: Path, progress: Progress | None = None) -> RunReport:
        with solver_options_of(spec.source):
            res = run_knee4dof(spec, progress)
        return RunReport(res.status, write_knee4dof(res, out_dir), summary_lines(res), res)


register_kind(Knee4DofKind())
