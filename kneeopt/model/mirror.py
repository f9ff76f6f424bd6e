"""A mechanism reflected through its sagittal plane: the same knee on the other side.

The sagittal plane is the plane normal to the lateral axis of the bones' anatomical frames
(z of the ISB-like frames, :mod:`kneeopt.geometry.anatomy`). Every link keeps a right-handed
frame: its new frame is the reflected old one with the lateral axis turned back, so that in
the link's own coordinates the mirror is the reflection ``S_link`` (3, 3), det -1::

    S_link = A S A^T,   S = diag(1, 1, -1)

with ``A`` the bone's anatomical axes in its link frame (identity for a link without
``<bone>`` axes, and for the links between the bones: any reflection gives the same mirrored
geometry, this one keeps their joint axes on the coordinate axes). Then, link by link:

- points (on a link, a pivot's, the bone's anatomical origin): ``p -> S_link p``;
- a joint's origin (child frame in the parent frame): ``R -> S_parent R S_child``,
  ``xyz -> S_parent xyz``;
- a revolute or continuous axis is an axial vector: ``a -> -S_child a``; a prismatic axis is a
  direction: ``a -> S_child a``. With these, every one-coordinate joint keeps its coordinate: its
  value, limits, couplings and drivers are unchanged (the convention of OpenSim's left legs:
  ``hip_adduction_l`` turns about -x where ``hip_adduction_r`` turns about +x);
- a spherical or floating joint's coordinates change (:func:`mirror_configuration`): the rotation
  ``R -> S R S`` (quaternion vector part ``v -> -S v``), the translation ``p -> S p``;
- a ``sphere_plane`` normal (in the plane point's link): ``n -> S_link n``; distances, radii,
  coincidences, couplings, angle drivers and probes are unchanged;
- the anatomy: ``side`` flipped; each bone's axes ``A`` stay (``S_link A S = A``), its origin is
  mirrored; the Grood-Suntay values of the mirror, read with the other side's signs, are the
  original's (``T_anat -> S T_anat S``: beta, gamma, pz of the formula change sign).

Mirroring twice gives the mechanism back: ``S_link`` depends only on ``A``, which the mirror
keeps, and ``S_link^2 = I``.
"""

from __future__ import annotations

import warnings
from dataclasses import replace
from xml.etree import ElementTree as ET

import numpy as np

from ..errors import KneeoptWarning, ModelError
from ..geometry import Anatomy, matrix_from_rpy, rpy_from_matrix
from ..geometry.rotations import FloatArray
from .kinds import Closure
from .mechanism import Joint, Link, Mechanism, Parameter

#: the reflection through the sagittal plane in anatomical coordinates: z (to the subject's right) negated
SAGITTAL: FloatArray = np.diag([1.0, 1.0, -1.0])
OTHER_SIDE = {"right": "left", "left": "right"}
#: the closure kinds whose file elements have a mirror rule (:func:`_mirror_closure`)
MIRRORED_CLOSURE_KINDS = ("coincident", "distance", "sphere_plane", "coupling")


class MirrorWarning(KneeoptWarning):
    """A mechanism of the other side is used through its mirror (:func:`mechanism_for_side`)."""


# --------------------------------------------------------------------------- reflections per link


def _axis_aligned(M: FloatArray) -> bool:
    """True for a matrix whose entries are all 0 or +-1 (a signed permutation)."""
    return bool(np.all((M == 0.0) | (np.abs(M) == 1.0)))


def _diagonal(S: FloatArray) -> bool:
    return bool(np.array_equal(S, np.diag(np.diag(S))))


def _rpy_signs(Sp: FloatArray, Sc: FloatArray) -> list[float | None]:
    """Signs of roll, pitch, yaw under ``R -> Sp R Sc`` when both are one reflection of one coordinate axis
    (the angles about the other two axes change sign); None otherwise."""
    if np.array_equal(Sp, Sc) and _diagonal(Sp) and int(np.sum(np.diag(Sp) < 0)) == 1:
        k = int(np.argmin(np.diag(Sp)))
        return [1.0 if i == k else -1.0 for i in range(3)]
    return [None, None, None]


