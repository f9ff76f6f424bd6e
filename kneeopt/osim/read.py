"""Reading an OpenSim 4 ``CustomJoint`` from a ``.osim`` file's XML alone (no OpenSim needed).

A ``CustomJoint`` places its child frame ``M`` in its parent frame ``F`` by six transform
axes, each a function of the joint's coordinates: three rotations, applied in turn about
their axes as the body turns (each axis in the frame the rotations before it left), then
three translations along axes fixed in ``F``. ``F`` and ``M`` are usually
``PhysicalOffsetFrame``s of the two bodies (a translation and a body-fixed x-y-z
orientation). :func:`read_custom_joint` returns what the file says, in SI;
:func:`mechanism_from_osim` writes it as a kneeopt mechanism whose transform axes are
one-coordinate joints tied to the coordinate by ``coupling`` closures
(:class:`kneeopt.model.kinds.CouplingSpec`; OpenSim's ``SimmSpline`` is the
``simm_spline`` function).

Errors name the file, the line and the element (:class:`kneeopt.errors.ModelError`).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, NoReturn
from xml.sax.saxutils import escape

import numpy as np

from ..errors import ModelError
from ..geometry.rotations import FloatArray

ROTATIONS = ("rotation1", "rotation2", "rotation3")
TRANSLATIONS = ("translation1", "translation2", "translation3")

#: OpenSim function elements this reader understands
FUNCTIONS = ("Constant", "LinearFunction", "SimmSpline", "PolynomialFunction", "NaturalCubicSpline",
             "MultiplierFunction")


@dataclass(frozen=True)
class Frame:
    """A frame on a body: ``body`` and the frame's pose ``T_body_frame`` (4, 4) [m]."""

    name: str
    body: str
    T: FloatArray


@dataclass(frozen=True)
class Coordinate:
    name: str
    range: tuple[float, float]  # [rad] or [m]
    default: float
    rotational: bool


@dataclass(frozen=True)
class TransformAxis:
    """One of the six axes: ``kind`` 'rotation' or 'translation', a unit ``axis`` (3,), the
    ``coordinate`` it follows (None for a constant) and its function as a kneeopt coupling
    function: ``function`` (constant, linear, polynomial lowest order first,
    natural_cubic_spline, simm_spline) and its ``values`` (SI)."""

    name: str
    kind: str
    axis: tuple[float, float, float]
    coordinate: str | None
    function: str
    values: tuple[float, ...]

    @property
    def is_zero(self) -> bool:
        return self.function == "constant" and self.values[0] == 0.0

    def is_identity_of(self, coordinate: str) -> bool:
        return self.coordinate == coordinate and self.function == "linear" and self.values == (0.0, 1.0)


@dataclass(frozen=True)
class CustomJoint:
    """What a ``.osim`` file says of one ``CustomJoint`` (SI units)."""

    name: str
    source: str
    parent: Frame
    child: Frame
    coordinates: tuple[Coordinate, ...]
    axes: tuple[TransformAxis, ...]

    def coordinate(self, name: str) -> Coordinate:
        return next(c for c in self.coordinates if c.name == name)


def matrix_from_body_xyz(angles: Sequence[float] | FloatArray) -> FloatArray:
    """OpenSim's frame orientation, a body-fixed x-y-z sequence: ``R = Rx(a) Ry(b) Rz(c)``."""
    a, b, c = (float(v) for v in angles)
    ca, sa, cb, sb, cc, sc = math.cos(a), math.sin(a), math.cos(b), math.sin(b), math.cos(c), math.sin(c)
    Rx = np.array([[1, 0, 0], [0, ca, -sa], [0, sa, ca]])
    Ry = np.array([[cb, 0, sb], [0, 1, 0], [-sb, 0, cb]])
    Rz = np.array([[cc, -sc, 0], [sc, cc, 0], [0, 0, 1]])
    R: FloatArray = Rx @ Ry @ Rz
    return R


