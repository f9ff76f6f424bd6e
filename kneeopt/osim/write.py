"""A kneeopt mechanism written as an OpenSim 4 model (``.osim`` XML, written without OpenSim).

Two forms:

- :func:`spline_model`, for any one-degree-of-freedom mechanism: the fixed link welded to
  ground, the moving link on a ``CustomJoint`` whose coordinate is the driver and whose six
  transform axes are OpenSim ``SimmSpline``s of it, through the poses kneeopt solves at the
  knots (the form OpenSim's own knees take). Rotations about the fixed bone's lateral axis,
  its anterior axis and their cross product, in that body-fixed order (flexion first: no
  gimbal lock in a knee's range); translations along the fixed link's axes. Between knots
  the splines depart from kneeopt's motion: :attr:`SplineExport.error_mm` and
  :attr:`SplineExport.error_deg` say by how much, measured against kneeopt's poses between
  every two knots.
- :func:`mechanism_model`, the mechanism itself where OpenSim has the parts: every link a body,
  each joint the OpenSim joint that moves as it does (:data:`EXACT_JOINTS`: revolute joints as
  ``PinJoint``s, prismatic ones as ``SliderJoint``s, spherical as ``BallJoint``s, floating as
  ``FreeJoint``s, fixed as ``WeldJoint``s), each closure the constraint that holds as it does
  (:data:`EXACT_CLOSURES`); :func:`exact_coordinates` gives the model's coordinates at a
  kneeopt configuration.

Both carry the named points of the bodies they keep as markers. Numbers are written in the
shortest form that reads back exactly.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from xml.sax.saxutils import escape

import numpy as np

from ..errors import InfeasiblePoseError, ModelError
from ..geometry.rotations import FloatArray
from ..model.kinds import Closure
from ..model.mechanism import Joint, Mechanism
from .read import body_xyz_from_matrix

ROTATION_AXES_NOTE = "rotation1 about the fixed bone's lateral axis, rotation2 its anterior axis, rotation3 their cross product"


def _n(v: float) -> str:
    return repr(float(v)) if v != 0 else "0"


def _v(vals: FloatArray | tuple[float, ...] | list[float]) -> str:
    return " ".join(_n(v) for v in vals)


def _body(name: str) -> str:
    # kinematics only: a unit mass and a small inertia keep OpenSim's mass matrix regular
    return (f'<Body name="{escape(name)}"><mass>1</mass><mass_center>0 0 0</mass_center>'
            f'<inertia>0.001 0.001 0.001 0 0 0</inertia></Body>')


def _offset(name: str, body: str, T: FloatArray) -> str:
    return (f'<PhysicalOffsetFrame name="{escape(name)}"><socket_parent>/bodyset/{escape(body)}</socket_parent>'
            f'<translation>{_v(T[:3, 3])}</translation><orientation>{_v(body_xyz_from_matrix(T[:3, :3]))}</orientation>'
            f'</PhysicalOffsetFrame>')


def _document(name: str, bodies: list[str], joints: list[str], constraints: list[str], markers: list[str],
              note: str) -> str:
    lines = ['<?xml version="1.0" encoding="UTF-8" ?>', '<OpenSimDocument Version="40000">',
             f'  <Model name="{escape(name)}">', f"    <credits>{escape(note)}</credits>",
             "    <length_units>meters</length_units>", "    <force_units>N</force_units>",
             '    <Ground name="ground"/>', '    <BodySet name="bodyset"><objects>']
    lines += [f"      {b}" for b in bodies]
    lines += ["    </objects></BodySet>", '    <JointSet name="jointset"><objects>']
    lines += [f"      {j}" for j in joints]
    lines += ["    </objects></JointSet>", '    <ConstraintSet name="constraintset"><objects>']
    lines += [f"      {c}" for c in constraints]
    lines += ["    </objects></ConstraintSet>", '    <MarkerSet name="markerset"><objects>']
    lines += [f"      {m}" for m in markers]
    lines += ["    </objects></MarkerSet>", "  </Model>", "</OpenSimDocument>", ""]
    return "\n".join(lines)


def _markers(mech: Mechanism, links: set[str]) -> tuple[list[str], list[str]]:
    """Markers of the points on ``links``; the names of the points left out."""
    out, skipped = [], []
    for p in mech.points:
        if p.link in links:
            out.append(f'<Marker name="{escape(p.name)}"><socket_parent_frame>/bodyset/{escape(p.link)}'
                       f'</socket_parent_frame><location>{_v(mech.point_xyz(p.name))}</location></Marker>')
        else:
            skipped.append(p.name)
    return out, skipped


def _weld(fixed: str) -> str:
    return (f'<WeldJoint name="ground_{escape(fixed)}"><socket_parent_frame>/ground</socket_parent_frame>'
            f'<socket_child_frame>/bodyset/{escape(fixed)}</socket_child_frame></WeldJoint>')


# --------------------------------------------------------------------------- the spline form


@dataclass(frozen=True)
class SplineExport:
    """A spline model and what it is worth.

    ``knots`` (n,) [SI] driver values; ``axes`` (3, 3) rows the rotation axes in the fixed link
    frame; ``values`` (n, 6) the six transform-axis values at the knots (rad, m);
    ``error_mm`` the largest distance between a point of the moving body (its origin and its
    named points) placed by the splines and by kneeopt, ``error_deg`` the largest angle between
    the two orientations, both over ``checked`` driver values between the knots;
    ``residual`` the largest closure residual of kneeopt's poses [m or rad]; per checked value,
    ``checked_values`` (m, 6) kneeopt's own transform-axis values and ``errors_mm``,
    ``errors_deg`` (m,) the spline's errors.
    """

    text: str
    driver: str
    unit: str
    knots: FloatArray
    axes: FloatArray
    values: FloatArray
    error_mm: float
    error_deg: float
    checked: FloatArray
    residual: float
    skipped_points: list[str] = field(default_factory=list)
    checked_values: FloatArray = field(default_factory=lambda: np.zeros((0, 6)))
    errors_mm: FloatArray = field(default_factory=lambda: np.zeros(0))
    errors_deg: FloatArray = field(default_factory=lambda: np.zeros(0))

    def poses(self, driver_values: FloatArray) -> FloatArray:
        """``T_fixed_moving`` (k, 4, 4) of the spline model at ``driver_values`` (as OpenSim evaluates it)."""
        return spline_poses(self.knots, self.values, self.axes, driver_values)


def rotation_axes(mech: Mechanism) -> FloatArray:
    """Rows: the fixed bone's lateral axis, its anterior axis and their cross product (fixed link frame)."""
    an = mech.anatomy
    assert an is not None
    bone = "femur" if an.femur == mech.fixed_link else "tibia"
    d = an.directions(bone)
    a1 = np.asarray(d["lateral"], dtype=float)
    a2 = np.asarray(d["anterior"], dtype=float)
    return np.array([a1, a2, np.cross(a1, a2)])


