"""Interval search along a branch: arclength walks, folds, joints' limits and the circle.

A walk follows the closures' solution curve from a pose by pseudo-arclength continuation
(the curve's own length is the parameter, so that it passes a fold where the driver turns
back), or by driver steps where the closures leave more than a curve. It ends at its
target, at a fold (located where the driver's rate along the curve changes sign, by
bisection of the arclength), where a joint meets its ``<limit>`` (bisection on the
limits' margin), at the end of the driver's range, or, for a driver that wraps
(:mod:`~kneeopt.kinematics.circle`), a whole turn round. The branch's interval is the two
walks' ends from a start pose.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from ..geometry.rotations import FloatArray
from ..units import DEG, MM
from .circle import TURN
from .continuation import ContinuationSolver, History
from .newton import _check_resolution
from .results import BranchEnd, BranchInterval, Halt, PoseSolution, WalkEnd


class IntervalSolver(ContinuationSolver):
    """The solver with the search for the branch's ends (:class:`ContinuationSolver` beneath)."""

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
        """The end in ``direction`` (+1 or -1) of the branch through the solution ``q`` (driver value ``v``):
        ``q`` itself, of kind ``'rigid'``, where the closures alone leave no motion."""
        nullity = self._curve_nullity(q)
        if nullity == 0:
            return BranchEnd(float(v), "rigid")
        if nullity != 1:
            # the closures leave more (or less) than a curve: march along the driver instead
            return self._walk_steps(q, v, direction, None, resolution).branch_end()
        return self._walk_arclength(q, v, direction).branch_end()

    def _curve_nullity(self, q: FloatArray) -> int:
        """Dimension of the closures' solution set at ``q`` (1: a curve)."""
        _, J = self.evaluate(q[None, :], 0.0)
        Jc = J[0, : self.m][:, self.active]
        sv = np.linalg.svd(Jc, compute_uv=False) if Jc.size else np.zeros(0)
        return int(Jc.shape[1]) - int((sv > 1e-9 * max(sv[0] if sv.size else 0.0, 1e-300)).sum())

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
                if rate_new * rate > 0 and ds > 1e-6:
                    # the driver turned back with its rate of one sign at both ends: the step passed two folds
                    # (or more), and bisecting on the rate's sign would find neither; a shorter step holds the first
                    ds *= 0.5
                    continue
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
