"""OpenSim 4.6 in a process of its own, for the tests (``tests/osim_support.py`` calls it).

OpenSim's Python package bundles a CasADi library of the same soname as the ``casadi``
package's and a different version: whichever loads second fails to import. The tests
therefore never import ``opensim`` next to kneeopt's CasADi; they send this script one JSON
task on stdin and read its JSON answer on stdout. Tasks:

- ``version``;
- ``simm_spline`` (x, y, t): OpenSim's SimmSpline values and first derivatives at t;
- ``build`` (joint, path): a model of two bodies joined by a CustomJoint, built with
  OpenSim's API from the joint's numbers, printed to ``path``;
- ``poses`` (path, coordinate, values, fixed, moving): ``T_fixed_moving`` at each value;
- ``assemble`` (path, coordinates: list of {name: value}, fixed, moving, markers): for each
  set, the pose and marker positions as set, then after ``Model.assemble``, what the assembly
  raised, if anything, every body's pose in ground at both stages, and the model's size
  (coordinates, constraints, markers, bodies, and each joint's OpenSim type);
- ``assemble_locked`` (path, coordinates, locked, fixed, moving, markers): for each set, the
  model read again with the set as its coordinates' default values and the coordinates named in
  ``locked`` locked there (OpenSim keeps a locked coordinate only when it is locked before
  ``initSystem``, which assembles); the pose, markers and bodies then, and the coordinates.
"""

from __future__ import annotations

import json
import sys

import numpy as np


def _opensim():
    import opensim

    opensim.Logger.setLevelString("error")
    return opensim


def _matrix(X) -> list:
    T = np.eye(4)
    R, p = X.R(), X.p()
    for i in range(3):
        T[i, 3] = p.get(i)
        for j in range(3):
            T[i, j] = R.get(i, j)
    return T.tolist()


def _relative(model, state, fixed: str, moving: str) -> list:
    b = model.getBodySet()
    Tf = np.array(_matrix(b.get(fixed).getTransformInGround(state)))
    Tm = np.array(_matrix(b.get(moving).getTransformInGround(state)))
    return (np.linalg.inv(Tf) @ Tm).tolist()


def version(task: dict) -> dict:
    return {"version": _opensim().__version__}


def simm_spline(task: dict) -> dict:
    osim = _opensim()
    f = osim.SimmSpline()
    for a, b in zip(task["x"], task["y"]):
        f.addPoint(float(a), float(b))
    first = osim.StdVectorInt()
    first.append(0)
    return {"value": [f.calcValue(osim.Vector(1, float(t))) for t in task["t"]],
            "derivative": [f.calcDerivative(first, osim.Vector(1, float(t))) for t in task["t"]]}


def _body_xyz(R: np.ndarray) -> list:
    b = np.arctan2(R[0, 2], np.hypot(R[0, 0], R[0, 1]))
    return [float(np.arctan2(-R[1, 2], R[2, 2])), float(b), float(np.arctan2(-R[0, 1], R[0, 0]))]


def build(task: dict) -> dict:
    osim = _opensim()
    j = task["joint"]
    model = osim.Model()
    model.setName(j["name"])
    parent = osim.Body(j["parent"], 1.0, osim.Vec3(0), osim.Inertia(0.001))
    child = osim.Body(j["child"], 1.0, osim.Vec3(0), osim.Inertia(0.001))
    model.addBody(parent)
    model.addBody(child)
    model.addJoint(osim.WeldJoint("ground_weld", model.getGround(), parent))
    st = osim.SpatialTransform()
    for i, a in enumerate(j["axes"]):
        ta = st.updTransformAxis(i)
        ta.setAxis(osim.Vec3(*(float(v) for v in a["axis"])))
        names = osim.ArrayStr()
        if a["coordinate"]:
            names.append(a["coordinate"])
        ta.setCoordinateNames(names)
        v = a["values"]
        if a["function"] == "constant":
            fn = osim.Constant(v[0])
        elif a["function"] == "linear":
            fn = osim.LinearFunction(v[1], v[0])
        elif a["function"] == "polynomial":
            fn = osim.PolynomialFunction(osim.Vector([float(c) for c in reversed(v)]))
        elif a["function"] == "simm_spline":
            n = len(v) // 2
            fn = osim.SimmSpline()
            for x, y in zip(v[:n], v[n:]):
                fn.addPoint(float(x), float(y))
        else:
            raise ValueError(a["function"])
        ta.setFunction(fn)
        fn.thisown = False  # the axis owns its function now

    def vec(T: list, rot: bool):
        T = np.array(T)
        return osim.Vec3(*(_body_xyz(T[:3, :3]) if rot else [float(t) for t in T[:3, 3]]))

    joint = osim.CustomJoint(j["name"], parent, vec(j["parent_T"], False), vec(j["parent_T"], True),
                             child, vec(j["child_T"], False), vec(j["child_T"], True), st)
    model.addJoint(joint)
    for k in range(joint.numCoordinates()):
        c = joint.upd_coordinates(k)
        lo, hi = j["ranges"][c.getName()]
        c.setRangeMin(lo)
        c.setRangeMax(hi)
    model.finalizeConnections()
    model.printToXML(task["path"])
    return {"path": task["path"]}