def axis_values(poses: FloatArray, axes: FloatArray) -> FloatArray:
    """The six transform-axis values (n, 6) of ``T_fixed_moving`` (n, 4, 4): three body-fixed angles
    about ``axes`` (rows, orthonormal, right-handed) [rad], unwrapped, then x, y, z [m]."""
    A = axes.T
    angles = np.array([body_xyz_from_matrix(A.T @ T[:3, :3] @ A) for T in poses])
    angles = np.unwrap(angles, axis=0)
    out: FloatArray = np.column_stack([angles, poses[:, :3, 3]])
    return out


def spline_poses(knots: FloatArray, values: FloatArray, axes: FloatArray, x: FloatArray) -> FloatArray:
    """Poses (k, 4, 4) that SimmSplines of ``values`` (n, 6) over ``knots`` give at ``x`` (k,)."""
    from ..kinematics.closures import PiecewisePolynomial

    x = np.atleast_1d(np.asarray(x, dtype=float))
    v = np.column_stack([PiecewisePolynomial.simm_spline(knots, values[:, i])(x) for i in range(6)])
    T = np.tile(np.eye(4), (len(x), 1, 1))
    for k in range(len(x)):
        R = np.eye(3)
        for i in range(3):
            R = R @ _rotation(axes[i], v[k, i])
        T[k, :3, :3] = R
        T[k, :3, 3] = v[k, 3:]
    return T


def _rotation(axis: FloatArray, angle: float) -> FloatArray:
    from ..geometry.rotations import matrix_from_axis_angle

    return matrix_from_axis_angle(axis, angle)


def _moving_points(mech: Mechanism) -> list[FloatArray]:
    """Local coordinates (3,) of the moving body's origin and named points."""
    return [np.zeros(3)] + [mech.point_xyz(p.name) for p in mech.points if p.link == mech.moving_link]


