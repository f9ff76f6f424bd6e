"""The 4-DoF knee of seed 001 (Arredondo Soto 2019, chapter 6): tables, mechanism files, configurations.

Two femoral spheres (radius ``r`` = 25 mm, centres 60 mm apart) roll and slide on a
tibial plane; the RRPP chain ``theta1, theta2, p1, p2`` (Eq. 6.6-6.9) describes the same
motion. Four SPS chains (spherical at the femoral insertion ``A_i``, prismatic, spherical
at the tibial insertion ``B_i``) model the ACL, PCL, MCL and LCL; their lengths are the
probes ``ACL, PCL, MCL, LCL``. The femur is fixed, the tibia moves.

The thesis's frames (section 6.1.1, Table 6.1) are not ISB's: y points along gravity in the
standing leg (distally: the tibia origin is 2r along +y of the femur frame at full extension),
z laterally (the lateral sphere ``C_L`` and the LCL's insertions at +z), and x, normal to the
coronal plane, anteriorly (``theta1 > 0``, about z, is flexion). That right-handed set is a left
knee's, so the files declare ``side="left"`` and each bone's axes
(``anterior="x" proximal="-y" lateral="z"``); their anatomical flexion is ``theta1`` exactly.

Each SPS chain is written as a spherical joint at ``A_i`` (a ``<pivot>``), a prismatic
joint ``<lig>_length`` along the chain, and a coincidence closure of the chain's end with
``B_i``: the second spherical pair cuts the loop. Its reference orientation points the
chain from ``A_i`` to ``B_i`` at full extension, and the prismatic coordinate is zero
there, so the zero configuration is assembled exactly at full extension.

Table 6.3 (the initial insertion points) did not survive in the source text; the
shipped files use Table 6.6's adjusted points.
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import ArrayLike

from ...errors import DataError, UnknownNameError
from ...io.tables import column_index, numeric_column, read_table
from ...paths import project_data_file
from ...units import MM
from .dh import rrpp_pose

if TYPE_CHECKING:
    from ...model import Mechanism

LIGAMENTS = ("ACL", "PCL", "MCL", "LCL")
RRPP_JOINTS = ("theta1", "theta2", "p1", "p2")

#: Table 6.1 / section 6.1.1: sphere radius and centre separation [m]
RADIUS = 25.0 * MM
SEPARATION = 60.0 * MM


@dataclass(frozen=True)
class Insertions:
    """Insertion points of the four ligaments [m].

    Attributes
    ----------
    femur : dict[str, (3,) array]
        ``A_i`` in the femur frame, by ligament name.
    tibia : dict[str, (3,) array]
        ``B_i`` in the tibia frame, by ligament name.
    """

    femur: dict[str, np.ndarray]
    tibia: dict[str, np.ndarray]

    def __post_init__(self) -> None:
        for role, d in (("femur", self.femur), ("tibia", self.tibia)):
            for name in d:
                if name not in LIGAMENTS:
                    raise UnknownNameError("ligament", name, LIGAMENTS)
            missing = [n for n in LIGAMENTS if n not in d]
            if missing:
                raise DataError(f"{role} insertion points missing for {', '.join(missing)}")

    def with_point(self, ligament: str, femur: ArrayLike | None = None, tibia: ArrayLike | None = None) -> Insertions:
        f, t = dict(self.femur), dict(self.tibia)
        if femur is not None:
            f[ligament] = np.asarray(femur, dtype=float)
        if tibia is not None:
            t[ligament] = np.asarray(tibia, dtype=float)
        return Insertions(f, t)

    def to_display(self) -> dict[str, dict[str, list[float]]]:
        """``{lig: {'femur_point_mm': [...], 'tibia_point_mm': [...]}}``."""
        return {n: {"femur_point_mm": (self.femur[n] / MM).tolist(), "tibia_point_mm": (self.tibia[n] / MM).tolist()}
                for n in LIGAMENTS}


def table_6_6(path: str | os.PathLike[str] | None = None) -> Insertions:
    """Table 6.6's adjusted insertion points (from ``data/arredondo2019_table6_6_insertions.csv``) [m]."""
    path = Path(path) if path else project_data_file("arredondo2019_table6_6_insertions.csv")
    header, rows = read_table(path, "insertion table")
    names = [r[column_index(path, header, "ligament", "insertion table")].strip() for r in rows]
    cols = {f"{b}_{k}_mm": numeric_column(path, header, rows, f"{b}_{k}_mm", "insertion table") * MM
            for b in ("femur", "tibia") for k in "xyz"}
    fem = {n: np.array([cols[f"femur_{k}_mm"][i] for k in "xyz"]) for i, n in enumerate(names)}
    tib = {n: np.array([cols[f"tibia_{k}_mm"][i] for k in "xyz"]) for i, n in enumerate(names)}
    return Insertions(fem, tib)