def poses(task: dict) -> dict:
    osim = _opensim()
    model = osim.Model(task["path"])
    state = model.initSystem()
    c = model.getCoordinateSet().get(task["coordinate"])
    out = []
    for v in task["values"]:
        c.setValue(state, float(v), False)
        model.realizePosition(state)
        out.append(_relative(model, state, task["fixed"], task["moving"]))
    return {"poses": out, "coordinates": model.getNumCoordinates(), "constraints": model.getConstraintSet().getSize(),
            "markers": model.getMarkerSet().getSize(), "bodies": model.getBodySet().getSize()}


def assemble(task: dict) -> dict:
    osim = _opensim()
    model = osim.Model(task["path"])
    state = model.initSystem()
    cs = model.getCoordinateSet()
    markers = model.getMarkerSet()
    out = []

    bodies = model.getBodySet()

    def snapshot():
        model.realizePosition(state)
        return {"pose": _relative(model, state, task["fixed"], task["moving"]),
                "markers": {m: [markers.get(m).getLocationInGround(state).get(i) for i in range(3)]
                            for m in task.get("markers", [])},
                "bodies": {bodies.get(k).getName(): _matrix(bodies.get(k).getTransformInGround(state))
                           for k in range(bodies.getSize())}}

    for values in task["coordinates"]:
        for name, v in values.items():
            cs.get(name).setValue(state, float(v), False)
        entry = {"set": snapshot(), "error": None}
        try:
            model.assemble(state)
        except Exception as e:  # what OpenSim's assembly says, reported as it is
            entry["error"] = " ".join(str(e).split())
        entry["assembled"] = snapshot()
        entry["coordinates"] = {cs.get(k).getName(): cs.get(k).getValue(state) for k in range(cs.getSize())}
        out.append(entry)
    joints = model.getJointSet()
    return {"results": out, "coordinates": cs.getSize(), "constraints": model.getConstraintSet().getSize(),
            "markers": markers.getSize(), "bodies": bodies.getSize(),
            "joints": {joints.get(k).getName(): joints.get(k).getConcreteClassName() for k in range(joints.getSize())}}


def assemble_locked(task: dict) -> dict:
    osim = _opensim()
    out = []
    for values in task["coordinates"]:
        model = osim.Model(task["path"])
        cs = model.updCoordinateSet()
        for name, v in values.items():
            cs.get(name).setDefaultValue(float(v))
        for name in task["locked"]:
            cs.get(name).set_locked(True)
        entry = {"error": None}
        try:
            state = model.initSystem()
            model.assemble(state)
        except Exception as e:  # what OpenSim's assembly says, reported as it is
            entry["error"] = " ".join(str(e).split())
            out.append(entry)
            continue
        model.realizePosition(state)
        bodies, markers = model.getBodySet(), model.getMarkerSet()
        entry["assembled"] = {
            "pose": _relative(model, state, task["fixed"], task["moving"]),
            "markers": {m: [markers.get(m).getLocationInGround(state).get(i) for i in range(3)]
                        for m in task.get("markers", [])},
            "bodies": {bodies.get(k).getName(): _matrix(bodies.get(k).getTransformInGround(state))
                       for k in range(bodies.getSize())}}
        entry["coordinates"] = {cs.get(k).getName(): cs.get(k).getValue(state) for k in range(cs.getSize())}
        out.append(entry)
    return {"results": out}


TASKS = {f.__name__: f for f in (version, simm_spline, build, poses, assemble, assemble_locked)}

if __name__ == "__main__":
    task = json.load(sys.stdin)
    json.dump(TASKS[task["task"]](task), sys.stdout)
