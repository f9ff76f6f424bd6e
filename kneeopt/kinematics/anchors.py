"""Anchors and the poses between them: a path's values solved along the branch, the gaps in batches.

Anchor poses about ``anchor_step`` apart are solved in sequence by continuation
(:class:`~kneeopt.kinematics.tracking.BranchWalk`); the poses between two solved anchors are
predicted by Hermite interpolation (the anchors' positions and curve tangents, and their
neighbours') and corrected together by one batched Newton; a correction that moves too far
or breaks the chain into a zig-zag counts as a jump and is redone by stepping.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import replace

import numpy as np
import pinocchio as pin

from ..geometry.rotations import FloatArray
from ..units import DEG
from .assembly import AssemblySolver
from .continuation import History
from .newton import BoolArray
from .results import PoseSolution
from .tracking import BranchWalk


class AnchorSolver(AssemblySolver):
    """The solver that solves a path's values by anchors and batched gaps (:class:`AssemblySolver` beneath)."""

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


def _anchors(values: FloatArray, anchor_step: float) -> list[int]:
    """Indices of the anchors: the first value, the last, and every value at least ``anchor_step``
    from the previous anchor."""
    anchors = [0]
    n = len(values)
    for i in range(1, n):
        if abs(values[i] - values[anchors[-1]]) >= anchor_step or i == n - 1:
            anchors.append(i)
    return anchors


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
