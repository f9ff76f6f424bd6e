"""The closed-loop position solver: assembly, continuation along a driver, feasible intervals.

One solver for every mechanism: Newton's method on the configuration manifold
(``pin.integrate``) for the stacked closure residuals and the driver equation,
with minimum-norm steps so that coordinates the equations do not determine stay
where they are. Newton runs over batches of poses (a single pose is a batch of
one), so that everything but Pinocchio's own kinematics is vectorised.

Continuation (:meth:`ClosedLoopSolver.track`) follows one branch: anchor poses
about ``anchor_step`` apart are solved in sequence, each predicted by polynomial
extrapolation of the previous ones in the tangent space (a tangent predictor for
the first), with step halving and a jump test that refuses a switch to another
branch; the poses between anchors are then predicted by interpolation between
the anchors and corrected together. Newton needs about one iteration a pose.
Where the branch folds and no real solution exists beyond, the end of the
feasible interval is found by bisection to a stated resolution.

Every solution reports its largest closure residual [m].
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from dataclasses import replace
from typing import Literal, TypeAlias, cast, overload

import numpy as np
import numpy.typing as npt
import pinocchio as pin

from ..errors import InfeasiblePoseError, ModelError, SolverError, UnknownNameError
from ..geometry import Anatomy
from ..geometry.rotations import FloatArray
from ..model.mechanism import Mechanism
from ..units import DEG, MM, display_unit, to_display
from .circle import TURN, is_circle, unwrapped, wrap
from .closures import check_contact_sides, closure_terms
from .drivers import Driver, FlexionDriver, JointDriver, make_driver
from .limits import JointLimits
from .results import BranchEnd, BranchInterval, Fold, Halt, PathResult, PoseSolution, WalkEnd
from .state import BatchKinematics, Kinematics
from .tracking import BranchWalk, plan

IntArray: TypeAlias = npt.NDArray[np.int_]
BoolArray: TypeAlias = npt.NDArray[np.bool_]
#: the driver's target(s) [SI]: one for every pose, or one each
Targets: TypeAlias = float | FloatArray | None
#: Newton's result: configurations (N, nq), iterations (N,), converged (N,), residuals (N, rows)
NewtonResult: TypeAlias = tuple[FloatArray, IntArray, BoolArray, FloatArray]
#: the last poses of a branch, (driver value [SI], q), oldest first
History: TypeAlias = list[tuple[float, FloatArray]]

__all__ = ["MAX_STEP_TRIALS", "BranchEnd", "BranchInterval", "ClosedLoopSolver", "Fold", "PathResult", "PoseSolution"]

#: Newton runs one continuation step (:meth:`ClosedLoopSolver._advance`) may spend, its step halvings
#: included, before it gives up with a SolverError (the sweeps of the test suite need at most about 150)
MAX_STEP_TRIALS = 1000


class ClosedLoopSolver:
    """Solve the closures of a mechanism, optionally with one driver held at a value.

    Parameters
    ----------
    mech : Mechanism
    driver : str or Driver or None
        Name accepted by :func:`~kneeopt.kinematics.drivers.make_driver`.
    hold : dict[str, float], optional
        Coordinates (SI) of 1-DoF joints held at given values and removed from the unknowns.
    tol : float
        Convergence tolerance on every closure residual [m].
    driver_tol : float
        Convergence tolerance on the driver equation [rad or m] (1e-12 rad moves a point
        40 mm away by 4e-11 mm).
    max_iterations : int
    max_jump : float
        Largest tangent-space distance a continuation step may move from its prediction
        before it counts as a jump to another branch.
    """

    def __init__(self, mech: Mechanism, driver: str | Driver | None = None, *, hold: Mapping[str, float] | None = None,
                 tol: float = 1e-13, driver_tol: float = 1e-12, max_iterations: int = 30, max_jump: float = 0.5):
        self.mech = mech
        self.terms = closure_terms(mech)
        self._contacts = any(t.checked for t in self.terms)
        self.m = sum(t.size for t in self.terms)
        self.driver: Driver | None = make_driver(mech, driver) if isinstance(driver, str) else driver
        users = list(self.terms) + ([self.driver] if self.driver is not None else [])
        frames = [f for u in users for f in u.frames]
        oriented = [f for u in users for f in u.oriented]
        self.bk = BatchKinematics(mech, frames, oriented)
        self.model = self.bk.model
        self.nq: int = self.model.nq
        self.nv: int = self.model.nv
        self.tol = tol
        self.max_iterations = max_iterations
        self.max_jump = max_jump
        self.q_reference: FloatArray = mech.pinocchio.neutral()
        self.active: BoolArray = np.ones(self.nv, dtype=bool)
        for name, value in (hold or {}).items():
            js = mech.pinocchio.joints.get(name)
            if js is None or js.nq != 1:
                valid = [n for n, s in mech.pinocchio.joints.items() if s.nq == 1]
                raise UnknownNameError("joint to hold", name, valid)
            self.q_reference[js.idx_q] = value
            self.active[js.idx_v] = False
        self.rows = self.m + (1 if self.driver is not None else 0)
        if isinstance(self.driver, FlexionDriver):
            self._check_flexion_defined(self.driver)
        #: the driver's values wrap at +-pi (:mod:`kneeopt.kinematics.circle`): counted unwrapped along a branch
        self.circle = self.driver is not None and is_circle(mech, self.driver)
        held = set(hold or {})
        #: every joint's <limit>, held whichever coordinate drives (the driver's own joint is its range)
        self.limits = JointLimits(mech, held | ({self.driver.name} if isinstance(self.driver, JointDriver) else set()))
        self._reference: tuple[PoseSolution, int, FloatArray | None] | None = None  # pose, orientation, null basis
        # Where the equations leave freedom, the side chains that close loops (ligament chains) move
        # first and the joints between the fixed and the moving link (the knee's own) only as far as
        # the equations need: coordinates nothing determines keep their values.
        self.knee_dofs: BoolArray = np.zeros(self.nv, dtype=bool)
        for jname in _path_joints(mech):
            js = mech.pinocchio.joints.get(jname)
            if js is not None:
                self.knee_dofs[js.idx_v:js.idx_v + js.nv] = True
        self._side_chains_first = True
        self._corrector_iterations = 0  # arclength corrector iterations, counted for the poses they find
        self._last_jacobians: FloatArray | None = None  # Jacobians at newton's last result
        self._side_cache: tuple[FloatArray, FloatArray] | None = None  # (q, Jacobian at q) of _same_side's last new pose
        self.driver_tol = driver_tol
        # residuals divided by their tolerances: converged when every entry is at most 1
        self._inv_tol = np.full(self.rows, 1.0 / tol)
        if self.driver is not None:
            self._inv_tol[-1] = 1.0 / driver_tol

    @property
    def _drv(self) -> Driver:
        """The driver, for what moves along it (a ValueError for a solver without one)."""
        if self.driver is None:
            raise ValueError("this solver has no driver: give one (ClosedLoopSolver(mech, driver)) to move along it")
        return self.driver

    # ------------------------------------------------------------------ equations
    def _check_flexion_defined(self, driver: FlexionDriver) -> None:
        """Refuse a flexion driver where Grood-Suntay flexion is undefined at the reference configuration.

        alpha = atan2(r21, r22) of the anatomical rotation has no value where beta = +-90 deg
        (r21 = r22 = 0, gimbal lock). A knee never adducts by 90 deg: the bones' frames are then
        not those the file declares (or, with no declaration, assumes).
        """
        mech = self.mech
        anatomy = cast(Anatomy, mech.anatomy)  # the mechanism sets its (declared or assumed) anatomy when built
        kin = Kinematics(mech).update(self.q_reference, jacobians=False)
        T = kin.relative_pose()[None]
        beta = float(anatomy.grood_suntay(T, mech.fixed_link, mech.moving_link)[0, 1])
        if np.cos(beta) < 1e-3:
            raise ModelError(
                f"driver '{driver.name}': Grood-Suntay flexion is undefined at the reference configuration, "
                f"where beta = {np.degrees(beta):.2f} deg (+-90 deg is the angle set's singularity): the bones' "
                f"frames are not ISB-like as {'declared' if anatomy.declared else 'assumed'} "
                f"({anatomy.describe()}); declare each bone's axes with <bone link='LINK' anterior='..' "
                f"proximal='..' lateral='..'/>",
                source=mech.source)

    @overload
    def evaluate(self, Q: npt.ArrayLike, targets: Targets = None,
                 jacobian: Literal[True] = True) -> tuple[FloatArray, FloatArray]: ...

    @overload
    def evaluate(self, Q: npt.ArrayLike, targets: Targets = None, *,
                 jacobian: Literal[False]) -> tuple[FloatArray, None]: ...

    def evaluate(self, Q: npt.ArrayLike, targets: Targets = None,
                 jacobian: bool = True) -> tuple[FloatArray, FloatArray | None]:
        """Residuals (N, rows) and Jacobians (N, rows, nv) at configurations ``Q`` (N, nq).

        Rows: every closure [m] in file order, then ``driver - target`` [rad or m].
        """
        bk = self.bk.update(Q, jacobians=jacobian)
        if jacobian:
            return self._residuals_and_jacobians(bk, targets)
        return self._residuals(bk, targets), None

    def _residuals(self, bk: BatchKinematics, targets: Targets) -> FloatArray:
        r = np.empty((bk.P.shape[0], self.rows))
        i = 0
        for t in self.terms:
            r[:, i:i + t.size] = t.value(bk)
            i += t.size
        if self.driver is not None:
            r[:, i] = self._driver_gap(self.driver.value(bk), targets)
        return r

    def _driver_gap(self, v: FloatArray, targets: Targets) -> FloatArray:
        """The driver's rows ``v - target`` (N,) [SI], by the shorter way round for a driver that wraps."""
        d = v - (0.0 if targets is None else targets)
        if self.circle:
            d = (d + np.pi) % TURN - np.pi
        gap: FloatArray = d
        return gap

    def _residuals_and_jacobians(self, bk: BatchKinematics, targets: Targets) -> tuple[FloatArray, FloatArray]:
        N = bk.P.shape[0]
        r = np.empty((N, self.rows))
        J = np.empty((N, self.rows, self.nv))
        i = 0
        for t in self.terms:
            r[:, i:i + t.size], J[:, i:i + t.size] = t.value_and_jacobian(bk)
            i += t.size
        if self.driver is not None:
            v, J[:, i] = self.driver.value_and_jacobian(bk)
            r[:, i] = self._driver_gap(v, targets)
        return r, J

    def closure_residual(self, Q: npt.ArrayLike) -> FloatArray:
        """Largest absolute closure residual [m] at each configuration of ``Q`` (N, nq)."""
        Q2: FloatArray = np.atleast_2d(Q)
        if not self.terms:
            return np.zeros(len(Q2))
        r, _ = self.evaluate(Q2, None if self.driver is None else np.zeros(len(Q2)), jacobian=False)
        largest: FloatArray = np.abs(r[:, : self.m]).max(axis=1)
        return largest

    def _closure_max(self, r: FloatArray) -> float:
        """Largest absolute closure residual [m] in the residual row ``r`` (rows), the driver's left out."""
        return float(np.abs(r[: self.m]).max()) if self.m else 0.0

    def driver_values(self, Q: npt.ArrayLike) -> FloatArray:
        """Driver value (N,) [SI] at each configuration."""
        driver = self._drv
        bk = self.bk.update(np.atleast_2d(Q), jacobians=False)
        return driver.value(bk)

    def _driver_near(self, q: FloatArray, near: float) -> float:
        """The driver's value [SI] at ``q``, counted unwrapped near ``near`` for a driver that wraps."""
        raw = float(self.driver_values(q[None, :])[0])
        return unwrapped(raw, near) if self.circle else raw

    def _driver_value(self, sol: PoseSolution) -> float:
        """The driver's value [SI] at a solution (computed where the solution has none)."""
        if sol.driver_value is not None:
            return float(sol.driver_value)
        return float(self.driver_values(sol.q[None, :])[0])

    def _steps(self, J: FloatArray, r: FloatArray) -> FloatArray:
        """Minimum-norm Newton steps (N, nv) for Jacobians (N, rows, nv) and residuals (N, rows)."""
        Ja = J[:, :, self.active]
        dx: npt.NDArray[np.floating] | None = None
        if Ja.shape[1] == Ja.shape[2]:
            try:
                dx = np.linalg.solve(Ja, r[:, :, None])[:, :, 0]
            except np.linalg.LinAlgError:
                dx = None
        if dx is None:  # under- or over-determined: minimum-norm least squares, side chains first
            knee = self.knee_dofs[self.active]
            if knee.all() or not knee.any() or not self._side_chains_first:
                dx = np.einsum("nij,nj->ni", np.linalg.pinv(Ja, rcond=1e-12), r)
            else:
                Js, Jk = Ja[:, :, ~knee], Ja[:, :, knee]
                Js_pinv = np.linalg.pinv(Js, rcond=1e-12)
                # the part of r the side chains cannot reach, and the knee coordinates' least move for it
                Pk = Jk - Js @ (Js_pinv @ Jk)
                rk = r - np.einsum("nij,nj->ni", Js, np.einsum("nij,nj->ni", Js_pinv, r))
                dk = np.einsum("nij,nj->ni", np.linalg.pinv(Pk, rcond=1e-12), rk)
                ds = np.einsum("nij,nj->ni", Js_pinv, r - np.einsum("nij,nj->ni", Jk, dk))
                dx = np.empty((Ja.shape[0], Ja.shape[2]))
                dx[:, knee] = dk
                dx[:, ~knee] = ds
        dq = np.zeros((J.shape[0], self.nv))
        dq[:, self.active] = dx
        return dq

    def newton(self, Q0: npt.ArrayLike, targets: npt.ArrayLike | None = None, max_jump: float = np.inf) -> NewtonResult:
        """Newton from each row of ``Q0`` (N, nq).

        Returns
        -------
        Q : (N, nq), iterations : (N,) int, converged : (N,) bool, r : (N, rows)
        """
        Q0 = np.atleast_2d(np.asarray(Q0, dtype=float))
        N = Q0.shape[0]
        T = None if targets is None else np.broadcast_to(np.asarray(targets, dtype=float), (N,)).copy()
        Q = Q0.copy()
        r, J = self.evaluate(Q, T)
        err = np.abs(r * self._inv_tol).max(axis=1) if self.rows else np.zeros(N)
        best = err.copy()
        iters = np.zeros(N, dtype=int)
        done = err <= 1.0
        failed = np.zeros(N, dtype=bool)
        grow = np.zeros(N, dtype=int)
        model = self.model
        for _ in range(self.max_iterations):
            idx = np.flatnonzero(~done & ~failed)
            if idx.size == 0:
                break
            dq = self._steps(J[idx], r[idx])
            finite = np.isfinite(dq).all(axis=1)
            failed[idx[~finite]] = True
            idx, dq = idx[finite], dq[finite]
            if idx.size == 0:
                break
            for k, i in enumerate(idx):
                Q[i] = pin.integrate(model, Q[i], -dq[k])
            iters[idx] += 1
            # Jacobians come with the kinematics at little extra cost: evaluate them now, in case
            # another iteration is needed
            ri, Ji = self.evaluate(Q[idx], None if T is None else T[idx])
            r[idx] = ri
            J[idx] = Ji
            ei = np.abs(ri * self._inv_tol).max(axis=1)
            conv = ei <= 1.0
            if np.isfinite(max_jump):
                # a jump is judged where Newton stopped: on converged poses, and every few iterations
                check = idx if (iters[idx[0]] % 4 == 0) else idx[conv]
                if check.size:
                    dif = np.array([pin.difference(model, Q0[i], Q[i]) for i in check])
                    failed[check[(dif * dif).sum(axis=1) > max_jump * max_jump]] = True
            done[idx[conv & ~failed[idx]]] = True
            worse = ei > best[idx]
            grow[idx[worse]] += 1
            failed[idx[grow[idx] >= 4]] = True
            best[idx] = np.minimum(best[idx], ei)
        self._last_jacobians = J  # at the returned Q, for a caller that needs them (no re-evaluation)
        return Q, iters, done & ~failed, r

    def _solutions(self, Q: FloatArray, iters: IntArray, r: FloatArray, idx: Sequence[int] | None = None,
                   targets: FloatArray | None = None, method: str = "newton") -> list[PoseSolution]:
        """PoseSolution objects for rows of ``Q`` (``r``: their residuals, ``targets``: driver targets)."""
        rows = list(range(len(Q)) if idx is None else idx)
        if not rows:
            return []
        dv: list[float | None]
        if self.driver is None:
            dv = [None] * len(rows)
        elif targets is not None:  # the driver row of r is value - target
            dv = [float(d) for d in np.asarray(targets, dtype=float)[rows] + r[rows, -1]]
        else:
            dv = [float(d) for d in self.driver_values(Q[rows])]
        res = np.abs(r[rows, : self.m]).max(axis=1) if self.m else np.zeros(len(rows))
        return [PoseSolution(Q[i].copy(), d, float(e), int(iters[i]), method) for i, d, e in zip(rows, dv, res)]

    # ------------------------------------------------------------------ single poses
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

    def _guess(self, q_guess: npt.ArrayLike | None) -> FloatArray:
        return self.q_reference if q_guess is None else np.asarray(q_guess, dtype=float)

    def _solve_closures(self, q0: FloatArray, target: float | None) -> PoseSolution:
        """:meth:`solve` for a solver without a driver: Newton from ``q0`` on the closures alone."""
        Q, it, ok, r = self._assemble(q0, None)
        if ok[0]:
            return self._solutions(Q, it, r)[0]
        raise InfeasiblePoseError(self._fail_message(r[0]), driver_value=target, residual=float(np.abs(r[0]).max()))

    def _start_pose(self, q_guess: npt.ArrayLike | None, where: str = "the start configuration",
                    target: float | None = None) -> PoseSolution:
        """The start pose: ``q_guess`` (default: the reference configuration) assembled by Newton at its
        own driver value (clipped to the driver's range; wrapped into [-pi, pi) for a driver that wraps).

        Raises InfeasiblePoseError where it does not assemble or lies outside a joint's limit (the
        message names ``target`` [SI], the value sought, when given).
        """
        q0 = self._guess(q_guess).copy()
        driver = self._drv
        v0 = float(self.driver_values(q0[None, :])[0])
        if self.circle:
            if isinstance(driver, JointDriver):
                q0[driver.idx_q] += wrap(v0) - v0
            v0 = wrap(v0)
        else:
            lo, hi = driver.range
            v0 = min(max(v0, lo), hi)
        Q, it, ok, r = self._assemble(q0, v0)
        name = driver.name
        lead = "" if target is None else f"no solution at {name} = {self._show(target)}: "
        if not ok[0]:
            raise InfeasiblePoseError(
                f"{lead}{where} does not assemble at its own {name} = {self._show(v0)} (largest closure residual "
                f"{self._closure_max(r[0]) / MM:.3g} mm after Newton), so there is no branch to follow",
                driver_value=v0, residual=self._closure_max(r[0]))
        joint = self.limits.outside(Q[0])
        if joint is not None:
            raise InfeasiblePoseError(f"{lead}{where}, assembled at its own {name} = {self._show(v0)}, is past the limit "
                                      f"of joint {joint}", driver_value=v0, residual=0.0)
        return self._solutions(Q, it, r)[0]

    def _reach(self, start: PoseSolution, target: float,
               resolution: float = 0.01 * DEG) -> PoseSolution | list[Halt]:
        """The pose at ``target`` [SI] on the branch of ``start``, by continuation; for a driver that wraps,
        the other way round where the branch ends first. Else the halts met (one per way tried)."""
        v0 = self._driver_value(start)
        if target == v0:
            return start
        if abs(target - v0) <= 1e3 * self.driver_tol:
            # the start's own value to rounding: Newton polishes the driver, and may not move (1e-6)
            Q, it, ok, r = self.newton(start.q[None, :], target, max_jump=1e-6)
            if ok[0]:
                return self._solutions(Q, it + start.iterations, r, [0], np.array([target]))[0]
        found = self._continue_to(start.q, v0, target, resolution)
        if isinstance(found, PoseSolution):
            return found
        halts = [found]
        if self.circle and found.kind != "stalled":
            other = target - TURN if target > v0 else target + TURN
            again = self._continue_to(start.q, v0, other, resolution)
            if isinstance(again, PoseSolution):
                return again
            halts.append(again)
        return halts

    def _assemble(self, q0: FloatArray, target: float | None, max_jump: float = np.inf) -> NewtonResult:
        """Newton from one guess; far from a solution, where the side chains alone may not get
        there, every joint is let help. ``sphere_plane`` contacts must have their sphere centres on
        the normal's positive side at the reference configuration, when that is the guess (the
        file's own pose: a centre behind its plane there means the normal points the wrong way;
        any other guess may lie off the contact and is projected onto it), and at the pose
        assembled (a ModelError otherwise)."""
        if self._contacts and np.array_equal(q0, self.q_reference):
            check_contact_sides(self.terms, self.bk.update(q0[None, :], jacobians=False),
                                "the reference configuration", self.mech.source)
        Q, it, ok, r = self.newton(q0[None, :], target, max_jump=max_jump)
        if not ok[0] and self.knee_dofs.any() and not self.knee_dofs.all():
            self._side_chains_first = False
            try:
                Q, it2, ok, r = self.newton(q0[None, :], target, max_jump=max_jump)
                it = it + it2
            finally:
                self._side_chains_first = True
        if ok[0] and self._contacts:
            check_contact_sides(self.terms, self.bk.update(Q[:1], jacobians=False),
                                "the first assembled pose", self.mech.source)
        return Q, it, ok, r

    def _show(self, v: float) -> str:
        unit = self._drv.unit
        return f"{to_display(v, unit):.6g} {display_unit(unit)}"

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

    def _continue_to(self, q: FloatArray, v: float, target: float, resolution: float = 0.01 * DEG,
                     iterations: int = 0) -> PoseSolution | Halt:
        """Follow the branch through the solution ``q`` (driver value ``v``) to ``target``.

        Returns the pose, or a :class:`Halt`: a fold (``value`` the fold's driver value), a joint's
        limit, or a stall before ``target``.
        """
        if target == v:
            Q, it, ok, r = self.newton(q[None, :], target, max_jump=1e-6)
        else:
            direction = 1.0 if target > v else -1.0
            before = self._corrector_iterations
            if self._curve_nullity(q) == 1:
                end = self._walk_arclength(q, v, direction, target)
            else:
                end = self._walk_steps(q, v, direction, target, resolution)
            iterations += self._corrector_iterations - before
            if end.kind != "target" or end.q is None:
                if end.kind == "fold":
                    return Halt("fold", end.value, v, q)
                if end.kind == "joint":
                    return Halt("limit", end.value, v, q, end.joint)
                return Halt("stalled", end.value, v, q)
            # the continuation put end.q on the closures and at the target to the bisection's precision:
            # Newton only polishes the driver equation, and must not move
            Q, it, ok, r = self.newton(end.q[None, :], target, max_jump=1e-6)
        if not ok[0]:
            return Halt("stalled", target, v, q)
        return self._solutions(Q, it + iterations, r, [0], np.array([target]), method="continuation")[0]

    # ------------------------------------------------------------------ continuation
    def tangent(self, q: FloatArray, v: float) -> FloatArray:
        """Tangent dq/dv (nv,) of the solution curve at a solution ``q`` with driver value ``v``."""
        _, J = self.evaluate(q[None, :], v)
        e = np.zeros((1, self.rows))
        e[0, -1] = 1.0  # closures stay zero, the driver moves at unit rate
        t: FloatArray = self._steps(J, e)[0]
        return t

    def tangents(self, Q: FloatArray, V: FloatArray) -> FloatArray:
        """Tangents (N, nv) of the solution curve at solutions ``Q`` (N, nq) with driver values ``V``."""
        _, J = self.evaluate(Q, V)
        e = np.zeros((len(Q), self.rows))
        e[:, -1] = 1.0
        return self._steps(J, e)

    def _extrapolate(self, history: History, target: float) -> FloatArray:
        """Predict q at ``target`` from up to three previous (value, q) of the branch."""
        v0, q0 = history[-1]
        if target == v0:
            return q0
        distinct: dict[float, FloatArray] = {}
        for v, q in history[-3:]:
            distinct[v] = q
        points = list(distinct.items())
        if len(points) == 1:
            q_pred: FloatArray = pin.integrate(self.model, q0, self.tangent(q0, v0) * (target - v0))
            return q_pred
        q_interp: FloatArray = _lagrange(self.model, points[-3:], q0, [target])[0]
        return q_interp

    def _advance(self, history: History, target: float, min_step: float) -> tuple[FloatArray, int, FloatArray] | None:
        """Continue the branch from ``history[-1]`` to ``target``, halving the step when Newton fails.

        Returns (q, iterations, r) or None when the branch cannot reach ``target`` (a step below
        ``min_step`` fails); ``history`` is updated with the poses reached. Raises SolverError,
        naming the driver value reached, when :data:`MAX_STEP_TRIALS` Newton runs have not settled it.
        """
        total = 0
        goal = target
        for _ in range(MAX_STEP_TRIALS):
            q_pred = self._extrapolate(history, goal)
            # the corrector must stay small next to the predictor's step, or it may have
            # jumped to a neighbouring branch (near a fold the branches come close)
            step_q = float(np.linalg.norm(pin.difference(self.model, history[-1][1], q_pred)))
            limit = min(self.max_jump, max(0.25 * step_q, 1e-7))
            Q, it, ok, r = self.newton(q_pred[None, :], goal, max_jump=limit)
            total += int(it[0])
            q_new = Q[0]
            J_new = None if self._last_jacobians is None else self._last_jacobians[0]
            if ok[0] and not self._same_side(history[-1][1], q_new, J_new):
                ok[0] = False  # converged across a fold, onto the curve's other sheet: not this branch
            if ok[0]:
                history.append((goal, q_new))
                del history[:-3]
                if goal == target:
                    return q_new, total, r[0]
                goal = target
                continue
            last = history[-1][0]
            if abs(goal - last) <= min_step:
                return None
            goal = last + 0.5 * (goal - last)
        name = self._drv.name
        raise SolverError(
            f"continuation along {name} could not proceed at {name} = {self._show(history[-1][0])} (towards "
            f"{self._show(target)}): {MAX_STEP_TRIALS} Newton runs with step halving neither reached the target "
            f"nor failed at the minimum step {self._show(min_step)}", status="continuation step limit")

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

    # ------------------------------------------------------------------ assembly
    def _reference_pose(self) -> tuple[PoseSolution, int, FloatArray | None] | None:
        """The reference configuration assembled at its own driver value, the sign of det [J; N^T] there
        (0 at a fold) and N, the null basis of the equations there (None where they are square);
        None where the reference does not assemble."""
        if self._reference is None:
            try:
                pose = self._start_pose(None, "the reference pose")
            except InfeasiblePoseError:
                return None
            _, J = self.evaluate(pose.q[None, :], 0.0)
            Ja = J[0][:, self.active]
            N = None
            if Ja.shape[0] < Ja.shape[1]:
                N = np.linalg.svd(Ja)[2][Ja.shape[0]:]
            self._reference = (pose, 0, N)
            signs = self._orientation_signs(pose.q[None, :])
            self._reference = (pose, 0 if signs is None else int(signs[0]), N)
        return self._reference

    def _orientation_signs(self, Q: FloatArray) -> IntArray | None:
        """The sign (N,) of det [J; N^T] at configurations ``Q`` (N, nq), J the closures' and driver's
        Jacobian (active columns) and N the null basis at the reference pose (none where the equations
        are square), normalised by its rows' norms: 0 where its size is below 1e-9 (a fold). None
        where there is no such test (no driver, more equations than unknowns)."""
        if self.driver is None:
            return None
        _, J = self.evaluate(Q, 0.0)
        Ja = J[:, :, self.active]
        rows, cols = Ja.shape[1], Ja.shape[2]
        if rows > cols:
            return None
        if rows < cols:
            ref = self._reference_pose()
            N = None if ref is None else ref[2]
            if N is None or N.shape[0] != cols - rows:
                return None
            Ja = np.concatenate([Ja, np.broadcast_to(N, (len(Q),) + N.shape)], axis=1)
        norms = np.linalg.norm(Ja, axis=2).prod(axis=1)
        d = np.linalg.det(Ja) / np.maximum(norms, 1e-300)
        signs: IntArray = np.where(np.abs(d) < 1e-9, 0, np.sign(d)).astype(int)
        return signs

    def assembly_of(self, sol: PoseSolution) -> int | None:
        """+1 where the pose ``sol`` is on the reference configuration's assembly (the sign of det [J; N^T]
        is the reference pose's), -1 on the other, 0 at a fold; None without a test (no driver, a
        reference that does not assemble, more equations than unknowns)."""
        ref = self._reference_pose()
        if ref is None or not ref[1]:
            return None
        if np.array_equal(sol.q, ref[0].q):
            return 1
        signs = self._orientation_signs(sol.q[None, :])
        return None if signs is None else int(signs[0] * ref[1])

    # ------------------------------------------------------------------ the branch's interval
    def branch_interval(self, start: PoseSolution | None = None, resolution: float = 0.01 * DEG) -> BranchInterval:
        """The driver's interval on the branch of ``start`` (default: the reference pose), found from it.

        Each end is a fold, the limit of a joint or the end of the driver's range, found to
        ``resolution``; an angle driver that wraps may go round the whole circle (both ends of kind
        ``'circle'``, the interval [-pi, pi]).
        """
        _check_resolution(resolution)
        if start is None:
            start = self._start_pose(None, "the reference pose")
        v0 = self._driver_value(start)
        hi = self.branch_end(start.q, v0, 1, resolution)
        if hi.kind == "circle":
            return BranchInterval(BranchEnd(-np.pi, "circle"), BranchEnd(np.pi, "circle"), True)
        lo = self.branch_end(start.q, v0, -1, resolution)
        if lo.kind == "circle":
            return BranchInterval(BranchEnd(-np.pi, "circle"), BranchEnd(np.pi, "circle"), True)
        return BranchInterval(lo, hi, self.circle)

    def branch_end(self, q: FloatArray, v: float, direction: int, resolution: float = 0.01 * DEG) -> BranchEnd:
        """The end in ``direction`` (+1 or -1) of the branch through the solution ``q`` (driver value ``v``)."""
        if self._curve_nullity(q) != 1:
            # the closures leave more (or less) than a curve: march along the driver instead
            return self._walk_steps(q, v, direction, None, resolution).branch_end()
        return self._walk_arclength(q, v, direction).branch_end()

    def _solve_anchors_and_gaps(self, walk: BranchWalk, anchors: list[int],
                                progress: Callable[[int], object] | None) -> None:
        """The anchors in sequence along the branch, then each gap between two solved anchors
        together (:meth:`_fill`, once the next anchor is known too); a gap where the branch ends
        (or starts) is walked value by value."""
        values, sols = walk.values, walk.sols
        pending: list[int] = []  # gaps between solved anchors, filled once the next anchor is known too
        for k, a in enumerate(anchors):
            walk.step(a)
            if k == 0:
                if progress:
                    progress(1)
                continue
            prev = anchors[k - 1]
            inner = list(range(prev + 1, a))
            if inner:
                if sols[prev] is not None and sols[a] is not None:
                    pending.append(k)
                else:
                    # the branch ends (or starts) in this gap: walk it pose by pose, then redo the anchor
                    walk.rewind(prev, a)
                    for i in inner:
                        walk.step(i)
                    walk.step(a)
            for g in [g for g in pending if g < k]:
                self._fill(values, sols, anchors, g)
                pending.remove(g)
            if progress:
                progress(a - anchors[k - 1])
        for g in pending:
            self._fill(values, sols, anchors, g)

    def _fill(self, values: FloatArray, sols: list[PoseSolution | None], anchors: list[int], k: int) -> None:
        """Solve the values between anchors ``k - 1`` and ``k`` of one branch together.

        Each is predicted by Hermite interpolation between the anchors (:meth:`_hermite_guesses`),
        then all are corrected by one batched Newton (:meth:`_correct_together`); a solution that
        moves from its prediction by more than a tenth of the anchors' distance, or breaks the
        chain into a zig-zag, counts as a branch jump and is redone by stepping along the branch
        (:meth:`_fill_by_stepping`).
        """
        a, b = anchors[k - 1], anchors[k]
        sa, sb = sols[a], sols[b]
        if sa is None or sb is None:
            return  # only a gap between two solved anchors is filled
        inner = list(range(a + 1, b))
        if values[b] == values[a]:  # one value asked again and again: the anchor's pose
            for i in inner:
                sols[i] = replace(sa, q=sa.q.copy(), iterations=0)
            return
        Q0, span = self._hermite_guesses(values, sols, anchors, k, sa.q, sb.q)
        corrected = self._correct_together(Q0, values[inner], sa.q, sb.q, 0.1 * span + 1e-12)
        for i, s in zip(inner, corrected):
            if s is not None:
                sols[i] = s
        self._fill_by_stepping(values, sols, inner, corrected, (float(values[a]), sa.q))

    def _hermite_guesses(self, values: FloatArray, sols: list[PoseSolution | None], anchors: list[int], k: int,
                         qa: FloatArray, qb: FloatArray) -> tuple[FloatArray, float]:
        """Predictions (n, nq) for the values between anchors ``k - 1`` and ``k`` (their poses ``qa`` and
        ``qb``), and the anchors' distance in the tangent space.

        The polynomial of degree up to 5 in s = (v - va) / h, in the first anchor's chart, meets the
        anchors' positions and curve tangents (Hermite conditions) and the positions of the
        neighbouring anchors of the same branch where they are solved.
        """
        a, b = anchors[k - 1], anchors[k]
        va, vb = values[a], values[b]
        Tan = self.tangents(np.array([qa, qb]), np.array([va, vb]))
        Db = pin.difference(self.model, qa, qb)
        tb = pin.dDifference(self.model, qa, qb, pin.ArgumentPosition.ARG1) @ Tan[1]
        h = vb - va
        rows = [(0.0, 0, np.zeros(self.nv)), (0.0, 1, h * Tan[0]), (1.0, 0, Db), (1.0, 1, h * tb)]
        for j in (k - 2, k + 1):
            if 0 <= j < len(anchors):
                n = anchors[j]
                sn = sols[n]
                if sn is not None:
                    rows.append(((values[n] - va) / h, 0, pin.difference(self.model, qa, sn.q)))
        deg = len(rows)
        M = np.zeros((deg, deg))
        for r_, (sv, der, _) in enumerate(rows):
            for p in range(deg):
                M[r_, p] = sv**p if der == 0 else (p * sv ** (p - 1) if p > 0 else 0.0)
        C = np.linalg.solve(M, np.array([rw[2] for rw in rows]))
        s_ = (values[a + 1:b] - va) / h
        D = np.vander(s_, deg, increasing=True) @ C
        Q0 = np.array([pin.integrate(self.model, qa, d) for d in D])
        return Q0, float(np.linalg.norm(Db))

    def _correct_together(self, Q0: FloatArray, targets: FloatArray, qa: FloatArray, qb: FloatArray,
                          max_jump: float) -> list[PoseSolution | None]:
        """One batched Newton from the predictions ``Q0`` between the anchor poses ``qa`` and ``qb``:
        a pose, or None where it did not converge within ``max_jump``, breaks the chain into a zig-zag, or lies
        past a joint's limit."""
        Q, it, ok, r = self.newton(Q0, targets, max_jump=max_jump)
        ok = ok & _smooth_chain(self.model, qa, Q, qb, ok)
        if self.limits:
            ok &= np.array([self.limits.outside(q) is None for q in Q], dtype=bool)
        good = [m for m in range(len(Q0)) if ok[m]]
        out: list[PoseSolution | None] = [None] * len(Q0)
        for m, s in zip(good, self._solutions(Q, it, r, good, targets, method="continuation")):
            out[m] = s
        return out

    def _fill_by_stepping(self, values: FloatArray, sols: list[PoseSolution | None], inner: list[int],
                          corrected: list[PoseSolution | None], start: tuple[float, FloatArray]) -> None:
        """The values of ``inner`` the batched correction left without a pose, each reached by
        stepping along the branch from the last pose before it (``start``: the first anchor's)."""
        hist: History = [start]
        for i, s in zip(inner, corrected):
            if s is not None:
                hist.append((values[i], s.q))
                del hist[:-3]
                continue
            out = self._advance(hist, values[i], 0.0025 * DEG)
            if out is not None and self.limits.outside(out[0]) is not None:
                hist.pop()  # reached, but past a joint's limit: no pose there
                out = None
            if out is not None:
                sols[i] = self._solutions(out[0][None, :], np.array([out[1]]), out[2][None, :],
                                          method="continuation")[0]
                continue
            # between two poses of the branch, the value is on it: follow the curve itself
            found = self._continue_to(hist[-1][1], hist[-1][0], values[i])
            if isinstance(found, PoseSolution):
                sols[i] = found
                hist.append((values[i], found.q))
                del hist[:-3]

    def interval_end(self, sol: PoseSolution, direction: float, resolution: float = 0.01 * DEG) -> float:
        """Driver value [SI] where the branch through ``sol`` ends in ``direction`` (+1 or -1).

        The branch is followed by pseudo-arclength continuation (the curve's own length is the
        parameter, so the path can pass a fold where the driver turns back); the end is the fold,
        the driver's extreme value along the curve, located where its rate along the curve
        changes sign, where a joint meets its limit, or the end of the driver's range (for a driver
        that wraps: a whole turn from ``sol``). ``resolution`` (positive) bounds the error of the
        value returned (the fold is usually found far more precisely). :meth:`branch_end` says
        which kind of end it is.
        """
        _check_resolution(resolution)
        return self.branch_end(sol.q, self._driver_value(sol), 1 if direction > 0 else -1, resolution).value

    def _curve_nullity(self, q: FloatArray) -> int:
        """Dimension of the closures' solution set at ``q`` (1: a curve)."""
        _, J = self.evaluate(q[None, :], 0.0)
        Jc = J[0, : self.m][:, self.active]
        sv = np.linalg.svd(Jc, compute_uv=False) if Jc.size else np.zeros(0)
        return int(Jc.shape[1]) - int((sv > 1e-9 * max(sv[0] if sv.size else 0.0, 1e-300)).sum())

    def _same_side(self, q_prev: FloatArray, q_new: FloatArray, J_new: FloatArray | None = None) -> bool:
        """False when ``q_new`` lies across a fold from the solution ``q_prev`` (on the curve's other sheet).

        The test is the sign of det [J; N^T], J the closures' and driver's Jacobian (active
        columns) and N a basis of its null space at ``q_prev`` (the directions nothing determines,
        such as a ligament chain's spin about its own axis; none for a square system): between
        two folds the sign stays the same, and a simple fold changes it. ``J_new``: the Jacobian
        at ``q_new`` if known; the one at ``q_prev`` is kept from the previous call when
        ``q_prev`` was that call's ``q_new``.
        """
        cached = self._side_cache
        J_prev = cached[1] if cached is not None and cached[0] is q_prev else None
        if J_prev is None or J_new is None:
            _, J = self.evaluate(np.array([q_prev, q_new]), 0.0)
            J_prev, J_new = (J[0] if J_prev is None else J_prev), (J[1] if J_new is None else J_new)
        self._side_cache = (q_new, J_new)
        Ja = np.array([J_prev[:, self.active], J_new[:, self.active]])
        if Ja.shape[1] != Ja.shape[2]:
            _, sv, Vt = np.linalg.svd(Ja[0])
            rank = int((sv > 1e-9 * max(sv[0] if sv.size else 0.0, 1e-300)).sum())
            if rank < Ja.shape[1]:
                return True  # redundant equations: no such test
            N = Vt[rank:]
            Ja = np.concatenate([Ja, np.broadcast_to(N, (2,) + N.shape)], axis=1)
        d = np.linalg.det(Ja)
        return bool(d[0] * d[1] > 0)

    def _walk_arclength(self, q: FloatArray, v: float, direction: float, target: float | None = None) -> WalkEnd:
        """Follow the closures' solution curve from the solution ``q`` (driver value ``v``) by
        pseudo-arclength continuation, the driver moving in ``direction`` at first, to ``target``
        (if given), a fold, a joint's limit, the end of the driver's range (a whole turn for a driver
        that wraps), or a stall (:class:`~kneeopt.kinematics.results.WalkEnd`).
        """
        lo_range, hi_range = self._drv.range
        limit = hi_range if direction > 0 else lo_range
        v_start = v
        t, rate = self._curve_tangent(q, direction)
        ds = 0.02  # [tangent norm] initial arclength step
        for _ in range(5000):
            q_new = self._arclength_step(q, t, ds)
            if q_new is None:
                ds *= 0.5
                if ds < 1e-10:
                    break
                continue
            joint = self.limits.outside(q_new)
            if joint is not None:  # the step ends where the first joint meets its limit
                ds = self._inside_within_step(q, t, ds)
                q_new = self._arclength_step(q, t, ds) if ds > 0 else q
                if q_new is None:
                    return WalkEnd("joint", float(v), joint=joint)
            v_new = self._driver_near(q_new, v)
            if target is not None and (v_new - target) * direction >= 0:
                return WalkEnd("target", float(target), self._bisect_target(q, t, 0.0, ds, target, direction))
            wrapped = self._drv.unit == "rad" and abs(v_new - v) > np.pi  # an atan2 angle that wrapped at +-pi
            if not self.circle and ((v_new - limit) * direction >= 0 or wrapped):
                return WalkEnd("range", float(limit))
            if self.circle and (v_new - v_start) * direction >= TURN:
                return WalkEnd("circle", float(v_start + direction * TURN))
            t_new, rate_new = self._curve_tangent(q_new, direction, t)
            if rate_new * rate <= 0 or (v_new - v) * direction < 0:
                return self._fold_within_step(q, t, rate, ds, (v, v_new), direction, target)
            if joint is not None:
                return WalkEnd("joint", float(v_new), joint=joint)
            q, v, t, rate = q_new, v_new, t_new, rate_new
            ds = min(ds * 1.5, 0.1)
        return WalkEnd("stalled", float(v))

    def _inside_within_step(self, q: FloatArray, t: FloatArray, ds: float) -> float:
        """The largest arclength of the step from ``q`` along ``t`` (at most ``ds``) whose end is inside
        every joint's limit, by bisection on the limits' margin (``q`` itself is inside)."""
        a, b = 0.0, ds
        while b - a > 1e-12:
            m = 0.5 * (a + b)
            qm = self._arclength_step(q, t, m)
            if qm is not None and self.limits.outside(qm) is None:
                a = m
            else:
                b = m
        return a

    def _fold_within_step(self, q: FloatArray, t: FloatArray, rate: float, ds: float, ends: tuple[float, float],
                          direction: float, target: float | None) -> WalkEnd:
        """The fold within the arclength step ``ds`` from ``q`` along ``t`` (driver rate ``rate`` at ``q``,
        driver values ``ends`` at both ends of the step): bisection of the arclength on the sign of dv/ds,
        keeping the driver's extreme met. The target instead, where that extreme reaches it."""
        v, v_new = ends
        a, b = 0.0, ds
        best = max(v, v_new) if direction > 0 else min(v, v_new)
        s_best = ds if best == v_new else 0.0
        while b - a > 1e-9:
            m = 0.5 * (a + b)
            qm = self._arclength_step(q, t, m)
            if qm is None:
                break
            vm = self._driver_near(qm, v)
            if (vm - best) * direction > 0:
                best, s_best = vm, m
            _, rm = self._curve_tangent(qm, direction, t)
            if rm * rate > 0:
                a = m
            else:
                b = m
        if target is not None and (best - target) * direction >= 0:
            return WalkEnd("target", float(target), self._bisect_target(q, t, 0.0, s_best, target, direction))
        return WalkEnd("fold", float(best))

    def _bisect_target(self, q: FloatArray, t: FloatArray, a: float, b: float, target: float,
                       direction: float) -> FloatArray | None:
        """The point of the arclength step from ``q`` along ``t`` where the driver reaches ``target``,
        the driver short of it at arclength ``a`` and not short at ``b``."""
        while b - a > 1e-13 * max(1.0, b):
            m = 0.5 * (a + b)
            qm = self._arclength_step(q, t, m)
            if qm is None:
                break
            if (self._driver_near(qm, target) - target) * direction < 0:
                a = m
            else:
                b = m
        return self._arclength_step(q, t, b)

    def _walk_steps(self, q: FloatArray, v: float, direction: float, target: float | None,
                    resolution: float) -> WalkEnd:
        """As :meth:`_walk_arclength` where the closures leave more than a curve: driver steps of
        1 deg (or 1 mm) with step halving; where they cannot go on (or a joint leaves its limit),
        the end is found by bisection of the driver to ``resolution``."""
        driver = self._drv
        step = 1.0 * DEG if driver.unit == "rad" else 1.0 * MM
        lo_range, hi_range = driver.range
        limit = hi_range if direction > 0 else lo_range
        v_start = v
        history: History = [(v, q)]
        while True:
            nxt = v + direction * step
            if target is not None and (nxt - target) * direction > 0:
                nxt = target
            if not self.circle and (nxt - limit) * direction >= 0:
                nxt = limit
            if self.circle and (nxt - v_start) * direction >= TURN:
                return WalkEnd("circle", float(v_start + direction * TURN))
            out = self._advance(history, nxt, resolution / 4)
            joint = None if out is None else self.limits.outside(out[0])
            if out is None or joint is not None:
                if history[-1][0] == nxt:
                    history.pop()  # reached, but past a joint's limit
                good_v, good_q = history[-1]
                end = self._bisect_end(good_q, good_v, nxt, resolution)
                return WalkEnd("fold" if joint is None else "joint", float(end), joint=joint)
            v = nxt
            if target is not None and v == target:
                return WalkEnd("target", float(target), out[0])
            if not self.circle and v == limit:
                return WalkEnd("range", float(limit))

    def _bisect_end(self, good_q: FloatArray, good_v: float, bad_v: float, resolution: float) -> float:
        """The last driver value between ``good_v`` (its pose ``good_q``) and ``bad_v`` with a pose inside
        every joint's limit, by bisection to ``resolution``."""
        while abs(bad_v - good_v) > resolution:
            mid = 0.5 * (good_v + bad_v)
            Q, _, ok, _ = self.newton(good_q[None, :], mid, max_jump=self.max_jump)
            if ok[0] and self.limits.outside(Q[0]) is None:
                good_v, good_q = mid, Q[0]
            else:
                bad_v = mid
        return float(good_v)

    def _curve_tangent(self, q: FloatArray, direction: float,
                       previous: FloatArray | None = None) -> tuple[FloatArray, float]:
        """Unit tangent (nv,) of the closures' solution curve at ``q`` and the driver's rate along it.

        Oriented along ``previous`` when given, else so that the driver moves in ``direction``.
        """
        r, J = self.evaluate(q[None, :], 0.0)
        Jc = J[0, : self.m][:, self.active]
        _, _, Vt = np.linalg.svd(Jc)
        t = np.zeros(self.nv)
        t[self.active] = Vt[-1]
        if previous is not None:
            if t @ previous < 0:
                t = -t
        elif J[0, -1] @ t * direction < 0:
            t = -t
        return t, float(J[0, -1] @ t)

    def _arclength_step(self, q: FloatArray, t: FloatArray, ds: float) -> FloatArray | None:
        """Corrected point at arclength ``ds`` along tangent ``t`` from ``q``, or None."""
        model = self.model
        x: FloatArray = pin.integrate(model, q, t * ds)
        for _ in range(self.max_iterations):
            self._corrector_iterations += 1
            r, J = self.evaluate(x[None, :], 0.0)
            d = pin.difference(model, q, x)
            F = np.concatenate([r[0, : self.m], [t @ d - ds]])
            if np.abs(F).max() <= self.tol:
                return x
            A = np.vstack([J[0, : self.m], t[None, :]])
            A[:, ~self.active] = 0.0
            try:
                dx = np.linalg.lstsq(A, F, rcond=None)[0]
            except np.linalg.LinAlgError:
                return None
            x = pin.integrate(model, x, -dx)
            if np.linalg.norm(pin.difference(model, q, x)) > 4 * ds + 1e-9:
                return None
        return None