def body_xyz_from_matrix(R: FloatArray) -> FloatArray:
    """Inverse of :func:`matrix_from_body_xyz` (b in [-pi/2, pi/2])."""
    b = math.atan2(R[0, 2], math.hypot(R[0, 0], R[0, 1]))
    if abs(math.cos(b)) < 1e-12:
        return np.array([math.atan2(R[2, 1], R[1, 1]), b, 0.0])
    return np.array([math.atan2(-R[1, 2], R[2, 2]), b, math.atan2(-R[0, 1], R[0, 0])])


class _Xml:
    """The parsed file and its error messages (file, line, element)."""

    def __init__(self, path: str | Path):
        from lxml import etree

        self.source = str(path)
        try:
            data = Path(path).read_bytes()
        except OSError as e:
            raise ModelError(f"cannot read the OpenSim model: {e.strerror or e}", source=self.source) from None
        try:
            self.root = etree.fromstring(data, etree.XMLParser(remove_comments=True, resolve_entities=False))
        except etree.XMLSyntaxError as e:
            raise ModelError(f"not an XML file: {e}", source=self.source) from None
        if self.root.tag != "OpenSimDocument":
            raise ModelError(f"the root element is <{self.root.tag}>, not <OpenSimDocument>: not an OpenSim model",
                             source=self.source)
        version = self.root.get("Version", "")
        if not version.isdigit() or int(version) < 40000:
            raise ModelError(f"<OpenSimDocument Version='{version}'>: only OpenSim 4 models (Version 40000 or "
                             "later) are read; open and save the model in OpenSim 4 first", source=self.source)
        self.model = self.root.find("Model")
        if self.model is None:
            raise ModelError("no <Model> element", source=self.source)

    def fail(self, message: str, el: Any) -> NoReturn:
        name = el.get("name")
        label = f"<{el.tag} name='{name}'>" if name is not None else f"<{el.tag}>"
        line = getattr(el, "sourceline", None)
        raise ModelError(message, source=self.source, element=f"line {line}: {label}" if line else label)

    def name(self, el: Any) -> str:
        """The element's ``name`` attribute, which OpenSim requires (refused when absent or empty)."""
        name = el.get("name")
        if not name:
            self.fail(f"a <{el.tag}> without a name", el)
        return str(name)

    def unique(self, elements: list[Any], what: str) -> list[Any]:
        """``elements``, each named (:meth:`name`) and no name twice (OpenSim's names are unique)."""
        seen: dict[str, Any] = {}
        for el in elements:
            name = self.name(el)
            if name in seen:
                self.fail(f"{what} '{name}' is defined twice (lines {seen[name].sourceline} and {el.sourceline})", el)
            seen[name] = el
        return elements

    def text(self, el: Any, tag: str) -> str:
        child = el.find(tag)
        if child is None:
            self.fail(f"missing <{tag}>", el)
        return (child.text or "").strip()

    def floats(self, el: Any, tag: str, n: int | None = None) -> tuple[float, ...]:
        raw = self.text(el, tag)
        try:
            vals = tuple(float(v) for v in raw.split())
        except ValueError:
            self.fail(f"<{tag}>{raw}</{tag}> is not a list of numbers", el)
        if not all(math.isfinite(v) for v in vals):
            self.fail(f"<{tag}>{raw}</{tag}> is not finite", el)
        if n is not None and len(vals) != n:
            self.fail(f"<{tag}> has {len(vals)} numbers; {n} expected", el)
        return vals


def _bodies(x: _Xml) -> list[str]:
    bodies = x.unique(list(x.model.iterfind("BodySet/objects/Body")), "body")
    if any(b.get("name") == "ground" for b in bodies):
        x.fail("a body named 'ground' (OpenSim's ground is its own)", next(b for b in bodies if b.get("name") == "ground"))
    return [x.name(b) for b in bodies] + ["ground"]