def spline_model(mech: Mechanism, driver: str, knots: FloatArray, *, between: int = 4,
                 name: str | None = None, progress: Callable[[float], object] | None = None) -> SplineExport:
    """The mechanism as an OpenSim model: a ``CustomJoint`` of SimmSplines of ``driver`` through
    kneeopt's poses at ``knots`` (n >= 4, increasing, SI), with the spline error measured at
    ``between`` values inside every interval; ``progress`` (optional) is called with each pose
    solved, as :func:`kneeopt.kinematics.sweep.sweep` calls it.

    Raises
    ------
    InfeasiblePoseError
        A knot where the mechanism has no pose (the values are named).
    """
    from ..kinematics.sweep import sweep
    from ..units import display_unit, to_display

    knots = np.asarray(knots, dtype=float)
    if knots.ndim != 1 or len(knots) < 4 or np.any(np.diff(knots) <= 0):
        raise ModelError("the spline export needs at least 4 strictly increasing driver values", source=mech.source)
    res = sweep(mech, driver, knots, progress=progress)
    if not res.feasible.all():
        bad = res.requested[~res.feasible]
        u = display_unit(res.driver_unit)
        raise InfeasiblePoseError(
            f"{mech.name}: no pose at {driver} = {', '.join(f'{to_display(v, res.driver_unit):.6g}' for v in bad[:5])} "
            f"{u}; feasible interval(s): "
            + ", ".join(f"[{to_display(a, res.driver_unit):.6g}, {to_display(b, res.driver_unit):.6g}]"
                        for a, b in res.intervals) + f" {u}; choose knots inside one")
    axes = rotation_axes(mech)
    values = axis_values(res.motion.poses, axes)
    t = (np.arange(1, between + 1) / (between + 1))[None, :]
    checked = (knots[:-1, None] + t * np.diff(knots)[:, None]).ravel()
    dense = sweep(mech, driver, checked, progress=progress)
    if not dense.feasible.all():
        raise InfeasiblePoseError(f"{mech.name}: the motion has no pose at some {driver} values between the knots "
                                  "(a fold inside the range); choose a range without one")
    T_k = dense.motion.poses
    T_s = spline_poses(knots, values, axes, checked)
    errors_m = np.zeros(len(checked))
    for p in _moving_points(mech):
        a = np.einsum("nij,j->ni", T_k[:, :3, :3], p) + T_k[:, :3, 3]
        b = np.einsum("nij,j->ni", T_s[:, :3, :3], p) + T_s[:, :3, 3]
        errors_m = np.maximum(errors_m, np.linalg.norm(a - b, axis=1))
    from ..geometry.rotations import rotation_angle

    errors_rad = np.asarray(rotation_angle(np.einsum("nji,njk->nik", T_k[:, :3, :3], T_s[:, :3, :3])))
    err_m, err_rad = float(errors_m.max()), float(errors_rad.max())
    checked_values = axis_values(T_k, axes)
    checked_values[:, :3] += 2 * np.pi * np.round((values[:-1].repeat(between, axis=0)[:, :3]
                                                   - checked_values[:, :3]) / (2 * np.pi))
    coord = driver
    f, m = mech.fixed_link, mech.moving_link
    axis_xml = []
    labels = ["rotation1", "rotation2", "rotation3", "translation1", "translation2", "translation3"]
    directions = list(axes) + list(np.eye(3))
    for i, label in enumerate(labels):
        axis_xml.append(f'<TransformAxis name="{label}"><coordinates>{escape(coord)}</coordinates>'
                        f'<axis>{_v(directions[i])}</axis><SimmSpline name="function"><x>{_v(knots)}</x>'
                        f'<y>{_v(values[:, i])}</y></SimmSpline></TransformAxis>')
    joint = (f'<CustomJoint name="{escape(mech.name)}_joint"><socket_parent_frame>{escape(f)}_offset</socket_parent_frame>'
             f'<socket_child_frame>{escape(m)}_offset</socket_child_frame><coordinates>'
             f'<Coordinate name="{escape(coord)}"><default_value>{_n(knots[0])}</default_value>'
             f'<range>{_n(knots[0])} {_n(knots[-1])}</range><clamped>false</clamped><locked>false</locked>'
             f'</Coordinate></coordinates><frames>{_offset(f"{f}_offset", f, np.eye(4))}'
             f'{_offset(f"{m}_offset", m, np.eye(4))}</frames><SpatialTransform>{"".join(axis_xml)}'
             f'</SpatialTransform></CustomJoint>')
    markers, skipped = _markers(mech, {f, m})
    u = display_unit(res.driver_unit)
    note = (f"kneeopt export of {mech.name}: {m} on {f}, six SimmSplines of {coord} through kneeopt's poses at "
            f"{len(knots)} knots from {to_display(knots[0], res.driver_unit):.6g} to "
            f"{to_display(knots[-1], res.driver_unit):.6g} {u} ({ROTATION_AXES_NOTE}); spline error "
            f"{err_m * 1e3:.3g} mm, {np.degrees(err_rad):.3g} deg")
    text = _document(name or mech.name, [_body(f), _body(m)], [_weld(f), joint], [], markers, note)
    return SplineExport(text, driver, res.driver_unit, knots, axes, values, err_m * 1e3, float(np.degrees(err_rad)),
                        checked, float(max(res.residual.max(), dense.residual.max())), skipped, checked_values,
                        errors_m * 1e3, np.degrees(errors_rad))


