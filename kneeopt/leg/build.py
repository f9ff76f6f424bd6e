"""The leg as one mechanism file: pelvis, thigh, shank and foot with a kneeopt knee between thigh and shank.

The kinematic tree is rooted at the knee mechanism's own root link (its fixed body as the file gives
it, e.g. the tibia of seed 000's spherical knee or the femur of seed 001's 4-DoF knee), hung from
the ground by a ``floating`` joint; the mechanism's joints and closures enter unchanged. The thigh is
fixed to the mechanism's femur and the shank to its tibia, the pelvis turns on the thigh about the
hip centre and the foot on the shank about the ankle centre (spherical joints, as ``<pivot>``
between named points). So the pelvis is a free body, as the whole leg is: six degrees of freedom
of the root, three at the hip, the knee mechanism's own, three at the ankle.

Markers are named points on their links; the knee's anatomy is that of the thigh and shank link
frames (ISB-like, :mod:`kneeopt.leg.anatomy`), so the mechanism's Grood-Suntay angles are anatomical
knee angles whatever frames the mechanism file uses for its bones.
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from collections.abc import Mapping
from dataclasses import dataclass, field

import numpy as np
import numpy.typing as npt

from ..errors import DataError
from ..geometry import Anatomy
from ..geometry.rotations import FloatArray, rpy_from_matrix
from ..model.mechanism import Mechanism

GROUND = "ground"
ROOT_JOINT = "leg_root"


@dataclass(frozen=True)
class LegGeometry:
    """Where the leg's joints and the knee mechanism sit, SI, in the leg's (anatomical) link frames.

    Attributes
    ----------
    side : str
    hip_in_pelvis, hip_in_thigh, ankle_in_shank, ankle_in_foot : (3,) arrays [m]
    T_thigh_femur, T_shank_tibia : (4, 4) arrays
        The knee mechanism's femur and tibia frames in the thigh and shank frames.
    markers : dict[str, tuple[str, (3,) array]]
        Marker -> (link, position [m] in the link frame).
    visuals : dict[str, str]
        Link -> ``<visual>`` XML (meshes of the human model, placed and scaled to the subject).
    """

    side: str
    hip_in_pelvis: FloatArray
    hip_in_thigh: FloatArray
    ankle_in_shank: FloatArray
    ankle_in_foot: FloatArray
    T_thigh_femur: FloatArray
    T_shank_tibia: FloatArray
    markers: Mapping[str, tuple[str, FloatArray]]
    visuals: Mapping[str, str] = field(default_factory=dict)

    @property
    def links(self) -> tuple[str, str, str, str]:
        s = self.side
        return ("middle_pelvis", f"{s}_upperleg", f"{s}_lowerleg", f"{s}_foot")


def _f(v: float) -> str:
    return format(float(v), ".17g")


def _xyz(v: npt.ArrayLike) -> str:
    return " ".join(_f(x) for x in np.asarray(v, dtype=float).reshape(-1))


def _origin(T: FloatArray) -> str:
    return f'<origin xyz="{_xyz(T[:3, 3])}" rpy="{_xyz(rpy_from_matrix(T[:3, :3]))}"/>'


def marker_parameter_prefix(name: str) -> str:
    """The parameter prefix of marker ``name``'s coordinates (``mk_<name>`` with non-word characters as _)."""
    return "mk_" + "".join(c if c.isalnum() else "_" for c in name)


