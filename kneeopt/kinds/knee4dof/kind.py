
"""Problem kind 'knee4dof': the 4-DoF knee of seed 001 in a measured workspace.

Stages, one function each: read the workspace, place the model in it, closest reachable poses
(sequential and NLP), flexion per pose, prescribed lengths, insertion-point adjustment (IPOPT and
the thesis's Gauss-Newton), multi-start per ligament; then the result and its files.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ...errors import KneeoptError
from ...motion import Motion
from ...nlp.problem import MultiStart, SolverOptions
from ...units import DEG, MM
from ..registry import ProblemFileError, ProblemKind, RunReport, Table, register_kind
from .model import LIGAMENTS, Insertions
from .nlp import core_mechanism, pose_term_cost, solve_adjustment, solve_closest_pose

WORKSPACE_FORMATS = ("sto", "csv", "synthetic")
FLEXION_SOURCES = ("jam", "theta1", "driver")
PRESCRIBED = ("table_6_5", "workspace_columns")


@dataclass
class Knee4DofSpec:
    """A 'knee4dof' problem file, validated (see ``docs_rrpp.md`` for the keys)."""

    name: str
    source: Path
    mechanism: object
    workspace: dict
    placement: dict
    closest: dict
    adjustment: dict
    options: SolverOptions
    multistart: MultiStart
    notes: dict = field(default_factory=dict)


def load_knee4dof_table(t: Table, source: Path) -> Knee4DofSpec:
    """Read and validate a 'knee4dof' problem file."""
    from ...model import load_mechanism

    name = t.get("name", str, Path(source).stem)
    mpath = t.path_value("mechanism")
    try:
        mech = load_mechanism(mpath)
    except KneeoptError as exc:
        raise ProblemFileError(f"{source}: key 'mechanism': {exc}") from None
    missing = [p for lig in LIGAMENTS for p in (f"A_{lig}", f"B_{lig}") if p not in [q.name for q in mech.points]]
    if missing or "theta1_origin_y" not in mech.parameters:
        t.fail("mechanism", f"not a 4-DoF knee of seed 001 (needs the RRPP chain and points A_<lig>, B_<lig>); "
                            f"missing: {', '.join(missing) or 'theta1'}")
    wt = t.table("workspace", required=True)
    ws = {"format": wt.require("format", str, choices=WORKSPACE_FORMATS)}
    if ws["format"] == "synthetic":
        ws["poses"] = wt.integer("poses", 21, minimum=3, maximum=100_000)
    else:
        ws["file"] = wt.path_value("file")
    if ws["format"] == "sto":
        ws["fixed_body"] = wt.require("fixed_body", str)
        ws["moving_body"] = wt.require("moving_body", str)
        ws["pattern_offset_mm"] = wt.numbers("pattern_offset_mm", [0.0, 0.0, 0.0])
        if len(ws["pattern_offset_mm"]) != 3:
            wt.fail("pattern_offset_mm", "must hold 3 numbers (x, y, z in the moving body's frame, mm)")
    ws["flexion"] = wt.get("flexion", str, "theta1", choices=FLEXION_SOURCES)
    ws["flexion_offset_deg"] = wt.number("flexion_offset_deg", 0.0)
    wt.done()
    pt = t.table("placement", required=True)
    pl = {"method": pt.require("method", str, choices=["fit", "given"])}
    if pl["method"] == "fit":
        ref = pt.get("reference", (int, str), 0)
        if isinstance(ref, str) and ref != "min_flexion":
            pt.fail("reference", f"'{ref}' is not valid; valid: a pose index or 'min_flexion'")
        pl["reference"] = ref
        pl["check_planar"] = pt.number("planar_limit", 0.5, minimum=0.0)
    else:
        for k in ("femur_xyz_mm", "femur_rpy_deg", "pattern_xyz_mm", "pattern_rpy_deg"):
            v = pt.numbers(k)
            if len(v) != 3:
                pt.fail(k, "must hold 3 numbers")
            pl[k] = v
    pt.done()
    ct = t.table("closest")
    closest = {"w_rot_per_deg": ct.number("w_rot_per_deg", 1.0, minimum=0.0),
               "w_pos_per_mm": ct.number("w_pos_per_mm", 1.0, minimum=0.0),
               "axis": ct.get("sequential_axis", str, "x", choices=["x", "z"])}
    if closest["w_rot_per_deg"] == 0 and closest["w_pos_per_mm"] == 0:
        ct.fail("w_rot_per_deg", "w_rot_per_deg and w_pos_per_mm are both 0: the closest pose has nothing to fit")
    ct.done()
    at = t.table("adjustment")
    adj = {"prescribed": at.get("prescribed", str, "table_6_5", choices=PRESCRIBED),
           "bound_mm": at.number("bound_mm", 20.0, minimum=0.0),
           "regularisation": at.number("regularisation", 0.0, minimum=0.0),
           "weight_per_mm": at.number("weight_per_mm", 1.0, minimum=0.0)}
    for k in ("bound_mm", "weight_per_mm"):
        if adj[k] <= 0:
            at.fail(k, f"{adj[k]:g} leaves the adjustment nothing to fit; give a positive number")
    if adj["prescribed"] == "workspace_columns" and ws["format"] == "sto":
        at.fail("prescribed", "an .sto workspace has no length columns; use 'table_6_5'")
    at.done()
    st = t.table("solver")
    d = SolverOptions(tol=1e-10)
    extra = {}
    if "mu_strategy" in st:
        extra["mu_strategy"] = st.get("mu_strategy", str, choices=["monotone", "adaptive"])
    if "nlp_scaling_method" in st:
        extra["nlp_scaling_method"] = st.get("nlp_scaling_method", str, choices=["gradient-based", "none"])
    options = SolverOptions(max_iter=st.integer("max_iter", d.max_iter, minimum=0), tol=st.number("tol", d.tol, minimum=0.0),
                            print_level=st.integer("print_level", 0, minimum=0, maximum=12), extra=extra)
    st.done()
    mt = t.table("multistart")
    ms = MultiStart(starts=mt.integer("starts", 0, minimum=0, maximum=100_000), seed=mt.integer("seed", 0, minimum=0),
                    spread=mt.number("spread", 1.0, minimum=0.0, maximum=1.0), tol_mm=mt.number("tol_mm", 1e-3, minimum=0.0))
    mt.done()
    nt = t.table("notes")
    nt.take_all()
    notes = {k: nt.get(k, str) for k in nt.keys()}
    return Knee4DofSpec(name, Path(source), mech, ws, pl, closest, adj, options, ms, notes)


def _jam_flexion(poses: np.ndarray) -> np.ndarray:
    """Flexion [rad] of ``T_femur_tibia`` by the JAM knee convention R = Rz(-flexion) Rx(add) Ry(rot)."""
    return -np.arctan2(-poses[:, 0, 1], poses[:, 1, 1])


def _read_length_columns(path: Path) -> dict:
    """The ``<LIG>_length_mm`` columns of a workspace table [m] (prescribed = 'workspace_columns')."""
    from ...io.tables import numeric_column, read_table

    header, rows = read_table(path, "workspace table")
    return {lig: numeric_column(path, header, rows, f"{lig}_length_mm", "workspace table (prescribed = "
                                "'workspace_columns')") * MM for lig in LIGAMENTS}


def prepare_workspace(spec: Knee4DofSpec):
    """Workspace poses ``T_A_pattern`` (n, 4, 4), measured flexion (n,) or None, length columns or None, notes."""
    from ...io.sto import read_sto_motion
    from .placement import pattern_poses
    from .synthetic import synthetic_workspace

    ws = spec.workspace
    notes = {}
    if ws["format"] == "synthetic":
        sw = synthetic_workspace(ws["poses"])
        return sw.workspace.poses, sw.flexion, sw.lengths, {"generated": "kneeopt.kinds.knee4dof.synthetic"}
    if ws["format"] == "csv":
        m = Motion.from_csv(ws["file"])
        cols = _read_length_columns(ws["file"]) if spec.adjustment["prescribed"] == "workspace_columns" else None
        return m.poses, m.driver, cols, {"file": str(ws["file"])}
    import warnings

    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        m = read_sto_motion(ws["file"], ws["fixed_body"], ws["moving_body"])
    notes["file"] = str(ws["file"])
    notes["warnings"] = [str(w.message) for w in caught]
    for w in caught:
        warnings.warn(w.message, w.category, stacklevel=2)
    flex = _jam_flexion(m.poses)
    return pattern_poses(m.poses, np.array(ws["pattern_offset_mm"]) * MM), flex, None, notes


def run_knee4dof(spec: Knee4DofSpec, progress=None) -> dict:
    """The whole pipeline: placement, closest poses (sequential, NLP), lengths, adjustment (IPOPT, Gauss-Newton)."""
    import time
    import warnings

    from .closest import pose_errors, sequential_closest
    from .dh import rrpp_poses
    from .ligaments import all_lengths, gauss_newton_adjust
    from .model import insertions_of, table_6_5
    from .placement import place_model
    from .synthetic import pose_from_display

    mech = spec.mechanism
    r = mech.value("theta1_origin_y")
    W, flex_meas, columns, wnotes = prepare_workspace(spec)
    pl = spec.placement
    placement_info = {"method": pl["method"]}
    if pl["method"] == "fit":
        ref = pl["reference"]
        if ref == "min_flexion":
            if flex_meas is None:
                raise ProblemFileError(f"{spec.source}: key 'placement.reference': 'min_flexion' needs a measured "
                                       f"flexion (an .sto workspace or a CSV with driver_deg)")
            ref = int(np.argmin(flex_meas))
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            placed = place_model(W, r, reference=int(ref), limits={"planar": pl["check_planar"]})
        for w in caught:
            warnings.warn(w.message, w.category, stacklevel=2)
        goals = placed.goals(W)
        placement_info.update(placed.to_display())
    else:
        from ...kinematics.spatial import inverse_pose

        T_A_f = pose_from_display(pl["femur_xyz_mm"], pl["femur_rpy_deg"])
        T_t_B = pose_from_display(pl["pattern_xyz_mm"], pl["pattern_rpy_deg"])
        goals = inverse_pose(T_A_f) @ W @ inverse_pose(T_t_B)
        placement_info.update({"T_A_femur": T_A_f.tolist(), "T_tibia_pattern": T_t_B.tolist()})
    n = len(goals)
    # ---- closest reachable poses
    wr, wp = spec.closest["w_rot_per_deg"], spec.closest["w_pos_per_mm"]
    seq = sequential_closest(goals, r, axis=spec.closest["axis"])
    core = core_mechanism(insertions_of(mech), radius=r)
    q_nlp, sol_pose = solve_closest_pose(core, goals, seq.q, wr, wp, spec.options)
    T_nlp = rrpp_poses(q_nlp, r)
    errs = {"sequential": pose_errors(seq.poses, goals), "nlp": pose_errors(T_nlp, goals)}
    costs = {"sequential": pose_term_cost(seq.poses, goals, wr, wp), "nlp": pose_term_cost(T_nlp, goals, wr, wp)}
    if progress:
        progress(1, 3)
    # ---- flexion per pose and prescribed curves
    src = spec.workspace["flexion"]
    if src == "theta1":
        flex = q_nlp[:, 0] + spec.workspace["flexion_offset_deg"] * DEG
    else:
        if flex_meas is None:
            raise ProblemFileError(f"{spec.source}: key 'workspace.flexion': '{src}' needs a measured flexion")
        flex = flex_meas + spec.workspace["flexion_offset_deg"] * DEG
    if spec.adjustment["prescribed"] == "workspace_columns":
        prescribed = columns
    else:
        curves = table_6_5()
        prescribed = {lig: curves.length(lig, flex) for lig in LIGAMENTS}
    start = insertions_of(mech)
    before = all_lengths(T_nlp, start)
    # ---- adjustment: IPOPT on the layer, all four ligaments in one NLP
    adj = spec.adjustment
    ins_ipopt, sol_adj = solve_adjustment(core, q_nlp, prescribed, bound_mm=adj["bound_mm"],
                                          regularisation=adj["regularisation"], weight=adj["weight_per_mm"],
                                          options=spec.options)
    after = all_lengths(T_nlp, ins_ipopt)
    if progress:
        progress(2, 3)
    # ---- the thesis's Gauss-Newton beside it (unbounded)
    t0 = time.perf_counter()
    gn = {lig: gauss_newton_adjust(T_nlp, prescribed[lig], start.femur[lig], start.tibia[lig]) for lig in LIGAMENTS}
    gn_time = time.perf_counter() - t0
    # ---- multi-start per ligament (Appendix C's convexity claim)
    convexity = {}
    if spec.multistart.starts > 0:
        for lig in LIGAMENTS:
            _, s = solve_adjustment(core, q_nlp, {lig: prescribed[lig]}, bound_mm=adj["bound_mm"],
                                    regularisation=adj["regularisation"], weight=adj["weight_per_mm"],
                                    options=spec.options, multistart=spec.multistart)
            objs = [st.objective for st in s.starts if st.status == "solved"]
            convexity[lig] = {"starts": len(s.starts), "solved": len(objs), "distinct_minima": s.distinct_minima,
                              "objective_min": float(min(objs)) if objs else None,
                              "objective_max": float(max(objs)) if objs else None}
    if progress:
        progress(3, 3)

    def rms(a, b):
        return float(np.sqrt(np.mean((a - b) ** 2)) / MM)

    ligaments = {}
    for lig in LIGAMENTS:
        ligaments[lig] = {
            "rms_before_mm": rms(before[lig], prescribed[lig]),
            "rms_after_mm": rms(after[lig], prescribed[lig]),
            "femur_point_mm": (ins_ipopt.femur[lig] / MM).tolist(),
            "tibia_point_mm": (ins_ipopt.tibia[lig] / MM).tolist(),
            "start_femur_point_mm": (start.femur[lig] / MM).tolist(),
            "start_tibia_point_mm": (start.tibia[lig] / MM).tolist(),
            "gauss_newton": {"rms_mm": gn[lig].rms / MM, "iterations": gn[lig].iterations,
                             "converged": gn[lig].converged, "femur_point_mm": (gn[lig].femur_point / MM).tolist(),
                             "tibia_point_mm": (gn[lig].tibia_point / MM).tolist()},
        }
    pose_error = {}
    for k, e in errs.items():
        pose_error[k] = dict(e.summary(), nlp_metric_total=float(costs[k].sum()))
    pose_error["nlp"]["worse_than_sequential_at"] = [int(i) for i in np.flatnonzero(
        costs["nlp"] > costs["sequential"] * (1 + 1e-9) + 1e-12)]
    pose_error["weights"] = {"w_rot_per_deg": wr, "w_pos_per_mm": wp,
                             "rotation_error": "vee(R_goal^T R - R^T R_goal) / 2 [deg], tibia frame",
                             "position_error": "origin difference [mm], femur frame"}
    # a closest-pose NLP whose start is already exact (cost ~ 0) stops with 'search direction becomes too small':
    # that is success when no pose got worse than its sequential start
    pose_ok = sol_pose.success or (not pose_error["nlp"]["worse_than_sequential_at"]
                                   and sol_pose.status in ("search direction becomes too small", "solved to acceptable level"))
    adj_ok = sol_adj.success or sol_adj.status == "solved to acceptable level"
    status = "solved" if pose_ok and adj_ok else (sol_pose.status if not pose_ok else sol_adj.status)
    result = {
        "kind": "knee4dof", "name": spec.name, "problem_file": str(spec.source), "status": status,
        "objective": sol_adj.objective, "iterations": sol_adj.iterations,
        "solve_time_s": sol_pose.solve_time_s + sol_adj.solve_time_s,
        "build_time_s": sol_pose.build_time_s + sol_adj.build_time_s,
        "constraint_violation": max(sol_pose.constraint_violation, sol_adj.constraint_violation),
        "parameters": {k: v / MM for k, v in sol_adj.parameters.items()},
        "initial_parameters": {k: v / MM for k, v in sol_adj.initial_parameters.items()},
        "parameter_unit": "mm", "rms_errors": sol_adj.rms_errors, "samples": n,
        "closest_pose_nlp": {"status": sol_pose.status, "objective": sol_pose.objective,
                             "iterations": sol_pose.iterations, "solve_time_s": sol_pose.solve_time_s,
                             "build_time_s": sol_pose.build_time_s},
        "adjustment_nlp": {"status": sol_adj.status, "objective": sol_adj.objective, "iterations": sol_adj.iterations,
                           "solve_time_s": sol_adj.solve_time_s, "build_time_s": sol_adj.build_time_s,
                           "bound_mm": adj["bound_mm"], "regularisation": adj["regularisation"]},
        "gauss_newton_time_s": gn_time,
        "pose_error": pose_error, "ligaments": ligaments, "placement": placement_info,
        "flexion_source": src, "flexion_deg": (flex / DEG).tolist(), "prescribed": adj["prescribed"],
        "workspace": wnotes, "notes": spec.notes,
    }
    if convexity:
        result["convexity"] = convexity
    arrays = {"goals": goals, "q_sequential": seq.q, "q_nlp": q_nlp, "T_sequential": seq.poses, "T_nlp": T_nlp,
              "errors": errs, "costs": costs, "flexion": flex, "prescribed": prescribed, "before": before,
              "after": after, "anatomy": mech.anatomy, "gauss_newton": {lig: all_lengths(T_nlp, Insertions(
                  {k: gn[k].femur_point for k in LIGAMENTS}, {k: gn[k].tibia_point for k in LIGAMENTS}))[lig]
                  for lig in LIGAMENTS}}
    return {"result": result, "arrays": arrays}


def write_knee4dof(out: dict, out_dir) -> list:
    """Write ``result.json``, ``closest_poses.csv``, ``ligament_lengths.csv``, ``reached_motion.csv`` and figures."""
    import csv
    import io

    from ...io.files import atomic_write_json, atomic_write_text

    out_dir = Path(out_dir)
    res, a = out["result"], out["arrays"]
    files = [atomic_write_json(out_dir / "result.json", res)]
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    head = ["pose", "flexion_deg"]
    for m in ("sequential", "nlp"):
        head += [f"{m}_theta1_deg", f"{m}_theta2_deg", f"{m}_p1_mm", f"{m}_p2_mm", f"{m}_angle_x_deg",
                 f"{m}_angle_y_deg", f"{m}_angle_z_deg", f"{m}_distance_mm", f"{m}_nlp_metric"]
    w.writerow(head)
    for i in range(len(a["goals"])):
        row = [i, f"{a['flexion'][i] / DEG:.10g}"]
        for m, q in (("sequential", a["q_sequential"]), ("nlp", a["q_nlp"])):
            e = a["errors"][m]
            row += [f"{q[i, 0] / DEG:.12g}", f"{q[i, 1] / DEG:.12g}", f"{q[i, 2] / MM:.12g}", f"{q[i, 3] / MM:.12g}"]
            row += [f"{v / DEG:.6e}" for v in e.axis_angle[i]] + [f"{e.distance[i] / MM:.6e}", f"{a['costs'][m][i]:.6e}"]
        w.writerow(row)
    files.append(atomic_write_text(out_dir / "closest_poses.csv", buf.getvalue()))
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(["pose", "flexion_deg"] + [f"{lig}_{k}_mm" for lig in LIGAMENTS
                                          for k in ("before", "prescribed", "after", "gauss_newton")])
    for i in range(len(a["goals"])):
        row = [i, f"{a['flexion'][i] / DEG:.10g}"]
        for lig in LIGAMENTS:
            row += [f"{a[k][lig][i] / MM:.12g}" for k in ("before", "prescribed", "after", "gauss_newton")]
        w.writerow(row)
    files.append(atomic_write_text(out_dir / "ligament_lengths.csv", buf.getvalue()))
    an = a.get("anatomy")
    reached = Motion(a["T_nlp"], driver=a["flexion"], driver_name="flexion", driver_unit="rad",
                     fixed_frame=an.femur if an else "femur", moving_frame=an.tibia if an else "tibia", anatomy=an)
    files.append(reached.to_csv(out_dir / "reached_motion.csv"))
    return files


def _g(v) -> str:
    return "n/a" if v is None else f"{v:.6g}"


class Knee4DofKind(ProblemKind):
    """'knee4dof': the 4-DoF knee of seed 001 in a workspace, closest poses, ligament lengths, adjustment."""

    name = "knee4dof"

    def load(self, table: Table, source: Path) -> Knee4DofSpec:
        return load_knee4dof_table(table, source)

    def run(self, spec: Knee4DofSpec, out_dir: Path, progress=None) -> RunReport:
        from ...nlp.problem import IpoptOptionError

        try:
            out = run_knee4dof(spec, progress)
        except IpoptOptionError as exc:
            raise IpoptOptionError(f"{spec.source}: [solver]: {exc}") from None
        files = write_knee4dof(out, out_dir)
        r = out["result"]
        lines = [f"status: {r['status']}", f"poses: {r['samples']}"]
        for m in ("sequential", "nlp"):
            e = r["pose_error"][m]
            lines.append(f"pose error {m}: max angle {e['max_angle_deg']:.4g} deg, mean {e['mean_angle_deg']:.4g} deg, "
                         f"max distance {e['max_distance_mm']:.4g} mm, mean {e['mean_distance_mm']:.4g} mm")
        for lig, v in r["ligaments"].items():
            lines.append(f"{lig}: rms before {v['rms_before_mm']:.4g} mm, after {v['rms_after_mm']:.4g} mm "
                         f"(Gauss-Newton {v['gauss_newton']['rms_mm']:.4g} mm)")
        lines.append(f"adjustment: IPOPT {r['adjustment_nlp']['solve_time_s']:.3f} s (build "
                     f"{r['adjustment_nlp']['build_time_s']:.3f} s), Gauss-Newton {r['gauss_newton_time_s']:.3f} s")
        for lig, c in r.get("convexity", {}).items():
            lines.append(f"multi-start {lig}: {c['solved']}/{c['starts']} solved, {c['distinct_minima']} distinct minima, "
                         f"objective {_g(c['objective_min'])} .. {_g(c['objective_max'])}")
        return RunReport(r["status"], files, lines, out)


register_kind(Knee4DofKind())