# --------------------------------------------------------------------------- the mechanism itself

#: kneeopt joint type -> the OpenSim joint written for it by :func:`mechanism_model`
EXACT_JOINTS = {"revolute": "PinJoint", "continuous": "PinJoint", "prismatic": "SliderJoint",
                "spherical": "BallJoint", "floating": "FreeJoint", "fixed": "WeldJoint"}
#: kneeopt closure kind -> the OpenSim constraint written for it
EXACT_CLOSURES = {"distance": "ConstantDistanceConstraint", "coincident": "PointConstraint",
                  "coupling": "CoordinateCouplerConstraint"}
#: characters OpenSim does not take in a component's name (they separate the parts of a component path)
_BAD_NAME_CHARACTERS = set("/\\*+ \t\n\r")
_HINT = "; export the spline form instead (kneeopt export ... --osim OUT.osim without --exact)"


def _frame_turning(e: int, axis: tuple[float, float, float]) -> FloatArray:
    """The rotation (3, 3) that turns the unit vector along coordinate ``e`` (0 x, 2 z) onto ``axis``
    by the smallest angle (the identity when they are the same): OpenSim's PinJoint turns about its
    frames' z axis and its SliderJoint slides along their x axis."""
    from ..geometry.rotations import matrix_from_axis_angle

    a = np.asarray(axis, dtype=float) / np.linalg.norm(axis)
    u = np.eye(3)[e]
    turn = np.cross(u, a)
    s, c = float(np.linalg.norm(turn)), float(u @ a)
    if s < 1e-15:
        return np.eye(3) if c > 0 else matrix_from_axis_angle(np.eye(3)[(e + 1) % 3], np.pi)
    return matrix_from_axis_angle(turn / s, float(np.arctan2(s, c)))


def _joint_frames(mech: Mechanism, j: Joint) -> tuple[FloatArray, FloatArray]:
    """``T_parent_F`` and ``T_child_M`` (4, 4) [m] of the OpenSim joint written for ``j``: the child
    link's frame in the parent link's is ``T_parent_F @ X(q) @ inv(T_child_M)``, ``X(q)`` the OpenSim
    joint's own motion, as kneeopt places it (origin, pivot and axis)."""
    from ..geometry.rotations import matrix_from_rpy

    xyz, rpy = mech.joint_origin(j)
    turn = np.eye(3)
    if j.type in ("revolute", "continuous"):
        turn = _frame_turning(2, j.axis)
    elif j.type == "prismatic":
        turn = _frame_turning(0, j.axis)
    F, M = np.eye(4), np.eye(4)
    F[:3, :3] = matrix_from_rpy(rpy) @ turn
    M[:3, :3] = turn
    if j.pivot is not None:
        F[:3, 3] = mech.point_xyz(j.pivot[0])
        M[:3, 3] = mech.point_xyz(j.pivot[1])
    else:
        F[:3, 3] = xyz
    return F, M


def _coordinate(name: str, rng: tuple[float, float], clamped: bool) -> str:
    return (f'<Coordinate name="{escape(name)}"><default_value>0</default_value><range>{_n(rng[0])} {_n(rng[1])}'
            f'</range><clamped>{"true" if clamped else "false"}</clamped><locked>false</locked></Coordinate>')


