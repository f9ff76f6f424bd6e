"""Multi-body kinematics optimisation (MKO), frame by frame, through the NLP layer.

Per frame, the leg's configuration minimises the weighted marker residuals
(:class:`~kneeopt.nlp.markers.MarkerTerm`) under the knee mechanism's closures (hard constraints),
with exact derivatives, by the constrained least-squares solver made for this shape
(:class:`~kneeopt.nlp.lsq.ConstrainedLeastSquares`, the default) or by IPOPT, the reference
(:class:`FrameSolver`). One NLP is built for the trial and re-solved with each frame's markers as new
data, in the chart centred on the previous frame's answer and started at that frame's own step again
(constant velocity) where the frames follow each other. A frame in which a segment holds fewer markers than
the marker set asks for is reported and left unsolved, never guessed; a frame the solver does not solve is
reported with the solver's reason and does not start the next one.

The whole-trial option (:func:`fit_whole_trial`) solves one NLP over the frames (or over windows of frames)
with the same marker term and closures and a :class:`~kneeopt.nlp.markers.SmoothnessTerm` on the second
differences of the configuration between consecutive frames, started from the per-frame fit.
"""

from __future__ import annotations

import time
import warnings
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np
import numpy.typing as npt

from ...errors import DataError, UnknownNameError
from ...geometry.rotations import FloatArray
from ...geometry.transforms import horn_absolute_orientation
from ...io.markers import MarkerTrial, SegmentShortage
from ...leg.build import knee_anatomy
from ...model.mechanism import Mechanism
from ...nlp import BuiltNLP, MarkerTerm, Problem, Sample, SmoothnessTerm, SolverOptions, build_nlp, solve_nlp
from ...nlp.compiled import compiled_functions
from ...nlp.lsq import ConstrainedLeastSquares, Evaluator, LeastSquaresOptions
from ...nlp.markers import marker_data
from ...nlp.problem import IPOPT_SOLVED
from ...units import MM
from .calibrate import Calibration
from .markerset import MarkerSet
from .spec import DEFAULT_FRAME_SOLVER, DEFAULT_SOLVER, FRAME_SOLVERS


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


def marker_residual(built: BuiltNLP) -> Any:
    """The residual (3 k,) of a built NLP whose one term is a :class:`~kneeopt.nlp.markers.MarkerTerm`, as a
    CasADi expression of its variables and data: the weights times the errors it reports (zero where a marker is
    missing, as its weight), whose squares sum to the objective. None for any other problem."""
    import casadi as ca

    terms = built.problem.terms
    if len(terms) != 1 or not isinstance(terms[0], MarkerTerm):
        return None
    name = terms[0].name
    sl, _ = built._slice(f"{name}.weights")
    w = built.p[sl.start:sl.stop]
    errors = built.term_errors[f"{name}.position"][0]
    return ca.repmat(w.T, 3, 1).reshape((-1, 1)) * errors


#: a frame whose answer leaves a closure open by more than this [mm] is not solved, whatever its solver says
CLOSURE_TOL_MM = 1e-6

#: the least-squares frame solver compiles its derivatives (once per leg, some 20 s) for trials this long
COMPILE_FRAMES = 5000