@dataclass(frozen=True)
class PrescribedCurves:
    """Prescribed ligament lengths ``L*(theta)`` as polynomials (Table 6.5).

    Attributes
    ----------
    coefficients : dict[str, (7,) array]
        Highest power first (theta^6 ... theta^0), for theta in deg and L* in mm.
    """

    coefficients: dict[str, np.ndarray]

    def length(self, ligament: str, flexion_rad: ArrayLike) -> np.ndarray:
        """``L*`` [m] at flexion angles [rad] (the polynomials take degrees and give mm)."""
        if ligament not in self.coefficients:
            raise UnknownNameError("ligament", ligament, list(self.coefficients))
        theta_deg = np.degrees(np.asarray(flexion_rad, dtype=float))
        lengths: np.ndarray = np.polyval(self.coefficients[ligament], theta_deg) * MM
        return lengths


def table_6_5(path: str | os.PathLike[str] | None = None) -> PrescribedCurves:
    """Table 6.5's prescribed polynomials (from ``data/arredondo2019_table6_5_prescribed.csv``)."""
    path = Path(path) if path else project_data_file("arredondo2019_table6_5_prescribed.csv")
    header, rows = read_table(path, "polynomial table")
    names = [r[column_index(path, header, "ligament", "polynomial table")].strip() for r in rows]
    c = np.column_stack([numeric_column(path, header, rows, f"c{k}", "polynomial table") for k in range(6, -1, -1)])
    coef = {n: c[i] for i, n in enumerate(names)}
    return PrescribedCurves(coef)


# ------------------------------------------------------------------ mechanism files


def _f(v: float) -> str:
    v = float(v)
    return "0" if v == 0 else repr(v)


def _xyz(v: ArrayLike) -> str:
    return " ".join(_f(x) for x in np.asarray(v, dtype=float))


def knee4dof_urdf(insertions: Insertions | None = None, *, free_tibia: bool = False, radius: float = RADIUS,
                  separation: float = SEPARATION, sps_chains: bool = True, name: str | None = None) -> str:
    """URDF text of the RRPP+4-SPS knee (or, with ``free_tibia``, the tibia free with two sphere-plane closures).

    Parameters
    ----------
    insertions : Insertions, optional
        Ligament insertion points [m]; default Table 6.6.
    free_tibia : bool
        False: the RRPP chain ``theta1, theta2, p1, p2`` (zero at full extension). True: a floating
        tibia held by the sphere-on-plane closures ``medial`` and ``lateral``.
    radius, separation : float
        Sphere radius and distance between the sphere centres [m] (Table 6.1: 25 and 60 mm).
    sps_chains : bool
        False leaves out the SPS chains' joints and closures and keeps only the insertion points
        and the length probes: the tibia's motion is the same, with four coordinates instead of 20.
    """
    ins = insertions or table_6_6()
    r, h = float(radius), float(separation) / 2
    name = name or ("arredondo2019_free_tibia" if free_tibia else "arredondo2019_rrpp_4sps")
    chains = _sps_chains(ins, r)
    out = _urdf_comment(r, h, free_tibia, sps_chains)
    out.append(f'<robot name="{name}">')
    out.append('  <link name="femur"/>')
    out.append('  <link name="tibia"/>')
    out += _urdf_floating_tibia(r) if free_tibia else _urdf_rrpp_chain(r)
    if sps_chains:
        for chain in chains:
            out += _urdf_sps_joints(chain)
    out += _urdf_kneeopt_block(ins, chains, r, h, free_tibia, sps_chains)
    out.append("</robot>")
    return "\n".join(out) + "\n"


