"""The ``<limit>`` of every one-coordinate joint, held whichever coordinate drives.

A pose is inside the limits when each limited joint's coordinate lies in its
``[lower, upper]``; for a revolute joint a whole turn more or less is the same pose, so its
coordinate counts as inside when some ``q + k 2 pi`` is (a limit spanning a whole turn is no
limit). The driver's own joint and the held joints are left out: the driver's range and
``hold`` already keep them.
"""

from __future__ import annotations

from collections.abc import Iterable

import numpy as np

from ..geometry.rotations import FloatArray
from ..model.mechanism import Mechanism
from .circle import TURN

#: a coordinate this far [rad or m] past its limit still counts as inside (the limit itself is inside)
SLACK = 1e-12


class JointLimits:
    """The limited joints of a mechanism and how far a configuration is inside them.

    Parameters
    ----------
    mech : Mechanism
    skip : iterable of str
        Joints whose limits are kept by other means (the driver's joint, held joints).
    """

    def __init__(self, mech: Mechanism, skip: Iterable[str] = ()):
        left_out = set(skip)
        self.names: list[str] = []
        idx, lo, hi, turn = [], [], [], []
        for j in mech.joints:
            js = mech.pinocchio.joints.get(j.name)
            if js is None or js.nq != 1 or j.name in left_out or j.type not in ("revolute", "prismatic"):
                continue
            lower = -np.inf if j.lower is None else j.lower
            upper = np.inf if j.upper is None else j.upper
            revolute = j.type == "revolute"
            if not np.isfinite(lower) and not np.isfinite(upper):
                continue
            if revolute and upper - lower >= TURN - 1e-9:
                continue  # a whole turn: every angle is inside
            self.names.append(j.name)
            idx.append(js.idx_q)
            lo.append(lower)
            hi.append(upper)
            turn.append(revolute and np.isfinite(lower) and np.isfinite(upper))
        self.idx = np.array(idx, dtype=int)
        self.lower = np.array(lo, dtype=float)
        self.upper = np.array(hi, dtype=float)
        self.turn = np.array(turn, dtype=bool)

    def __bool__(self) -> bool:
        return bool(self.names)

    def margins(self, q: FloatArray) -> FloatArray:
        """How far (k,) [rad or m] each limited coordinate of ``q`` (nq,) lies inside its limit
        (negative: outside), a whole turn being the same angle for a revolute joint."""
        x = q[self.idx].astype(float)
        shifted = self.lower + np.mod(x - self.lower, TURN)  # the turn's representative at or above lower
        x = np.where(self.turn, shifted, x)
        inside = np.minimum(x - self.lower, self.upper - x)
        outside = -np.minimum(x - self.upper, self.lower + TURN - x)  # for a turn: the nearer limit
        out: FloatArray = np.where(self.turn & (x > self.upper), outside, inside)
        return out

    def outside(self, q: FloatArray) -> str | None:
        """The first joint whose limit ``q`` (nq,) lies outside, or None."""
        if not self.names:
            return None
        m = self.margins(q)
        bad = np.flatnonzero(m < -SLACK)
        return self.names[int(bad[0])] if bad.size else None

    def margin(self, q: FloatArray) -> float:
        """The smallest margin [rad or m] of ``q`` (inf without limited joints)."""
        return float(self.margins(q).min()) if self.names else float("inf")

    def normalised(self, q: FloatArray) -> FloatArray:
        """``q`` with each limited revolute coordinate moved by whole turns into its limit where it fits."""
        if not self.turn.any():
            return q
        out = q.copy()
        x = out[self.idx]
        shifted = self.lower + np.mod(x - self.lower, TURN)
        fits = self.turn & (shifted <= self.upper + SLACK)
        out[self.idx[fits]] = shifted[fits]
        return out
