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

from dataclasses import dataclass, field

import numpy as np
import pinocchio as pin

from ..errors import InfeasiblePoseError, UnknownNameError
from ..model.mechanism import Mechanism
from ..units import DEG, MM, display_unit, to_display
from .closures import closure_terms
from .drivers import Driver, make_driver
from .state import BatchKinematics


@dataclass(frozen=True)
class PoseSolution:
    """One assembled configuration.

    Attributes
    ----------
    q : (nq,) array
    driver_value : float or None
        SI value of the driver at ``q``.
    residual : float
        Largest absolute closure residual [m].
    iterations : int
        Newton iterations spent on this pose.
    """

    q: np.ndarray
    driver_value: float | None
    residual: float
    iterations: int


@dataclass
class PathResult:
    """Solutions along a list of driver values.

    ``solutions[i]`` is None where ``values[i]`` has no real solution on the tracked branch.
    ``intervals`` lists the feasible intervals [lo, hi] (SI) of the driver that hold the solved
    values, each end found to ``resolution`` unless it is the end of the driver's range.
    """

    values: np.ndarray
    solutions: list
    intervals: list = field(default_factory=list)

    @property
    def feasible(self) -> np.ndarray:
        return np.array([s is not None for s in self.solutions], dtype=bool)

    @property
    def iterations(self) -> int:
        return sum(s.iterations for s in self.solutions if s is not None)

    @property
    def max_residual(self) -> float:
        r = [s.residual for s in self.solutions if s is not None]
        return max(r) if r else float("nan")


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

    def __init__(self, mech: Mechanism, driver=None, *, hold: dict | None = None, tol: float = 1e-13,
                 driver_tol: float = 1e-12, max_iterations: int = 30, max_jump: float = 0.5):
        self.mech = mech
        self.terms = closure_terms(mech)
        self.m = sum(t.size for t in self.terms)
        self.driver: Driver | None = make_driver(mech, driver) if isinstance(driver, str) else driver
        users = list(self.terms) + ([self.driver] if self.driver is not None else [])
        frames = [f for u in users for f in u.frames]
        oriented = [f for u in users for f in u.oriented]
        self.bk = BatchKinematics(mech, frames, oriented)
        self.model = self.bk.model
        self.nq, self.nv = self.model.nq, self.model.nv
        self.tol = tol
        self.max_iterations = max_iterations
        self.max_jump = max_jump
        self.q_reference = mech.pinocchio.neutral()
        self.active = np.ones(self.nv, dtype=bool)
        for name, value in (hold or {}).items():
            js = mech.pinocchio.joints.get(name)
            if js is None or js.nq != 1:
                valid = [n for n, s in mech.pinocchio.joints.items() if s.nq == 1]
                raise UnknownNameError("joint to hold", name, valid)
            self.q_reference[js.idx_q] = value
            self.active[js.idx_v] = False
        self.rows = self.m + (1 if self.driver is not None else 0)
        # Where the equations leave freedom, the side chains that close loops (ligament chains) move
        # first and the joints between the fixed and the moving link (the knee's own) only as far as
        # the equations need: coordinates nothing determines keep their values.
        self.knee_dofs = np.zeros(self.nv, dtype=bool)
        for jname in _path_joints(mech):
            js = mech.pinocchio.joints.get(jname)
            if js is not None:
                self.knee_dofs[js.idx_v:js.idx_v + js.nv] = True
        self._side_chains_first = True
        self.driver_tol = driver_tol
        # residuals divided by their tolerances: converged when every entry is at most 1
        self._inv_tol = np.full(self.rows, 1.0 / tol)
        if self.driver is not None:
            self._inv_tol[-1] = 1.0 / driver_tol

    # ------------------------------------------------------------------ equations
    def evaluate(self, Q: np.ndarray, targets=None, jacobian: bool = True):
        """Residuals (N, rows) and Jacobians (N, rows, nv) at configurations ``Q`` (N, nq).

        Rows: every closure [m] in file order, then ``driver - target`` [rad or m].
        """
        bk = self.bk.update(Q, jacobians=jacobian)
        N = bk.Q.shape[0]
        r = np.empty((N, self.rows))
        J = np.empty((N, self.rows, self.nv)) if jacobian else None
        i = 0
        for t in self.terms:
            if jacobian:
                r[:, i:i + t.size], J[:, i:i + t.size] = t.value_and_jacobian(bk)
            else:
                r[:, i:i + t.size] = t.value(bk)
            i += t.size
        if self.driver is not None:
            if jacobian:
                v, J[:, i] = self.driver.value_and_jacobian(bk)
            else:
                v = self.driver.value(bk)
            r[:, i] = v - (0.0 if targets is None else targets)
        return r, J

    def closure_residual(self, Q: np.ndarray) -> np.ndarray:
        """Largest absolute closure residual [m] at each configuration of ``Q`` (N, nq)."""
        Q = np.atleast_2d(Q)
        if not self.terms:
            return np.zeros(len(Q))
        r, _ = self.evaluate(Q, None if self.driver is None else np.zeros(len(Q)), jacobian=False)
        return np.abs(r[:, : self.m]).max(axis=1)

    def driver_values(self, Q: np.ndarray) -> np.ndarray:
        """Driver value (N,) [SI] at each configuration."""
        bk = self.bk.update(np.atleast_2d(Q), jacobians=False)
        return self.driver.value(bk)

    def _steps(self, J, r):
        """Minimum-norm Newton steps (N, nv) for Jacobians (N, rows, nv) and residuals (N, rows)."""
        Ja = J[:, :, self.active]
        dx = None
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

    def newton(self, Q0: np.ndarray, targets=None, max_jump: float = np.inf):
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
        return Q, iters, done & ~failed, r

    def _solutions(self, Q, iters, r, idx=None, targets=None):
        """PoseSolution objects for rows of ``Q`` (``r``: their residuals, ``targets``: driver targets)."""
        idx = range(len(Q)) if idx is None else idx
        idx = list(idx)
        if not idx:
            return []
        if self.driver is None:
            dv = [None] * len(idx)
        elif targets is not None:  # the driver row of r is value - target
            dv = np.asarray(targets, dtype=float)[idx] + r[idx, -1]
        else:
            dv = self.driver_values(Q[idx])
        res = np.abs(r[idx, : self.m]).max(axis=1) if self.m else np.zeros(len(idx))
        return [PoseSolution(Q[i].copy(), None if d is None else float(d), float(e), int(iters[i]))
                for i, d, e in zip(idx, dv, res)]

    # ------------------------------------------------------------------ single poses
    def solve(self, target: float | None = None, q_guess: np.ndarray | None = None) -> PoseSolution:
        """Assemble the mechanism at driver value ``target`` [SI] from ``q_guess`` (default: reference).

        Raises
        ------
        DriverRangeError
            ``target`` outside the driver's range.
        InfeasiblePoseError
            Newton did not converge: no real solution near the guess.
        """
        if self.driver is not None:
            if target is None:
                raise ValueError("this solver has a driver: give a target value")
            self.driver.check(target)
        q0 = self.q_reference if q_guess is None else np.asarray(q_guess, dtype=float)
        Q, it, ok, r = self._assemble(q0, None if self.driver is None else target)
        if not ok[0]:
            raise InfeasiblePoseError(self._fail_message(target, r[0]), driver_value=target,
                                      residual=float(np.abs(r[0]).max()))
        return self._solutions(Q, it, r)[0]

    def _assemble(self, q0: np.ndarray, target, max_jump: float = np.inf):
        """Newton from one guess; far from a solution, where the side chains alone may not get
        there, every joint is let help."""
        Q, it, ok, r = self.newton(q0[None, :], target, max_jump=max_jump)
        if not ok[0] and self.knee_dofs.any() and not self.knee_dofs.all():
            self._side_chains_first = False
            try:
                Q, it2, ok, r = self.newton(q0[None, :], target, max_jump=max_jump)
                it = it + it2
            finally:
                self._side_chains_first = True
        return Q, it, ok, r

    def _fail_message(self, target, r):
        msg = "no real solution of the closures"
        if self.driver is not None and target is not None:
            msg += f" at {self.driver.name} = {to_display(target, self.driver.unit):.6g} {display_unit(self.driver.unit)}"
        return msg + f" (largest residual {np.abs(r).max() / MM:.3g} mm after Newton)"

    # ------------------------------------------------------------------ continuation
    def tangent(self, q: np.ndarray, v: float) -> np.ndarray:
        """Tangent dq/dv (nv,) of the solution curve at a solution ``q`` with driver value ``v``."""
        _, J = self.evaluate(q[None, :], v)
        e = np.zeros((1, self.rows))
        e[0, -1] = 1.0  # closures stay zero, the driver moves at unit rate
        return self._steps(J, e)[0]

    def tangents(self, Q: np.ndarray, V: np.ndarray) -> np.ndarray:
        """Tangents (N, nv) of the solution curve at solutions ``Q`` (N, nq) with driver values ``V``."""
        _, J = self.evaluate(Q, V)
        e = np.zeros((len(Q), self.rows))
        e[:, -1] = 1.0
        return self._steps(J, e)

    def _extrapolate(self, history, target):
        """Predict q at ``target`` from up to three previous (value, q) of the branch."""
        v0, q0 = history[-1]
        if target == v0:
            return q0
        distinct = {}
        for v, q in history[-3:]:
            distinct[v] = q
        history = list(distinct.items())
        if len(history) == 1:
            return pin.integrate(self.model, q0, self.tangent(q0, v0) * (target - v0))
        return _lagrange(self.model, history[-3:], q0, [target])[0]

    def _advance(self, history, target, min_step):
        """Continue the branch from ``history[-1]`` to ``target``, halving the step when Newton fails.

        Returns (q, iterations, r) or None when the branch cannot reach ``target``; ``history``
        is updated with the poses reached.
        """
        total = 0
        goal = target
        while True:
            q_pred = self._extrapolate(history, goal)
            # the corrector must stay small next to the predictor's step, or it may have
            # jumped to a neighbouring branch (near a fold the branches come close)
            step_q = float(np.linalg.norm(pin.difference(self.model, history[-1][1], q_pred)))
            limit = min(self.max_jump, max(0.25 * step_q, 1e-7))
            Q, it, ok, r = self.newton(q_pred[None, :], goal, max_jump=limit)
            total += int(it[0])
            if ok[0]:
                history.append((goal, Q[0]))
                del history[:-3]
                if goal == target:
                    return Q[0], total, r[0]
                goal = target
                continue
            last = history[-1][0]
            if abs(goal - last) <= min_step:
                return None
            goal = last + 0.5 * (goal - last)

    def track(self, values, q_start: np.ndarray | None = None, *, find_intervals: bool = True,
              resolution: float = 0.01 * DEG, anchor_step: float | None = None, progress=None) -> PathResult:
        """Solve along driver ``values`` (SI, in the order given) on one branch.

        The first feasible value is assembled from ``q_start`` (default: the reference
        configuration); later values continue the branch. Values with no real solution on
        the branch get ``None``. With ``find_intervals``, the feasible interval(s) of the
        driver around the solved values are located to ``resolution`` (default 0.01 deg).
        ``progress``, if given, is called with the number of values done.
        """
        if self.driver is None:
            raise ValueError("tracking needs a driver")
        values = np.asarray(values, dtype=float).reshape(-1)
        for v in values:
            self.driver.check(v)
        n = len(values)
        if anchor_step is None:
            anchor_step = 3.0 * DEG if self.driver.unit == "rad" else 3.0 * MM
        min_step = resolution / 4
        # anchors: the first, the last, and every value at least anchor_step from the previous anchor
        anchors = [0]
        for i in range(1, n):
            if abs(values[i] - values[anchors[-1]]) >= anchor_step or i == n - 1:
                anchors.append(i)
        sols: list = [None] * n
        seg = np.full(n, -1)
        state = {"history": [], "segment": -1}
        guess = self.q_reference.copy() if q_start is None else np.asarray(q_start, dtype=float)

        def sequential(i):
            v = values[i]
            out = self._advance(state["history"], v, min_step) if state["history"] else None
            if out is None:
                # start (or restart) a branch: assemble from the last solution or from the guess
                q0 = state["history"][-1][1] if state["history"] else guess
                Q, it, ok, r = self._assemble(q0, v)
                if not ok[0]:
                    return
                state["history"] = [(v, Q[0])]
                state["segment"] += 1
                out = (Q[0], int(it[0]), r[0])
            q, it, r = out
            sols[i] = self._solutions(q[None, :], np.array([it]), r[None, :])[0]
            seg[i] = state["segment"]

        pending = []  # gaps between solved anchors, filled once the next anchor is known too
        for k, a in enumerate(anchors):
            sequential(a)
            if k == 0:
                if progress:
                    progress(1)
                continue
            prev = anchors[k - 1]
            inner = list(range(prev + 1, a))
            if inner:
                if sols[prev] is not None and sols[a] is not None and seg[prev] == seg[a]:
                    pending.append(k)
                else:
                    # the branch ends (or starts) in this gap: walk it pose by pose, then redo the anchor
                    if sols[prev] is not None:
                        state["history"] = [(values[prev], sols[prev].q)]
                        state["segment"] = seg[prev]
                    for i in inner:
                        sequential(i)
                    sols[a] = None
                    seg[a] = -1
                    sequential(a)
            for g in [g for g in pending if g < k]:
                self._fill(values, sols, seg, anchors, g, list(range(anchors[g - 1] + 1, anchors[g])))
                pending.remove(g)
            if progress:
                progress(a - anchors[k - 1])
        for g in pending:
            self._fill(values, sols, seg, anchors, g, list(range(anchors[g - 1] + 1, anchors[g])))
        result = PathResult(values, sols)
        if find_intervals:
            for s in sorted(set(seg[seg >= 0])):
                idx = np.flatnonzero(seg == s)
                lo_i = idx[np.argmin(values[idx])]
                hi_i = idx[np.argmax(values[idx])]
                lo = self.interval_end(sols[lo_i], -1.0, resolution)
                hi = self.interval_end(sols[hi_i], +1.0, resolution)
                if not any(abs(lo - a) <= resolution and abs(hi - b) <= resolution for a, b in result.intervals):
                    result.intervals.append([lo, hi])
            result.intervals.sort()
        return result

    def _fill(self, values, sols, seg, anchors, k, inner):
        """Solve the values between two anchors of one branch together.

        Each is predicted by Hermite interpolation between the anchors (their positions and
        curve tangents, and the neighbouring anchors' positions, in the chart of the first
        anchor: a polynomial of degree up to 5 in the driver), then all are
        corrected by one batched Newton; a solution that moves from its prediction by
        more than half the anchors' distance counts as a branch jump and is redone by
        stepping along the branch.
        """
        a, b = anchors[k - 1], anchors[k]
        qa, qb = sols[a].q, sols[b].q
        va, vb = values[a], values[b]
        Tan = self.tangents(np.array([qa, qb]), np.array([va, vb]))
        Db = pin.difference(self.model, qa, qb)
        tb = pin.dDifference(self.model, qa, qb, pin.ArgumentPosition.ARG1) @ Tan[1]
        h = vb - va
        # Hermite conditions at both anchors, plus the neighbouring anchors of the same branch
        # where they exist: a polynomial of degree up to 5 in s = (v - va) / h, in qa's chart
        rows = [(0.0, 0, np.zeros(self.nv)), (0.0, 1, h * Tan[0]), (1.0, 0, Db), (1.0, 1, h * tb)]
        for j in (k - 2, k + 1):
            if 0 <= j < len(anchors):
                n = anchors[j]
                if sols[n] is not None and seg[n] == seg[a]:
                    rows.append(((values[n] - va) / h, 0, pin.difference(self.model, qa, sols[n].q)))
        deg = len(rows)
        M = np.zeros((deg, deg))
        for r_, (sv, der, _) in enumerate(rows):
            for p in range(deg):
                M[r_, p] = sv**p if der == 0 else (p * sv ** (p - 1) if p > 0 else 0.0)
        C = np.linalg.solve(M, np.array([rw[2] for rw in rows]))
        s_ = (values[inner] - va) / h
        D = np.vander(s_, deg, increasing=True) @ C
        Q0 = np.array([pin.integrate(self.model, qa, d) for d in D])
        tight = 0.1 * float(np.linalg.norm(Db)) + 1e-12
        Q, it, ok, r = self.newton(Q0, values[inner], max_jump=tight)
        ok = ok & _smooth_chain(self.model, qa, Q, qb, ok)
        good = [m for m in range(len(inner)) if ok[m]]
        for m, s in zip(good, self._solutions(Q, it, r, good, values[inner])):
            sols[inner[m]] = s
            seg[inner[m]] = seg[a]
        hist = [(values[a], sols[a].q)]
        for m, i in enumerate(inner):
            if not ok[m]:  # fall back to stepping along the branch from the last solved pose
                out = self._advance(hist, values[i], 0.0025 * DEG)
                if out is None:
                    continue
                sols[i] = self._solutions(out[0][None, :], np.array([out[1]]), out[2][None, :])[0]
                seg[i] = seg[a]
            else:
                hist.append((values[i], sols[i].q))
                del hist[:-3]

    def interval_end(self, sol: PoseSolution, direction: float, resolution: float = 0.01 * DEG) -> float:
        """Driver value [SI] where the branch through ``sol`` ends in ``direction`` (+1 or -1).

        The branch is followed by pseudo-arclength continuation (the curve's own length is the
        parameter, so the path can pass a fold where the driver turns back); the end is the fold,
        the driver's extreme value along the curve, located where its rate along the curve
        changes sign, or the end of the driver's range. ``resolution`` bounds the error of
        the value returned (the fold is usually found far more precisely).
        """
        lo_range, hi_range = self.driver.range
        limit = hi_range if direction > 0 else lo_range
        q, v = sol.q, float(sol.driver_value)
        _, J = self.evaluate(q[None, :], 0.0)
        Jc = J[0, : self.m][:, self.active]
        sv = np.linalg.svd(Jc, compute_uv=False) if Jc.size else np.zeros(0)
        nullity = Jc.shape[1] - int((sv > 1e-9 * max(sv[0] if sv.size else 0.0, 1e-300)).sum())
        if nullity != 1:
            # the closures leave more (or less) than a curve: march along the driver instead
            return self._interval_end_by_steps(sol, direction, limit, resolution)
        t, rate = self._curve_tangent(q, direction)
        ds = 0.02  # [tangent norm] initial arclength step
        for _ in range(2000):
            q_new = self._arclength_step(q, t, ds)
            if q_new is None:
                ds *= 0.5
                if ds < 1e-10:
                    break
                continue
            v_new = float(self.driver_values(q_new[None, :])[0])
            if (v_new - limit) * direction >= 0:
                return float(limit)
            t_new, rate_new = self._curve_tangent(q_new, direction, t)
            if rate_new * rate <= 0 or (v_new - v) * direction < 0:
                # the fold lies within this step: bisect the arclength on the sign of dv/ds
                a, b = 0.0, ds
                best = max(v, v_new) if direction > 0 else min(v, v_new)
                while b - a > 1e-9:
                    m = 0.5 * (a + b)
                    qm = self._arclength_step(q, t, m)
                    if qm is None:
                        break
                    vm = float(self.driver_values(qm[None, :])[0])
                    best = max(best, vm) if direction > 0 else min(best, vm)
                    _, rm = self._curve_tangent(qm, direction, t)
                    if rm * rate > 0:
                        a = m
                    else:
                        b = m
                return float(best)
            q, v, t, rate = q_new, v_new, t_new, rate_new
            ds = min(ds * 1.5, 0.1)
        return float(v)

    def _interval_end_by_steps(self, sol, direction, limit, resolution):
        """End of the driver's feasible interval by continuation in driver steps and bisection."""
        step = 1.0 * DEG if self.driver.unit == "rad" else 1.0 * MM
        good_v, good_q = float(sol.driver_value), sol.q
        history = [(good_v, good_q)]
        while True:
            v = good_v + direction * step
            if (v - limit) * direction >= 0:
                v = limit
            out = self._advance(history, v, resolution / 4)
            if out is None:
                bad_v = v
                good_v, good_q = history[-1]
                break
            good_v, good_q = v, out[0]
            if v == limit:
                return float(limit)
        while abs(bad_v - good_v) > resolution:
            mid = 0.5 * (good_v + bad_v)
            Q, _, ok, _ = self.newton(good_q[None, :], mid, max_jump=self.max_jump)
            if ok[0]:
                good_v, good_q = mid, Q[0]
            else:
                bad_v = mid
        return float(good_v)

    def _curve_tangent(self, q, direction, previous=None):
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

    def _arclength_step(self, q, t, ds):
        """Corrected point at arclength ``ds`` along tangent ``t`` from ``q``, or None."""
        model = self.model
        x = pin.integrate(model, q, t * ds)
        for _ in range(self.max_iterations):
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


def _path_joints(mech: Mechanism) -> set[str]:
    """Joints on the tree path between the fixed and the moving link."""
    parent = {j.child: j for j in mech.joints}

    def up(link):
        out = []
        while link in parent:
            out.append(parent[link].name)
            link = parent[link].parent
        return out

    a, b = up(mech.fixed_link), up(mech.moving_link)
    return set(a) ^ set(b)


def _lagrange(model, history, q_base, targets):
    """Lagrange inter/extrapolation of configurations ``history`` [(v, q)] at ``targets``, in q_base's chart."""
    vs = np.array([h[0] for h in history])
    ds = np.array([pin.difference(model, q_base, h[1]) for h in history])
    targets = np.asarray(targets, dtype=float)
    W = np.ones((len(targets), len(vs)))
    for k in range(len(vs)):
        for j in range(len(vs)):
            if j != k:
                W[:, k] *= (targets - vs[j]) / (vs[k] - vs[j])
    D = W @ ds
    return np.array([pin.integrate(model, q_base, d) for d in D])


def _smooth_chain(model, qa, Q, qb, ok):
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
