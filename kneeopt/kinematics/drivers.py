"""Drivers: the one scalar that moves a one-degree-of-freedom mechanism along its path.

Three kinds: a joint coordinate (a 1-DoF joint's ``q``), the anatomical Grood-Suntay
flexion angle alpha of the femur relative to the tibia (seed 000 Eq. 2.18, in the bones'
anatomical frames whichever is fixed: :mod:`kneeopt.geometry.anatomy`), and the angle at a
named point between two named points (seed 000 Eq. 2.3: delta, at A1 between
A1->A2 and A1->B1). Each kind is one class that knows its value (N,) [rad or m] and
Jacobian (N, nv) over a batch (Pinocchio frames, for the solver), the same value as a
CasADi expression of the twin's placements (:meth:`Driver.expression`, for the NLPs),
and its admissible range. The kinds are registered in :data:`DRIVER_KINDS`, in the
order :func:`make_driver` tries them; ``tests/test_kind_contract.py`` checks every one.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from typing import TYPE_CHECKING, TypeVar, cast

import numpy as np

from ..errors import DriverRangeError, UnknownNameError
from ..geometry import Anatomy, flexion_from_matrix
from ..geometry.rotations import FloatArray
from ..model.mechanism import Mechanism
from ..units import display_unit, to_display
from .state import BatchKinematics

if TYPE_CHECKING:  # CasADi is imported only where an expression is built
    from ..geometry.symbolic import Expression, Placement

FLEXION_NAMES = ("flexion", "alpha")

#: driver classes in the order :func:`make_driver` tries them; filled by :func:`register_driver`
DRIVER_KINDS: list[type[Driver]] = []

_DriverT = TypeVar("_DriverT", bound="Driver")


def register_driver(cls: type[_DriverT]) -> type[_DriverT]:
    """Class decorator: register a :class:`Driver` subclass (its ``kind``, ``names`` and ``example``)."""
    if any(c.kind == cls.kind for c in DRIVER_KINDS):
        raise ValueError(f"driver kind '{cls.kind}' is registered twice")
    DRIVER_KINDS.append(cls)
    return cls


def flexion_alpha(R: FloatArray | Expression) -> FloatArray | Expression:
    """Grood-Suntay flexion ``alpha = atan2(r21, r22)`` (seed 000 Eq. 2.18) of anatomical rotations
    ``A_tibia^-1 R_tibia_femur A_femur`` (:mod:`kneeopt.geometry.anatomy`): numpy (..., 3, 3) or a CasADi
    3x3, by the geometry layer's one formula in each form."""
    if isinstance(R, np.ndarray):
        return flexion_from_matrix(R)
    from ..geometry.symbolic import flexion_from_matrix as symbolic_flexion

    return symbolic_flexion(R)


class Driver(ABC):
    """Base: ``name``, ``unit`` ('rad' or 'm'), ``range`` (lo, hi) SI, ``value``, ``jacobian`` and
    ``expression``; the class methods ``names(mech)`` (the names it answers to) and ``example``
    (a mechanism file and a name, for the contract test)."""

    kind: str = ""
    example: tuple[str, str] = ("", "")
    name: str
    unit: str = "rad"
    range: tuple[float, float] = (-np.pi, np.pi)
    frames: tuple[str, ...] = ()
    oriented: tuple[str, ...] = ()

    if TYPE_CHECKING:
        # every kind is built as ``cls(mech, name)`` (:func:`make_driver`)
        def __init__(self, mech: Mechanism, name: str) -> None: ...

    @abstractmethod
    def value(self, bk: BatchKinematics) -> FloatArray:
        """Driver value (N,) [rad or m] at the batch's configurations."""

    @abstractmethod
    def jacobian(self, bk: BatchKinematics) -> FloatArray:
        """Driver Jacobian (N, nv) with respect to the tangent of the configuration."""

    def value_and_jacobian(self, bk: BatchKinematics) -> tuple[FloatArray, FloatArray]:
        """Both at once; a driver may override it to share intermediate results."""
        return self.value(bk), self.jacobian(bk)

    @abstractmethod
    def expression(self, frames: dict[str, Placement], q: Expression) -> Expression:
        """The value as a CasADi scalar from twin placements ``frames`` and the configuration ``q`` (nq)."""

    @classmethod
    @abstractmethod
    def names(cls, mech: Mechanism) -> list[str]:
        """Names of the drivers of this kind that ``mech`` has."""

    def check(self, v: float) -> None:
        """Raise :class:`DriverRangeError` when ``v`` [SI] is outside the admissible range."""
        lo, hi = self.range
        if not np.isfinite(v) or v < lo - 1e-12 or v > hi + 1e-12:
            u = display_unit(self.unit)
            raise DriverRangeError(
                f"driver '{self.name}' value {to_display(v, self.unit):g} {u} is outside its range "
                f"[{to_display(lo, self.unit):g}, {to_display(hi, self.unit):g}] {u}"
            )