def _frame(x: _Xml, joint_el: Any, path: str, depth: int = 0) -> Frame:
    """The frame a socket names: a body, ground, or an offset frame of the joint (chained)."""
    bodies = _bodies(x)
    name = path.rsplit("/", 1)[-1]
    if path.startswith("/bodyset/") or path in ("/ground", "ground") or (name in bodies and "/" not in path.strip("./")):
        if name not in bodies:
            x.fail(f"frame '{path}' is not a body of the model; bodies: {', '.join(bodies)}", joint_el)
        return Frame(name, name, np.eye(4))
    for f in x.unique(list(joint_el.iterfind("frames/PhysicalOffsetFrame")), "offset frame"):
        if f.get("name") == name:
            if depth > 10:
                x.fail("offset frames nest too deeply (a cycle?)", f)
            parent = _frame(x, joint_el, x.text(f, "socket_parent"), depth + 1)
            T = np.eye(4)
            T[:3, :3] = matrix_from_body_xyz(x.floats(f, "orientation", 3))
            T[:3, 3] = x.floats(f, "translation", 3)
            return Frame(name, parent.body, parent.T @ T)
    x.fail(f"frame '{path}' is neither a body nor a PhysicalOffsetFrame of the joint", joint_el)


def _function(x: _Xml, axis_el: Any) -> tuple[str, tuple[float, ...]]:
    """The axis's function as (kneeopt coupling function, values)."""
    fns = [c for c in axis_el if c.tag in FUNCTIONS or c.get("name") == "function"]
    if len(fns) != 1:
        x.fail("a transform axis needs one function element", axis_el)
    return _read_function(x, fns[0], axis_el)


def _read_function(x: _Xml, f: Any, axis_el: Any) -> tuple[str, tuple[float, ...]]:
    if f.tag == "Constant":
        return "constant", x.floats(f, "value", 1)
    if f.tag == "LinearFunction":
        slope, intercept = x.floats(f, "coefficients", 2)
        return "linear", (intercept, slope)
    if f.tag == "PolynomialFunction":
        c = x.floats(f, "coefficients")
        if not c:
            x.fail("a polynomial needs at least one coefficient", f)
        return "polynomial", tuple(reversed(c))  # OpenSim: highest order first
    if f.tag in ("SimmSpline", "NaturalCubicSpline"):
        xs, ys = x.floats(f, "x"), x.floats(f, "y")
        if len(xs) != len(ys):
            x.fail(f"<x> has {len(xs)} knots and <y> {len(ys)}; they must have as many", f)
        if len(xs) < 2:
            x.fail("a spline needs at least two knots", f)
        if np.any(np.diff(xs) <= 0):
            x.fail("the knots <x> must be strictly increasing", f)
        # OpenSim's NaturalCubicSpline computes SimmSpline's spline (the same end conditions, not zero
        # second derivatives): read as such, it places the body as OpenSim 4.6 does (tests/test_osim_knees.py)
        return "simm_spline", xs + ys
    if f.tag == "MultiplierFunction":
        wrapper = f.find("function")  # OpenSim 4 writes <function><SimmSpline>...</SimmSpline></function>
        inner = list(wrapper) if wrapper is not None else [c for c in f if c.tag in FUNCTIONS]
        if len(inner) != 1:
            x.fail("a MultiplierFunction needs one function element", f)
        scale = x.floats(f, "scale", 1)[0]
        fn, values = _read_function(x, inner[0], axis_el)
        if fn in ("simm_spline", "natural_cubic_spline"):
            n = len(values) // 2
            return fn, values[:n] + tuple(scale * v for v in values[n:])
        return fn, tuple(scale * v for v in values)
    x.fail(f"function <{f.tag}> is not supported; supported: {', '.join(FUNCTIONS)}", f)


def custom_joint_names(path: str | Path) -> list[str]:
    """Names of the model's ``CustomJoint``s."""
    x = _Xml(path)
    return [x.name(j) for j in x.model.iterfind("JointSet/objects/CustomJoint")]