@dataclass(frozen=True)
class _SpsChain:
    """One SPS chain at full extension: its ligament, length ``L0`` [m] and the yaw and pitch [rad] that
    point the chain's x axis from ``A_i`` to ``B_i``."""

    ligament: str
    length: float
    yaw: float
    pitch: float


def _sps_chains(ins: Insertions, r: float) -> list[_SpsChain]:
    """The four SPS chains at full extension (refuses insertion points that coincide there)."""
    T0 = rrpp_pose(0.0, 0.0, 0.0, 0.0, r)  # T_femur_tibia at full extension
    chains = []
    for lig in LIGAMENTS:
        a = np.asarray(ins.femur[lig], dtype=float)
        b_f = T0[:3, :3] @ np.asarray(ins.tibia[lig], dtype=float) + T0[:3, 3]
        d = b_f - a
        L0 = float(np.linalg.norm(d))
        if L0 < 1e-6:
            raise DataError(f"ligament {lig}: insertion points coincide at full extension")
        u = d / L0
        chains.append(_SpsChain(lig, L0, float(np.arctan2(u[1], u[0])), float(np.arctan2(-u[2], np.hypot(u[0], u[1])))))
    return chains


def _urdf_comment(r: float, h: float, free_tibia: bool, sps_chains: bool) -> list[str]:
    """The XML declaration and the comment that says what the file is."""
    return [
        '<?xml version="1.0"?>',
        "<!--",
        "  The 4-DoF knee of Arredondo Soto (2019), chapter 6: femur fixed, tibia moving; spheres of radius",
        f"  {r / MM:g} mm, centres {2 * h / MM:g} mm apart, on the tibia plane (Table 6.1); "
        + ("a floating tibia held by two sphere-on-plane closures." if free_tibia else
           "the RRPP chain theta1, theta2, p1, p2 of Table 6.4 / Eq. 6.6, all zero at full extension."),
        "  " + ("SPS chains ACL, PCL, MCL, LCL: spherical at A_i, prismatic <lig>_length, closure at B_i."
                if sps_chains else "Ligaments as length probes only (no SPS joints)."),
        "  Insertion points: Table 6.6 unless given (Table 6.3 did not survive in the source text).",
        "  Written by kneeopt.kinds.knee4dof.model.knee4dof_urdf; SI units.",
        "-->",
    ]


def _urdf_floating_tibia(r: float) -> list[str]:
    """The tibia as a floating body, 2r below the femur origin."""
    return ['  <joint name="tibia_free" type="floating">',
            '    <parent link="femur"/>\n    <child link="tibia"/>',
            f'    <origin xyz="0 {_f(2 * r)} 0" rpy="0 0 0"/>',
            "  </joint>"]


def _urdf_rrpp_chain(r: float) -> list[str]:
    """The RRPP chain theta1, theta2, p1, p2 (Table 6.4) from the femur to the tibia."""
    out = [f'  <link name="{lk}"/>' for lk in ("rrpp_1", "rrpp_2", "rrpp_3")]
    big = 0.1  # [m] slide limits, far beyond any knee
    chain = [
        ("theta1", "revolute", "femur", "rrpp_1", (0, r, 0), (0, 0, 1), (-np.pi / 2, np.pi)),
        ("theta2", "revolute", "rrpp_1", "rrpp_2", (0, r, 0), (0, 1, 0), (-np.pi / 2, np.pi / 2)),
        ("p1", "prismatic", "rrpp_2", "rrpp_3", (0, 0, 0), (1, 0, 0), (-big, big)),
        ("p2", "prismatic", "rrpp_3", "tibia", (0, 0, 0), (0, 0, 1), (-big, big)),
    ]
    for jn, jt, par, ch, xyz, axis, (lo, hi) in chain:
        out.append(f'  <joint name="{jn}" type="{jt}">')
        out.append(f'    <parent link="{par}"/>\n    <child link="{ch}"/>')
        out.append(f'    <origin xyz="{_xyz(xyz)}" rpy="0 0 0"/>')
        out.append(f'    <axis xyz="{_xyz(axis)}"/>')
        out.append(f'    <limit lower="{_f(lo)}" upper="{_f(hi)}" effort="0" velocity="0"/>')
        out.append("  </joint>")
    return out