def exact_coordinate_names(j: Joint) -> list[str]:
    """The OpenSim coordinates of the joint written for ``j``, in OpenSim's order: a one-coordinate joint's
    is the joint's own name; a BallJoint's ``J_rx, J_ry, J_rz`` (body-fixed x-y-z); a FreeJoint's those,
    then ``J_tx, J_ty, J_tz`` (the translation in the parent frame)."""
    if j.type in ("revolute", "continuous", "prismatic"):
        return [j.name]
    if j.type == "spherical":
        return [f"{j.name}_r{k}" for k in "xyz"]
    if j.type == "floating":
        return [f"{j.name}_r{k}" for k in "xyz"] + [f"{j.name}_t{k}" for k in "xyz"]
    return []


def _coordinates(j: Joint) -> str:
    """The ``<coordinates>`` of the joint written for ``j``: a limited one-coordinate joint's range is its
    limits (clamped, so that OpenSim's assembly keeps them as kneeopt does); unlimited, the whole turn
    [rad] or +-1 m, not clamped; rotations of a ball or free joint the whole turn, translations +-1 m."""
    pi = float(np.pi)
    out = []
    for name in exact_coordinate_names(j):
        if j.type in ("revolute", "continuous", "prismatic"):
            whole = (-pi, pi) if j.type != "prismatic" else (-1.0, 1.0)
            limited = j.lower is not None and j.upper is not None
            rng = (j.lower, j.upper) if j.lower is not None and j.upper is not None else whole
            out.append(_coordinate(name, rng, limited))
        else:
            out.append(_coordinate(name, (-pi, pi) if "_r" in name[-3:] else (-1.0, 1.0), False))
    return f"<coordinates>{''.join(out)}</coordinates>" if out else ""


def _exact_joint(mech: Mechanism, j: Joint) -> str:
    """One kneeopt joint as the OpenSim joint of :data:`EXACT_JOINTS`."""
    tag = EXACT_JOINTS.get(j.type)
    if tag is None:
        raise ModelError(f"joint '{j.name}' ({j.type}) has no OpenSim counterpart in this export{_HINT}",
                         source=mech.source)
    F, M = _joint_frames(mech, j)
    frames = f'{_offset(f"{j.parent}_offset", j.parent, F)}{_offset(f"{j.child}_offset", j.child, M)}'
    return (f'<{tag} name="{escape(j.name)}"><socket_parent_frame>{escape(j.parent)}_offset</socket_parent_frame>'
            f'<socket_child_frame>{escape(j.child)}_offset</socket_child_frame>{_coordinates(j)}'
            f'<frames>{frames}</frames></{tag}>')


def _function_xml(mech: Mechanism, c: Closure) -> str:
    """A coupling closure's function as an OpenSim function element (SI, as kneeopt's)."""
    v = c.values
    if c.function == "constant":
        return f"<Constant><value>{_n(v[0])}</value></Constant>"
    if c.function == "linear":
        return f"<LinearFunction><coefficients>{_n(v[1])} {_n(v[0])}</coefficients></LinearFunction>"
    if c.function == "polynomial":
        return f"<PolynomialFunction><coefficients>{_v(list(reversed(v)))}</coefficients></PolynomialFunction>"
    if c.function == "simm_spline":
        n = len(v) // 2
        return f"<SimmSpline><x>{_v(list(v[:n]))}</x><y>{_v(list(v[n:]))}</y></SimmSpline>"
    raise ModelError(f"closure '{c.name}': a coupling by a {c.function.replace('_', ' ')} has no OpenSim function "
                     f"that evaluates it the same (OpenSim 4.6's NaturalCubicSpline has SimmSpline's end "
                     f"conditions){_HINT}", source=mech.source)


def _exact_constraint(mech: Mechanism, c: Closure) -> str:
    """One kneeopt closure as the OpenSim constraint of :data:`EXACT_CLOSURES`."""
    name = escape(c.name)
    if c.kind in ("distance", "coincident"):
        l1, l2 = mech.point(c.point1).link, mech.point(c.point2).link
        loc = (f"<socket_body_1>/bodyset/{escape(l1)}</socket_body_1><socket_body_2>/bodyset/{escape(l2)}"
               f"</socket_body_2><location_body_1>{_v(mech.point_xyz(c.point1))}</location_body_1>"
               f"<location_body_2>{_v(mech.point_xyz(c.point2))}</location_body_2>")
        if c.kind == "distance":
            return (f'<ConstantDistanceConstraint name="{name}">{loc}<constant_distance>{_n(mech.value(c.length))}'
                    f'</constant_distance></ConstantDistanceConstraint>')
        return f'<PointConstraint name="{name}">{loc}</PointConstraint>'
    if c.kind == "coupling":
        return (f'<CoordinateCouplerConstraint name="{name}"><coupled_coordinates_function>{_function_xml(mech, c)}'
                f'</coupled_coordinates_function><independent_coordinate_names>{escape(c.driver)}'
                f'</independent_coordinate_names><dependent_coordinate_name>{escape(c.joint)}'
                f'</dependent_coordinate_name><scale_factor>1</scale_factor></CoordinateCouplerConstraint>')
    raise ModelError(f"closure '{c.name}' of kind '{c.kind}' has no OpenSim constraint in this export; "
                     f"written: {', '.join(f'{k} ({v})' for k, v in EXACT_CLOSURES.items())}{_HINT}",
                     source=mech.source)


