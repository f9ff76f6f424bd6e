"""Build the ``pinocchio.Model`` of a mechanism ourselves, from its parameter values.

Joint types URDF lacks (spherical) become real Pinocchio joints. Fixed joints
create no Pinocchio joint: their child link is a frame on the parent's joint.
Every link is a BODY frame and every named point an OP_FRAME, both named as in
the file. The world frame is the root link's frame.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from ..geometry import matrix_from_rpy
from ..geometry.rotations import FloatArray
from .mechanism import Joint, Mechanism

_AXES: dict[tuple[float, ...], str] = {(1.0, 0.0, 0.0): "X", (0.0, 1.0, 0.0): "Y", (0.0, 0.0, 1.0): "Z"}


@dataclass(frozen=True)
class JointSlice:
    """Where a joint's coordinates live: ``q[idx_q:idx_q+nq]``, ``v[idx_v:idx_v+nv]``."""

    name: str
    type: str
    pin_id: int
    idx_q: int
    nq: int
    idx_v: int
    nv: int


@dataclass(frozen=True)
class PinocchioModel:
    """A built model and the maps from kneeopt names to Pinocchio indices.

    Attributes
    ----------
    model : pinocchio.Model
    frame_ids : dict[str, int]
        Link and point names to frame indices.
    link_joint : dict[str, int]
        Pinocchio joint each link is attached to (0: the world, i.e. the root link).
    link_offset : dict[str, pinocchio.SE3]
        Each link frame's placement relative to its joint frame.
    joints : dict[str, JointSlice]
        Non-fixed joints.
    """

    model: pin.Model
    frame_ids: dict[str, int]
    link_joint: dict[str, int]
    link_offset: dict[str, pin.SE3]
    joints: dict[str, JointSlice]

    def neutral(self) -> FloatArray:
        """Reference configuration: zero coordinates, identity rotations."""
        q: FloatArray = pin.neutral(self.model)
        return q

    def frame_id(self, name: str) -> int:
        from ..errors import UnknownNameError

        try:
            return self.frame_ids[name]
        except KeyError:
            raise UnknownNameError("frame", name, list(self.frame_ids)) from None


def _joint_model(j: Joint) -> pin.JointModel:
    axis = tuple(float(a) for a in j.axis)
    if j.type in ("revolute", "continuous"):
        key = _AXES.get(axis)
        return getattr(pin, f"JointModelR{key}")() if key else pin.JointModelRevoluteUnaligned(np.array(axis))
    if j.type == "prismatic":
        key = _AXES.get(axis)
        return getattr(pin, f"JointModelP{key}")() if key else pin.JointModelPrismaticUnaligned(np.array(axis))
    if j.type == "spherical":
        return pin.JointModelSpherical()
    if j.type == "floating":
        return pin.JointModelFreeFlyer()
    raise AssertionError(j.type)  # validated by the loader


def build_model(mech: Mechanism) -> PinocchioModel:
    """Build the Pinocchio model of ``mech`` at its current parameter values."""
    model = pin.Model()
    model.name = mech.name
    place: dict[str, tuple[int, pin.SE3]] = {mech.root_link: (0, pin.SE3.Identity())}
    joints: dict[str, JointSlice] = {}
    tiny = pin.Inertia(1e-3, np.zeros(3), np.eye(3) * 1e-6)
    for j in mech.joints:
        pj, M_pj_parent = place[j.parent]
        xyz, rpy = mech.joint_origin(j)
        R = matrix_from_rpy(rpy)
        child_offset = pin.SE3.Identity()
        if j.pivot:
            centre = mech.point_xyz(j.pivot[0])
            M_parent_joint = pin.SE3(R, centre)
            child_offset = pin.SE3(np.eye(3), -mech.point_xyz(j.pivot[1]))
        else:
            M_parent_joint = pin.SE3(R, xyz)
        M = M_pj_parent * M_parent_joint
        if j.type == "fixed":
            place[j.child] = (pj, M * child_offset)
            continue
        jm = _joint_model(j)
        nq, nv = jm.nq, jm.nv
        lo = np.full(nq, -np.inf)
        hi = np.full(nq, np.inf)
        if j.type == "spherical" or j.type == "floating":
            lo[-4:], hi[-4:] = -1.0, 1.0
        if j.lower is not None:
            lo[0] = j.lower
        if j.upper is not None:
            hi[0] = j.upper
        big = np.full(nv, 1e6)
        jid = model.addJoint(pj, jm, M, j.name, big, big, lo, hi)
        model.appendBodyToJoint(jid, tiny, pin.SE3.Identity())
        place[j.child] = (jid, child_offset)
        jmod = model.joints[jid]
        joints[j.name] = JointSlice(j.name, j.type, jid, jmod.idx_q, nq, jmod.idx_v, nv)
    frame_ids: dict[str, int] = {}
    for link in mech.links:
        jid, off = place[link.name]
        frame_ids[link.name] = model.addFrame(pin.Frame(link.name, jid, off, pin.FrameType.BODY))
    for p in mech.points:
        jid, off = place[p.link]
        frame_ids[p.name] = model.addFrame(
            pin.Frame(p.name, jid, off * pin.SE3(np.eye(3), mech.point_xyz(p.name)), pin.FrameType.OP_FRAME)
        )
    link_joint = {k: v[0] for k, v in place.items()}
    link_offset = {k: v[1] for k, v in place.items()}
    return PinocchioModel(model, frame_ids, link_joint, link_offset, joints)
