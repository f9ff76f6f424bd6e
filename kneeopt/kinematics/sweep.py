"""The passive motion of a one-degree-of-freedom mechanism along a driver: a sweep.

:func:`sweep` runs the closed-loop solver along driver values and collects what a
person wants to read: the relative motion ``T_fixed_moving`` (a :class:`Motion`),
Grood-Suntay angles and translations, named points of the moving body in the
fixed body's frame, length probes, every pose's closure residual, and the
feasible interval(s) of the driver.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from typing import cast

import numpy as np
import numpy.typing as npt

from ..errors import InfeasiblePoseError
from ..geometry.rotations import FloatArray
from ..model.mechanism import Mechanism
from ..motion import Motion
from ..units import display_unit, to_display
from .drivers import Driver
from .results import past_folds
from .solver import ClosedLoopSolver, Fold, PathResult
from .state import Kinematics


@dataclass
class SweepResult:
    """A solved sweep; arrays run over the feasible samples only.

    Attributes
    ----------
    mech : Mechanism
    driver : str
    driver_unit : {'rad', 'm'}
    requested : (n,) array
        Every driver value asked for [SI].
    feasible : (n,) bool array
        Which of them had a real solution on the tracked branch.
    motion : Motion
        ``T_fixed_moving`` at the feasible values, with the driver values and the mechanism's anatomy.
    q : (k, nq) array
    residual : (k,) array
        Largest closure residual [m] per pose.
    iterations : (k,) int array
    points : dict[str, (k, 3) array]
        Named points of the moving link in the fixed link's frame [m].
    probes : dict[str, (k,) array]
        Lengths of the length probes [m].
    intervals : list of [lo, hi]
        Feasible interval of the driver on the followed branch [SI] (at most one).
    folds : list of Fold
        The folds of the followed branch that the sweep reached, each with the requested
        values past it [SI] (they have no row: the sweep does not change branch).
    start : str or None
        How the first requested value with a row was reached: ``'newton'`` (it is the start
        configuration's own driver value, assembled there) or ``'continuation'`` (along the branch
        from the start pose: never a Newton step from elsewhere).
    assembly : (k,) int array
        Each row's assembly: +1 the reference configuration's, -1 the other, 0 at a fold
        (undetermined); see :attr:`~kneeopt.kinematics.results.PoseSolution.assembly`.
    start_assembly : int or None
        The start pose's assembly (every row shares it); None where it cannot be told.
    start_value : float or None
        The start pose's driver value [SI].
    """

    mech: Mechanism
    driver: str
    driver_unit: str
    requested: FloatArray
    feasible: npt.NDArray[np.bool_]
    motion: Motion
    q: FloatArray
    residual: FloatArray
    iterations: npt.NDArray[np.int_]
    points: dict[str, FloatArray] = field(default_factory=dict)
    probes: dict[str, FloatArray] = field(default_factory=dict)
    intervals: list[list[float]] = field(default_factory=list)
    path: PathResult | None = None
    folds: list[Fold] = field(default_factory=list)
    start: str | None = None
    assembly: npt.NDArray[np.int_] = field(default_factory=lambda: np.zeros(0, dtype=int))
    start_assembly: int | None = None
    start_value: float | None = None

    @property
    def infeasible_values(self) -> FloatArray:
        """Every requested value without a row [SI], past a fold or not."""
        return self.requested[~self.feasible]

    @property
    def past_fold(self) -> npt.NDArray[np.bool_]:
        """(n,) bool: the requested value lies past a fold (or a joint's limit) of the followed branch."""
        return past_folds(self.requested, self.folds)

    @property
    def unsolved_values(self) -> FloatArray:
        """Requested values without a row that are not past a fold [SI] (the solver found no pose)."""
        return self.requested[~self.feasible & ~self.past_fold]

    def columns(self) -> dict[str, FloatArray]:
        """The ``sweep.csv`` columns in order, in mm and degrees: the anatomical Grood-Suntay angles and
        the femur origin in the tibia frame (``Motion.grood_suntay``, whichever bone is fixed), then the
        moving body's named points in the fixed body's frame and the probes."""
        gs = self.motion.grood_suntay()
        unit = display_unit(self.driver_unit)
        # a sweep's motion always carries its driver values
        driver_values = cast(FloatArray, self.motion.driver)
        cols: dict[str, FloatArray] = {
            f"driver_{unit}": np.array([to_display(v, self.driver_unit) for v in driver_values])}
        for k, name in enumerate(("alpha_deg", "beta_deg", "gamma_deg")):
            cols[name] = np.degrees(gs[:, k])
        for k, name in enumerate(("px_mm", "py_mm", "pz_mm")):
            cols[name] = gs[:, 3 + k] * 1e3
        cols["closure_residual_mm"] = self.residual * 1e3
        for name, xyz in self.points.items():
            for k, ax in enumerate("xyz"):
                cols[f"{name}_{ax}_mm"] = xyz[:, k] * 1e3
        for name, length in self.probes.items():
            cols[f"{name}_length_mm"] = length * 1e3
        return cols


def sweep(mech: Mechanism, driver: str, values: npt.ArrayLike, *, hold: dict[str, float] | None = None,
          q_start: FloatArray | None = None, find_intervals: bool = True,
          progress: Callable[[float], object] | None = None, solver: ClosedLoopSolver | None = None) -> SweepResult:
    """Solve the mechanism along ``values`` [SI] of ``driver``, on the branch of ``q_start`` (default: the
    reference configuration), every value reached by continuation from it
    (:meth:`~kneeopt.kinematics.solver.ClosedLoopSolver.track`).

    Raises
    ------
    UnknownNameError
        Unknown driver or held joint (the message lists the valid names).
    DriverRangeError
        A value outside the driver's range.
    InfeasiblePoseError
        No value of the sweep has a real solution on the branch of the start pose (the
        message names the fold the values lie past, when they do).
    """
    solver = solver or ClosedLoopSolver(mech, driver, hold=hold)
    values_: FloatArray = np.asarray(values, dtype=float).reshape(-1)
    path = solver.track(values_, q_start, find_intervals=find_intervals, progress=progress)
    ok = path.feasible
    if not ok.any():
        d = cast(Driver, solver.driver)  # a solver along a named driver
        lo, hi = to_display(values_.min(), d.unit), to_display(values_.max(), d.unit)
        why = "".join(f"; every value lies past {f.describe(f'{to_display(f.value, d.unit):.6g} {display_unit(d.unit)}')} "
                      f"on the branch of the start pose" for f in path.folds if f.past.size == values_.size)
        raise InfeasiblePoseError(
            f"{mech.source or mech.name}: no real solution for driver '{driver}' anywhere in "
            f"[{lo:g}, {hi:g}] {display_unit(d.unit)}{why}",
            fold=path.folds[0].value if path.folds else None,
        )
    sols = [s for s in path.solutions if s is not None]
    Q = np.array([s.q for s in sols])
    kin = Kinematics(mech)
    poses = np.empty((len(sols), 4, 4))
    moving_points = [p.name for p in mech.points_on(mech.moving_link)]
    points = {n: np.empty((len(sols), 3)) for n in moving_points}
    probes = {p.name: np.empty(len(sols)) for p in mech.probes}
    for i, q in enumerate(Q):
        kin.update(q, jacobians=False)
        poses[i] = kin.relative_pose()
        if moving_points:
            P = kin.points_in(mech.fixed_link, moving_points)
            for k, n in enumerate(moving_points):
                points[n][i] = P[k]
        for n in probes:
            probes[n][i] = kin.probe_length(n)
    unit = cast(Driver, solver.driver).unit
    motion = Motion(poses, np.array([s.driver_value for s in sols]), driver, unit,
                    mech.fixed_link, mech.moving_link, anatomy=mech.anatomy)
    return SweepResult(mech, driver, unit, values_, ok, motion, Q,
                       np.array([s.residual for s in sols]), np.array([s.iterations for s in sols]),
                       points, probes, [list(iv) for iv in path.intervals], path, list(path.folds), path.start,
                       np.array([0 if s.assembly is None else s.assembly for s in sols], dtype=int), path.assembly,
                       path.start_value)
