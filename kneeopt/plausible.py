"""What a body can be: the plausible ranges of the lengths a marker trial, a leg and a knee imply, and the
checks that refuse a value a person's unit made wrong.

A file declares its unit (a TRC's ``Units``, a C3D's ``POINT:UNITS``, a mechanism's metres); the numbers it
holds may be in another one. Every check here takes a value as the declared unit makes it [m], compares it
with a range a human body allows (:data:`RANGES`, each with its reason; docs/markers.md lists them), and
refuses a value outside it with :class:`ImplausibleError`: one line naming the file, the value, the unit the
file declared and, where the numbers read in another length unit would be plausible, that unit::

    trial.trc: thigh 390,677 mm with the unit it declares (m); a thigh is 150 to 750 mm: is the file in mm
    rather than m?

The ranges are wide on purpose (a child's leg to a tall adult's, skin and marker radius included): they are
there to catch a factor of 10 or 1000, not to judge a subject.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from .errors import DataError

#: metres per unit, the length units a marker file may declare (one spelling each)
UNIT_SCALE = {"mm": 1e-3, "cm": 1e-2, "dm": 1e-1, "m": 1.0}
#: the order in which a refusal suggests another unit: mm and m, the units of TRC and C3D files, first
UNIT_PREFERENCE = ("mm", "m", "cm", "dm")
#: other spellings of those units
UNIT_ALIASES = {"millimeters": "mm", "millimetres": "mm", "meters": "m", "metres": "m"}


class ImplausibleError(DataError):
    """A value no human body can have with the unit its file declares."""


@dataclass(frozen=True)
class PlausibleRange:
    """A closed interval [low, high] of a length [m] and why it bounds what a body can be.

    Attributes
    ----------
    quantity : str
        What is bounded, in words ("a thigh").
    low, high : float
        Bounds [m], inclusive.
    reason : str
        The source or the reasoning of the bounds.
    """

    quantity: str
    low: float
    high: float
    reason: str

    def holds(self, value_m: float) -> bool:
        """True when ``value_m`` [m] is finite and within [low, high]."""
        return math.isfinite(value_m) and self.low <= value_m <= self.high

    def text(self) -> str:
        """``"a thigh is 150 to 750 mm"``."""
        return f"{self.quantity} is {mm_text(self.low)} to {mm_text(self.high)} mm"


#: the plausible ranges, by name; docs/markers.md gives the same table
RANGES: dict[str, PlausibleRange] = {
    "thigh": PlausibleRange(
        "a thigh (hip centre to knee centre)", 0.15, 0.75,
        "Drillis and Contini (1966): thigh 0.245 of stature, for statures 0.8 to 2.3 m: 196 to 564 mm, widened"),
    "shank": PlausibleRange(
        "a shank (knee centre to ankle centre)", 0.15, 0.75,
        "Drillis and Contini (1966): shank 0.246 of stature, for statures 0.8 to 2.3 m: 197 to 566 mm, widened"),
    "epicondyles": PlausibleRange(
        "the epicondyle markers' distance", 0.04, 0.30,
        "femoral bi-epicondylar breadth 60 to 110 mm, plus skin and two marker radii; the JAM static trial: 171 mm"),
    "asis": PlausibleRange(
        "the distance of the two ASIS markers", 0.10, 0.45,
        "bi-spinous breadth of children to large adults 150 to 300 mm, plus skin and markers"),
    "malleoli": PlausibleRange(
        "the malleolus markers' distance", 0.03, 0.20,
        "bimalleolar breadth 50 to 90 mm, plus skin and two marker radii"),
    "frame_span": PlausibleRange(
        "the span of one frame's markers", 0.01, 5.0,
        "two markers at least a marker's diameter (9 mm and up) apart; a person's markers, arms raised, span some "
        "2.5 m (the three real captures here: 1.36 to 1.48 m)"),
    "marker_reach_end": PlausibleRange(
        "a pelvis or foot marker's distance from mid-ASIS or the ankle centre", 0.0, 0.40,
        "a pelvis is some 300 mm deep and wide with its markers, "
        "a foot 300 mm long"),
    "knee_translation": PlausibleRange(
        "the distance between the femur's and the tibia's anatomical origins", 0.0, 0.15,
        "both origins lie in the knee; the shipped mechanisms keep them 0 to 57 mm apart"),
    "knee_displacement": PlausibleRange(
        "the knee's translation from the static pose", 0.0, 0.15,
        "tibio-femoral translations in vivo stay within some 20 mm; a femur 150 mm off its tibia is dislocated"),
    "marker_rms": PlausibleRange(
        "a fit's marker RMS", 0.0, 0.06,
        "skin markers move on their bones by up to some 30 mm (Leardini et al. 2005, Gait Posture 21:212): a fit "
        "whose markers miss their model by twice that on average is not a fit of this leg"),
    "marker_rms_one": PlausibleRange(
        "one marker's RMS over a fit", 0.0, 0.10,
        "as the fit's RMS, for a single marker: a marker 100 mm from its model is off its segment"),
}

#: a marker of the thigh or the shank is within the segment's length and this of the segment's origin (the knee
#: centre) [m]: a thigh's girth, marker and skin included
MARKER_REACH_MARGIN_M = 0.15
#: the ratio of a trial's marker distances on one segment to the calibrated leg's that a rigid-enough cluster allows
CLUSTER_RATIO = (0.5, 2.0)
#: pairs of markers closer than this on the leg [m] do not enter the ratio (soft tissue moves them by as much)
CLUSTER_PAIR_MIN_M = 0.05


def mm_text(value_m: float) -> str:
    """A length [m] in mm for a message: ``390,677`` or ``0.39`` or ``12.5``."""
    v = value_m * 1e3
    if not math.isfinite(v):
        return str(v)
    if abs(v) >= 1000:
        return f"{v:,.0f}"
    if abs(v) >= 10:
        return f"{v:.1f}".rstrip("0").rstrip(".")
    return f"{v:.3g}"


def ratio_text(ratio: float) -> str:
    """A ratio for a message: ``1,000`` or ``12.5`` or ``0.1``."""
    if math.isfinite(ratio) and abs(ratio) >= 100:
        return f"{ratio:,.0f}"
    return f"{ratio:.3g}"


def canonical_unit(unit: str) -> str | None:
    """``"mm"``, ``"cm"``, ``"dm"`` or ``"m"`` for a unit's spelling (None when it is not a length unit)."""
    u = unit.strip().lower()
    u = UNIT_ALIASES.get(u, u)
    return u if u in UNIT_SCALE else None


