"""Which assembly a pose is on: the sign of det [J; N^T] against the reference configuration's.

J is the closures' and the driver's Jacobian (active columns) and N the null basis of the
equations at the reference pose (none where they are square). Between two folds of a
branch the sign does not change, and the other assembly at the same driver value has the
other sign: +1 is the reference configuration's assembly, -1 the other, 0 a fold.
"""

from __future__ import annotations

import numpy as np

from ..errors import InfeasiblePoseError
from ..geometry.rotations import FloatArray
from .intervals import IntervalSolver
from .newton import IntArray
from .results import PoseSolution


class AssemblySolver(IntervalSolver):
    """The solver that tells the assembly of a pose (:class:`IntervalSolver` beneath)."""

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