def read_custom_joint(path: str | Path, joint: str) -> CustomJoint:
    """The ``CustomJoint`` named ``joint`` of the model at ``path``.

    Raises
    ------
    ModelError
        The file is not an OpenSim 4 model, has no such joint (the names it has are listed), or
        the joint holds what this reader cannot read (the element is named).
    """
    x = _Xml(path)
    joints = x.unique(list(x.model.iterfind("JointSet/objects/*")), "joint")
    el = next((j for j in joints if j.get("name") == joint), None)
    if el is None:
        custom = [j.get("name") for j in joints if j.tag == "CustomJoint"]
        raise ModelError(f"no joint '{joint}'; CustomJoints: {', '.join(custom) or 'none'}", source=x.source,
                         element="<JointSet>")
    if el.tag != "CustomJoint":
        x.fail(f"joint '{joint}' is a {el.tag}; only a CustomJoint is read", el)
    parent = _frame(x, el, x.text(el, "socket_parent_frame"))
    child = _frame(x, el, x.text(el, "socket_child_frame"))
    st = el.find("SpatialTransform")
    if st is None:
        x.fail("missing <SpatialTransform>", el)
    coord_names = [x.name(c) for c in x.unique(list(el.iterfind("coordinates/Coordinate")), "coordinate")]
    x.unique(list(st.iterfind("TransformAxis")), "transform axis")
    axes = []
    for axis_name in ROTATIONS + TRANSLATIONS:
        ae = next((a for a in st.iterfind("TransformAxis") if a.get("name") == axis_name), None)
        if ae is None:
            x.fail(f"missing <TransformAxis name='{axis_name}'>", st)
        v = np.array(x.floats(ae, "axis", 3))
        if np.linalg.norm(v) < 1e-12:
            x.fail("the axis must not be zero", ae)
        coords = x.text(ae, "coordinates").split() if ae.find("coordinates") is not None else []
        if len(coords) > 1:
            x.fail(f"the axis follows {len(coords)} coordinates ({', '.join(coords)}); only functions of one "
                   "coordinate are read", ae)
        for c in coords:
            if c not in coord_names:
                x.fail(f"coordinate '{c}' is not a coordinate of the joint; coordinates: {', '.join(coord_names) or 'none'}",
                       ae)
        fn, values = _function(x, ae)
        if fn != "constant" and not coords:
            x.fail(f"a {fn} function needs a coordinate", ae)
        unit = tuple(float(t) for t in v / np.linalg.norm(v))
        axes.append(TransformAxis(axis_name, axis_name[:-1], (unit[0], unit[1], unit[2]),
                                  coords[0] if coords and fn != "constant" else None, fn, values))
    if (np.linalg.matrix_rank(np.array([a.axis for a in axes[:3]]), tol=1e-9) < 3
            and not (axes[1].is_zero and axes[2].is_zero)):
        x.fail("the three rotation axes are not independent; OpenSim replaces such axes by others, which this "
               "reader does not do", st)
    coordinates = []
    for ce in el.iterfind("coordinates/Coordinate"):
        name = ce.get("name")
        rng = x.floats(ce, "range", 2) if ce.find("range") is not None else (-math.pi, math.pi)
        if rng[0] > rng[1]:
            x.fail(f"<range>{x.text(ce, 'range')}</range>: the lower end is above the upper", ce)
        default = x.floats(ce, "default_value", 1)[0] if ce.find("default_value") is not None else 0.0
        rotational = any(a.coordinate == name for a in axes[:3])
        if rotational and not all(math.isfinite(math.degrees(v)) for v in rng):
            x.fail(f"<range>{rng[0]:g} {rng[1]:g}</range>: not a finite angle in degrees", ce)
        coordinates.append(Coordinate(name, (rng[0], rng[1]), default, rotational))
    return CustomJoint(joint, x.source, parent, child, tuple(coordinates), tuple(axes))


