"""Newton's method on the closures and the driver: the solver's equations and its one corrector.

One solver for every mechanism: Newton's method on the configuration manifold
(``pin.integrate``) for the stacked closure residuals and the driver equation,
with minimum-norm steps so that coordinates the equations do not determine stay
where they are (the side chains that close loops first). Newton runs over batches
of poses (a single pose is a batch of one), so that everything but Pinocchio's own
kinematics is vectorised. The start pose of every continuation is a configuration
assembled here at its own driver value.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Literal, TypeAlias, cast, overload

import numpy as np
import numpy.typing as npt
import pinocchio as pin

from ..errors import InfeasiblePoseError, ModelError, UnknownNameError
from ..geometry import Anatomy
from ..geometry.rotations import FloatArray
from ..model.mechanism import Mechanism
from ..units import MM, display_unit, to_display
from .circle import TURN, is_circle, unwrapped, wrap
from .closures import check_contact_sides, closure_terms
from .drivers import Driver, FlexionDriver, JointDriver, make_driver
from .limits import JointLimits
from .results import PoseSolution
from .state import BatchKinematics, Kinematics

IntArray: TypeAlias = npt.NDArray[np.int_]
BoolArray: TypeAlias = npt.NDArray[np.bool_]
#: the driver's target(s) [SI]: one for every pose, or one each
Targets: TypeAlias = float | FloatArray | None
#: Newton's result: configurations (N, nq), iterations (N,), converged (N,), residuals (N, rows)
NewtonResult: TypeAlias = tuple[FloatArray, IntArray, BoolArray, FloatArray]


class NewtonSolver:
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

    def _guess(self, q_guess: npt.ArrayLike | None) -> FloatArray:
        return self.q_reference if q_guess is None else np.asarray(q_guess, dtype=float)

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

    def _show(self, v: float) -> str:
        unit = self._drv.unit
        x = to_display(v, unit)
        return f"{0.0 if abs(x) < 5e-10 else x:.6g} {display_unit(unit)}"  # rounding off a zero shown as 0


def _check_resolution(resolution: float) -> None:
    """A ValueError unless ``resolution`` is a positive number (at zero, bisections and step halving never end)."""
    if not resolution > 0:
        raise ValueError(f"resolution must be a positive driver value [rad or m], got {resolution!r}")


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
