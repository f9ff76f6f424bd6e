"""Continuation over requested driver values: which values lie on the branch, and the walk that solves them.

:func:`plan` puts every requested value on one of the two sides of the start pose (above its
driver value, ascending, or below it, descending), at its representative on the branch's
interval for an angle driver that wraps, or marks it past an end of that interval.
:class:`BranchWalk` then solves one side value by value from the start pose: each value is
reached by continuation from the previous one (an arclength walk for the first, when it is
far from the start), and a value beyond an end of the branch (a fold, or a joint's limit) gets
no pose. The order of the values asked changes neither which values have a pose nor the poses.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np

from ..geometry.rotations import FloatArray
from .results import BranchEnd, BranchInterval, PoseSolution

if TYPE_CHECKING:
    from .solver import ClosedLoopSolver

#: the last poses of a branch, (driver value [SI], q), oldest first
History = list[tuple[float, FloatArray]]


@dataclass
class Plan:
    """The requested values put on the branch: ``sides[d]`` = (indices into the requested values,
    their representatives [SI] in the walk's order) for d = +1 (ascending from the start's driver
    value) and -1 (descending); ``past``: index -> the end of the branch the value lies beyond."""

    sides: dict[int, tuple[list[int], FloatArray]]
    past: dict[int, tuple[int, BranchEnd]] = field(default_factory=dict)


def plan(values: FloatArray, v0: float, branch: BranchInterval | None) -> Plan:
    """The plan for ``values`` [SI] from a start pose at driver value ``v0``, on ``branch`` when known."""
    past: dict[int, tuple[int, BranchEnd]] = {}
    reps: list[tuple[int, float]] = []
    for i, v in enumerate(values):
        u = float(v) if branch is None else branch.representative(float(v))
        if u is None and branch is not None:
            past[i] = (1, branch.hi) if v >= v0 else (-1, branch.lo)
            continue
        reps.append((i, float(v) if u is None else u))
    up = sorted([r for r in reps if r[1] >= v0], key=lambda r: r[1])
    down = sorted([r for r in reps if r[1] < v0], key=lambda r: -r[1])
    sides = {d: ([i for i, _ in side], np.array([u for _, u in side], dtype=float)) for d, side in ((1, up), (-1, down))}
    return Plan(sides, past)


class BranchWalk:
    """One side of a start pose, solved value by value along the branch.

    Holds the poses solved so far (``sols``), the last few for prediction (``history``), and the
    branch's end in the walk's direction once known (``end``). A value beyond the end is past it:
    it gets no pose, and nothing is sought on another branch.

    Parameters
    ----------
    solver : ClosedLoopSolver
    values : (k,) array
        Driver values [SI] in the walk's order (monotone in ``direction``).
    start : PoseSolution
        The start pose (assembled at its own driver value).
    direction : {+1, -1}
    end : BranchEnd or None
        The branch's end in ``direction`` if known.
    resolution : float
        To which the branch's end is found [SI].
    far : float
        A first value farther than this from the start [SI] is reached by an arclength walk.
    """

    def __init__(self, solver: ClosedLoopSolver, values: FloatArray, start: PoseSolution, direction: int,
                 end: BranchEnd | None, resolution: float, far: float):
        self.solver = solver
        self.values = values
        self.start = start
        self.direction = direction
        self.end = end
        self.resolution = resolution
        self.min_step = resolution / 4
        self.far = far
        self.sols: list[PoseSolution | None] = [None] * len(values)
        self.history: History = [(float(start.driver_value or 0.0), start.q)]
        self.past: set[int] = set()

    def _beyond(self, v: float) -> bool:
        return self.end is not None and (v - self.end.value) * self.direction > 1e-12

    def _end(self) -> BranchEnd:
        """The branch's end in the walk's direction, found once from the last pose reached."""
        if self.end is None:
            v, q = self.history[-1]
            self.end = self.solver.branch_end(q, v, self.direction, self.resolution)
        return self.end

    def _accept(self, i: int, sol: PoseSolution) -> None:
        self.sols[i] = sol
        if self.history[-1][0] != self.values[i]:  # _advance has put it there already
            self.history.append((float(self.values[i]), sol.q))
            del self.history[:-3]

    def rewind(self, prev: int, a: int) -> None:
        """Forget value ``a`` and continue from value ``prev`` again (if it was solved)."""
        self.sols[a] = None
        self.past.discard(a)
        sp = self.sols[prev]
        if sp is not None:
            self.history = [(float(self.values[prev]), sp.q)]

    def step(self, i: int) -> None:
        """Solve value ``i`` on the branch, or mark it past the branch's end."""
        v = float(self.values[i])
        if self._beyond(v):
            self.past.add(i)
            return
        s = self.solver
        last_v, last_q = self.history[-1]
        if v == last_v:  # the start's own value, or a value asked again: the same pose
            at_start = last_q is self.start.q
            self._accept(i, PoseSolution(last_q.copy(), v, float(s.closure_residual(last_q)[0]),
                                         self.start.iterations if at_start else 0,
                                         "newton" if at_start else "continuation"))
            return
        if last_q is self.start.q and abs(v - last_v) <= 1e3 * s.driver_tol:
            near = s._reach(self.start, v)  # the start's own value to rounding: Newton, not allowed to move
            if isinstance(near, PoseSolution):
                self._accept(i, near)
                return
        if last_q is self.start.q and abs(v - last_v) > self.far:
            self._reach(i, v)  # far from the start: follow the curve itself
            return
        out = s._advance(self.history, v, self.min_step)
        if out is not None and s.limits.outside(out[0]) is not None:
            out = None  # reached, but past a joint's limit (the history is reset below)
        if out is not None:
            self._accept(i, s._solutions(out[0][None, :], np.array([out[1]]), out[2][None, :],
                                         method="continuation")[0])
            return
        self.history = [(last_v, last_q)]
        if (v - self._end().value) * self.direction > 0:
            self.past.add(i)
            return
        # inside the branch's interval, where stepping in the driver failed (a sharp turn)
        self._reach(i, v)

    def _reach(self, i: int, v: float) -> None:
        """Value ``i`` (``v``) by an arclength walk from the last pose; past the end it meets instead."""
        last_v, last_q = self.history[-1]
        found = self.solver._continue_to(last_q, last_v, v, self.resolution)
        if isinstance(found, PoseSolution):
            self.history = [(last_v, last_q)]
            self._accept(i, found)
            return
        if found.kind != "stalled":
            self.end = found.branch_end()
            self.past.add(i)
