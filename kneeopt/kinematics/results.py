"""What the closed-loop solver returns: poses, the branch's ends, folds and limits, paths.

Every pose says how it was found (``method``), its largest closure residual [m] and its
assembly relative to the mechanism's reference configuration (``assembly``: +1 the
reference's, -1 the other). A path (:class:`PathResult`) lies on one branch, the one of its
start pose; the branch's interval of the driver (:class:`BranchInterval`) is found from that
start pose, whatever values were asked, and ends at a fold, at the limit of a joint, at the end
of the driver's range, or nowhere (a whole circle).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Literal, NamedTuple, TypeAlias

import numpy as np
import numpy.typing as npt

from ..geometry.rotations import FloatArray
from .circle import representative

BoolArray: TypeAlias = npt.NDArray[np.bool_]

#: how a branch ends: where the driver turns back, where a joint meets its <limit>, at the end of
#: the driver's range, or nowhere (an angle driver that goes round the whole circle)
EndKind: TypeAlias = Literal["fold", "limit", "range", "circle", "stalled", "rigid"]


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
        Newton iterations spent on this pose (for a pose reached by continuation: the
        corrector iterations of the continuation steps too).
    method : {'newton', 'continuation'}
        How the pose was found: ``'newton'``, the start configuration assembled by Newton at its
        own driver value; ``'continuation'``, followed along the branch from that pose.
    assembly : int or None
        +1: the assembly of the reference configuration (the sign of det [J; N^T] at the pose,
        J the closures' and driver's Jacobian, equals its sign at the reference configuration),
        -1: the other assembly, 0: at a fold (undetermined), None: not determined (no driver, or
        equations that leave more than a curve, started elsewhere than at the reference).
    """

    q: FloatArray
    driver_value: float | None
    residual: float
    iterations: int
    method: str = "newton"
    assembly: int | None = None


@dataclass(frozen=True)
class BranchEnd:
    """One end of a branch's interval of the driver.

    Attributes
    ----------
    value : float
        Driver value [SI] of the end (for an angle driver that wraps, counted continuously from
        the start pose: 190 deg is 10 deg past 180 deg).
    kind : {'fold', 'limit', 'range', 'circle', 'stalled', 'rigid'}
        A fold (the branch turns back), the ``<limit>`` of joint ``joint``, the end of the
        driver's range, no end (the branch goes round the whole circle), where the
        continuation could not go on (``stalled``), or the start pose itself where the closures
        alone leave no motion (``rigid``: e.g. every coordinate held but the driver's).
    joint : str or None
        The joint whose limit ends the branch (``kind == 'limit'``).
    """

    value: float
    kind: EndKind
    joint: str | None = None


@dataclass(frozen=True)
class BranchInterval:
    """The interval [lo, hi] of the driver [SI] on the branch of a start pose (``lo <= start <= hi``).

    For an angle driver that wraps (``circle``), ``lo`` and ``hi`` are counted continuously from
    the start pose: ``hi`` may exceed pi (the interval passes 180 deg) and ``hi - lo`` is at
    most one turn; the whole circle is ``[-pi, pi]`` with both ends of kind ``'circle'``.
    """

    lo: BranchEnd
    hi: BranchEnd
    circle: bool = False

    @property
    def whole_circle(self) -> bool:
        return self.lo.kind == "circle"

    @property
    def bounds(self) -> list[float]:
        return [self.lo.value, self.hi.value]

    def representative(self, v: float) -> float | None:
        """The value [SI] of the branch's interval that is the pose of the requested value ``v``, or None."""
        if self.circle:
            return representative(v, self.lo.value, self.hi.value)
        return v if self.lo.value - 1e-12 <= v <= self.hi.value + 1e-12 else None


@dataclass(frozen=True)
class Fold:
    """An end of the followed branch with requested values beyond it: a fold, where the branch turns
    back, or the limit of a joint (``joint``: "past the limit of joint J").

    Attributes
    ----------
    value : float
        Driver value at the end [SI] (the driver's extreme along the branch, or where joint
        ``joint`` meets its limit).
    direction : int
        +1: the branch's largest driver value; -1: its smallest.
    past : (k,) array
        The requested driver values [SI] beyond it, in the order asked; they have no solution on
        the followed branch (another branch may hold them).
    joint : str or None
        None for a fold; else the joint whose ``<limit>`` ends the branch there.
    """

    value: float
    direction: int
    past: FloatArray
    joint: str | None = None

    @property
    def kind(self) -> Literal["fold", "limit"]:
        return "fold" if self.joint is None else "limit"

    def describe(self, shown_value: str) -> str:
        """'the fold at X' or 'the limit of joint J at X', ``shown_value`` being X for a person."""
        return f"the fold at {shown_value}" if self.joint is None else f"the limit of joint {self.joint} at {shown_value}"


