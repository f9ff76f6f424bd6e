"""Evaluate a mechanism at configurations: frame placements and frame Jacobians from Pinocchio.

:class:`Kinematics` answers questions about one configuration (for sweeps, views and
scripts); :class:`BatchKinematics` evaluates many at once for the solver's residual terms.
World = the root link's frame. Jacobians map a tangent vector ``dq`` (nv,) to world-aligned
velocities (``pin.LOCAL_WORLD_ALIGNED``): for a point frame, the first three rows give the
point's linear velocity.
"""

from __future__ import annotations

from collections.abc import Iterable
from typing import cast

import numpy as np
import numpy.typing as npt
import pinocchio as pin

from ..geometry.rotations import FloatArray
from ..model.build import PinocchioModel
from ..model.mechanism import Mechanism

_LWA = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED


class Kinematics:
    """Frame placements and Jacobians of one mechanism at one configuration.

    Parameters
    ----------
    mech : Mechanism
        Its Pinocchio model is built on first use.
    """

    def __init__(self, mech: Mechanism):
        self.mech = mech
        self.pm: PinocchioModel = mech.pinocchio
        self.model = self.pm.model
        self.data = self.model.createData()
        self.nq: int = self.model.nq
        self.nv: int = self.model.nv
        self.q: FloatArray = self.pm.neutral()
        self._have_jac = False

    def frame_id(self, name: str) -> int:
        return self.pm.frame_id(name)

    def update(self, q: FloatArray, jacobians: bool = True) -> Kinematics:
        """Run forward kinematics (and the joint Jacobians when asked) at ``q`` (nq,)."""
        self.q = q
        if jacobians:
            pin.computeJointJacobians(self.model, self.data, q)
            pin.updateFramePlacements(self.model, self.data)
        else:
            pin.framesForwardKinematics(self.model, self.data, q)
        self._have_jac = jacobians
        return self

    # ------------------------------------------------------------------ frames
    def position(self, name: str) -> FloatArray:
        """World position (3,) [m] of a point or link frame."""
        x: FloatArray = self.data.oMf[self.frame_id(name)].translation.copy()
        return x

    def placement(self, name: str) -> FloatArray:
        """World pose (4, 4) of a point or link frame."""
        T: FloatArray = self.data.oMf[self.frame_id(name)].homogeneous
        return T

    def frame_jacobian(self, name: str) -> FloatArray:
        """(6, nv) world-aligned Jacobian (linear; angular) of a frame."""
        if not self._have_jac:
            raise RuntimeError("Kinematics.update(q, jacobians=True) must run before asking for Jacobians")
        J: FloatArray = pin.getFrameJacobian(self.model, self.data, self.frame_id(name), _LWA)
        return J

    def point_jacobian(self, name: str) -> FloatArray:
        """(3, nv) linear velocity Jacobian of a frame's origin, world-aligned."""
        return self.frame_jacobian(name)[:3]

    # ------------------------------------------------------------------ the knee
    def relative_pose(self, fixed: str | None = None, moving: str | None = None) -> FloatArray:
        """``T_fixed_moving`` (4, 4): the moving link's pose in the fixed link's frame."""
        f = self.data.oMf[self.frame_id(fixed or self.mech.fixed_link)]
        m = self.data.oMf[self.frame_id(moving or self.mech.moving_link)]
        T: FloatArray = (f.actInv(m)).homogeneous
        return T

    def points_in(self, link: str, names: Iterable[str]) -> FloatArray:
        """(k, 3) positions of named frames expressed in ``link``'s frame [m]."""
        M = self.data.oMf[self.frame_id(link)]
        R, p = M.rotation, M.translation
        return np.array([(self.position(n) - p) @ R for n in names])

    def probe_length(self, name: str) -> float:
        """Current length [m] of a length probe."""
        pr = self.mech.probe(name)
        return float(np.linalg.norm(self.position(pr.point1) - self.position(pr.point2)))