def leg_urdf(knee_text: str, knee: Mechanism, geometry: LegGeometry, name: str = "leg") -> str:
    """The leg's URDF text (with the knee's ``<kneeopt>`` elements and the leg's points).

    Parameters
    ----------
    knee_text : str
        The knee mechanism file's text (its links, joints and closure elements are copied).
    knee : Mechanism
        The same file, loaded (for its root link and its bones).
    geometry : LegGeometry
    """
    g = geometry
    pelvis, thigh, shank, foot = g.links
    femur, tibia = knee_anatomy(knee).femur, knee_anatomy(knee).tibia
    root = ET.fromstring(knee_text)
    knee_links = [str(el.get("name")) for el in root.findall("link")]
    clash = sorted(set(knee_links) & {GROUND, *g.links})
    if clash:
        raise DataError(f"{knee.source}: link name(s) {', '.join(clash)} of the knee are the leg's own; rename them")
    out = ['<?xml version="1.0"?>', f'<robot name="{name}">', f'  <link name="{GROUND}"/>']
    for ln in g.links:
        vis = g.visuals.get(ln, "")
        out.append(f'  <link name="{ln}">{vis}</link>')
    for el in root.findall("link"):
        out.append("  " + ET.tostring(el, encoding="unicode").strip())
    out.append(f'  <joint name="{ROOT_JOINT}" type="floating"><parent link="{GROUND}"/>'
               f'<child link="{knee.root_link}"/></joint>')
    for el in root.findall("joint"):
        out.append("  " + ET.tostring(el, encoding="unicode").strip())
    T_femur_thigh = np.asarray(np.linalg.inv(g.T_thigh_femur), dtype=np.float64)
    T_tibia_shank = np.asarray(np.linalg.inv(g.T_shank_tibia), dtype=np.float64)
    out.append(f'  <joint name="{thigh}_on_femur" type="fixed"><parent link="{femur}"/><child link="{thigh}"/>'
               f'{_origin(T_femur_thigh)}</joint>')
    out.append(f'  <joint name="{shank}_on_tibia" type="fixed"><parent link="{tibia}"/><child link="{shank}"/>'
               f'{_origin(T_tibia_shank)}</joint>')
    out.append(f'  <joint name="hip" type="spherical"><parent link="{thigh}"/><child link="{pelvis}"/>'
               '<pivot parent_point="hip_thigh" child_point="hip_pelvis"/></joint>')
    out.append(f'  <joint name="ankle" type="spherical"><parent link="{shank}"/><child link="{foot}"/>'
               '<pivot parent_point="ankle_shank" child_point="ankle_foot"/></joint>')
    kel = root.find("kneeopt")
    out.append(f'  <kneeopt version="1" fixed="{shank}" moving="{thigh}" femur="{thigh}" tibia="{shank}" '
               f'side="{g.side}">')
    if kel is not None:
        for el in kel:
            if isinstance(el.tag, str) and el.tag != "bone":
                out.append("    " + ET.tostring(el, encoding="unicode").strip())
    for pname, link, xyz in (("hip_thigh", thigh, g.hip_in_thigh), ("hip_pelvis", pelvis, g.hip_in_pelvis),
                             ("ankle_shank", shank, g.ankle_in_shank), ("ankle_foot", foot, g.ankle_in_foot)):
        out.append(f'    <point name="{pname}" link="{link}" xyz="{_xyz(xyz)}"/>')
    for mname, (link, xyz) in g.markers.items():
        if link not in g.links:
            raise DataError(f"marker '{mname}' is on link '{link}', not a link of the leg; valid: {', '.join(g.links)}")
        esc = mname.replace("&", "&amp;").replace('"', "&quot;").replace("<", "&lt;")
        out.append(f'    <point name="{esc}" link="{link}" xyz="{_xyz(xyz)}" param="{marker_parameter_prefix(mname)}"/>')
    out.append("  </kneeopt>")
    out.append("</robot>")
    return "\n".join(out) + "\n"


def knee_anatomy(mech: Mechanism) -> Anatomy:
    """A mechanism's anatomy (always set once the mechanism is built)."""
    if mech.anatomy is None:  # pragma: no cover - Mechanism.__post_init__ sets it
        raise DataError(f"{mech.source}: the mechanism names no femur and tibia")
    return mech.anatomy


def knee_of_side(knee_text: str, knee: Mechanism, side: str, leg: str) -> tuple[str, Mechanism]:
    """The knee's file text and mechanism for a leg of ``side``: as given when the knee is of that side, else
    its mirror (:func:`kneeopt.model.mirror.mechanism_for_side`, one warning line saying so); ``leg`` names the
    leg for the message. A knee that cannot be mirrored is refused (ModelError, naming the element)."""
    from ..model.mirror import mechanism_for_side
    from ..model.urdf import mechanism_to_urdf, parse_mechanism

    mirrored = mechanism_for_side(knee, side, leg)
    if mirrored is knee:
        return knee_text, knee
    text = mechanism_to_urdf(mirrored)
    return text, parse_mechanism(text, str(mirrored.source))


def hinge_knee_text(name: str = "hinge_knee", side: str = "right") -> str:
    """A hinge knee of ``side``: the femur turns on the tibia about the tibia frame's z axis (to the subject's
    right) through the origin; the joint angle is the Grood-Suntay flexion on either side."""
    if side not in ("right", "left"):
        raise DataError(f"knee side '{side}' is not valid; valid: right, left")
    return (f'<?xml version="1.0"?>\n<robot name="{name}">\n  <link name="tibia"/>\n  <link name="femur"/>\n'
            '  <joint name="knee" type="revolute"><parent link="tibia"/><child link="femur"/>'
            '<axis xyz="0 0 1"/><limit lower="-0.5" upper="2.6"/></joint>\n'
            f'  <kneeopt version="1" fixed="tibia" moving="femur" femur="femur" tibia="tibia" side="{side}"/>\n'
            '</robot>\n')


__all__ = ["GROUND", "LegGeometry", "ROOT_JOINT", "hinge_knee_text", "knee_anatomy", "knee_of_side", "leg_urdf",
           "marker_parameter_prefix"]
