"""Closures, drivers and probes of a mechanism as CasADi expressions of twin placements.

Closures and drivers are not written here: each kind's class in
:mod:`kneeopt.kinematics.closures` / :mod:`kneeopt.kinematics.drivers` holds both its
numpy form (Pinocchio, coal) and its CasADi form over :class:`~kneeopt.nlp.twin.Placement`
objects; these functions reach them through the registries. Lengths are returned in
metres, angles in radians.
"""

from __future__ import annotations

import casadi as ca

from ..anatomy import SIDE_SIGNS
from ..kinematics.closures import closure_term
from ..kinematics.drivers import flexion_alpha, make_driver
from ..model.mechanism import Closure, Mechanism
from .twin import Placement


def closure_expression(mech: Mechanism, c: Closure, frames: dict[str, Placement], theta, index, q=None) -> object:
    """Residual of one closure [its term's unit: m, or rad for a coupling of revolute joints]: the
    CasADi form of its registered kind (:data:`kneeopt.kinematics.closures.CLOSURE_TERMS`).
    ``q`` (nq): the configuration, needed by kinds that read coordinates (coupling)."""
    return closure_term(c, mech).expression(frames, theta, index, q)


def relative_pose(frames: dict[str, Placement], fixed: str, moving: str) -> Placement:
    """``T_fixed_moving`` from world placements."""
    return frames[fixed].inverse() * frames[moving]


def anatomical_pose(frames: dict[str, Placement], anatomy) -> Placement:
    """``A_tibia^-1 T_tibia_femur A_femur``: the femur's anatomical frame in the tibia's
    (:mod:`kneeopt.anatomy`), from world placements, whichever bone is fixed."""
    T = relative_pose(frames, anatomy.tibia, anatomy.femur)
    At, Af = ca.DM(anatomy.A_tibia), ca.DM(anatomy.A_femur)
    return Placement(At.T @ T.R @ Af, At.T @ T.p)


def driver_expression(mech: Mechanism, name: str, frames: dict[str, Placement], q, pin_joints=None) -> tuple[object, str]:
    """Value of the driver called ``name`` and its unit ('rad' or 'm'): the CasADi form of the
    driver :func:`kneeopt.kinematics.drivers.make_driver` gives (a ``<driver>`` of the file, a
    one-coordinate joint, or 'flexion'/'alpha', the anatomical Grood-Suntay alpha)."""
    d = make_driver(mech, name)
    return d.expression(frames, q), d.unit


def probe_length(mech: Mechanism, name: str, frames: dict[str, Placement]):
    """Length [m] of a probe (an SPS ligament) between its two points."""
    pr = mech.probe(name)
    d = frames[pr.point1].p - frames[pr.point2].p
    return ca.sqrt(ca.dot(d, d))


def grood_suntay_expressions(T: Placement, side: str = "right") -> dict[str, object]:
    """alpha, beta, gamma [rad] (seed 000 Eq. 2.17-2.19, cos beta > 0) and px, py, pz [m] of a pose.

    ``beta = atan2(r23, sqrt(r21^2 + r22^2))`` (equal to Eq. 2.17 for a rotation matrix, and
    smooth), ``alpha = atan2(r21, r22)``, ``gamma = atan2(-r13, r33)``; on a left knee beta,
    gamma and pz are negated (:data:`kneeopt.anatomy.SIDE_SIGNS`).
    """
    R, p = T.R, T.p
    s = SIDE_SIGNS[side]
    return {
        "alpha": flexion_alpha(R),
        "beta": s[1] * ca.atan2(R[1, 2], ca.sqrt(R[1, 0] ** 2 + R[1, 1] ** 2)),
        "gamma": s[2] * ca.atan2(-R[0, 2], R[2, 2]),
        "px": p[0],
        "py": p[1],
        "pz": s[5] * p[2],
    }


def anatomical_grood_suntay(frames: dict[str, Placement], anatomy) -> dict[str, object]:
    """The anatomical Grood-Suntay values of a mechanism's bones (as :meth:`kneeopt.Motion.grood_suntay`)."""
    return grood_suntay_expressions(anatomical_pose(frames, anatomy), anatomy.side)