def bone_reflection(A: FloatArray) -> FloatArray:
    """``S_link = A S A^T`` (3, 3): the sagittal reflection in the coordinates of a link whose anatomical
    axes are the columns of ``A`` (3, 3). Exact for axes along the link's coordinate axes."""
    A = np.asarray(A, dtype=float)
    if _axis_aligned(A):
        S: FloatArray = A @ SAGITTAL @ A.T  # products of 0 and +-1: exact
        return S
    n = A[:, 2]
    reflection: FloatArray = np.eye(3) - 2.0 * np.outer(n, n)
    return reflection


def link_reflections(mech: Mechanism) -> dict[str, FloatArray]:
    """``{link: S_link (3, 3)}``: the femur's and the tibia's from their anatomical axes, ``diag(1, 1, -1)``
    for every other link."""
    an = _anatomy(mech)
    out = {link.name: SAGITTAL.copy() for link in mech.links}
    out[an.femur] = bone_reflection(an.A_femur)
    out[an.tibia] = bone_reflection(an.A_tibia)
    return out


def _anatomy(mech: Mechanism) -> Anatomy:
    if mech.anatomy is None:  # pragma: no cover - Mechanism.__post_init__ sets it
        raise ModelError("the mechanism names no femur and tibia", source=mech.source)
    return mech.anatomy


def _clean(v: FloatArray) -> tuple[float, float, float]:
    """Three floats with -0.0 written as 0.0."""
    return (float(v[0]) + 0.0, float(v[1]) + 0.0, float(v[2]) + 0.0)


# --------------------------------------------------------------------------- joints


def mirror_rpy(rpy: FloatArray, S_parent: FloatArray, S_child: FloatArray) -> FloatArray:
    """Roll, pitch, yaw [rad] of ``S_parent R(rpy) S_child``. Where both are the same reflection of one
    coordinate axis, the angles about the two other axes change sign, exactly; otherwise through the matrix."""
    rpy = np.asarray(rpy, dtype=float)
    signs = _rpy_signs(S_parent, S_child)
    if None not in signs:
        exact: FloatArray = rpy * np.array(signs, dtype=float) + 0.0
        return exact
    R = S_parent @ matrix_from_rpy(rpy) @ S_child
    mirrored: FloatArray = rpy_from_matrix(R)
    return mirrored


def _mirror_joint(j: Joint, S: dict[str, FloatArray]) -> Joint:
    a = np.asarray(j.axis, dtype=float)
    if j.type in ("revolute", "continuous"):
        return replace(j, axis=_clean(-(S[j.child] @ a)))
    if j.type == "prismatic":
        return replace(j, axis=_clean(S[j.child] @ a))
    return j


def _mirror_joint_origins(mech: Mechanism, S: dict[str, FloatArray], values: dict[str, float]) -> None:
    """The joints' origin parameters of the mirror, into ``values``."""
    for j in mech.joints:
        xyz, rpy = mech.joint_origin(j)
        Sp, Sc = S[j.parent], S[j.child]
        new_xyz = Sp @ xyz
        new_rpy = mirror_rpy(rpy, Sp, Sc)
        for name, v in zip(j.origin, list(new_xyz) + list(new_rpy)):
            if name is not None:
                values[name] = float(v) + 0.0


# --------------------------------------------------------------------------- closures and links


def _mirror_closure(c: Closure, mech: Mechanism, S: dict[str, FloatArray]) -> Closure:
    if c.kind in MIRRORED_CLOSURE_KINDS and c.kind != "sphere_plane":
        return c  # points (mirrored with their links), a length, one-coordinate joints (coordinates kept)
    if c.kind == "sphere_plane":
        n = S[mech.point(c.point2).link] @ np.asarray(c.normal, dtype=float)
        return Closure(c.name, c.kind, tuple((k, _clean(n) if k == "normal" else v) for k, v in c.attrs))
    raise ModelError(f"closure '{c.name}' of kind '{c.kind}' has no mirror rule; kinds that can be mirrored: "
                     "coincident, distance, sphere_plane, coupling", source=mech.source)