class FrameSolver:
    """A built one-sample NLP re-solved frame after frame, by IPOPT (``method='ipopt'``: the NLP layer's
    :meth:`BuiltNLP.solver`, created once) or by the constrained least-squares solver made for this shape
    (``method='least_squares'``: :class:`~kneeopt.nlp.lsq.ConstrainedLeastSquares`, the same objective,
    constraints and data, its multipliers carried from frame to frame). Either way the configuration comes from
    the twin's chart, the closure residual from the constraints and the model markers from the twin, in one
    evaluation, with none of the reports :func:`~kneeopt.nlp.solve_nlp` computes anew after every ``set_data``
    (they cost as much as IPOPT here). The solver keeps its own copy of the NLP's data (:attr:`p`, changed by
    :meth:`set_data`), so a frame costs no more than the solve. The first frame is also solved by
    :func:`~kneeopt.nlp.solve_nlp`, and the two must agree (``tests/test_markers_mko.py``); the two methods must
    agree (``tests/test_frame_solver.py``).

    Parameters
    ----------
    built : BuiltNLP
        One free sample, no other variable; its current data are the first frame's.
    method : {'ipopt', 'least_squares'}
    compile : bool
        Least squares: evaluate its derivatives and the read-back compiled to C (:mod:`kneeopt.nlp.compiled`,
        cached); where that cannot be done, CasADi's evaluation, and :attr:`compile_failure` says why.
    """

    def __init__(self, built: BuiltNLP, method: str = "ipopt", compile: bool = False):
        import casadi as ca

        twin = built.twin
        if built.n_variables != twin.nv or len(built.problem.samples) != 1:
            raise DataError("FrameSolver takes one free sample and no other variable")
        if method not in FRAME_SOLVERS:
            raise UnknownNameError("frame solver", method, list(FRAME_SOLVERS))
        self.built = built
        self.method = method
        self.p: FloatArray = built.p_values.copy()
        self._slices = {name: built._slice(name)[0] for name in built.data_names}
        self._q0 = self._slices["s0.q0"]
        self._ipopt = built.solver() if method == "ipopt" else None
        self._lsq = (ConstrainedLeastSquares(built, marker_residual(built),
                                             LeastSquaresOptions(max_iter=built.problem.options.max_iter))
                     if method == "least_squares" else None)
        self._multipliers: FloatArray | None = None
        markers = [m for t in built.problem.terms if isinstance(t, MarkerTerm) for m in t.markers]
        q = twin.chart(built.p[self._q0.start:self._q0.stop], built.x)
        placements = twin.placements(q, ca.DM(twin.theta0()))
        out = ca.vertcat(q, built.g, *[placements[m].p for m in markers])
        self._report = Evaluator(ca.Function("report", [ca.vertcat(built.x, built.p)], [out]))
        self._sizes = (twin.nq, built.n_constraints, len(markers))
        self._quaternions = [slice(j.idx_q, j.idx_q + 4) if j.type == "spherical" else slice(j.idx_q + 3, j.idx_q + 7)
                             for j in twin.joints.values() if j.type in ("spherical", "floating")]
        self.compiled = False
        self.compile_failure = ""
        if compile and self._lsq is not None:
            fns, self.compile_failure = compiled_functions(
                [*self._lsq.functions, self._report.function], f"frame_{built.problem.name}")
            if fns is not None:
                self._lsq.use(fns[:-1])
                self._report = Evaluator(fns[-1])
                self.compiled = True
            else:
                warnings.warn(f"the frame solver's derivatives are evaluated by CasADi, not compiled: "
                              f"{self.compile_failure}", RuntimeWarning, stacklevel=2)
        #: the model markers [m] (k, 3) of the last solve (in the order of the problem's marker terms)
        self.marker_positions: FloatArray = np.zeros((len(markers), 3))
        #: the last solve's answer in the chart centred on its ``q_start`` (nv,) [rad, m]
        self.step: FloatArray = np.zeros(built.n_variables)

    def set_data(self, values: Mapping[str, npt.ArrayLike]) -> None:
        """New data (``BuiltNLP.set_data``'s names and shapes, e.g. ``MarkerTerm.frame_data``) for the next solves,
        unchecked: they come from the marker term's own reader (finite, NaN replaced)."""
        for name, v in values.items():
            self.p[self._slices[name]] = np.asarray(v, dtype=float).reshape(-1)

    def _run(self, x0: FloatArray) -> tuple[str, int, FloatArray]:
        """The chosen solver from ``x0`` (nv,) in the chart with the current data: status, iterations, x."""
        b = self.built
        if self._lsq is not None:
            res = self._lsq.solve(x0, self.p, self._multipliers)
            if res.status == "solved":
                self._multipliers = res.multipliers
            return res.status, res.iterations, res.x
        assert self._ipopt is not None
        out = self._ipopt(x0=x0, p=self.p, lbx=b.lbx, ubx=b.ubx, lbg=b.lbg, ubg=b.ubg)
        stats = self._ipopt.stats()
        rs = str(stats.get("return_status", "unknown"))
        status = "solved" if rs in IPOPT_SOLVED else rs.replace("_", " ").lower()
        return status, int(stats.get("iter_count", -1)), np.array(out["x"], dtype=float).reshape(-1)

    def solve(self, q_start: FloatArray, x_start: FloatArray | None = None) -> tuple[str, int, FloatArray, float]:
        """Solve from configuration ``q_start`` (nq,) (the chart centred on it, as ``BuiltNLP.set_initial``) with
        the current data: status ('solved' or the solver's failure in words), iterations, the configuration
        (nq,) and the largest closure residual [mm]; the model markers in :attr:`marker_positions`, the answer's
        tangent coordinates in :attr:`step`. ``x_start`` (nv,): the start in that chart (default: its origin)."""
        b = self.built
        self.p[self._q0] = q_start
        status, iterations, x = self._run(np.zeros(b.n_variables) if x_start is None else x_start)
        nx = b.n_variables
        self._report.buffer[:nx] = x
        self._report.buffer[nx:] = self.p
        out = self._report()
        nq, m, k = self._sizes
        q: FloatArray = out[:nq]
        g = out[nq:nq + m]
        self.marker_positions = out[nq + m:].reshape(k, 3)
        self.step = x
        viol = float(np.max(np.maximum(b.lbg - g, 0) + np.maximum(g - b.ubg, 0))) if m else 0.0
        if status == "solved" and not viol <= CLOSURE_TOL_MM:  # never an open loop passed on as solved
            status = f"closure residual {viol:.3g} mm at the answer (more than {CLOSURE_TOL_MM:g} mm)"
        for sl in self._quaternions:
            q[sl] /= np.linalg.norm(q[sl])
        return status, iterations, q, viol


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
              progress: Callable[[int, int], object] | None = None,
              frame_solver: str = DEFAULT_FRAME_SOLVER, compile: bool | None = None) -> TrialFit:
    """Fit the leg to every frame (see the module docstring).

    Parameters
    ----------
    frames : (n,) int array, optional
        0-based frames to fit, in order (default: all).
    options : SolverOptions, optional
        IPOPT's settings (the least-squares solver takes their ``max_iter``).
    frame_solver : {'ipopt', 'least_squares'}
        Which solver fits each frame (:class:`FrameSolver`).
    compile : bool, optional
        Least squares: its derivatives compiled to C (:class:`FrameSolver`); default: when the trial has
        :data:`COMPILE_FRAMES` frames to fit or more.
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
    if compile is None:  # compiling takes some 20 s once per leg: worth it for long trials, or when done already
        compile = frame_solver == "least_squares" and len(todo) >= COMPILE_FRAMES
    solver = FrameSolver(built, frame_solver, compile)
    data = marker_data(P, np.broadcast_to(weights, P.shape[:2]))  # every frame at once: NaN replaced
    q_start = q0
    # the chart is centred on the last answer; where that is the frame before and its own chart was centred
    # on the frame before it, the solve starts at that frame's step again (constant velocity), else at the centre
    velocity: FloatArray | None = None
    last = -2
    for i, f in enumerate(frames):
        if f in skipped:
            if progress:
                progress(i + 1, n)
            continue
        x_start = velocity if last == f - 1 else None
        solver.set_data({f"{term.name}.{key}": v[f:f + 1] for key, v in data.items()})
        t0 = time.perf_counter()
        status[i], iters[i], q, closure[i] = solver.solve(q_start, x_start)
        times[i] = time.perf_counter() - t0
        if status[i] == "solved":
            velocity = solver.step.copy() if last == f - 1 else None
            q_start, last = q, int(f)  # the next frame's chart is centred here
        Q[i] = q
        marker_mm[i] = np.linalg.norm(solver.marker_positions - P[f], axis=1) / MM  # NaN where the marker is missing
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
                    progress: Callable[[int, int], object] | None = None,
                    frame_solver: str = DEFAULT_FRAME_SOLVER) -> TrialFit:
    """MKO of a whole trial as one NLP (or one NLP per window of ``window`` fitted frames; 0: one NLP).

    Every frame the per-frame fit (:func:`fit_trial`, its start) solves becomes a sample of the NLP; frames it
    skips (too few markers) or does not solve break the smoothness into runs, so no frame is guessed from its
    neighbours. The objective is the per-frame marker term summed over the frames plus
    :class:`~kneeopt.nlp.markers.SmoothnessTerm` of weight ``smoothness`` (per deg or mm of second difference
    between consecutive fitted frames); the knee's closures are hard constraints at every frame. Windows do not
    overlap: the second differences across a window's edge are not in either NLP. The closure residual is
    reported per frame (the largest of the frame's constraint rows, mm). ``frame_solver`` is the per-frame
    fit's (:func:`fit_trial`); the whole-trial NLP is IPOPT's.
    """
    per_frame = fit_trial(leg, knee, cal, trial, ms, frames, options, progress=None, frame_solver=frame_solver)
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
