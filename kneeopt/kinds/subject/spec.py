"""The file spec of a 'subject' problem: surfaces, ligaments, the measured motion, the contact and check settings."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from ...surfaces.mesh import UNITS_M
from ..registry import Table

SIDES = ("right", "left")
FIBRES_DEFAULT = ("ACL", "PCL", "MCL")
MOTION_FORMATS = ("sto",)


@dataclass(frozen=True)
class SurfacesSpec:
    """Mesh files [their declared unit] in the femur's and the tibia's body frames; bones are drawn only."""

    unit: str
    femur_cartilage: Path
    tibia_cartilage: Path
    femur_bone: Path | None
    tibia_bone: Path | None


@dataclass(frozen=True)
class SubjectSpec:
    """A validated 'subject' problem (SI inside: metres, radians)."""

    name: str
    source: Path
    femur: str
    tibia: str
    side: str
    surfaces: SurfacesSpec
    ligaments: Path
    fibres: tuple[str, ...]
    motion: Path
    contact_distance: float  # [m]
    region_sizes: tuple[float, ...]  # [m], the contact distances of the fit-against-size table
    check_flexion: tuple[float, float, float]  # start, stop, step [rad]
    calibration_bound: float  # [m], of every geometric parameter from its anatomical value


def load_subject_table(t: Table, source: Path) -> SubjectSpec:
    """Read and validate a 'subject' problem file (called by the registry), one table at a time."""
    name: str = t.get("name", str, Path(source).stem)
    femur: str = t.get("femur", str, "femur_distal_r")
    tibia: str = t.get("tibia", str, "tibia_proximal_r")
    if femur == tibia:
        t.fail("tibia", f"the femur and the tibia must be two bodies, both are '{femur}'")
    from ...model.mirror import side_of_bodies

    of_bodies = side_of_bodies(femur, tibia)  # OpenSim's _r / _l
    side: str = t.get("side", str, of_bodies or "right", SIDES)
    if of_bodies is not None and side != of_bodies:
        t.fail("side", f"'{side}', but the bodies {femur} and {tibia} are those of a {of_bodies} knee: her meshes, "
                       f"ligaments and motion would be read on the other side (medial taken for lateral)")
    surfaces = _surfaces(t.table("surfaces", required=True))
    lt = t.table("ligaments", required=True)
    ligaments = lt.path_value("file")
    fibres = tuple(lt.get("fibres", list, list(FIBRES_DEFAULT)))
    if len(fibres) != 3 or len(set(fibres)) != 3 or not all(isinstance(f, str) for f in fibres):
        lt.fail("fibres", f"the Sancisi form has three fibres: three different ligament names, not {list(fibres)}")
    lt.done()
    mt = t.table("motion", required=True)
    mt.get("format", str, "sto", MOTION_FORMATS)
    motion = mt.path_value("file")
    mt.done()
    ct = t.table("contact")
    distance = ct.number("distance_mm", 2.0, minimum=0.1, maximum=10.0) * 1e-3
    sizes = tuple(v * 1e-3 for v in ct.numbers("region_sizes_mm", [1.0, 2.0, 3.0, 4.0]))
    if not sizes or any(not 0.1e-3 <= s <= 10e-3 for s in sizes):
        ct.fail("region_sizes_mm", "each size must lie in 0.1..10 mm")
    ct.done()
    ch = t.table("check")
    start = ch.number("flexion_start_deg", 0.0, minimum=-30.0, maximum=170.0)
    stop = ch.number("flexion_stop_deg", 120.0, minimum=-30.0, maximum=170.0)
    step = ch.number("flexion_step_deg", 2.0, minimum=0.1, maximum=30.0)
    if stop <= start:
        ch.fail("flexion_stop_deg", f"{stop:g} deg must be above flexion_start_deg {start:g} deg")
    ch.done()
    cal = t.table("calibration")
    bound = cal.number("bound_mm", 5.0, minimum=0.1, maximum=50.0) * 1e-3
    cal.done()
    t.done()
    deg = 3.141592653589793 / 180.0
    return SubjectSpec(name, Path(source), femur, tibia, side, surfaces, ligaments, fibres, motion, distance, sizes,
                       (start * deg, stop * deg, step * deg), bound)


def _surfaces(t: Table) -> SurfacesSpec:
    unit: str = t.require("unit", str, tuple(UNITS_M))
    spec = SurfacesSpec(unit, t.path_value("femur_cartilage"), t.path_value("tibia_cartilage"),
                        t.path_value("femur_bone", None), t.path_value("tibia_bone", None))
    t.done()
    return spec