def _floats(text: str | None, default: str, what: str) -> FloatArray:
    """Three finite numbers of a link element's attribute (``what`` names it for the message)."""
    try:
        v = np.array([float(x) for x in (text or default).split()])
    except ValueError:
        v = np.array([])
    if v.shape != (3,) or not np.isfinite(v).all():
        raise ValueError(f"{what}='{text}' is not three finite numbers")
    return v


def _text(v: FloatArray) -> str:
    return " ".join(format(float(x) + 0.0, ".17g") for x in v)


def _mirror_origin_element(el: ET.Element, S: FloatArray) -> None:
    """An ``<origin xyz= rpy=>`` of a link's visual, collision or inertial, mirrored in place."""
    o = el.find("origin")
    if o is None:
        return
    xyz = _floats(o.get("xyz"), "0 0 0", f"<{el.tag}> origin xyz")
    rpy = _floats(o.get("rpy"), "0 0 0", f"<{el.tag}> origin rpy")
    o.set("xyz", _text(S @ xyz))
    o.set("rpy", _text(mirror_rpy(rpy, S, S)))


def _mirror_inertia(inertia: ET.Element, S: FloatArray) -> None:
    """An ``<inertia ixx= ...>`` mirrored in place: ``I -> S I S``."""
    keys = (("ixx", "ixy", "ixz"), ("ixy", "iyy", "iyz"), ("ixz", "iyz", "izz"))
    rows = [_floats(" ".join(inertia.get(k, "0") for k in row), "", "<inertia>") for row in keys]
    Im = S @ np.array(rows) @ S
    for i, m, k in ((0, 0, "ixx"), (1, 1, "iyy"), (2, 2, "izz"), (0, 1, "ixy"), (0, 2, "ixz"), (1, 2, "iyz")):
        inertia.set(k, format(float(Im[i, m]) + 0.0, ".17g"))


def _mirror_part(part: ET.Element, S: FloatArray, link: str, source: str | None) -> None:
    """A ``<visual>``, ``<collision>`` or ``<inertial>`` mirrored in place: its origin, a mesh's scale
    (-1 along the mirrored axis), an inertia tensor. ValueError for numbers that are not three."""
    _mirror_origin_element(part, S)
    for mesh in part.iter("mesh"):
        if not _diagonal(S):
            raise ModelError(f"link '{link}': a mesh cannot be mirrored through a plane that is not a coordinate "
                             "plane of its link frame (URDF scales a mesh along its own axes only)", source=source)
        mesh.set("scale", _text(_floats(mesh.get("scale"), "1 1 1", "<mesh> scale") * np.diag(S)))
    inertia = part.find("inertia")
    if inertia is not None:
        _mirror_inertia(inertia, S)


def _mirror_link(link: Link, S: FloatArray, source: str | None) -> Link:
    """A link whose ``<visual>``, ``<collision>`` and ``<inertial>`` are mirrored; a link without them is
    kept as it is."""
    xml = link.visuals[0] if link.visuals else None
    if not isinstance(xml, str):
        return link
    el = ET.fromstring(xml)
    if len(el) == 0:
        return link
    for part in el:
        if part.tag in ("visual", "collision", "inertial"):
            try:
                _mirror_part(part, S, link.name, source)
            except ValueError as exc:
                raise ModelError(f"link '{link.name}': {exc}", source=source) from None
    return replace(link, visuals=(ET.tostring(el, encoding="unicode"),))


# --------------------------------------------------------------------------- the mechanism


def _mirror_anatomy(an: Anatomy, S: dict[str, FloatArray]) -> Anatomy:
    return replace(an, side=OTHER_SIDE[an.side], declared=True,
                   femur_origin=_clean(S[an.femur] @ an.o_femur), tibia_origin=_clean(S[an.tibia] @ an.o_tibia))