def _check_names(mech: Mechanism) -> None:
    """Names OpenSim takes, none of them used twice where OpenSim needs them unique."""
    named = ([("link", link.name) for link in mech.links] + [("joint", j.name) for j in mech.joints]
             + [("closure", c.name) for c in mech.closures] + [("point", p.name) for p in mech.points])
    for what, name in named:
        bad = sorted(set(name) & _BAD_NAME_CHARACTERS)
        if not name or bad or name == "ground":
            why = "'ground' is OpenSim's" if name == "ground" else f"holds {', '.join(repr(b) for b in bad)}"
            raise ModelError(f"{what} name '{name}' is no OpenSim component name ({why}); rename it{_HINT}",
                             source=mech.source)
    seen: dict[str, str] = {}
    coords = [(f"coordinate of joint '{j.name}'", n) for j in mech.joints for n in exact_coordinate_names(j)]
    for what, name in coords + [("closure", c.name) for c in mech.closures]:
        if name in seen:
            raise ModelError(f"'{name}' would name both the {seen[name]} and the {what} in OpenSim; rename one",
                             source=mech.source)
        seen[name] = what


def mechanism_model(mech: Mechanism, name: str | None = None) -> str:
    """The mechanism itself as an OpenSim model: each link a body (unit mass: kinematics only), the root
    link welded to ground, each joint the OpenSim joint of :data:`EXACT_JOINTS` (its coordinates named by
    :func:`exact_coordinate_names`, 0 in kneeopt's reference configuration), each closure the constraint
    of :data:`EXACT_CLOSURES`, each named point a marker.

    Raises
    ------
    ModelError
        A closure OpenSim has no constraint for here, or a name OpenSim cannot take (named), with the
        spline form to use instead.
    """
    _check_names(mech)
    bodies = [_body(link.name) for link in mech.links]
    joints = [_weld(mech.root_link)] + [_exact_joint(mech, j) for j in mech.joints]
    constraints = [_exact_constraint(mech, c) for c in mech.closures]
    markers, _ = _markers(mech, {link.name for link in mech.links})
    note = (f"kneeopt export of {mech.name}, the mechanism itself: "
            f"{len(mech.joints)} joint(s), {len(constraints)} constraint(s)")
    return _document(name or mech.name, bodies, joints, constraints, markers, note)


def exact_coordinates(mech: Mechanism, q: FloatArray) -> dict[str, float]:
    """The OpenSim coordinate values [rad, m] of :func:`mechanism_model`'s model at kneeopt's
    configuration ``q`` (nq,): the same pose of every body."""
    import pinocchio as pin

    pm = mech.pinocchio
    out: dict[str, float] = {}
    for j in mech.joints:
        names = exact_coordinate_names(j)
        if not names:
            continue
        sl = pm.joints[j.name]
        qj = np.asarray(q[sl.idx_q:sl.idx_q + sl.nq], dtype=float)
        if j.type in ("revolute", "continuous", "prismatic"):
            values = [float(qj[0])]
        elif j.type == "spherical":
            values = list(ball_coordinates(pin.XYZQUATToSE3(np.r_[0.0, 0.0, 0.0, qj]).rotation))
        else:
            X = pin.XYZQUATToSE3(qj)
            values = list(ball_coordinates(X.rotation)) + [float(t) for t in X.translation]
        out.update(zip(names, (float(v) for v in values)))
    return out


def ball_coordinates(R: FloatArray) -> FloatArray:
    """OpenSim ``BallJoint`` coordinate values (3,) [rad] of the rotation ``R`` of its child offset
    frame in its parent offset frame (body-fixed x-y-z)."""
    return body_xyz_from_matrix(R)

