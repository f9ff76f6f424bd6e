"""MKO beside OpenSim 4.6's inverse kinematics on the same markers with the same leg.

The hinge-knee leg of ``problems/jam_lenhart2015_overground_hinge.toml`` (calibrated on the JAM static
trial) is written as an OpenSim model: pelvis on a ``FreeJoint``, ball joints at the hip and the ankle
centres, a ``PinJoint`` about the hinge's axis at the knee, every marker on its body at the calibrated
position. OpenSim's ``InverseKinematicsSolver`` tracks the 515 frames of the overground walk (every marker
weight 1, as the MKO's); kneeopt's MKO fits the same frames, in the same process one after the other, with each
frame solver: IPOPT, the constrained least squares (``[mko] solver = "least_squares"``, ``kneeopt.nlp.lsq``)
evaluated by CasADi, and the same with its derivatives compiled to C (compiled, or loaded from the cache, before
the timing; the time it took is printed). Both minimise the same sum of squared marker distances over the same
configurations, so their knee angles must agree; the script prints each one's frames per second, its ratio to
OpenSim's, marker RMS, and the largest difference of their knee flexion. OpenSim's time is its IK solver's
``assemble`` and ``track`` calls (the model, ``initSystem`` and the solver's creation not counted); kneeopt's is
given both ways: the frames alone (each frame's solve and read-back, as ``track``) and the whole fit with the
NLP's build and the solver's creation (``--profile``: where kneeopt's time
goes, by cProfile, which slows what it measures). OpenSim's PinJoint turns
the shank in the femur frame, kneeopt's hinge the femur in the tibia frame: the coordinates are opposite.
OpenSim runs in a child process: its wheel carries a CasADi library of its own, and CasADi's and OpenSim's
Python modules cannot be loaded into one process.

Usage: ``KNEEOPT_SHARED_DATA=../shared/data python benchmarks/markers_opensim.py [--accuracy 1e-5]``
(needs ``pip install opensim``). The last line is ``opensim_fps=... ipopt_fps=... ipopt_ratio=...
least_squares_fps=... least_squares_compiled_fps=... least_squares_compiled_ratio=...``.
"""

from __future__ import annotations

import argparse
import sys as _sys
import time
from pathlib import Path as _Path

_sys.path.insert(0, str(_Path(__file__).resolve().parents[1]))  # run from a checkout without installing

import numpy as np  # noqa: E402

ROOT = _Path(__file__).resolve().parents[1]


def _euler_xyz(R: np.ndarray) -> tuple[float, float, float]:
    """Body-fixed X-Y-Z angles (OpenSim's frame orientations) of R = Rx(a) Ry(b) Rz(c)."""
    b = float(np.arcsin(np.clip(R[0, 2], -1, 1)))
    return float(np.arctan2(-R[1, 2], R[2, 2])), b, float(np.arctan2(-R[0, 1], R[0, 0]))


def geometry_json(cal) -> dict:
    """What OpenSim needs of the calibrated leg, in plain numbers [m]."""
    g = cal.geometry
    return {"links": list(g.links), "hip_in_pelvis": list(g.hip_in_pelvis), "hip_in_thigh": list(g.hip_in_thigh),
            "ankle_in_shank": list(g.ankle_in_shank), "ankle_in_foot": list(g.ankle_in_foot),
            "T_thigh_femur": np.asarray(g.T_thigh_femur).tolist(), "T_shank_tibia": np.asarray(g.T_shank_tibia).tolist(),
            "markers": {k: [link, list(map(float, xyz))] for k, (link, xyz) in g.markers.items()}}