_KNEE = """<robot name="{name}">
  <link name="femur"/><link name="a"/><link name="tibia"/>
  <joint name="knee" type="revolute"><parent link="femur"/><child link="a"/>
    <origin xyz="0.001 -0.002 0.003" rpy="0.1 0.2 -0.1"/><axis xyz="0.2 0.1 1"/></joint>
  <joint name="free" type="spherical"><parent link="a"/><child link="tibia"/>
    <origin xyz="0.002 -0.04 0.001" rpy="0.3 -0.2 0.1"/></joint>
  <kneeopt fixed="femur" moving="tibia" femur="femur" tibia="tibia">
    <bone link="tibia" anterior="-z" proximal="y" lateral="x"/>
    <point name="V" link="femur" xyz="0.01 -0.02 0.03"/>
    <point name="P" link="a" xyz="0.02 0.01 -0.01"/>
    <point name="Q" link="tibia" xyz="0.004 0.002 -0.031"/>
    <driver name="delta" type="angle" vertex="V" point1="P" point2="Q"/>
  </kneeopt></robot>"""


@register_driver
class PointAngleDriver(Driver):
    """Angle at ``vertex`` between ``vertex->point1`` and ``vertex->point2``, in [0, pi]
    (``<driver type="angle">``, :class:`kneeopt.model.kinds.AngleDriverSpec`)."""

    kind = "angle"
    example = (_KNEE.format(name="angle"), "delta")

    @classmethod
    def names(cls, mech: Mechanism) -> list[str]:
        return [d.name for d in mech.drivers]

    def __init__(self, mech: Mechanism, name: str):
        d = next(x for x in mech.drivers if x.name == name)
        self.name = name
        self.vertex, self.p1, self.p2 = d.vertex, d.point1, d.point2
        self.frames = (d.vertex, d.point1, d.point2)
        self.range = (0.0, np.pi)

    def _vectors(self, bk: BatchKinematics) -> tuple[FloatArray, FloatArray]:
        v = bk.position(self.vertex)
        return bk.position(self.p1) - v, bk.position(self.p2) - v

    def expression(self, frames: dict[str, Placement], q: Expression) -> Expression:
        import casadi as ca

        v = frames[self.vertex].p
        u, w = frames[self.p1].p - v, frames[self.p2].p - v
        return ca.atan2(ca.norm_2(ca.cross(u, w)), ca.dot(u, w))

    def value(self, bk: BatchKinematics) -> FloatArray:
        u, w = self._vectors(bk)
        c = _cross(u, w)
        angle: FloatArray = np.arctan2(np.sqrt((c * c).sum(axis=1)), (u * w).sum(axis=1))
        return angle

    def jacobian(self, bk: BatchKinematics) -> FloatArray:
        return self.value_and_jacobian(bk)[1]

    def value_and_jacobian(self, bk: BatchKinematics) -> tuple[FloatArray, FloatArray]:
        u, w = self._vectors(bk)
        nu = np.sqrt((u * u).sum(axis=1))[:, None]
        nw = np.sqrt((w * w).sum(axis=1))[:, None]
        uh, wh = u / nu, w / nw
        c = (uh * wh).sum(axis=1)[:, None]
        x = _cross(uh, wh)
        s = np.sqrt((x * x).sum(axis=1))[:, None]  # sin of the angle, exact near 0 and pi
        angle: FloatArray = np.arctan2(s[:, 0], c[:, 0])
        s = np.maximum(s, 1e-300)
        Jv = bk.linear_jacobian(self.vertex)
        gu = (wh - c * uh) / (nu * s)
        gw = (uh - c * wh) / (nw * s)
        # d(angle) = -(gu . du + gw . dw), du = J1 - Jv, dw = J2 - Jv
        g = gu[:, :, None] * bk.linear_jacobian(self.p1) + gw[:, :, None] * bk.linear_jacobian(self.p2) \
            - (gu + gw)[:, :, None] * Jv
        return angle, -g.sum(axis=1)


