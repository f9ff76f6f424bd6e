"""The stages of a 'subject' problem, one function each, and its typed result.

1. :func:`read_inputs`: her cartilage and bone meshes, her ligament bundles and her measured motion (MRI).
2. :func:`build_anatomical`: contact regions, fits, isometric fibres and the mechanism file (no fit to motion).
3. :func:`predict`: the mechanism swept at the MRI frames' flexion against the MRI, beside a hinge and the
   quadratic-in-flexion floor.
4. :func:`check_cartilage` and :func:`ligament_strains`: her surfaces and her ligaments along the mechanism's motion
   over the whole flexion range, and along the MRI.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np

from ...errors import DataError, InfeasiblePoseError
from ...geometry import Anatomy
from ...io.ligaments import Bundle, read_ligaments
from ...io.sto import read_sto_motion
from ...kinematics.sweep import SweepResult, sweep
from ...model import Mechanism, parse_mechanism
from ...surfaces.contact import ArticularGap, coal_distance
from ...surfaces.mesh import FloatArray, Surface, read_surface
from ..registry import Progress
from .anatomy import CompartmentFit, ContactRegion, Fibre, contact_regions_by_size, fit_compartment, isometric_fibre
from .mechanism import Contact, contacts_at_reference, subject_urdf
from .spec import SubjectSpec

#: the coordinates compared with the MRI, and their display units
COORDINATES = ("adduction_deg", "rotation_deg", "px_mm", "py_mm", "pz_mm")
DEG = np.pi / 180.0


@dataclass(frozen=True)
class Inputs:
    femur_cartilage: Surface
    tibia_cartilage: Surface
    bundles: dict[str, Bundle]
    mri_poses: FloatArray  # (n, 4, 4) the femur in the tibia frame [m]
    mri_gs: FloatArray  # (n, 6) Grood-Suntay [rad, m]
    anatomy: Anatomy
    gap: ArticularGap  # the two cartilage sheets ready for distance queries (built once)


@dataclass(frozen=True)
class Anatomical:
    regions: list[ContactRegion]
    fits: list[CompartmentFit]
    fits_by_size: dict[float, list[CompartmentFit]]  # contact distance [m] -> fits
    fibres: list[Fibre]
    contacts: list[Contact]
    reference_frame: int  # the MRI frame of least flexion: the reference configuration
    urdf: str
    mechanism: Mechanism
    build_time_s: float


@dataclass(frozen=True)
class Prediction:
    """Errors [deg, mm] of the anatomical mechanism and the baselines at the MRI frames' flexion."""

    flexion_deg: FloatArray  # (n,) of the MRI frames
    predicted: FloatArray  # (n, 5) in COORDINATES' units; NaN where the mechanism has no pose
    measured: FloatArray  # (n, 5)
    rms: dict[str, dict[str, float]]  # model -> coordinate -> rms
    max: dict[str, dict[str, float]]
    interval_deg: list[list[float]]
    unsolved: int


@dataclass(frozen=True)
class CartilageCheck:
    """Signed cartilage distance [mm] per compartment (medial, lateral) along the mechanism and the MRI."""

    flexion_deg: FloatArray
    distance_mm: FloatArray  # (n, 2)
    contact_mm: FloatArray  # (n, 2, 3) where on the plateau, tibia frame
    mri_flexion_deg: FloatArray
    mri_distance_mm: FloatArray  # (m, 2)
    mri_contact_mm: FloatArray  # (m, 2, 3)
    query_ms: float  # per pose, both compartments
    coal_ms: float  # coal's exact mesh distance per pose, both compartments, same poses
    coal_difference_mm: float  # largest |ours - coal| where the sheets are apart (coal's distance > 0)
    interval_deg: list[list[float]]


@dataclass(frozen=True)
class LigamentStrains:
    """Straight-line length strain ((L - slack) / slack) of every femur-tibia bundle (wrapping not modelled)."""

    bundles: list[str]
    flexion_deg: FloatArray
    strain: FloatArray  # (n, k) along the mechanism
    mri_flexion_deg: FloatArray
    mri_strain: FloatArray  # (m, k) along the MRI
    slack_m: FloatArray


