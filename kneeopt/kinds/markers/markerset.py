"""The marker set file: which marker sits on which link of the leg, where, and the landmarks.

File format (TOML; positions in mm in the link's frame)::

    side = "right"                         # the leg modelled

    [segments]                             # fewest visible markers a frame needs on each link
    middle_pelvis = 3                      # (a frame with fewer is reported and left unsolved)
    right_upperleg = 3
    right_lowerleg = 3
    right_foot = 2

    [landmarks]                            # marker labels of the anatomical landmarks (ISB frames)
    right_asis = "R.ASIS"
    left_asis = "L.ASIS"
    right_psis = "R.PSIS"                  # or sacrum = "S2" in place of both PSIS
    left_psis = "L.PSIS"
    lateral_epicondyle = "R.Knee"
    medial_epicondyle = "R.Melb"
    lateral_malleolus = "R.Ankle"
    medial_malleolus = "R.Man"
    heel = "R.Heel"
    toe = ["R.MT5", "R.MT0"]               # one or more forefoot markers (their mean)

    [markers]                              # tracked markers
    "R.TH1" = { link = "right_upperleg" }  # position from the static trial
    "R.SH1" = { link = "right_lowerleg", weight = 0.5 }   # 0 to 1000 (relative)
    "X" = { link = "right_upperleg", position_mm = [10.0, -200.0, 40.0] }

Links are those of the leg (:mod:`kneeopt.leg`): ``middle_pelvis`` and ``<side>_upperleg``,
``<side>_lowerleg``, ``<side>_foot`` as example-robot-data's human model names them.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path

from ...errors import DataError
from ..registry import ProblemFileError, Table, read_problem_table

#: the largest marker weight: weights are relative (per mm of residual), and a marker 1000 times heavier than
#: the others already places its segment alone, so a larger weight is taken for a typing error
MAX_WEIGHT = 1000.0
LANDMARK_ROLES = ("right_asis", "left_asis", "right_psis", "left_psis", "sacrum", "lateral_epicondyle",
                  "medial_epicondyle", "lateral_malleolus", "medial_malleolus", "heel", "toe")
REQUIRED_LANDMARKS = ("right_asis", "left_asis", "lateral_epicondyle", "medial_epicondyle", "lateral_malleolus",
                      "medial_malleolus", "heel", "toe")


def segment_links(side: str) -> tuple[str, str, str, str]:
    """The leg's four links (pelvis, thigh, shank, foot) for a side."""
    return ("middle_pelvis", f"{side}_upperleg", f"{side}_lowerleg", f"{side}_foot")


@dataclass(frozen=True)
class MarkerSpec:
    """One tracked marker: its link, weight and position [m] in the link frame (None: from the static trial)."""

    name: str
    link: str
    weight: float = 1.0
    position_m: tuple[float, float, float] | None = None


@dataclass(frozen=True)
class MarkerSet:
    """A marker set file, read and checked."""

    side: str
    markers: tuple[MarkerSpec, ...]
    landmarks: Mapping[str, tuple[str, ...]]
    min_markers: Mapping[str, int]
    source: str = "<marker set>"

    def segments(self) -> dict[str, list[str]]:
        """Link -> its tracked marker labels."""
        out: dict[str, list[str]] = {ln: [] for ln in segment_links(self.side)}
        for m in self.markers:
            out[m.link].append(m.name)
        return out

    def min_markers_text(self) -> str:
        return ", ".join(f"{k} >= {v}" for k, v in self.min_markers.items())

    def landmark(self, role: str) -> tuple[str, ...]:
        try:
            return self.landmarks[role]
        except KeyError:
            raise DataError(f"{self.source}: landmark '{role}' is not given in [landmarks]") from None

    def labels(self) -> list[str]:
        return [m.name for m in self.markers]


def read_marker_set(path: str | Path) -> MarkerSet:
    """Read a marker set file (see the module docstring); errors name the file and the key."""
    t = read_problem_table(path)
    ms = marker_set_from_table(t)
    t.done()
    return ms


def marker_set_from_table(t: Table) -> MarkerSet:
    side = t.get("side", str, "right", choices=["right", "left"])
    links = segment_links(side)
    seg = t.table("segments")
    min_markers = {}
    for ln in links:
        min_markers[ln] = seg.integer(ln, 3, minimum=0, maximum=1000)
    seg.done()
    lm = t.table("landmarks", required=True)
    landmarks: dict[str, tuple[str, ...]] = {}
    for role in LANDMARK_ROLES:
        v = lm.get(role, (str, list), None)
        if v is None:
            continue
        labels = (v,) if isinstance(v, str) else tuple(v)
        if not labels or not all(isinstance(x, str) and x for x in labels):
            lm.fail(role, "must be a marker label or a list of marker labels")
        landmarks[role] = labels
    lm.done()
    for role in REQUIRED_LANDMARKS:
        if role not in landmarks:
            lm.fail(role, "missing; the anatomical frames need it")
    if "sacrum" not in landmarks and not ("right_psis" in landmarks and "left_psis" in landmarks):
        lm.fail("sacrum", "give either sacrum or both right_psis and left_psis")
    mt = t.table("markers", required=True)
    markers = []
    for name in mt.keys():
        m = mt.table(name)
        link = m.require("link", str, choices=list(links))
        w = m.number("weight", 1.0, minimum=0.0, maximum=MAX_WEIGHT)
        pos = None
        if "position_mm" in m:
            xyz = m.numbers("position_mm")
            if len(xyz) != 3:
                m.fail("position_mm", f"needs three numbers (x, y, z in mm), got {len(xyz)}")
            pos = (xyz[0] * 1e-3, xyz[1] * 1e-3, xyz[2] * 1e-3)
        m.done()
        markers.append(MarkerSpec(name, link, w, pos))
    mt.take_all()
    mt.done()
    if not markers:
        mt.fail("", "no markers")
    if not any(m.weight > 0 for m in markers):
        raise ProblemFileError(f"{t.source}: [markers]: every marker weighs 0: nothing to fit")
    for ln in links:
        mine = [m for m in markers if m.link == ln]
        if min_markers[ln] > 0 and mine and not any(m.weight > 0 for m in mine):
            raise ProblemFileError(f"{t.source}: [markers]: every marker of {ln} ({', '.join(m.name for m in mine)}) "
                                   f"weighs 0, but a frame needs {min_markers[ln]} of them to place it")
    return MarkerSet(side, tuple(markers), landmarks, min_markers, str(t.source))