def _urdf_sps_joints(c: _SpsChain) -> list[str]:
    """One SPS chain's links and joints: spherical at ``A_i`` (a pivot), prismatic ``<lig>_length``."""
    lig, L0 = c.ligament, c.length
    return [f'  <link name="{lig}_upper"/>\n  <link name="{lig}_lower"/>',
            f'  <joint name="{lig}_femur" type="spherical">',
            f'    <parent link="femur"/>\n    <child link="{lig}_upper"/>',
            f'    <origin xyz="0 0 0" rpy="0 {_f(c.pitch)} {_f(c.yaw)}"/>',
            f'    <pivot parent_point="A_{lig}" child_point="{lig}_top"/>',
            "  </joint>",
            f'  <joint name="{lig}_length" type="prismatic">',
            f'    <parent link="{lig}_upper"/>\n    <child link="{lig}_lower"/>',
            '    <origin xyz="0 0 0" rpy="0 0 0"/>\n    <axis xyz="1 0 0"/>',
            f'    <limit lower="{_f(-0.9 * L0)}" upper="{_f(L0)}" effort="0" velocity="0"/>',
            "  </joint>"]


def _urdf_kneeopt_block(ins: Insertions, chains: list[_SpsChain], r: float, h: float, free_tibia: bool,
                        sps_chains: bool) -> list[str]:
    """The ``<kneeopt>`` block: anatomy, points, closures (sphere-plane, SPS ends) and the length probes."""
    # the thesis's frames (section 6.1.1): y along gravity in a standing leg (distal), z lateral (C_L at +z,
    # the LCL's insertions at +z), x normal to the coronal plane, anterior since theta1 > 0 is flexion:
    # a right-handed set for a left knee
    out = ['  <kneeopt version="1" fixed="femur" moving="tibia" femur="femur" tibia="tibia" side="left">',
           '    <bone link="femur" anterior="x" proximal="-y" lateral="z"/>',
           '    <bone link="tibia" anterior="x" proximal="-y" lateral="z"/>',
           f'    <point name="C_M" link="femur" xyz="0 {_f(r)} {_f(-h)}" param="c_m"/>',
           f'    <point name="C_L" link="femur" xyz="0 {_f(r)} {_f(h)}" param="c_l"/>',
           '    <point name="O_t" link="tibia" xyz="0 0 0" param="o_t"/>',
           f'    <point name="D_M" link="tibia" xyz="0 0 {_f(-h)}" param="d_m"/>',
           f'    <point name="D_L" link="tibia" xyz="0 0 {_f(h)}" param="d_l"/>']
    for c in chains:
        lig = c.ligament
        out.append(f'    <point name="A_{lig}" link="femur" xyz="{_xyz(ins.femur[lig])}" param="a_{lig.lower()}"/>')
        out.append(f'    <point name="B_{lig}" link="tibia" xyz="{_xyz(ins.tibia[lig])}" param="b_{lig.lower()}"/>')
        if sps_chains:
            out.append(f'    <point name="{lig}_top" link="{lig}_upper" xyz="0 0 0" param="{lig.lower()}_top"/>')
            out.append(f'    <point name="{lig}_end" link="{lig}_lower" xyz="{_f(c.length)} 0 0" '
                       f'param="{lig.lower()}_end"/>')
    if free_tibia:
        for side, sphere, dpt in (("medial", "C_M", "D_M"), ("lateral", "C_L", "D_L")):
            out.append(f'    <closure name="{side}" type="sphere_plane" sphere="{sphere}" plane_point="{dpt}" '
                       f'radius="{_f(r)}" radius_param="radius_{side}" normal="0 -1 0"/>')
    for c in (chains if sps_chains else []):
        out.append(f'    <closure name="{c.ligament}_tibia" type="coincident" point1="{c.ligament}_end" '
                   f'point2="B_{c.ligament}"/>')
    for c in chains:
        out.append(f'    <probe name="{c.ligament}" point1="A_{c.ligament}" point2="B_{c.ligament}"/>')
    out.append("  </kneeopt>")
    return out