@dataclass(frozen=True)
class Fold:
    """One calibration: fitted on the ``fit`` MRI frames, judged on the ``test`` frames (errors in deg, mm)."""

    fit: str
    test: str
    fit_frames: list[int]
    test_frames: list[int]
    status: str
    fit_rms: dict[str, float]
    test_rms: dict[str, float]
    test_max: dict[str, float]
    anatomical_test_rms: dict[str, float]
    solve_time_s: float


@dataclass(frozen=True)
class Calibration:
    """The anatomical mechanism estimated against the MRI, each geometric parameter within ``bound_mm`` of its
    anatomical value: on all frames (the calibrated mechanism), and on each phase judged on the other."""

    bound_mm: float
    status: str
    parameters_mm: dict[str, float]
    anatomical_mm: dict[str, float]
    at_bound: list[str]
    rms_all: dict[str, float]
    folds: list[Fold]
    urdf: str
    solve_time_s: float


@dataclass
class SubjectResult:
    status: str
    spec: SubjectSpec
    anatomical: Anatomical
    prediction: Prediction
    calibration: Calibration
    cartilage: CartilageCheck
    ligaments: LigamentStrains
    mri_poses: FloatArray = field(default_factory=lambda: np.zeros((0, 4, 4)))  # the femur in the tibia frame [m]
    timings_s: dict[str, float] = field(default_factory=dict)


def read_inputs(spec: SubjectSpec) -> Inputs:
    u = spec.surfaces.unit
    fc = read_surface(spec.surfaces.femur_cartilage, spec.femur, u, "femur_cartilage")
    tc = read_surface(spec.surfaces.tibia_cartilage, spec.tibia, u, "tibia_cartilage")
    bundles = read_ligaments(spec.ligaments)
    motion = read_sto_motion(spec.motion, spec.tibia, spec.femur)
    if len(motion.poses) < 2:
        raise DataError(f"{spec.motion}: {len(motion.poses)} frame(s); the fibres' isometry needs a motion")
    anatomy = Anatomy(spec.femur, spec.tibia, spec.side)
    gs = anatomy.grood_suntay(motion.poses, spec.tibia, spec.femur)
    return Inputs(fc, tc, bundles, motion.poses, gs, anatomy, ArticularGap(fc, tc, _lateral(spec.side)))


def _lateral(side: str) -> FloatArray:
    return np.array([0.0, 0.0, 1.0 if side == "right" else -1.0])


def build_anatomical(spec: SubjectSpec, inp: Inputs) -> Anatomical:
    t0 = time.perf_counter()
    gap = inp.gap
    sizes = sorted(set(spec.region_sizes) | {spec.contact_distance})
    regions_by_size = contact_regions_by_size(gap, inp.mri_poses, sizes)
    by_size = {size: [fit_compartment(r) for r in regions] for size, regions in regions_by_size.items()}
    regions = regions_by_size[spec.contact_distance]
    fits = by_size[spec.contact_distance]
    fibres = []
    for lig in spec.fibres:
        group = [b for b in inp.bundles.values() if b.ligament == lig and set(b.bodies) == {spec.femur, spec.tibia}]
        if not group:
            known = sorted({b.ligament for b in inp.bundles.values()})
            raise DataError(f"{spec.ligaments}: no bundle of ligament '{lig}' joins {spec.femur} and {spec.tibia}; "
                            f"ligaments in the file: {', '.join(known)}")
        fibres.append(isometric_fibre(group, inp.mri_poses, spec.femur, spec.tibia))
    ref = int(np.argmin(inp.mri_gs[:, 0]))
    T_ref = inp.mri_poses[ref]
    contacts = contacts_at_reference(fits, T_ref)
    meshes = {spec.femur: [p for p in (spec.surfaces.femur_bone, spec.surfaces.femur_cartilage) if p is not None],
              spec.tibia: [p for p in (spec.surfaces.tibia_bone, spec.surfaces.tibia_cartilage) if p is not None]}
    comment = (f"The knee of the subject of {spec.source.name}, built by kneeopt from her cartilage and ligaments\n"
               f"(no fit to her motion): spheres fitted to the condyles' contact regions, planes to the plateaus',\n"
               f"isometric {', '.join(spec.fibres)} fibres over the MRI. Reference configuration: MRI frame {ref}\n"
               f"(flexion {np.degrees(inp.mri_gs[ref, 0]):.2f} deg). Links are the meshes' body frames. SI units.")
    text = subject_urdf(f"{spec.name}_anatomical", spec.femur, spec.tibia, spec.side, T_ref, contacts, fibres,
                        meshes, comment)
    mech = parse_mechanism(text, f"{spec.name}_anatomical.urdf")
    return Anatomical(regions, fits, by_size, fibres, contacts, ref, text, mech, time.perf_counter() - t0)


