"""Closure residuals and their Jacobians, from Pinocchio frame placements and frame Jacobians.

Each residual term knows two things, its value and its Jacobian with respect to
the configuration's tangent vector, over a batch of configurations
(:class:`~kneeopt.kinematics.state.BatchKinematics`); the solver stacks them in
one place. Residuals are in metres.
"""

from __future__ import annotations

from abc import ABC, abstractmethod

import numpy as np

from ..model.mechanism import Closure, Mechanism
from .state import BatchKinematics


class ClosureTerm(ABC):
    """Base: ``size`` equations; ``value(bk)`` (N, size) [m] and ``jacobian(bk)`` (N, size, nv).

    ``frames`` and ``oriented`` name the frames the term reads.
    """

    size: int = 1
    frames: tuple[str, ...] = ()
    oriented: tuple[str, ...] = ()

    def __init__(self, closure: Closure, mech: Mechanism):
        self.closure = closure
        self.name = closure.name
        self.frames = (closure.point1, closure.point2)

    @abstractmethod
    def value(self, bk: BatchKinematics) -> np.ndarray:
        """Residual (N, size) [m] at the batch's configurations."""

    @abstractmethod
    def jacobian(self, bk: BatchKinematics) -> np.ndarray:
        """Residual Jacobian (N, size, nv) with respect to the tangent of the configuration."""

    def value_and_jacobian(self, bk: BatchKinematics) -> tuple[np.ndarray, np.ndarray]:
        """Both at once; a term may override it to share intermediate results."""
        return self.value(bk), self.jacobian(bk)


class CoincidenceTerm(ClosureTerm):
    """``p1 - p2 = 0``: a spherical pair that cuts a loop (3 equations)."""

    size = 3

    def value(self, bk):
        return bk.position(self.closure.point1) - bk.position(self.closure.point2)

    def jacobian(self, bk):
        return bk.linear_jacobian(self.closure.point1) - bk.linear_jacobian(self.closure.point2)


class DistanceTerm(ClosureTerm):
    """``|p1 - p2| - L = 0``: a fixed-length SS link."""

    def __init__(self, closure, mech):
        super().__init__(closure, mech)
        self.length = mech.value(closure.length)

    def value(self, bk):
        d = bk.position(self.closure.point1) - bk.position(self.closure.point2)
        return np.sqrt(np.einsum("ni,ni->n", d, d))[:, None] - self.length

    def jacobian(self, bk):
        return self.value_and_jacobian(bk)[1]

    def value_and_jacobian(self, bk):
        d = bk.position(self.closure.point1) - bk.position(self.closure.point2)
        n = np.sqrt(np.einsum("ni,ni->n", d, d))
        u = d / n[:, None]
        dJ = bk.linear_jacobian(self.closure.point1) - bk.linear_jacobian(self.closure.point2)
        return (n - self.length)[:, None], np.einsum("ni,niv->nv", u, dJ)[:, None, :]


class SpherePlaneTerm(ClosureTerm):
    """Signed gap between a sphere and a plane (an articular contact), evaluated with coal.

    The sphere is centred at ``point1`` (on its link) with the radius parameter;
    the plane passes through ``point2`` with the outward unit ``normal`` given in
    ``point2``'s link frame. The Jacobian is ``n . (J_w2 - J_w1)`` with ``n``
    coal's contact normal (from body 1 to body 2) and ``J_w`` the velocity
    Jacobians of the material points at coal's witness points, so other convex
    shape pairs follow the same path.
    """

    def __init__(self, closure, mech):
        import coal

        super().__init__(closure, mech)
        self._coal = coal
        self.sphere_link = mech.point(closure.point1).link
        self.plane_link = mech.point(closure.point2).link
        self.oriented = (self.sphere_link, self.plane_link)
        self.sphere = coal.Sphere(mech.value(closure.radius))
        self.normal_local = np.asarray(closure.normal, dtype=float)
        self._req = coal.DistanceRequest()
        self._res = coal.DistanceResult()
        self._stamp = None

    def _distance(self, bk):
        # the batch itself, not its id(), keys the cache: a new batch may reuse a freed one's id
        if self._stamp is not None and self._stamp[0] is bk and self._stamp[1] == bk.stamp:
            return self._cache
        coal = self._coal
        C = bk.position(self.closure.point1)
        P = bk.position(self.closure.point2)
        Rn = bk.rotation(self.plane_link) @ self.normal_local
        N = len(C)
        d = np.empty(N)
        W1 = np.empty((N, 3))
        W2 = np.empty((N, 3))
        Nrm = np.empty((N, 3))
        ident = coal.Transform3s()
        for i in range(N):
            half = coal.Halfspace(Rn[i], float(Rn[i] @ P[i]))
            self._res.clear()
            d[i] = coal.distance(self.sphere, coal.Transform3s(np.eye(3), C[i]), half, ident, self._req, self._res)
            W1[i] = self._res.getNearestPoint1()
            W2[i] = self._res.getNearestPoint2()
            Nrm[i] = self._res.normal
        self._cache = (d, W1, W2, Nrm)
        self._stamp = (bk, bk.stamp)
        return self._cache

    def value(self, bk):
        return self._distance(bk)[0][:, None]

    def jacobian(self, bk):
        _, W1, W2, Nrm = self._distance(bk)
        J1 = bk.material_point_jacobian(self.sphere_link, W1)
        J2 = bk.material_point_jacobian(self.plane_link, W2)
        return np.einsum("ni,niv->nv", Nrm, J2 - J1)[:, None, :]


TERMS = {"coincident": CoincidenceTerm, "distance": DistanceTerm, "sphere_plane": SpherePlaneTerm}


def closure_terms(mech: Mechanism) -> list[ClosureTerm]:
    """One residual term per closure of the mechanism, in file order."""
    return [TERMS[c.kind](c, mech) for c in mech.closures]