def rrpp_indices(mech: Mechanism) -> np.ndarray:
    """Indices (4,) into ``q`` of ``theta1, theta2, p1, p2`` in a mechanism with the RRPP chain."""
    joints = mech.pinocchio.joints
    missing = [j for j in RRPP_JOINTS if j not in joints]
    if missing:
        raise UnknownNameError("RRPP joint", missing[0], list(joints))
    return np.array([joints[j].idx_q for j in RRPP_JOINTS])


def insertions_of(mech: Mechanism) -> Insertions:
    """The insertion points ``A_<lig>`` (femur) and ``B_<lig>`` (tibia) of a knee-4-DoF mechanism [m]."""
    return Insertions({n: mech.point_xyz(f"A_{n}") for n in LIGAMENTS},
                      {n: mech.point_xyz(f"B_{n}") for n in LIGAMENTS})


def insertion_parameters(ligament: str) -> tuple[list[str], list[str]]:
    """Parameter names of ``A_<lig>`` and ``B_<lig>`` (x, y, z each) in the shipped files."""
    if ligament not in LIGAMENTS:
        raise UnknownNameError("ligament", ligament, LIGAMENTS)
    s = ligament.lower()
    return [f"a_{s}_{k}" for k in "xyz"], [f"b_{s}_{k}" for k in "xyz"]


def _rotation_between(u: np.ndarray, v: np.ndarray) -> np.ndarray:
    """The smallest rotation (3, 3) taking unit vector ``u`` to unit vector ``v``."""
    w = np.cross(u, v)
    c = float(u @ v)
    if c < -1 + 1e-12:  # opposite: turn by pi about any axis normal to u
        a = np.cross(u, [1.0, 0.0, 0.0] if abs(u[0]) < 0.9 else [0.0, 1.0, 0.0])
        a /= np.linalg.norm(a)
        return np.asarray(2 * np.outer(a, a) - np.eye(3), float)
    K = np.array([[0.0, -w[2], w[1]], [w[2], 0.0, -w[0]], [-w[1], w[0], 0.0]])
    R: np.ndarray = np.eye(3) + K + K @ K / (1 + c)
    return R


def assemble(mech: Mechanism, q_rrpp: ArrayLike) -> np.ndarray:
    """Full configuration (nq,) of the RRPP+4-SPS mechanism at ``q_rrpp`` = (theta1, theta2, p1, p2).

    Each SPS chain is pointed from ``A_i`` to ``B_i`` with the smallest turn from its reference
    direction and its prismatic coordinate set to the length change, in closed form (no spin):
    the closures hold to round-off.
    """
    import pinocchio as pin

    from ...geometry import matrix_from_rpy

    q: np.ndarray = mech.pinocchio.neutral()
    q[rrpp_indices(mech)] = np.asarray(q_rrpp, dtype=float)
    theta1, theta2, p1, p2 = (float(v) for v in q[rrpp_indices(mech)])
    T = rrpp_pose(theta1, theta2, p1, p2, mech.value("theta1_origin_y"))
    for lig in LIGAMENTS:
        if f"{lig}_femur" not in mech.pinocchio.joints:
            continue
        a = mech.point_xyz(f"A_{lig}")
        b = T[:3, :3] @ mech.point_xyz(f"B_{lig}") + T[:3, 3]
        d = b - a
        L = float(np.linalg.norm(d))
        jf = mech.joint(f"{lig}_femur")
        _, rpy = mech.joint_origin(jf)
        R0 = matrix_from_rpy(rpy)
        Rj = R0.T @ _rotation_between(R0[:, 0], d / L) @ R0
        js = mech.pinocchio.joints[f"{lig}_femur"]
        q[js.idx_q:js.idx_q + 4] = pin.Quaternion(Rj).normalized().coeffs()
        jl = mech.pinocchio.joints[f"{lig}_length"]
        q[jl.idx_q] = L - mech.value(f"{lig.lower()}_end_x")
    return q