def opensim_leg(g: dict, path: _Path):
    import opensim as osim

    pelvis_n, thigh_n, shank_n, foot_n = g["links"]
    m = osim.Model()
    m.setName("leg_hinge")
    bodies = {}
    for n in g["links"]:
        b = osim.Body(n, 1.0, osim.Vec3(0), osim.Inertia(0.01, 0.01, 0.01))
        m.addBody(b)
        bodies[n] = b
    v = lambda x: osim.Vec3(*(float(c) for c in x))  # noqa: E731
    zero = [0.0, 0.0, 0.0]
    m.addJoint(osim.FreeJoint("pelvis_free", m.getGround(), v(zero), v(zero), bodies[pelvis_n], v(zero), v(zero)))
    m.addJoint(osim.BallJoint("hip", bodies[pelvis_n], v(g["hip_in_pelvis"]), v(zero), bodies[thigh_n],
                              v(g["hip_in_thigh"]), v(zero)))
    T, S = np.array(g["T_thigh_femur"]), np.array(g["T_shank_tibia"])  # the hinge: z of the femur (= tibia) frame
    m.addJoint(osim.PinJoint("knee", bodies[thigh_n], v(T[:3, 3]), v(_euler_xyz(T[:3, :3])), bodies[shank_n],
                             v(S[:3, 3]), v(_euler_xyz(S[:3, :3]))))
    m.addJoint(osim.BallJoint("ankle", bodies[shank_n], v(g["ankle_in_shank"]), v(zero), bodies[foot_n],
                              v(g["ankle_in_foot"]), v(zero)))
    for name, (link, xyz) in g["markers"].items():
        m.addMarker(osim.Marker(name, bodies[link], v(xyz)))
    m.finalizeConnections()
    m.printToXML(str(path))
    return m


def run_opensim(geometry: _Path, trc: str, accuracy: float, out: _Path) -> None:
    """In a process of its own (OpenSim's wheel carries a CasADi library that clashes with CasADi's own):
    the model, IK over every frame, and the results as JSON."""
    import json

    import opensim as osim

    g = json.loads(geometry.read_text())
    model = opensim_leg(g, out.parent / "leg_hinge.osim")
    state = model.initSystem()
    weights = osim.SetMarkerWeights()
    for name in g["markers"]:
        weights.cloneAndAppend(osim.MarkerWeight(name, 1.0))
    mref = osim.MarkersReference(trc, weights, osim.Units(osim.Units.Meters))  # the TRC's mm read as m
    ik = osim.InverseKinematicsSolver(model, mref, osim.SimTKArrayCoordinateReference(), float("inf"))
    ik.setAccuracy(accuracy)
    times = [float(t) for t in g["times"]]
    coord = model.getCoordinateSet().get("knee_coord_0")
    names = list(g["markers"])
    wall = 0.0
    t0 = time.perf_counter()
    state.setTime(times[0])
    ik.assemble(state)
    wall += time.perf_counter() - t0
    knee, errs = [], []
    for t in times:
        t0 = time.perf_counter()
        state.setTime(t)
        ik.track(state)
        wall += time.perf_counter() - t0  # the marker errors below are not timed
        knee.append(coord.getValue(state))
        errs.append([ik.computeCurrentMarkerError(n) for n in names])
    out.write_text(json.dumps({"knee": knee, "errors_m": errs, "wall_s": wall, "markers": ik.getNumMarkersInUse()}))