class BatchKinematics:
    """Frame positions, rotations and Jacobians at many configurations at once.

    The solver's residual terms are written once, over batches: a single pose is
    a batch of one. Pinocchio runs pose by pose; everything after it is numpy
    over the batch.

    Parameters
    ----------
    mech : Mechanism
    frames : iterable of str
        Frames whose origin positions (N, 3) and linear Jacobians (N, 3, nv) are needed.
    oriented : iterable of str
        Frames whose rotations (N, 3, 3) and angular Jacobians (N, 3, nv) are needed too.
    """

    def __init__(self, mech: Mechanism, frames: Iterable[str] = (), oriented: Iterable[str] = ()):
        self.mech = mech
        self.pm: PinocchioModel = mech.pinocchio
        self.model = self.pm.model
        self.data = self.model.createData()
        self.nv: int = self.model.nv
        names = list(dict.fromkeys(list(frames) + list(oriented)))
        for n in names:
            self.pm.frame_id(n)  # raises UnknownNameError
        link_of = {p.name: p.link for p in mech.points}
        self.index: dict[str, int] = {n: k for k, n in enumerate(names)}
        self.fids: list[int] = [self.pm.frame_ids[n] for n in names]
        self.static = np.array([self.pm.link_joint[link_of.get(n, n)] == 0 for n in names], dtype=bool)
        self.oriented = np.array([n in set(oriented) for n in names], dtype=bool)
        # frames on the root link do not move: evaluate them once
        pin.framesForwardKinematics(self.model, self.data, self.pm.neutral())
        self._P0: FloatArray = np.array([self.data.oMf[f].translation for f in self.fids]).reshape(len(names), 3)
        self._R0: FloatArray = np.array([self.data.oMf[f].rotation for f in self.fids]).reshape(len(names), 3, 3)
        self._moving = [(k, f, bool(self.oriented[k])) for k, f in enumerate(self.fids) if not self.static[k]]
        self.stamp = 0
        self.Q: FloatArray | None = None
        # set by update(): positions (N, F, 3), rotations (N, F, 3, 3), Jacobians (N, F, 6, nv) or None
        self.P: FloatArray
        self.R: FloatArray
        self.J: FloatArray | None

    def update(self, Q: npt.ArrayLike, jacobians: bool = True) -> BatchKinematics:
        """Evaluate at configurations ``Q`` (N, nq)."""
        Q2: FloatArray = np.atleast_2d(Q)
        N, F, nv = Q2.shape[0], len(self.fids), self.nv
        P = np.empty((N, F, 3))
        P[:] = self._P0
        R = np.empty((N, F, 3, 3))
        R[:] = self._R0
        J = np.zeros((N, F, 6, nv)) if jacobians else None
        model, data, moving = self.model, self.data, self._moving
        if moving:
            # Pinocchio pose by pose (only the frames needed), collected in lists, stored at once
            upd, getJ = pin.updateFramePlacement, pin.getFrameJacobian
            kin = pin.computeJointJacobians if jacobians else pin.forwardKinematics
            pos: list[FloatArray] = []
            rot: list[FloatArray] = []
            jac: list[FloatArray] = []
            frames = [(f, r) for _, f, r in moving]
            for i in range(N):
                kin(model, data, Q2[i])
                for f, r in frames:
                    M = upd(model, data, f)
                    pos.append(M.translation)
                    if r:
                        rot.append(M.rotation)
                    if jacobians:
                        jac.append(getJ(model, data, f, _LWA))
            ks = [k for k, _, _ in moving]
            P[:, ks] = np.array(pos).reshape(N, len(ks), 3)
            kr = [k for k, _, r in moving if r]
            if kr:
                R[:, kr] = np.array(rot).reshape(N, len(kr), 3, 3)
            if J is not None:  # i.e. jacobians
                J[:, ks] = np.array(jac).reshape(N, len(ks), 6, nv)
        self.Q, self.P, self.R, self.J = Q2, P, R, J
        self.stamp += 1
        return self

    def position(self, name: str) -> FloatArray:
        """(N, 3) world positions [m]."""
        return self.P[:, self.index[name]]

    def rotation(self, name: str) -> FloatArray:
        """(N, 3, 3) world rotations (frame must be 'oriented')."""
        return self.R[:, self.index[name]]

    def linear_jacobian(self, name: str) -> FloatArray:
        """(N, 3, nv) world-aligned linear Jacobian of the frame origin."""
        # self.J is None unless the last update() had jacobians=True (indexing None then raises TypeError, as before)
        return cast(FloatArray, self.J)[:, self.index[name], :3]

    def angular_jacobian(self, name: str) -> FloatArray:
        """(N, 3, nv) world-aligned angular Jacobian of the frame."""
        return cast(FloatArray, self.J)[:, self.index[name], 3:]

    def material_point_jacobian(self, link: str, x_world: FloatArray) -> FloatArray:
        """(N, 3, nv) velocity Jacobian of the points of ``link`` at world positions ``x_world`` (N, 3)."""
        r = x_world - self.position(link)
        Jw = self.angular_jacobian(link)
        # v = v_o + w x r  ->  (w x r)_i = -(r x w)_i
        cross = np.stack([
            r[:, 2, None] * Jw[:, 1] - r[:, 1, None] * Jw[:, 2],
            r[:, 0, None] * Jw[:, 2] - r[:, 2, None] * Jw[:, 0],
            r[:, 1, None] * Jw[:, 0] - r[:, 0, None] * Jw[:, 1],
        ], axis=1)
        Jv: FloatArray = self.linear_jacobian(link) + cross
        return Jv
