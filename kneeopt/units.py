"""Unit conversion at the boundary: SI inside, mm and degrees for people."""

from __future__ import annotations

from typing import SupportsFloat

import numpy as np

MM = 1e-3  #: one millimetre in metres
DEG = np.pi / 180.0  #: one degree in radians


def to_display(value: SupportsFloat, unit: str) -> float:
    """Convert an SI value of kind ``unit`` ('m' or 'rad') to mm or deg."""
    if unit == "m":
        return float(value) / MM
    if unit == "rad":
        return float(value) / DEG
    return float(value)


def from_display(value: SupportsFloat, unit: str) -> float:
    """Convert a value given in mm or deg to SI for kind ``unit`` ('m' or 'rad')."""
    if unit == "m":
        return float(value) * MM
    if unit == "rad":
        return float(value) * DEG
    return float(value)


def display_unit(unit: str) -> str:
    return {"m": "mm", "rad": "deg"}.get(unit, unit)