def _display(gs: FloatArray) -> FloatArray:
    """(n, 6) Grood-Suntay [rad, m] -> (n, 5) adduction, rotation [deg], px, py, pz [mm]."""
    return np.column_stack([np.degrees(gs[:, 1:3]), gs[:, 3:6] * 1e3])


def _stats(err: FloatArray) -> tuple[dict[str, float], dict[str, float]]:
    ok = np.isfinite(err).all(axis=1)
    e = err[ok]
    rms = {c: float(np.sqrt(np.mean(e[:, k] ** 2))) if len(e) else float("nan") for k, c in enumerate(COORDINATES)}
    mx = {c: float(np.abs(e[:, k]).max()) if len(e) else float("nan") for k, c in enumerate(COORDINATES)}
    return rms, mx


def _sweep_at(mech: Mechanism, flexion: FloatArray, intervals: bool = False) -> tuple[SweepResult, FloatArray]:
    """The mechanism's Grood-Suntay values (n, 6) at each flexion [rad] (NaN rows where it has no pose on its
    branch), swept in increasing order; ``intervals``: also locate the branch's feasible interval."""
    order = np.argsort(flexion)
    res = sweep(mech, "flexion", flexion[order], find_intervals=intervals)
    out = np.full((len(flexion), 6), np.nan)
    out[order[np.flatnonzero(res.feasible)]] = res.motion.grood_suntay()  # rows: the solved requested values
    return res, out


def predict(inp: Inputs, ana: Anatomical) -> Prediction:
    flex = inp.mri_gs[:, 0]
    res, gs = _sweep_at(ana.mechanism, flex, intervals=True)
    measured = _display(inp.mri_gs)
    predicted = _display(gs)
    rms: dict[str, dict[str, float]] = {}
    mx: dict[str, dict[str, float]] = {}
    rms["anatomical"], mx["anatomical"] = _stats(predicted - measured)
    rms["hinge"], mx["hinge"] = _stats(measured.mean(axis=0) - measured)
    quad = np.column_stack([np.polyval(np.polyfit(flex, measured[:, k], 2), flex) for k in range(5)])
    rms["quadratic"], mx["quadratic"] = _stats(quad - measured)
    return Prediction(np.degrees(flex), predicted, measured, rms, mx, np.degrees(res.intervals).tolist(),
                      int(np.isnan(predicted).any(axis=1).sum()))


def phases(flexion: FloatArray) -> dict[str, list[int]]:
    """The MRI frames of the flexing phase (flexion rising) and of the extending one (falling), by the sign of
    the flexion's central difference."""
    rate = np.gradient(np.asarray(flexion, float))
    return {"flexing": [int(i) for i in np.flatnonzero(rate > 0)],
            "extending": [int(i) for i in np.flatnonzero(rate <= 0)]}


