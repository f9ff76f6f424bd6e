"""The circle of an angle driver: values that wrap at +-180 deg.

A driver is a circle when it is the coordinate of a revolute joint whose ``<limit>`` spans a
whole turn (or that has none): its values -180 and 180 deg are one pose. (The Grood-Suntay
flexion angle is an ``atan2`` too, but a knee's flexion does not go round: its range ends at
+-180 deg, where a branch that reaches it stops.) Along a branch the solver then counts the driver *unwrapped*:
each value is the previous one plus the wrapped difference, so that a branch passing 180 deg
reads 181 deg rather than -179 deg and an interval is one piece ``[lo, hi]`` with
``lo <= reference <= hi`` and ``hi - lo <= 360 deg``. Every requested value (in [-180, 180]
deg) is mapped to its representative in that piece (:func:`representative`).
"""

from __future__ import annotations

import numpy as np

from ..model.mechanism import Mechanism
from .drivers import Driver, JointDriver

TURN = 2.0 * np.pi  #: one whole turn [rad]


def is_circle(mech: Mechanism, driver: Driver) -> bool:
    """True when ``driver``'s values wrap: a revolute joint with a whole turn of range."""
    if isinstance(driver, JointDriver) and mech.joint(driver.name).type in ("revolute", "continuous"):
        lo, hi = driver.range
        return bool(hi - lo >= TURN - 1e-9)
    return False


def wrap(x: float) -> float:
    """``x`` [rad] moved by whole turns into [-pi, pi)."""
    return float((x + np.pi) % TURN - np.pi)


def unwrapped(raw: float, near: float) -> float:
    """The value ``raw`` [rad] moved by whole turns to within half a turn of ``near`` [rad]."""
    return near + wrap(raw - near)


def representative(v: float, lo: float, hi: float) -> float | None:
    """The value ``v + k * 2 pi`` inside [lo, hi] (``v`` itself when it is inside), or None.

    ``v`` [rad] is a requested value in [-pi, pi]; [lo, hi] an unwrapped interval at most one
    turn long. Where two representatives lie inside (a whole circle, where -pi and pi are one
    pose), ``v`` itself is returned.
    """
    if lo - 1e-12 <= v <= hi + 1e-12:
        return v
    for k in (1, -1, 2, -2):
        u = v + k * TURN
        if lo - 1e-12 <= u <= hi + 1e-12:
            return u
    return None