# --------------------------------------------------------------------------- the kneeopt mechanism


def _num(v: float) -> str:
    return repr(float(v)) if v != 0 else "0"


def _q(name: str) -> str:
    """A name as the text of an XML attribute (OpenSim's names may hold what XML escapes)."""
    return escape(name, {'"': "&quot;"})


def _origin(T: FloatArray) -> str:
    from ..geometry.rotations import rpy_from_matrix

    xyz = " ".join(_num(v) for v in T[:3, 3])
    rpy = " ".join(_num(v) for v in rpy_from_matrix(T[:3, :3]))
    return f'<origin xyz="{xyz}" rpy="{rpy}"/>'


def _child_origin_at_zero(cj: CustomJoint, moving: list[TransformAxis]) -> FloatArray:
    """The child body's origin in the parent body's frame [m] with every coordinate at 0."""
    from ..geometry.rotations import matrix_from_axis_angle
    from ..geometry.transforms import inverse_pose
    from ..kinematics.closures import coupling_function

    T = np.array(cj.parent.T, dtype=float)
    for a in moving:
        v = float(coupling_function(a.function, a.values)(np.zeros(1))[0])
        step = np.eye(4)
        if a.kind == "rotation":
            step[:3, :3] = matrix_from_axis_angle(a.axis, v)
        else:
            step[:3, 3] = v * np.asarray(a.axis, dtype=float)
        T = T @ step
    out: FloatArray = (T @ inverse_pose(cj.child.T))[:3, 3]
    return out


