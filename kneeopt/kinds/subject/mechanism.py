"""The subject's knee written as a mechanism file in the zoo's Sancisi form: two sphere-on-plane contacts (the
fitted condyle spheres on the fitted plateau planes) and three fixed-length fibres (the isometric ones), the tibia
fixed, the femur floating; links named as the meshes' body frames, so that poses compare with the MRI's as they are.

At the reference pose (the measured pose of least flexion) every closure holds exactly: each fibre's length is
its length there, and each plateau plane is moved along its normal until its sphere touches it there (the shift is
reported: it is how far the fitted surfaces are from touching in the measured pose).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ...geometry.rotations import rpy_from_matrix
from ...surfaces.mesh import FloatArray
from .anatomy import CompartmentFit, Fibre

_SHORT = {"medial": "med", "lateral": "lat"}


@dataclass(frozen=True)
class Contact:
    """A sphere-on-plane contact of the mechanism: the fit, and the plane point as written (moved by ``shift``
    [m] along the normal so that the sphere touches the plane at the reference pose)."""

    fit: CompartmentFit
    plane_point: FloatArray
    shift: float


def contacts_at_reference(fits: Sequence[CompartmentFit], T_ref: FloatArray) -> list[Contact]:
    """Each fit's plane moved along its normal so that ``n . (C - P) = r`` at the reference pose ``T_ref``
    (the femur in the tibia frame, 4x4 [m])."""
    out = []
    for f in fits:
        c = T_ref[:3, :3] @ f.centre + T_ref[:3, 3]
        shift = float(f.normal @ (c - f.plane_point) - f.radius)  # > 0: the sphere stands above the plane
        out.append(Contact(f, f.plane_point + shift * f.normal, shift))
    return out


def _v(x: FloatArray) -> str:
    return " ".join(format(float(v), ".15g") for v in x)


def subject_urdf(name: str, femur: str, tibia: str, side: str, T_ref: FloatArray, contacts: Sequence[Contact],
                 fibres: Sequence[Fibre], meshes: Mapping[str, Sequence[Path]] | None = None,
                 comment: str = "") -> str:
    """The URDF text of the subject's knee (SI).

    ``meshes`` maps a body name to the mesh files drawn as its visuals (absolute paths)."""
    meshes = meshes or {}

    def link(body: str) -> str:
        files = meshes.get(body, ())
        if not files:
            return f'  <link name="{body}"/>\n'
        vis = "".join(f'    <visual><geometry><mesh filename="{Path(f).resolve()}"/></geometry></visual>\n'
                      for f in files)
        return f'  <link name="{body}">\n{vis}  </link>\n'

    out = ['<?xml version="1.0"?>\n']
    if comment:  # XML comments may not hold "--"
        lines = comment.replace("--", "- -").strip().splitlines()
        out.append("<!--\n" + "\n".join("  " + line for line in lines) + "\n-->\n")
    out.append(f'<robot name="{name}">\n')
    out.append(link(tibia))
    out.append(link(femur))
    out.append(f'  <joint name="femur_free" type="floating">\n    <parent link="{tibia}"/>\n    <child link="{femur}"/>\n'
               f'    <origin xyz="{_v(T_ref[:3, 3])}" rpy="{_v(rpy_from_matrix(T_ref[:3, :3]))}"/>\n  </joint>\n')
    out.append(f'  <kneeopt version="1" fixed="{tibia}" moving="{femur}" femur="{femur}" tibia="{tibia}" side="{side}">\n')
    for c in contacts:
        s = _SHORT[c.fit.compartment]
        out.append(f'    <point name="C_{s}" link="{femur}" xyz="{_v(c.fit.centre)}"/>\n')
        out.append(f'    <point name="P_{s}" link="{tibia}" xyz="{_v(c.plane_point)}"/>\n')
    for fb in fibres:
        out.append(f'    <point name="{fb.ligament}_f" link="{femur}" xyz="{_v(fb.femur_point)}"/>\n')
        out.append(f'    <point name="{fb.ligament}_t" link="{tibia}" xyz="{_v(fb.tibia_point)}"/>\n')
    for c in contacts:
        s = _SHORT[c.fit.compartment]
        out.append(f'    <closure name="{c.fit.compartment}" type="sphere_plane" sphere="C_{s}" '
                   f'radius="{format(c.fit.radius, ".15g")}" plane_point="P_{s}" normal="{_v(c.fit.normal)}"/>\n')
    for fb in fibres:
        L = float(np.linalg.norm(T_ref[:3, :3] @ fb.femur_point + T_ref[:3, 3] - fb.tibia_point))
        out.append(f'    <closure name="{fb.ligament}" type="distance" point1="{fb.ligament}_f" '
                   f'point2="{fb.ligament}_t" length="{format(L, ".15g")}"/>\n')
    out.append("  </kneeopt>\n</robot>\n")
    return "".join(out)
