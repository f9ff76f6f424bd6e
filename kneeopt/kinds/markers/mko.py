"""Multi-body kinematics optimisation (MKO), frame by frame, through the NLP layer.

Per frame, the leg's configuration minimises the weighted marker residuals
(:class:`~kneeopt.nlp.markers.MarkerTerm`) under the knee mechanism's closures (hard constraints),
solved by IPOPT with exact derivatives. One NLP is built for the trial and re-solved with each
frame's markers as new data (:meth:`~kneeopt.nlp.problem.BuiltNLP.set_data`), warm-started from the
previous frame's solution. A frame in which a segment holds fewer markers than the marker set asks
for is reported and left unsolved, never guessed.

The whole-trial option (:func:`fit_whole_trial`) solves one NLP over the frames (or over windows of frames)
with the same marker term and closures and a :class:`~kneeopt.nlp.markers.SmoothnessTerm` on the second
differences of the configuration between consecutive frames, started from the per-frame fit.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from ...errors import DataError
from ...geometry.rotations import FloatArray
from ...geometry.transforms import horn_absolute_orientation
from ...io.markers import MarkerTrial, SegmentShortage
from ...leg.build import knee_anatomy
from ...model.mechanism import Mechanism
from ...nlp import BuiltNLP, MarkerTerm, Problem, Sample, SmoothnessTerm, SolverOptions, build_nlp, solve_nlp
from ...nlp.problem import IPOPT_SOLVED
from ...units import MM
from .calibrate import Calibration
from .markerset import MarkerSet
from .spec import DEFAULT_SOLVER


def segment_pose(lab: FloatArray, local: FloatArray) -> FloatArray | None:
    """``T_lab_link`` (4, 4) from three or more markers seen in the lab (k, 3) and known on the link (k, 3)
    (Horn's closed form, the least-squares rigid fit of Soderkvist and Wedin), or None with fewer than three."""
    ok = np.isfinite(lab).all(axis=1)
    if ok.sum() < 3:
        return None
    T: FloatArray = horn_absolute_orientation(lab[ok], local[ok]).T
    return T


def _quat_xyzw(R: FloatArray) -> FloatArray:
    import pinocchio as pin

    out: FloatArray = np.asarray(pin.Quaternion(np.asarray(R, dtype=float)).normalized().coeffs(), dtype=float)
    return out


def initial_configuration(leg: Mechanism, knee: Mechanism, cal: Calibration, positions: FloatArray,
                          labels: list[str]) -> FloatArray:
    """A configuration (nq,) of the leg near one frame's markers (positions (k, 3) [m] for ``labels``).

    The knee as in the static trial; each segment's pose from its markers where it has three, else its
    pose relative to its neighbour as in the static trial; the root from the shank (or thigh)."""
    g = cal.geometry
    pelvis, thigh, shank, foot = g.links
    T_static = cal.T_lab
    T: dict[str, FloatArray | None] = {}
    for link in g.links:
        names = [m for m in labels if g.markers[m][0] == link]
        lab = np.array([positions[labels.index(m)] for m in names]).reshape(-1, 3)
        loc = np.array([g.markers[m][1] for m in names]).reshape(-1, 3)
        T[link] = segment_pose(lab, loc)
    def rel(a: str, b: str) -> FloatArray:
        out: FloatArray = np.linalg.inv(T_static[a]) @ T_static[b]
        return out

    # a segment short of markers: placed from its neighbour as in the static trial
    T_sh, T_th, T_pe, T_ft = T[shank], T[thigh], T[pelvis], T[foot]
    if T_sh is None:
        if T_th is None:
            raise DataError("the first frame to fit places neither the thigh nor the shank "
                            "(fewer than three markers on each)")
        T_sh = T_th @ rel(thigh, shank)
    Tsh: FloatArray = T_sh
    Tth: FloatArray = Tsh @ rel(shank, thigh)  # the knee as in the static trial
    Tpe: FloatArray = T_pe if T_pe is not None else Tth @ rel(thigh, pelvis)
    Tft: FloatArray = T_ft if T_ft is not None else Tsh @ rel(shank, foot)
    pm = leg.pinocchio
    q = pm.neutral().copy()
    # the knee mechanism's joints as assembled in the static trial
    kpm = knee.pinocchio
    for name, js in kpm.joints.items():
        ljs = pm.joints[name]
        q[ljs.idx_q:ljs.idx_q + ljs.nq] = cal.knee_configuration[js.idx_q:js.idx_q + js.nq]
    root = knee.root_link
    an = knee_anatomy(knee)
    T_root = Tsh @ g.T_shank_tibia if root == an.tibia else Tth @ g.T_thigh_femur
    if root not in (an.tibia, an.femur):
        raise DataError(f"{knee.source}: the knee's root link '{root}' is neither its femur nor its tibia")
    js = pm.joints["leg_root"]
    q[js.idx_q:js.idx_q + 3] = T_root[:3, 3]
    q[js.idx_q + 3:js.idx_q + 7] = _quat_xyzw(T_root[:3, :3])
    for jname, parent, child in (("hip", Tth, Tpe), ("ankle", Tsh, Tft)):
        js = pm.joints[jname]
        q[js.idx_q:js.idx_q + 4] = _quat_xyzw(parent[:3, :3].T @ child[:3, :3])
    return q


class FrameSolver:
    """A built one-sample NLP re-solved frame after frame: the NLP layer's IPOPT (:meth:`BuiltNLP.solver`, created
    once), the configuration from the twin's chart and the closure residual from the constraints, with none of
    the reports :func:`~kneeopt.nlp.solve_nlp` computes anew after every ``set_data`` (they cost as much as IPOPT
    here). The first frame is also solved by :func:`~kneeopt.nlp.solve_nlp`, and the two must agree
    (``tests/test_markers_mko.py``)."""

    def __init__(self, built: BuiltNLP):
        import casadi as ca

        twin = built.twin
        if built.n_variables != twin.nv or len(built.problem.samples) != 1:
            raise DataError("FrameSolver takes one free sample and no other variable")
        self.built = built
        self._ipopt = built.solver()
        self._g = ca.Function("g", [built.x, built.p], [built.g])
        self._chart = twin.configuration_function()
        self._quaternions = [slice(j.idx_q, j.idx_q + 4) if j.type == "spherical" else slice(j.idx_q + 3, j.idx_q + 7)
                             for j in twin.joints.values() if j.type in ("spherical", "floating")]

    def solve(self, q_start: FloatArray) -> tuple[str, int, FloatArray, float]:
        """IPOPT from configuration ``q_start`` (the chart centred on it: ``BuiltNLP.set_initial``) with the NLP's
        current data: status ('solved' or IPOPT's failure in words), iterations, the configuration (nq,) and the
        largest closure residual [mm]."""
        b = self.built
        b.set_initial({"s0": q_start})
        x0, q0 = b.x0, b.data("s0.q0")
        out = self._ipopt(x0=x0, p=b.p_values, lbx=b.lbx, ubx=b.ubx, lbg=b.lbg, ubg=b.ubg)
        stats = self._ipopt.stats()
        rs = str(stats.get("return_status", "unknown"))
        status = "solved" if rs in IPOPT_SOLVED else rs.replace("_", " ").lower()
        x: FloatArray = np.array(out["x"], dtype=float).reshape(-1)
        g = np.array(self._g(x, b.p_values), dtype=float).reshape(-1)
        viol = float(np.max(np.maximum(b.lbg - g, 0) + np.maximum(g - b.ubg, 0))) if g.size else 0.0
        q: FloatArray = np.array(self._chart(q0, x), dtype=float).reshape(-1)
        for sl in self._quaternions:
            q[sl] /= np.linalg.norm(q[sl])
        return status, int(stats.get("iter_count", -1)), q, viol


@dataclass
class TrialFit:
    """The MKO of a trial.

    Attributes
    ----------
    frames : (n,) int array
        0-based frames of the trial that were fitted (solved or not).
    status : list[str]
        Per frame: 'solved', IPOPT's failure in words, or 'skipped: <why>'.
    configurations : (n, nq) array
        NaN rows where a frame was skipped.
    closure_mm : (n,) array
        Largest closure residual per frame [mm] (NaN where skipped).
    marker_mm : (n, k) array
        Distance of each model marker from the measured one [mm], NaN where the marker is missing.
    iterations : (n,) int array
    solve_time_s : (n,) array
    shortages : list[SegmentShortage]
    labels : list[str]
    build_time_s : float
    whole_trial : dict or None
        For a whole-trial fit (:func:`fit_whole_trial`): the smoothness weight, the window, and per NLP its
        first and last frame (numbered as in the file), variables, constraints, IPOPT status, iterations, build
        time, IPOPT's time and the wall time of creating the IPOPT solver and solving; iterations and solve
        times per frame are then each NLP's shared out over its frames.
    """

    frames: np.ndarray
    status: list[str]
    configurations: np.ndarray
    closure_mm: np.ndarray
    marker_mm: np.ndarray
    iterations: np.ndarray
    solve_time_s: np.ndarray
    shortages: list[SegmentShortage]
    labels: list[str]
    build_time_s: float
    whole_trial: dict[str, Any] | None = None

    @property
    def solved(self) -> np.ndarray:
        return np.array([s == "solved" for s in self.status], dtype=bool)


def fit_trial(leg: Mechanism, knee: Mechanism, cal: Calibration, trial: MarkerTrial, ms: MarkerSet,
              frames: np.ndarray | None = None, options: SolverOptions | None = None,
              progress: Callable[[int, int], object] | None = None) -> TrialFit:
    """Fit the leg to every frame (see the module docstring).

    Parameters
    ----------
    frames : (n,) int array, optional
        0-based frames to fit, in order (default: all).
    progress : callable, optional
        ``progress(done, total)`` after each frame.
    """
    labels = [m.name for m in ms.markers if m.name in trial.labels]
    if not labels:
        raise DataError(f"{trial.source}: none of the markers of {ms.source} is in the trial")
    weights = np.array([m.weight for m in ms.markers if m.name in trial.labels])
    sub = trial.subset(labels)
    P = sub.positions
    frames = np.arange(trial.n_frames) if frames is None else np.asarray(frames, dtype=int)
    short = [s for s in sub.shortages(ms.segments(), ms.min_markers) if s.frame in set(frames.tolist())]
    skipped: dict[int, str] = {}
    for s in short:
        skipped.setdefault(s.frame, f"skipped: {s.segment} has {len(s.visible)} of {s.needed} markers")
    todo = [f for f in frames if f not in skipped]
    n, k = len(frames), len(labels)
    nq = leg.pinocchio.model.nq
    Q = np.full((n, nq), np.nan)
    closure = np.full(n, np.nan)
    marker_mm = np.full((n, k), np.nan)
    iters = np.zeros(n, dtype=int)
    times = np.zeros(n)
    status = ["skipped"] * n
    for i, f in enumerate(frames):
        if int(f) in skipped:
            status[i] = skipped[int(f)]
    if not todo:
        return TrialFit(frames, status, Q, closure, marker_mm, iters, times, short, labels, 0.0)
    W0 = np.broadcast_to(weights, (1, k))
    first = todo[0]
    q0 = initial_configuration(leg, knee, cal, P[first], labels)
    term = MarkerTerm(labels, P[first:first + 1], W0)
    opts = options or DEFAULT_SOLVER
    problem = Problem(leg, [Sample(q0)], [], [term], closures=True, options=opts, name="markers")
    built = build_nlp(problem)
    frame_solver = FrameSolver(built)
    q_start = q0
    from ...kinematics.state import Kinematics

    kin = Kinematics(leg)
    for i, f in enumerate(frames):
        if f in skipped:
            if progress:
                progress(i + 1, n)
            continue
        built.set_data(term.frame_data(P[f:f + 1], W0))
        t0 = time.perf_counter()
        status[i], iters[i], q, closure[i] = frame_solver.solve(q_start)
        times[i] = time.perf_counter() - t0
        if status[i] == "solved":
            q_start = q  # the next frame starts here, its chart centred here
        Q[i] = q
        kin.update(q, jacobians=False)
        model = np.array([kin.position(m) for m in labels])
        d = np.linalg.norm(model - P[f], axis=1) / MM
        marker_mm[i] = d  # NaN where the marker is missing
        if progress:
            progress(i + 1, n)
    return TrialFit(frames, status, Q, closure, marker_mm, iters, times, short, labels, built.build_time_s)


def _marker_distances(leg: Mechanism, Q: FloatArray, labels: list[str], P: FloatArray) -> FloatArray:
    """(n, k) distances [mm] of the model markers at configurations Q from the measured P (n, k, 3)."""
    from ...kinematics.state import Kinematics

    kin = Kinematics(leg)
    out = np.full(P.shape[:2], np.nan)
    for i, q in enumerate(Q):
        kin.update(q, jacobians=False)
        out[i] = np.linalg.norm(np.array([kin.position(m) for m in labels]) - P[i], axis=1) / MM
    return out


def _runs(idx: list[int]) -> list[list[int]]:
    """Runs of consecutive entries of a sorted list of fit indices."""
    runs: list[list[int]] = []
    for i in idx:
        if runs and i == runs[-1][-1] + 1:
            runs[-1].append(i)
        else:
            runs.append([i])
    return runs


def fit_whole_trial(leg: Mechanism, knee: Mechanism, cal: Calibration, trial: MarkerTrial, ms: MarkerSet,
                    smoothness: float, window: int = 0, frames: np.ndarray | None = None,
                    options: SolverOptions | None = None,
                    progress: Callable[[int, int], object] | None = None) -> TrialFit:
    """MKO of a whole trial as one NLP (or one NLP per window of ``window`` fitted frames; 0: one NLP).

    Every frame the per-frame fit (:func:`fit_trial`, its start) solves becomes a sample of the NLP; frames it
    skips (too few markers) or does not solve break the smoothness into runs, so no frame is guessed from its
    neighbours. The objective is the per-frame marker term summed over the frames plus
    :class:`~kneeopt.nlp.markers.SmoothnessTerm` of weight ``smoothness`` (per deg or mm of second difference
    between consecutive fitted frames); the knee's closures are hard constraints at every frame. Windows do not
    overlap: the second differences across a window's edge are not in either NLP. The closure residual is
    reported per frame (the largest of the frame's constraint rows, mm).
    """
    per_frame = fit_trial(leg, knee, cal, trial, ms, frames, options, progress=None)
    labels = per_frame.labels
    weights = np.array([m.weight for m in ms.markers if m.name in trial.labels])
    P = trial.subset(labels).positions[per_frame.frames]
    ok = [i for i in range(len(per_frame.frames)) if per_frame.status[i] == "solved"]
    size = len(ok) if window <= 0 else int(window)
    chunks = [ok[a:a + size] for a in range(0, len(ok), max(size, 1))]
    Q = per_frame.configurations.copy()
    closure = per_frame.closure_mm.copy()
    status = list(per_frame.status)
    iters = per_frame.iterations.copy()
    times = per_frame.solve_time_s.copy()
    nlps: list[dict[str, Any]] = []
    opts = options or DEFAULT_SOLVER
    done = 0
    for chunk in chunks:
        runs = [[chunk.index(i) for i in r] for r in _runs(chunk)]
        term = MarkerTerm(labels, P[chunk], np.broadcast_to(weights, (len(chunk), len(labels))))
        problem = Problem(leg, [Sample(per_frame.configurations[i]) for i in chunk], [],
                          [term, SmoothnessTerm(smoothness, runs)], closures=True, options=opts, name="markers_trial")
        built = build_nlp(problem)
        t0 = time.perf_counter()
        sol = solve_nlp(built)
        wall = time.perf_counter() - t0
        g = np.array(built.function("g")(sol.x), dtype=float).reshape(-1)
        viol = np.maximum(built.lbg - g, 0) + np.maximum(g - built.ubg, 0)
        rows: dict[int, list[float]] = {}
        for name, v in zip(built.constraints, viol):
            rows.setdefault(int(name.split(".", 1)[0][1:]), []).append(float(v))
        for k, i in enumerate(chunk):
            Q[i] = sol.configurations[k]
            closure[i] = max(rows.get(k, [0.0]))
            status[i] = sol.status
            iters[i] = sol.iterations
            times[i] = sol.solve_time_s / len(chunk)
        nlps.append({"frames": [int(per_frame.frames[chunk[0]]) + trial.first_frame,
                                int(per_frame.frames[chunk[-1]]) + trial.first_frame],
                     "samples": len(chunk), "variables": built.n_variables, "constraints": built.n_constraints,
                     "status": sol.status, "iterations": sol.iterations, "build_time_s": built.build_time_s,
                     "solve_time_s": sol.solve_time_s, "solver_creation_and_solve_wall_s": wall,
                     "smoothness_rms": {k: v["value"] for k, v in sol.rms_errors.items() if k.startswith("smoothness")}})
        done += len(chunk)
        if progress:
            progress(done, len(ok))
    marker_mm = np.full_like(per_frame.marker_mm, np.nan)
    if ok:
        marker_mm[ok] = _marker_distances(leg, Q[ok], labels, P[ok])
    info = {"smoothness_weight": float(smoothness), "window": int(window), "nlps": nlps,
            "per_frame_start": {"solved": int(len(ok)), "solve_time_s": float(per_frame.solve_time_s.sum())}}
    return TrialFit(per_frame.frames, status, Q, closure, marker_mm, iters, times, per_frame.shortages, labels,
                    float(sum(n["build_time_s"] for n in nlps)), info)