def main() -> None:
    import json
    import subprocess

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--accuracy", type=float, default=1e-5, help="OpenSim IK accuracy (default 1e-5)")
    ap.add_argument("--out", default="out/markers_opensim", help="folder of the .osim model and the results")
    ap.add_argument("--profile", action="store_true", help="print where kneeopt's time goes (cProfile)")
    ap.add_argument("--opensim-run", nargs=3, metavar=("GEOMETRY", "TRC", "OUT"), help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.opensim_run:
        run_opensim(_Path(args.opensim_run[0]), args.opensim_run[1], args.accuracy, _Path(args.opensim_run[2]))
        return
    from kneeopt.kinds.markers.calibrate import calibrate
    from kneeopt.kinds.markers.kind import build_leg, load_knee, read_trials
    from kneeopt.kinds.markers.mko import fit_trial
    from kneeopt.kinds.registry import load_problem

    spec = load_problem(ROOT / "problems" / "jam_lenhart2015_overground_hinge.toml").spec
    trial, static = read_trials(spec)
    text, knee = load_knee(spec)
    cal = calibrate(static, spec.marker_set, knee, spec.static_frames)
    _, leg = build_leg(text, knee, cal, "leg_hinge")
    out = _Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    g = geometry_json(cal)
    g["times"] = [float(t) for t in trial.time_s]
    (out / "geometry.json").write_text(json.dumps(g))
    subprocess.run([_sys.executable, __file__, "--accuracy", str(args.accuracy), "--opensim-run",
                    str(out / "geometry.json"), str(spec.trial), str(out / "opensim.json")], check=True)
    res = json.loads((out / "opensim.json").read_text())
    n = trial.n_frames
    os_fps = n / res["wall_s"]
    os_rms = float(np.sqrt(np.mean(np.array(res["errors_m"]) ** 2)) * 1e3)
    print(f"OpenSim 4.6 IK (accuracy {args.accuracy:g}, a process of its own): {n} frames in {res['wall_s']:.2f} s, "
          f"{os_fps:.1f} frames/s, marker RMS {os_rms:.3f} mm ({res['markers']} markers)", flush=True)
    # the compiled derivatives of the least-squares solver: compiled (or loaded from the cache) before timing
    t0 = time.perf_counter()
    warm = fit_trial(leg, knee, cal, trial, spec.marker_set, np.arange(2), spec.solver,
                     frame_solver="least_squares", compile=True)
    print(f"least-squares derivatives compiled or loaded in {time.perf_counter() - t0:.1f} s", flush=True)
    del warm
    js = leg.pinocchio.joints["knee"]
    line = [f"opensim_fps={os_fps:.1f}", f"opensim_rms_mm={os_rms:.3f}"]
    for label, solver, compiled in (("IPOPT", "ipopt", False), ("least squares", "least_squares", False),
                                    ("least squares, compiled", "least_squares", True)):
        profile = None
        if args.profile:
            import cProfile

            profile = cProfile.Profile()
            profile.enable()
        t0 = time.perf_counter()
        fit = fit_trial(leg, knee, cal, trial, spec.marker_set, None, spec.solver, frame_solver=solver,
                        compile=compiled)
        ko_time = time.perf_counter() - t0
        if profile is not None:
            import pstats

            profile.disable()
            print(f"--- where the time goes: kneeopt MKO, {label} (cProfile, the 12 largest by own time)")
            pstats.Stats(profile).sort_stats("tottime").print_stats(12)
        ko_fps = n / ko_time  # the whole fit_trial: the NLP's build and the solver's creation included
        frame_fps = n / float(fit.solve_time_s.sum())  # the frames alone (solve and read-back), as OpenSim's track
        ko_rms = float(np.sqrt(np.nanmean(fit.marker_mm ** 2)))
        diff = float(np.degrees(np.abs(fit.configurations[:, js.idx_q] + np.array(res["knee"])).max()))
        print(f"kneeopt MKO, {label}: {int(fit.solved.sum())}/{n} frames solved; the frames alone {frame_fps:.1f} "
              f"frames/s ({frame_fps / os_fps:.2f} x OpenSim); with the build, {ko_time:.2f} s, {ko_fps:.1f} frames/s "
              f"({ko_fps / os_fps:.2f} x); marker RMS {ko_rms:.4f} mm ({ko_rms - os_rms:+.4f} mm from OpenSim's), "
              f"{fit.iterations.mean():.2f} iterations a frame; largest knee flexion difference from OpenSim "
              f"{diff:.4f} deg", flush=True)
        key = solver if not compiled else "least_squares_compiled"
        line += [f"{key}_fps={frame_fps:.1f}", f"{key}_ratio={frame_fps / os_fps:.2f}",
                 f"{key}_with_build_fps={ko_fps:.1f}", f"{key}_rms_mm={ko_rms:.4f}", f"{key}_knee_diff_deg={diff:.4f}"]
    print(" ".join(line))

if __name__ == "__main__":
    main()