def _estimate(spec: SubjectSpec, inp: Inputs, mech: Mechanism, frames: list[int]) -> tuple[Mechanism, str, float]:
    """The mechanism's geometric parameters estimated against the MRI frames ``frames`` (seed 000 Eq. 2.23 as
    the estimation kind builds it), each within the spec's bound of its anatomical value."""
    from ...motion import Motion
    from ...nlp.problem import FreeParameter
    from ..estimation.kind import solve_estimation
    from ..estimation.spec import EstimationSpec

    b = spec.calibration_bound
    free = [FreeParameter(n, p.value - b, p.value + b) for n, p in mech.parameters.items() if p.unit == "m"
            and not n.startswith("femur_free_origin")]  # the geometry, not the reference configuration
    ref = Motion(inp.mri_poses[frames], fixed_frame=spec.tibia, moving_frame=spec.femur, anatomy=inp.anatomy)
    est = EstimationSpec(f"{spec.name}_calibration", None, mech, ref, "flexion", free,
                         {"beta": 1.0, "gamma": 1.0, "px": 1.0, "py": 1.0, "pz": 1.0}, normalise="range")
    res = solve_estimation(est)
    return mech.with_parameters(res.solution.parameters), res.status, float(res.solution.solve_time_s)


def calibrate(spec: SubjectSpec, inp: Inputs, ana: Anatomical, pred: Prediction) -> Calibration:
    from ...model.urdf import mechanism_to_urdf

    measured = _display(inp.mri_gs)
    flex = inp.mri_gs[:, 0]
    t_total = 0.0
    folds = []
    split = phases(flex)
    for fit, test in (("flexing", "extending"), ("extending", "flexing")):
        mech, status, t = _estimate(spec, inp, ana.mechanism, split[fit])
        t_total += t
        _, gs = _sweep_at(mech, flex)
        err = _display(gs) - measured
        fit_rms, _ = _stats(err[split[fit]])
        test_rms, test_max = _stats(err[split[test]])
        ana_rms, _ = _stats(pred.predicted[split[test]] - measured[split[test]])
        folds.append(Fold(fit, test, split[fit], split[test], status, fit_rms, test_rms, test_max, ana_rms, t))
    frames = list(range(len(flex)))
    mech, status, t = _estimate(spec, inp, ana.mechanism, frames)
    t_total += t
    _, gs_all = _sweep_at(mech, flex)
    rms_all, _ = _stats(_display(gs_all) - measured)
    names = [n for n, p in ana.mechanism.parameters.items() if p.unit == "m" and not n.startswith("femur_free_origin")]
    before = ana.mechanism.display_parameters(names)
    after = mech.display_parameters(names)
    bound = spec.calibration_bound * 1e3
    at_bound = [n for n in names if abs(abs(after[n] - before[n]) - bound) < 1e-3]
    source = spec.source.name.replace("--", "- -")  # XML comments may not hold "--"
    text = mechanism_to_urdf(mech).replace(f'<robot name="{spec.name}_anatomical">', f"<!--\n  The knee of the subject "
        f"of {source} calibrated against her MRI (all {len(flex)} frames), every geometric parameter within "
        f"{bound:g} mm of its anatomical value\n  ({spec.name}_anatomical.urdf). Written by kneeopt's subject kind. "
        f'SI units.\n-->\n<robot name="{spec.name}_calibrated">', 1)
    return Calibration(bound, status, after, before, at_bound, rms_all, folds, text, t_total)


def _check_values(spec: SubjectSpec) -> FloatArray:
    start, stop, step = spec.check_flexion
    return np.arange(start, stop + 0.5 * step, step)


def check_cartilage(spec: SubjectSpec, inp: Inputs, ana: Anatomical) -> tuple[CartilageCheck, SweepResult, FloatArray]:
    """The cartilage check along the mechanism's sweep over the check's flexion range; also returns the sweep and
    its poses ``T_tibia_femur`` (n, 4, 4) [m]."""
    gap = inp.gap
    try:
        res = sweep(ana.mechanism, "flexion", _check_values(spec))
    except InfeasiblePoseError as exc:
        raise DataError(f"the anatomical mechanism has no pose in the check's flexion range: {exc}") from None
    poses = res.motion.anatomy.tibia_femur(res.motion.poses, res.motion.fixed_frame, res.motion.moving_frame) \
        if res.motion.anatomy is not None else res.motion.poses
    t0 = time.perf_counter()
    dist, where = gap.along(poses)
    query_ms = (time.perf_counter() - t0) / max(len(poses), 1) * 1e3
    mri_dist, mri_where = gap.along(inp.mri_poses)
    # coal's exact mesh distance per compartment (0 where the sheets intersect) on every 4th pose: the check
    halves = _compartment_meshes(inp, spec.side)
    sample = np.arange(0, len(poses), 4)
    t0 = time.perf_counter()
    coal_d = np.array([[coal_distance(f, t, poses[i]) for f, t in halves] for i in sample]).reshape(-1, 2)
    coal_ms = (time.perf_counter() - t0) / max(len(sample), 1) * 1e3
    ours = dist[sample]
    apart = (coal_d > 0) & np.isfinite(ours)
    diff = float(np.max(np.abs(coal_d[apart] - ours[apart]))) * 1e3 if apart.any() else float("nan")
    check = CartilageCheck(np.degrees(np.asarray(res.motion.driver, float)), dist * 1e3, where * 1e3,
                           np.degrees(inp.mri_gs[:, 0]), mri_dist * 1e3, mri_where * 1e3, query_ms, coal_ms, diff,
                           np.degrees(res.intervals).tolist())
    return check, res, poses


