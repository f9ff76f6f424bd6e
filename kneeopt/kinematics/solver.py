"""The closed-loop position solver: assembly, continuation along a driver, feasible intervals.

:class:`ClosedLoopSolver` is the one position solver for every mechanism; its pieces are
each in a module of its own, each a layer of the class: Newton's method and the start pose
(:mod:`~kneeopt.kinematics.newton`), continuation along the driver
(:mod:`~kneeopt.kinematics.continuation`), the search for the branch's ends, folds, joints'
limits and the circle (:mod:`~kneeopt.kinematics.intervals`, :mod:`~kneeopt.kinematics.circle`,
:mod:`~kneeopt.kinematics.limits`), the assembly of a pose (:mod:`~kneeopt.kinematics.assembly`),
anchors and batched gaps (:mod:`~kneeopt.kinematics.anchors`), and which requested values lie
where on the branch (:mod:`~kneeopt.kinematics.tracking`). Here: a single pose
(:meth:`ClosedLoopSolver.solve`) and a path (:meth:`ClosedLoopSolver.track`), both reached
from the start pose (default: the reference configuration) by continuation, never by a
Newton step from elsewhere that may land on another assembly.

Every solution reports its largest closure residual [m] and its assembly.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from dataclasses import replace
from typing import cast

import numpy as np
import numpy.typing as npt

from ..errors import InfeasiblePoseError, SolverError
from ..geometry.rotations import FloatArray
from ..units import DEG, MM
from .anchors import AnchorSolver, _anchors
from .anchors import _smooth_chain as _smooth_chain
from .circle import unwrapped
from .continuation import MAX_STEP_TRIALS
from .drivers import JointDriver
from .newton import IntArray, _check_resolution
from .results import BranchEnd, BranchInterval, Fold, Halt, PathResult, PoseSolution
from .tracking import BranchWalk, plan

__all__ = ["MAX_STEP_TRIALS", "BranchEnd", "BranchInterval", "ClosedLoopSolver", "Fold", "PathResult", "PoseSolution"]


class ClosedLoopSolver(AnchorSolver):
    """Solve the closures of a mechanism, optionally with one driver held at a value: the one position solver.

    Its parameters are :class:`~kneeopt.kinematics.newton.NewtonSolver`'s (``mech``, ``driver``, ``hold``, ``tol``,
    ``driver_tol``, ``max_iterations``, ``max_jump``); its layers, each a module of its own, are Newton,
    continuation, interval ends (folds, joint limits, the circle) and anchors, and this class adds :meth:`solve`
    and :meth:`track`.
    """
    def solve(self, target: float | None = None, q_guess: npt.ArrayLike | None = None) -> PoseSolution:
        """Assemble the mechanism at driver value ``target`` [SI] on the branch of ``q_guess`` (default:
        the reference configuration).

        The guess is assembled by Newton at its own driver value (the start pose: the assembly
        is the guess's), and that branch is followed to ``target`` by continuation
        (pseudo-arclength where the closures leave a curve, driver steps otherwise); Newton never
        jumps from the guess to the target, where it may land on another assembly. For an angle
        driver that wraps, where the branch ends before ``target`` one way it is followed the other
        way round. ``PoseSolution.method`` is ``'newton'`` where ``target`` is the guess's own driver
        value, else ``'continuation'``; ``PoseSolution.assembly`` says which assembly the pose is on.

        Raises
        ------
        DriverRangeError
            ``target`` outside the driver's range.
        InfeasiblePoseError
            No pose on that branch. The message says what happened: the continuation reached a
            fold at X before ``target`` (no real solution on that branch; ``error.fold`` holds
            X [SI]), the limit of a joint, the guess itself does not assemble, or the
            continuation stalled.
        SolverError
            The continuation could not proceed at some driver value (its step halving gave up).
        """
        if self.driver is None:
            return self._solve_closures(self._guess(q_guess), target)
        if target is None:
            raise ValueError("this solver has a driver: give a target value")
        self.driver.check(target)
        where = "the reference pose" if q_guess is None else "the guess"
        start = self._start_pose(q_guess, where, float(target))
        found = self._reach(start, float(target))
        if isinstance(found, PoseSolution):
            return self._finish([found], [float(target)], [found.driver_value or 0.0], start)[0]
        halts = found
        raise InfeasiblePoseError(self._halt_message(float(target), halts, where), driver_value=target,
                                  residual=0.0, fold=next((h.value for h in halts if h.kind == "fold"), None))

    def _solve_closures(self, q0: FloatArray, target: float | None) -> PoseSolution:
        """:meth:`solve` for a solver without a driver: Newton from ``q0`` on the closures alone."""
        Q, it, ok, r = self._assemble(q0, None)
        if ok[0]:
            return self._solutions(Q, it, r)[0]
        raise InfeasiblePoseError(self._fail_message(r[0]), driver_value=target, residual=float(np.abs(r[0]).max()))

    def _fail_message(self, r: FloatArray) -> str:
        """Why Newton found no pose of a solver without a driver (``r``: the residuals where it stopped)."""
        return f"no real solution of the closures (largest residual {np.abs(r).max() / MM:.3g} mm after Newton)"

    def _halt_message(self, target: float, halts: list[Halt], where: str) -> str:
        """Why continuation along the branch of ``where`` did not reach ``target`` (each way tried)."""
        name = self._drv.name
        h0 = halts[0]
        parts = []
        for h in halts:
            way = "" if len(halts) == 1 else (" going up" if h.value > h.start_value else " going down")
            if h.kind == "fold":
                parts.append(f"reached a fold at {self._show(h.value)}{way}")
            elif h.kind == "limit":
                parts.append(f"reached the limit of joint {h.joint} at {self._show(h.value)}{way}")
            else:
                parts.append(f"stalled at {self._show(h.value)}{way}")
        lead = "no real solution" if all(h.kind != "stalled" for h in halts) else "no solution found"
        shown = self._show(target)
        return (f"{lead} at {name} = {shown} on the branch of {where}: continuation from {where} ({name} = "
                f"{self._show(h0.start_value)}) {' and '.join(parts)} before {shown}")

    def track(self, values: npt.ArrayLike, q_start: npt.ArrayLike | None = None, *, find_intervals: bool = True,
              resolution: float = 0.01 * DEG, anchor_step: float | None = None,
              progress: Callable[[int], object] | None = None) -> PathResult:
        """Solve along driver ``values`` (SI) on one branch: the branch of ``q_start`` (default: the
        reference configuration).

        ``q_start`` is assembled by Newton at its own driver value (the start pose); every value
        is then reached from it by continuation along the driver, those above the start's value
        in ascending order and those below in descending order, whatever order they are asked in
        (the poses do not depend on it). The branch is the piece of the solution curve through the
        start pose between its ends: folds (where the driver turns back), the limit of a joint, or
        the end of the driver's range; an angle driver that wraps (:mod:`~kneeopt.kinematics.circle`)
        may go round through +-180 deg, or round the whole circle. A value beyond an end gets
        ``None`` and is listed in ``PathResult.folds`` as past it; nothing is sought on another
        branch. With ``find_intervals``, the branch's interval is found from the start pose to
        ``resolution`` (default 0.01 deg, positive) before any value is solved. ``progress``, if
        given, is called with the number of values done.
        """
        if self.driver is None:
            raise ValueError("tracking needs a driver")
        _check_resolution(resolution)
        values = np.asarray(values, dtype=float).reshape(-1)
        if values.size == 0:
            raise ValueError(f"no values of driver '{self.driver.name}' to track")
        for v in values:
            self.driver.check(v)
        if anchor_step is None:
            anchor_step = 3.0 * DEG if self.driver.unit == "rad" else 3.0 * MM
        start = self._start_pose(q_start, "the reference pose" if q_start is None else "the start configuration")
        branch = self.branch_interval(start, resolution) if find_intervals else None
        sols, past = self._follow(values, start, branch, resolution, anchor_step, progress)
        if self.circle and branch is None and past:
            # values past an end one way may lie on the branch the other way round
            branch = self.branch_interval(start, resolution)
            sols, past = self._follow(values, start, branch, resolution, anchor_step, None)
        return self._path(values, start, sols, past, branch if find_intervals else None)

    def _follow(self, values: FloatArray, start: PoseSolution, branch: BranchInterval | None, resolution: float,
                anchor_step: float, progress: Callable[[int], object] | None
                ) -> tuple[list[tuple[float, PoseSolution] | None], dict[int, tuple[int, BranchEnd]]]:
        """Both sides of the start pose walked (:mod:`~kneeopt.kinematics.tracking`): for each value its
        representative on the branch and pose (or None), and the values past an end."""
        v0 = self._driver_value(start)
        p = plan(values, v0, branch)
        if progress and p.past:
            progress(len(p.past))
        sols: list[tuple[float, PoseSolution] | None] = [None] * len(values)
        past = dict(p.past)
        for d, (idx, u) in p.sides.items():
            if not idx:
                continue
            end = None if branch is None else (branch.hi if d > 0 else branch.lo)
            walk = BranchWalk(self, u, start, d, end, resolution, anchor_step)
            self._solve_anchors_and_gaps(walk, _anchors(u, anchor_step), progress)
            for k, i in enumerate(idx):
                sol = walk.sols[k]
                if sol is not None:
                    sols[i] = (float(u[k]), sol)
                elif k in walk.past and walk.end is not None:
                    past[i] = (d, walk.end)
        return sols, past

    def _path(self, values: FloatArray, start: PoseSolution, found: list[tuple[float, PoseSolution] | None],
              past: dict[int, tuple[int, BranchEnd]], branch: BranchInterval | None) -> PathResult:
        """The PathResult: poses moved to the requested values' turn, assemblies, folds and the interval."""
        idx = [i for i, f in enumerate(found) if f is not None]
        sols: list[PoseSolution | None] = [None] * len(values)
        done = self._finish([cast(tuple[float, PoseSolution], found[i])[1] for i in idx],
                            [float(values[i]) for i in idx], [cast(tuple[float, PoseSolution], found[i])[0] for i in idx],
                            start)
        for i, s in zip(idx, done):
            sols[i] = s
        result = PathResult(values, sols, start=None if not idx else done[0].method,
                            start_value=self._driver_value(start), assembly=self.assembly_of(start), branch=branch)
        if branch is not None:
            result.intervals.append(branch.bounds)
        result.folds = _folds(values, past)
        return result

    def _finish(self, sols: Sequence[PoseSolution], requested: Sequence[float], reps: Sequence[float],
                start: PoseSolution) -> list[PoseSolution]:
        """The poses as returned: each at its requested value's turn (an angle that wraps counted in
        [-pi, pi], a limited revolute joint inside its limit), with its assembly.

        Raises SolverError where a pose is on another assembly than the start pose (a jump: never
        expected of continuation, checked on every pose where the test applies).
        """
        if not sols:
            return []
        out = []
        for sol, v, u in zip(sols, requested, reps):
            q, dv = sol.q, sol.driver_value
            shift = v - u
            if shift != 0.0 and isinstance(self.driver, JointDriver):
                q = q.copy()
                q[self.driver.idx_q] += shift
            if self.circle and dv is not None:
                dv = unwrapped(dv, v)
            out.append(replace(sol, q=self.limits.normalised(q), driver_value=dv))
        start_assembly = self.assembly_of(start)
        ref = self._reference_pose()
        if self.rows != int(self.active.sum()) or ref is None or not ref[1]:
            # no sign test pose by pose: every pose is on the start pose's branch by continuation
            return [replace(s, assembly=start_assembly) for s in out]
        ref_sign = ref[1]
        signs = cast(IntArray, self._orientation_signs(np.array([s.q for s in out])))
        s0 = int(cast(IntArray, self._orientation_signs(start.q[None, :]))[0])
        for s, sign in zip(out, signs):
            if s0 and sign and sign != s0:
                name = self._drv.name
                raise SolverError(f"the pose at {name} = {self._show(self._driver_value(s))} is on another assembly "
                                  f"than the start pose (the sign of det [J; N^T] changed): a jump the continuation "
                                  f"should have refused", status="assembly jump")
        return [replace(s, assembly=int(sign * ref_sign) if sign else 0) for s, sign in zip(out, signs)]


def _folds(values: FloatArray, past: Mapping[int, tuple[int, BranchEnd]]) -> list[Fold]:
    """The folds and joint limits with requested values past them, each listing those values in the
    order asked, in the order the first of them was asked (ends of the driver's range left out)."""
    groups: dict[tuple[int, float, str | None], list[int]] = {}
    for i in sorted(past):
        direction, end = past[i]
        if end.kind in ("fold", "limit"):
            groups.setdefault((direction, end.value, end.joint), []).append(i)
    out = []
    for (direction, value, joint), idx in groups.items():
        out.append((idx[0], Fold(float(value), direction, values[idx].copy(), joint)))
    return [f for _, f in sorted(out, key=lambda m: m[0])]
