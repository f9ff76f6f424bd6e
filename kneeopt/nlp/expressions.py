"""Closures, drivers and probes of a mechanism as CasADi expressions of twin placements.

The same equations as :mod:`kneeopt.kinematics.closures` and
:mod:`kneeopt.kinematics.drivers` (which evaluate them with Pinocchio and coal),
written once more over :class:`~kneeopt.geometry.symbolic.Placement` objects so that they
can enter an NLP. Lengths are returned in metres, angles in radians.
"""

from __future__ import annotations

import casadi as ca

from ..errors import UnknownNameError
from ..geometry.symbolic import Placement, anatomical_pose
from ..kinematics.drivers import FLEXION_NAMES
from ..model.mechanism import Closure, Mechanism


def closure_expression(mech: Mechanism, c: Closure, frames: dict[str, Placement], theta, index) -> object:
    """Residual of one closure [m]: 3 rows (coincident) or 1 row (distance, sphere_plane)."""
    p1, p2 = frames[c.point1].p, frames[c.point2].p
    if c.kind == "coincident":
        return p1 - p2
    if c.kind == "distance":
        d = p1 - p2
        return ca.sqrt(ca.dot(d, d)) - theta[index(c.length)]
    # sphere on plane: signed distance of the sphere centre from the plane, minus the radius
    plane_link = mech.point(c.point2).link
    n = frames[plane_link].R @ ca.DM(c.normal)
    return ca.dot(n, p1 - p2) - theta[index(c.radius)]


def driver_expression(mech: Mechanism, name: str, frames: dict[str, Placement], q, pin_joints) -> tuple[object, str]:
    """Value of the driver called ``name`` and its unit ('rad' or 'm').

    Same names as :func:`kneeopt.kinematics.drivers.make_driver`: a ``<driver>`` of the
    file (angle at a vertex), a one-coordinate joint, or 'flexion'/'alpha' (the anatomical
    Grood-Suntay alpha, :func:`anatomical_pose`).
    """
    for d in mech.drivers:
        if d.name == name:
            v = frames[d.vertex].p
            u = frames[d.point1].p - v
            w = frames[d.point2].p - v
            return ca.atan2(ca.norm_2(ca.cross(u, w)), ca.dot(u, w)), "rad"
    js = pin_joints.get(name)
    if js is not None and js.nq == 1 and js.nv == 1:
        unit = "m" if mech.joint(name).type == "prismatic" else "rad"
        return q[js.idx_q], unit
    if name in FLEXION_NAMES:
        R = anatomical_pose(frames, mech.anatomy).R
        return ca.atan2(R[1, 0], R[1, 1]), "rad"
    valid = [d.name for d in mech.drivers] + [n for n, s in pin_joints.items() if s.nq == 1 and s.nv == 1]
    raise UnknownNameError("driver", name, valid + list(FLEXION_NAMES))


def probe_length(mech: Mechanism, name: str, frames: dict[str, Placement]):
    """Length [m] of a probe (an SPS ligament) between its two points."""
    pr = mech.probe(name)
    d = frames[pr.point1].p - frames[pr.point2].p
    return ca.sqrt(ca.dot(d, d))