def likely_units(ratio: float, declared: str) -> list[str]:
    """The length units other than ``declared`` under which a quantity that is ``ratio`` times too large reads
    as plausible: those whose scale over the declared one is within a factor of 2 of ``1 / ratio``."""
    d = canonical_unit(declared)
    if d is None or not (math.isfinite(ratio) and ratio > 0):
        return []
    out = []
    for u, s in UNIT_SCALE.items():
        if u == d:
            continue
        f = s / UNIT_SCALE[d]  # what the quantity becomes when the numbers are in u
        if 0.5 <= f * ratio <= 2.0:
            out.append(u)
    return out


def unit_for_range(value_m: float, declared: str, rng: PlausibleRange) -> str | None:
    """The length unit (other than ``declared``) in which the file's numbers give a value within ``rng``: the
    first that does of :data:`UNIT_PREFERENCE` (the units files are written in most); None when none does."""
    d = canonical_unit(declared)
    if d is None or not (math.isfinite(value_m) and value_m > 0):
        return None
    for u in UNIT_PREFERENCE:
        if u != d and rng.holds(value_m * UNIT_SCALE[u] / UNIT_SCALE[d]):
            return u
    return None


def implausible_length(source: str, what: str, value_m: float, declared: str, rng: PlausibleRange) -> str:
    """The refusal's line for a length outside ``rng`` (see the module docstring)."""
    head = f"{source}: {what} {mm_text(value_m)} mm with the unit it declares ({declared}); {rng.text()}"
    u = unit_for_range(value_m, declared, rng)
    return head + (f": is the file in {u} rather than {declared}?" if u else "")


def check_length(source: str, what: str, value_m: float, declared: str, rng: PlausibleRange | str) -> None:
    """Refuse ``value_m`` [m] (what ``source``'s numbers give with its ``declared`` unit) outside ``rng`` (a
    :class:`PlausibleRange` or a name of :data:`RANGES`).

    Raises
    ------
    ImplausibleError
        Naming the file, the quantity, the value in mm, the declared unit and a likely unit.
    """
    r = RANGES[rng] if isinstance(rng, str) else rng
    if not r.holds(value_m):
        raise ImplausibleError(implausible_length(source, what, value_m, declared, r))


def check_ratio(source: str, what: str, ratio: float, declared: str, bounds: tuple[float, float] = CLUSTER_RATIO,
                against: str = "") -> None:
    """Refuse a ratio (a file's lengths over lengths known otherwise, ``against``) outside ``bounds``.

    Raises
    ------
    ImplausibleError
        ``"walk.trc: with the unit it declares (m), the right_upperleg markers lie 1,000 times as far apart as on
        the leg calibrated on static.trc (median over pairs and frames); ...: is the file in mm rather than m?"``.
    """
    if math.isfinite(ratio) and bounds[0] <= ratio <= bounds[1]:
        return
    units = likely_units(ratio, declared)
    line = (f"{source}: with the unit it declares ({declared}), {what} {ratio_text(ratio)} times as far apart as "
            f"{against}; a rigid-enough cluster gives {bounds[0]:g} to {bounds[1]:g}")
    raise ImplausibleError(line + (f": is the file in {units[0]} rather than {declared}?" if units else ""))


__all__ = ["CLUSTER_PAIR_MIN_M", "CLUSTER_RATIO", "ImplausibleError", "MARKER_REACH_MARGIN_M", "PlausibleRange", "RANGES", "UNIT_PREFERENCE", "UNIT_SCALE",
           "canonical_unit", "check_length", "check_ratio", "implausible_length", "likely_units", "mm_text", "ratio_text",
           "unit_for_range"]