def urdf_from_custom_joint(cj: CustomJoint, name: str | None = None, comment: str | None = None) -> str:
    """The joint as a kneeopt mechanism file: the parent body fixed, the child body moving.

    Each transform axis whose function is not the constant zero is a one-coordinate joint
    (prismatic for a translation, revolute for a rotation): translations first, along axes
    in the parent frame ``F``, then the rotations in order, each about its axis in the frame
    the rotations before it left. An axis that is the identity of a coordinate (OpenSim's
    ``LinearFunction`` 1, 0) is that coordinate's joint, named after it and limited to its
    range; every other axis is tied to its coordinate's joint by a ``coupling`` closure. A
    coordinate without such an axis gets a joint of its own on a link of its own.
    """
    if not cj.coordinates:
        raise ModelError(f"joint '{cj.name}' has no coordinate", source=cj.source)
    parent, child = cj.parent.body, cj.child.body
    if parent == child:
        raise ModelError(f"joint '{cj.name}' joins body '{parent}' to itself", source=cj.source)
    moving = [a for a in cj.axes[3:] + cj.axes[:3] if not a.is_zero]
    joint_of: dict[str, str] = {}  # axis name -> kneeopt joint name
    for c in cj.coordinates:
        own = next((a for a in moving if a.is_identity_of(c.name) and a.name not in joint_of), None)
        if own is not None:
            joint_of[own.name] = c.name
    for a in moving:
        joint_of.setdefault(a.name, f"{cj.name}_{a.name}")
    links = [parent] + [f"{cj.name}_{a.name}_link" for a in moving] + [child]
    lines = [f'<robot name="{_q(name or cj.name)}">']
    if comment:
        lines.insert(0, f"<!-- {comment.replace('--', '- -')} -->")
    lines += [f'  <link name="{_q(n)}"/>' for n in links]
    coordinate_joints = set(joint_of.values()) & {c.name for c in cj.coordinates}
    lonely = [c for c in cj.coordinates if c.name not in coordinate_joints]
    lines += [f'  <link name="{_q(c.name)}_coordinate"/>' for c in lonely]

    def limit(c: Coordinate) -> str:
        return f'<limit lower="{_num(c.range[0])}" upper="{_num(c.range[1])}" effort="0" velocity="0"/>'

    prev_T = cj.parent.T
    for i, a in enumerate(moving):
        jn = joint_of[a.name]
        jtype = "revolute" if a.kind == "rotation" else "prismatic"
        lim = limit(cj.coordinate(jn)) if jn in coordinate_joints else ""
        lines.append(f'  <joint name="{_q(jn)}" type="{jtype}"><parent link="{_q(links[i])}"/>'
                     f'<child link="{_q(links[i + 1])}"/>'
                     f'{_origin(prev_T)}<axis xyz="{" ".join(_num(v) for v in a.axis)}"/>{lim}</joint>')
        prev_T = np.eye(4)
    from ..geometry.transforms import inverse_pose

    T_end = prev_T @ inverse_pose(cj.child.T)  # the child body in the frame M the axes move
    lines.append(f'  <joint name="{_q(cj.name)}_child_offset" type="fixed"><parent link="{_q(links[-2])}"/>'
                 f'<child link="{_q(child)}"/>{_origin(T_end)}</joint>')
    for c in lonely:
        jtype = "revolute" if c.rotational else "prismatic"
        lines.append(f'  <joint name="{_q(c.name)}" type="{jtype}"><parent link="{_q(parent)}"/>'
                     f'<child link="{_q(c.name)}_coordinate"/><origin xyz="0 0 0" rpy="0 0 0"/><axis xyz="1 0 0"/>'
                     f'{limit(c)}</joint>')
    femur_tibia = ""
    femur_origin: FloatArray | None = None
    if "femur" in parent.lower() and "tibia" in child.lower():
        # the femur's anatomical origin where the tibia's is at full extension (every coordinate 0), axes the
        # femur body's: OpenSim puts the femur's origin at the hip, whose place in the tibia frame is no knee
        # translation
        femur_origin = _child_origin_at_zero(cj, moving)
        femur_tibia = f' femur="{_q(parent)}" tibia="{_q(child)}"'
    elif "tibia" in parent.lower() and "femur" in child.lower():
        femur_tibia = f' femur="{_q(child)}" tibia="{_q(parent)}"'
    side = "left" if cj.name.endswith("_l") else "right"
    lines.append(f'  <kneeopt version="1" fixed="{_q(parent)}" moving="{_q(child)}"{femur_tibia}'
                 f'{f" side={chr(34)}{side}{chr(34)}" if femur_tibia else ""}>')
    if femur_origin is not None:
        lines.append(f'    <bone link="{_q(parent)}" origin="{" ".join(_num(v) for v in femur_origin)}"/>')
    first = cj.coordinates[0].name
    for a in moving:
        jn = joint_of[a.name]
        if jn in coordinate_joints:
            continue
        driver = a.coordinate or first
        v = a.values
        if a.function == "constant":
            attrs = f'value="{_num(v[0])}"'
        elif a.function == "linear":
            attrs = f'slope="{_num(v[1])}" intercept="{_num(v[0])}"'
        elif a.function == "polynomial":
            attrs = f'coefficients="{" ".join(_num(t) for t in v)}"'
        else:
            n = len(v) // 2
            attrs = f'x="{" ".join(_num(t) for t in v[:n])}" y="{" ".join(_num(t) for t in v[n:])}"'
        lines.append(f'    <closure name="{_q(a.name)}" type="coupling" joint="{_q(jn)}" driver="{_q(driver)}" '
                     f'function="{a.function}" {attrs}/>')
    lines.append("  </kneeopt>\n</robot>\n")
    return "\n".join(lines)


def mechanism_from_osim(path: str | Path, joint: str, name: str | None = None) -> Any:
    """The ``CustomJoint`` ``joint`` of the model at ``path`` as a kneeopt
    :class:`~kneeopt.model.mechanism.Mechanism` (:func:`urdf_from_custom_joint`)."""
    from ..model import parse_mechanism

    cj = read_custom_joint(path, joint)
    return parse_mechanism(urdf_from_custom_joint(cj, name), str(path))
