"""Mobility of a closed-loop mechanism from the rank of its closures' Jacobian.

At an assembled configuration ``q`` the closures' Jacobian ``J_c`` (m, nv) gives the
instantaneous mobility ``nv - rank(J_c)``. Of the admissible velocities (the null
space of ``J_c``), those that move the moving body relative to the fixed one are the
active degrees of freedom: the rank of the relative twist Jacobian restricted to the
null space. The rest are passive (here, each SPS chain spinning about its own axis,
seed 001 Eq. 6.5: F = 4 + 4).
"""

from __future__ import annotations

from typing import TYPE_CHECKING, NamedTuple

import numpy as np

from .solver import ClosedLoopSolver
from .state import Kinematics

if TYPE_CHECKING:
    from ..model.mechanism import Mechanism


class Mobility(NamedTuple):
    """Degrees of freedom at one configuration.

    Attributes
    ----------
    nv : int
        Tangent dimension of the tree.
    closure_rows : int
    closure_rank : int
    total : int
        ``nv - closure_rank``.
    active : int
        Independent relative motions of the moving body.
    passive : int
        ``total - active``.
    """

    nv: int
    closure_rows: int
    closure_rank: int
    total: int
    active: int
    passive: int


def mobility(mech: Mechanism, q: np.ndarray, rtol: float = 1e-9) -> Mobility:
    """Mobility of ``mech`` at an assembled configuration ``q`` (nq,).

    Ranks use singular values above ``rtol`` times the largest.
    """
    solver = ClosedLoopSolver(mech)
    _, J = solver.evaluate(np.asarray(q, dtype=float)[None, :])
    Jc = J[0, : solver.m]
    nv = Jc.shape[1]

    def rank(M: np.ndarray) -> int:
        if M.size == 0:
            return 0
        s = np.linalg.svd(M, compute_uv=False)
        return int((s > rtol * max(s[0], 1e-300)).sum())

    rc = rank(Jc)
    _, s, Vt = np.linalg.svd(Jc) if Jc.size else (None, np.zeros(0), np.eye(nv))
    null = Vt[rc:].T  # (nv, total)
    k = Kinematics(mech).update(np.asarray(q, dtype=float))
    Jf = k.frame_jacobian(mech.fixed_link)
    Jm = k.frame_jacobian(mech.moving_link)
    # relative twist (world-aligned linear at the moving origin, angular) of moving w.r.t. fixed
    r = k.data.oMf[k.frame_id(mech.moving_link)].translation - k.data.oMf[k.frame_id(mech.fixed_link)].translation
    Rx = np.array([[0.0, -r[2], r[1]], [r[2], 0.0, -r[0]], [-r[1], r[0], 0.0]])
    Jrel = np.vstack([Jm[:3] - (Jf[:3] - Rx @ Jf[3:]), Jm[3:] - Jf[3:]])
    active = rank(Jrel @ null)
    total = nv - rc
    return Mobility(nv, Jc.shape[0], rc, total, active, total - active)
