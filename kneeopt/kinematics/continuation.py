"""Continuation along the driver: predictor, corrector with step halving, and the branch's jump test.

A step from the last poses of a branch to a driver value is predicted by polynomial
extrapolation of up to three previous poses in the tangent space (a tangent predictor
for the first), corrected by Newton with a small allowed move, halved where Newton fails,
and refused where the corrector converged across a fold onto the curve's other sheet
(the sign of det [J; N^T] changes at a fold: :meth:`ContinuationSolver._same_side`).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import TypeAlias

import numpy as np
import pinocchio as pin

from ..errors import SolverError
from ..geometry.rotations import FloatArray
from .newton import NewtonSolver

#: the last poses of a branch, (driver value [SI], q), oldest first
History: TypeAlias = list[tuple[float, FloatArray]]

#: Newton runs one continuation step (:meth:`ContinuationSolver._advance`) may spend, its step halvings
#: included, before it gives up with a SolverError (the sweeps of the test suite need at most about 150)
MAX_STEP_TRIALS = 1000


class ContinuationSolver(NewtonSolver):
    """The solver with continuation along the driver (:class:`NewtonSolver` beneath)."""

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