@register_driver
class JointDriver(Driver):
    """The coordinate of a one-degree-of-freedom joint (revolute, continuous, prismatic)."""

    kind = "joint"
    example = (_KNEE.format(name="joint"), "knee")

    @classmethod
    def names(cls, mech: Mechanism) -> list[str]:
        return [n for n, js in mech.pinocchio.joints.items() if js.nv == 1 and js.nq == 1]

    def __init__(self, mech: Mechanism, joint: str):
        js = mech.pinocchio.joints[joint]
        j = mech.joint(joint)
        self.name = joint
        self.idx_q, self.idx_v = js.idx_q, js.idx_v
        self.unit = "m" if j.type == "prismatic" else "rad"
        lo = j.lower if j.lower is not None else (-np.pi if self.unit == "rad" else -np.inf)
        hi = j.upper if j.upper is not None else (np.pi if self.unit == "rad" else np.inf)
        self.range = (lo, hi)
        self._e: FloatArray = np.zeros(mech.pinocchio.model.nv)
        self._e[self.idx_v] = 1.0

    # bk.Q is set once the batch has been updated, which the solver does before asking a driver
    def value(self, bk: BatchKinematics) -> FloatArray:
        return cast(FloatArray, bk.Q)[:, self.idx_q].copy()

    def jacobian(self, bk: BatchKinematics) -> FloatArray:
        return np.broadcast_to(self._e, (cast(FloatArray, bk.Q).shape[0], self._e.shape[0]))

    def expression(self, frames: dict[str, Placement], q: Expression) -> Expression:
        return q[self.idx_q]


@register_driver
class FlexionDriver(Driver):
    """Anatomical Grood-Suntay flexion alpha = atan2(r21, r22) (seed 000 Eq. 2.18) of
    ``A_tibia^-1 R_tibia_femur A_femur`` (:mod:`kneeopt.geometry.anatomy`), whichever bone is fixed;
    the same on both sides."""

    kind = "flexion"
    example = (_KNEE.format(name="flexion"), "flexion")

    @classmethod
    def names(cls, mech: Mechanism) -> list[str]:
        return list(FLEXION_NAMES)

    def __init__(self, mech: Mechanism, name: str = "flexion"):
        an = cast(Anatomy, mech.anatomy)  # the mechanism sets its (declared or assumed) anatomy when built
        self.name = name
        self.tibia, self.femur = an.tibia, an.femur
        self.A_tibia, self.A_femur = an.A_tibia, an.A_femur
        self.oriented = (self.tibia, self.femur)
        self.range = (-np.pi, np.pi)

    def _R(self, bk: BatchKinematics) -> tuple[FloatArray, FloatArray]:
        Mt = bk.rotation(self.tibia) @ self.A_tibia  # world rotation of the tibia's anatomical frame
        Mf = bk.rotation(self.femur) @ self.A_femur
        R: FloatArray = np.einsum("nji,njk->nik", Mt, Mf)
        return Mt, R

    def value(self, bk: BatchKinematics) -> FloatArray:
        _, R = self._R(bk)
        return flexion_alpha(R)

    def expression(self, frames: dict[str, Placement], q: Expression) -> Expression:
        import casadi as ca

        Mt = frames[self.tibia].R @ ca.DM(self.A_tibia)
        Mf = frames[self.femur].R @ ca.DM(self.A_femur)
        return flexion_alpha(Mt.T @ Mf)

    def jacobian(self, bk: BatchKinematics) -> FloatArray:
        Mt, R = self._R(bk)
        # femur's angular velocity relative to the tibia, in the tibia's anatomical frame, (N, 3, nv)
        W = np.einsum("nji,njv->niv", Mt, bk.angular_jacobian(self.femur) - bk.angular_jacobian(self.tibia))
        # dR = [w]x R: dR[1,0] = w_z R00 - w_x R20, dR[1,1] = w_z R01 - w_x R21
        d10 = R[:, 0, 0, None] * W[:, 2] - R[:, 2, 0, None] * W[:, 0]
        d11 = R[:, 0, 1, None] * W[:, 2] - R[:, 2, 1, None] * W[:, 0]
        r10, r11 = R[:, 1, 0, None], R[:, 1, 1, None]
        J: FloatArray = (r11 * d10 - r10 * d11) / (r10 * r10 + r11 * r11)
        return J


def _cross(u: FloatArray, w: FloatArray) -> FloatArray:
    """Row-wise cross product of (N, 3) arrays (faster than ``np.cross`` for small N)."""
    out = np.empty_like(u)
    out[:, 0] = u[:, 1] * w[:, 2] - u[:, 2] * w[:, 1]
    out[:, 1] = u[:, 2] * w[:, 0] - u[:, 0] * w[:, 2]
    out[:, 2] = u[:, 0] * w[:, 1] - u[:, 1] * w[:, 0]
    return out


def available_drivers(mech: Mechanism) -> list[str]:
    """Names ``make_driver`` accepts for this mechanism."""
    return [n for cls in DRIVER_KINDS for n in cls.names(mech)]


def make_driver(mech: Mechanism, name: str) -> Driver:
    """The driver called ``name``: a ``<driver>`` of the file, a 1-DoF joint, or 'flexion'/'alpha'
    (the first registered kind that has the name)."""
    for cls in DRIVER_KINDS:
        if name in cls.names(mech):
            return cls(mech, name)
    raise UnknownNameError("driver", name, available_drivers(mech))