def mirror_mechanism(mech: Mechanism) -> Mechanism:
    """The mechanism reflected through its sagittal plane (see the module docstring): the same knee of the
    other side, every link frame right-handed, ``side`` flipped; ``mirror_mechanism(mirror_mechanism(m))``
    has ``m``'s numbers (to round-off, 1e-15).

    Raises
    ------
    ModelError
        For an element that has no mirror (a closure kind without a rule, a mesh in a link whose
        mirror is not a reflection of one of its coordinate axes).
    """
    S = link_reflections(mech)
    values: dict[str, float] = {}
    for p in mech.points:
        for name, v in zip(p.params, S[p.link] @ mech.point_xyz(p.name)):
            values[name] = float(v) + 0.0
    _mirror_joint_origins(mech, S, values)
    params: dict[str, Parameter] = {n: replace(p, value=values.get(n, p.value)) for n, p in mech.parameters.items()}
    source = f"{mech.source} (mirrored)" if mech.source else "(mirrored)"
    return replace(
        mech, links=tuple(_mirror_link(link, S[link.name], mech.source) for link in mech.links),
        joints=tuple(_mirror_joint(j, S) for j in mech.joints),
        closures=tuple(_mirror_closure(c, mech, S) for c in mech.closures),
        parameters=params, source=source, meta=dict(mech.meta), anatomy=_mirror_anatomy(_anatomy(mech), S))


def parameter_signs(mech: Mechanism) -> dict[str, float | None]:
    """``{parameter: +1 or -1}`` where the mirror keeps a parameter or changes its sign, ``None`` where it mixes
    it with others (a point or origin on a link whose mirror is not a reflection of one coordinate axis).
    Lengths and radii are kept."""
    S = link_reflections(mech)
    out: dict[str, float | None] = {n: 1.0 for n in mech.parameters}

    def signs(M: FloatArray) -> list[float | None]:
        return [float(v) for v in np.diag(M)] if _diagonal(M) else [None, None, None]

    for p in mech.points:
        out.update(zip(p.params, signs(S[p.link])))
    for j in mech.joints:
        for name, sign in zip(j.origin, signs(S[j.parent]) + _rpy_signs(S[j.parent], S[j.child])):
            if name is not None:
                out[name] = sign
    return out


def mirror_configuration(mech: Mechanism, q: FloatArray) -> FloatArray:
    """The configuration (nq,) of ``mirror_mechanism(mech)`` that is the mirror image of ``mech`` at ``q``:
    one-coordinate joints keep their values; a spherical joint's quaternion (x, y, z, w) becomes
    (-S v, w), a floating joint's translation S p, with S the child link's reflection."""
    S = link_reflections(mech)
    out = np.array(q, dtype=float)
    for j in mech.joints:
        js = mech.pinocchio.joints.get(j.name)
        if js is None or j.type not in ("spherical", "floating"):
            continue
        i, Sc = js.idx_q, S[j.child]
        if j.type == "floating":
            out[i:i + 3] = Sc @ out[i:i + 3]
            i += 3
        out[i:i + 3] = -(Sc @ out[i:i + 3])
    mirrored: FloatArray = out + 0.0
    return mirrored


def side_of_bodies(*names: str) -> str | None:
    """'right' or 'left' where every name ends in OpenSim's ``_r`` or ``_l`` alike, else None."""
    sides = {{"_r": "right", "_l": "left"}.get(n[-2:].lower()) if len(n) > 2 else None for n in names}
    side = sides.pop() if len(sides) == 1 else None
    return side


def mechanism_for_side(mech: Mechanism, side: str, data: str) -> Mechanism:
    """``mech`` when it is a ``side`` knee; otherwise its mirror, with one :class:`MirrorWarning` saying so.

    Parameters
    ----------
    mech : Mechanism
    side : {'right', 'left'}
        The side of the data the mechanism is fitted to.
    data : str
        What the data are, for the message (a file, a marker set).
    """
    if side not in OTHER_SIDE:
        raise ModelError(f"side '{side}' is not valid; valid: right, left", source=mech.source)
    own = _anatomy(mech).side
    if own == side:
        return mech
    mirrored = mirror_mechanism(mech)
    warnings.warn(f"{mech.source}: a {own} knee, and {data} is a {side} knee: using the mechanism's mirror "
                  f"through its sagittal plane (a {side} knee; `kneeopt mirror` writes it)", MirrorWarning, stacklevel=2)
    return mirrored


__all__ = ["MIRRORED_CLOSURE_KINDS", "MirrorWarning", "SAGITTAL", "bone_reflection", "link_reflections", "mechanism_for_side",
           "mirror_configuration", "mirror_mechanism", "mirror_rpy", "parameter_signs", "side_of_bodies"]