def past_folds(values: FloatArray, folds: list[Fold]) -> npt.NDArray[np.bool_]:
    """(n,) bool: which of ``values`` lie past one of ``folds`` (a fold or a joint's limit) of the followed branch."""
    out = np.zeros(len(values), dtype=bool)
    for f in folds:
        out |= np.isin(values, f.past)
    return out


@dataclass
class PathResult:
    """Solutions along a list of driver values, all on one branch.

    ``solutions[i]`` is None where ``values[i]`` has no real solution on the tracked branch.
    ``intervals`` lists the feasible interval [lo, hi] (SI) of the followed branch (at most one;
    for an angle driver that wraps, ``hi`` may exceed pi: see :class:`BranchInterval`), found from
    the start pose, each end found to ``resolution`` unless it is the end of the driver's range.
    ``branch`` is that interval with the kind of each end. ``folds`` lists the folds and joint
    limits with requested values past them (in the order they were met). ``start`` says how
    the first requested value that has a pose was reached: ``'newton'`` where it is the start
    configuration's own driver value (assembled there), ``'continuation'`` where it was reached
    by continuation along the branch from the start pose; None when no value has a pose.
    ``start_value`` is the start pose's driver value [SI] and ``assembly`` its assembly
    (:attr:`PoseSolution.assembly`), which every pose of the path shares.
    """

    values: FloatArray
    solutions: list[PoseSolution | None]
    intervals: list[list[float]] = field(default_factory=list)
    folds: list[Fold] = field(default_factory=list)
    start: str | None = None
    start_value: float | None = None
    assembly: int | None = None
    branch: BranchInterval | None = None

    @property
    def feasible(self) -> BoolArray:
        return np.array([s is not None for s in self.solutions], dtype=bool)

    @property
    def past_fold(self) -> BoolArray:
        """(n,) bool: the requested value lies past a fold (or a joint's limit) of the followed branch."""
        return past_folds(self.values, self.folds)

    @property
    def iterations(self) -> int:
        return sum(s.iterations for s in self.solutions if s is not None)

    @property
    def max_residual(self) -> float:
        r = [s.residual for s in self.solutions if s is not None]
        return max(r) if r else float("nan")


class WalkEnd(NamedTuple):
    """Where a walk along the branch ended: ``kind`` ``'target'`` (``q`` on the branch where the driver
    is ``value``, the target), ``'fold'`` (``value``: the driver's extreme, where the curve turns
    back), ``'joint'`` (``value``: where joint ``joint`` meets its limit), ``'range'`` (the end of
    the driver's range), ``'circle'`` (the walk went round the whole circle back to its start) or
    ``'stalled'`` (``value``: the last driver value reached)."""

    kind: Literal["target", "fold", "joint", "range", "circle", "stalled"]
    value: float
    q: FloatArray | None = None
    joint: str | None = None

    def branch_end(self) -> BranchEnd:
        """This end as an end of the branch's interval (a walk without a target)."""
        kinds: dict[str, EndKind] = {"fold": "fold", "joint": "limit", "range": "range", "circle": "circle"}
        return BranchEnd(self.value, kinds.get(self.kind, "stalled"), self.joint)


@dataclass(frozen=True)
class Halt:
    """Where a continuation stopped short of its target, and why.

    ``kind``: ``'fold'`` (``value``: the fold's driver value), ``'limit'`` (``value``: where joint
    ``joint`` meets its limit) or ``'stalled'`` (``value``: the last driver value reached).
    ``start_value`` and ``start_q``: the start of the continuation.
    """

    kind: Literal["fold", "limit", "stalled"]
    value: float
    start_value: float
    start_q: FloatArray
    joint: str | None = None

    def branch_end(self) -> BranchEnd:
        return BranchEnd(self.value, "fold" if self.kind == "fold" else "limit" if self.kind == "limit" else "stalled",
                         self.joint)