def _check_resolution(resolution: float) -> None:
    """A ValueError unless ``resolution`` is a positive number (at zero, bisections and step halving never end)."""
    if not resolution > 0:
        raise ValueError(f"resolution must be a positive driver value [rad or m], got {resolution!r}")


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


def _anchors(values: FloatArray, anchor_step: float) -> list[int]:
    """Indices of the anchors: the first value, the last, and every value at least ``anchor_step``
    from the previous anchor."""
    anchors = [0]
    n = len(values)
    for i in range(1, n):
        if abs(values[i] - values[anchors[-1]]) >= anchor_step or i == n - 1:
            anchors.append(i)
    return anchors


def _path_joints(mech: Mechanism) -> set[str]:
    """Joints on the tree path between the fixed and the moving link."""
    parent = {j.child: j for j in mech.joints}

    def up(link: str) -> list[str]:
        out = []
        while link in parent:
            out.append(parent[link].name)
            link = parent[link].parent
        return out

    a, b = up(mech.fixed_link), up(mech.moving_link)
    return set(a) ^ set(b)


def _lagrange(model: pin.Model, history: Sequence[tuple[float, FloatArray]], q_base: FloatArray,
              targets: Sequence[float] | FloatArray) -> FloatArray:
    """Lagrange inter/extrapolation of configurations ``history`` [(v, q)] at ``targets``, in q_base's chart."""
    vs = np.array([h[0] for h in history])
    ds = np.array([pin.difference(model, q_base, h[1]) for h in history])
    t = np.asarray(targets, dtype=float)
    W = np.ones((len(t), len(vs)))
    for k in range(len(vs)):
        for j in range(len(vs)):
            if j != k:
                W[:, k] *= (t - vs[j]) / (vs[k] - vs[j])
    D = W @ ds
    return np.array([pin.integrate(model, q_base, d) for d in D])


def _smooth_chain(model: pin.Model, qa: FloatArray, Q: FloatArray, qb: FloatArray, ok: BoolArray) -> BoolArray:
    """False for solutions that break the chain qa, Q..., qb into a zig-zag (a branch switch)."""
    chain = [qa] + [Q[i] for i in range(len(Q)) if ok[i]] + [qb]
    idx = [i for i in range(len(Q)) if ok[i]]
    if len(chain) < 4:
        return np.ones(len(Q), dtype=bool)
    D = np.array([pin.difference(model, chain[k], chain[k + 1]) for k in range(len(chain) - 1)])
    d = np.sqrt((D * D).sum(axis=1))
    med = float(np.median(d))
    bad = d > 3.0 * med + 1e-12
    good = np.ones(len(Q), dtype=bool)
    for k in np.flatnonzero(bad):  # step k joins chain[k] and chain[k + 1]
        for c in (k, k + 1):
            if 1 <= c <= len(idx):
                good[idx[c - 1]] = False
    return good