def _compartment_meshes(inp: Inputs, side: str) -> list[tuple[Surface, Surface]]:
    lat = _lateral(side)
    out = []
    for sign in (-1.0, 1.0):  # medial, lateral
        f, t = inp.femur_cartilage, inp.tibia_cartilage
        fm = f.submesh(sign * (f.vertices[f.faces].mean(axis=1) @ lat) >= 0)
        tm = t.submesh(sign * (t.vertices[t.faces].mean(axis=1) @ lat) >= 0)
        out.append((fm, tm))
    return out


def ligament_strains(spec: SubjectSpec, inp: Inputs, res: SweepResult, poses: FloatArray) -> LigamentStrains:
    """Every femur-tibia bundle's strain along the sweep ``res`` (its poses ``T_tibia_femur`` (n, 4, 4) [m]) and the
    MRI."""
    names = [n for n, b in inp.bundles.items() if set(b.bodies) == {spec.femur, spec.tibia}]
    eye = np.tile(np.eye(4), (len(poses), 1, 1))
    eye_mri = np.tile(np.eye(4), (len(inp.mri_poses), 1, 1))
    slack = np.array([inp.bundles[n].slack_length for n in names])
    L = np.column_stack([inp.bundles[n].length({spec.femur: poses, spec.tibia: eye}) for n in names])
    Lm = np.column_stack([inp.bundles[n].length({spec.femur: inp.mri_poses, spec.tibia: eye_mri}) for n in names])
    return LigamentStrains(names, np.degrees(np.asarray(res.motion.driver, float)), (L - slack) / slack,
                           np.degrees(inp.mri_gs[:, 0]), (Lm - slack) / slack, slack)


def run_subject(spec: SubjectSpec, progress: Progress | None = None) -> SubjectResult:
    timings: dict[str, float] = {}
    steps = 4  # read, anatomy, prediction and calibration, checks

    def step(k: int) -> None:
        if progress is not None:
            progress(k, steps)

    t0 = time.perf_counter()
    inp = read_inputs(spec)
    timings["read_s"] = time.perf_counter() - t0
    step(1)
    ana = build_anatomical(spec, inp)
    timings["anatomy_to_mechanism_s"] = ana.build_time_s
    step(2)
    t0 = time.perf_counter()
    pred = predict(inp, ana)
    timings["prediction_s"] = time.perf_counter() - t0
    t0 = time.perf_counter()
    cal = calibrate(spec, inp, ana, pred)
    timings["calibration_s"] = time.perf_counter() - t0
    timings["calibration_ipopt_s"] = cal.solve_time_s
    step(3)
    t0 = time.perf_counter()
    cart, res, poses = check_cartilage(spec, inp, ana)
    ligs = ligament_strains(spec, inp, res, poses)
    timings["checks_s"] = time.perf_counter() - t0
    step(4)
    status = "solved" if pred.unsolved == 0 else f"{pred.unsolved} MRI frame(s) outside the mechanism's flexion range"
    if cal.status != "solved":
        status = f"calibration: {cal.status}"
    return SubjectResult(status, spec, ana, pred, cal, cart, ligs, inp.mri_poses, timings)
