"""MKO speed on the real overground walk: frames per second of the per-frame fit, by knee and frame solver, in one
process.

For each knee (hinge, seed 000's spherical knee, seed 001's 4-DoF knee) the leg is calibrated on the JAM static
trial and fitted to the 515 frames of the overground walk (build once, re-solve each frame with its markers as
CasADi parameters, the chart centred on the previous frame's answer) by each frame solver: IPOPT, the constrained
least squares (``kneeopt.nlp.lsq``) evaluated by CasADi, and the same with its derivatives compiled to C (compiled,
or loaded from the cache, before the timing: the time it took is printed). The frames per second count the frames
alone (each frame's solve and read-back); the wall time of the whole fit, the NLP's build included, is printed
beside. The baseline of the same process is the same NLP built anew for every frame (the cost that
``BuiltNLP.set_data`` avoids), with IPOPT, on the first ``--rebuild-frames`` frames. With ``--opensim``, OpenSim
4.6's inverse kinematics tracks the same frames with the hinge leg first (``benchmarks/markers_opensim.py``, in a
process of its own), and every line gives its ratio to OpenSim's frames per second. The marker RMS, the largest
closure residual and the largest difference of the knee's Grood-Suntay angles from IPOPT's are printed beside.

Usage: ``KNEEOPT_SHARED_DATA=../shared/data python benchmarks/markers_mko.py [--every 1] [--rebuild-frames 20]
[--opensim]``. The last line is ``<knee>_<solver>_fps=...`` for every knee and solver (and ``opensim_hinge_fps``).
"""

from __future__ import annotations

import argparse
import sys as _sys
import time
from pathlib import Path as _Path

_sys.path.insert(0, str(_Path(__file__).resolve().parents[1]))  # run from a checkout without installing

import numpy as np  # noqa: E402

ROOT = _Path(__file__).resolve().parents[1]
KNEES = {"hinge": "jam_lenhart2015_overground_hinge", "spherical": "jam_lenhart2015_overground_spherical",
         "4-DoF": "jam_lenhart2015_overground_4dof"}
SOLVERS = (("IPOPT", "ipopt", False), ("least squares", "least_squares", False),
           ("least squares, compiled", "least_squares", True))


def opensim_hinge_fps(out: _Path, accuracy: float) -> float:
    """OpenSim's IK frames per second on the hinge leg (``benchmarks/markers_opensim.py``'s child process)."""
    import json
    import subprocess

    from kneeopt.kinds.markers.calibrate import calibrate
    from kneeopt.kinds.markers.kind import load_knee, read_trials
    from kneeopt.kinds.registry import load_problem

    _sys.path.insert(0, str(_Path(__file__).resolve().parent))
    from markers_opensim import geometry_json

    spec = load_problem(ROOT / "problems" / f"{KNEES['hinge']}.toml").spec
    trial, static = read_trials(spec)
    _, knee = load_knee(spec)
    cal = calibrate(static, spec.marker_set, knee, spec.static_frames)
    out.mkdir(parents=True, exist_ok=True)
    g = geometry_json(cal)
    g["times"] = [float(t) for t in trial.time_s]
    (out / "geometry.json").write_text(json.dumps(g))
    script = _Path(__file__).resolve().parent / "markers_opensim.py"
    subprocess.run([_sys.executable, str(script), "--accuracy", str(accuracy), "--opensim-run",
                    str(out / "geometry.json"), str(spec.trial), str(out / "opensim.json")], check=True)
    res = json.loads((out / "opensim.json").read_text())
    return float(trial.n_frames / res["wall_s"])


def main() -> None:
    from dataclasses import replace

    from kneeopt.kinds.markers.calibrate import calibrate
    from kneeopt.kinds.markers.kind import build_leg, load_knee, read_trials
    from kneeopt.kinds.markers.mko import fit_trial
    from kneeopt.kinds.markers.synthetic import knee_grood_suntay
    from kneeopt.kinds.registry import load_problem

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--every", type=int, default=1)
    ap.add_argument("--rebuild-frames", type=int, default=20)
    ap.add_argument("--opensim", action="store_true", help="OpenSim's IK on the hinge leg first, for the ratios")
    ap.add_argument("--accuracy", type=float, default=1e-5, help="OpenSim IK accuracy (default 1e-5)")
    ap.add_argument("--out", default="out/markers_mko", help="folder of the OpenSim run")
    args = ap.parse_args()
    out = []
    os_fps = None
    if args.opensim:
        os_fps = opensim_hinge_fps(_Path(args.out), args.accuracy)
        print(f"OpenSim 4.6 IK, hinge leg (accuracy {args.accuracy:g}): {os_fps:.1f} frames/s", flush=True)
        out.append(f"opensim_hinge_fps={os_fps:.1f}")
    for label, name in KNEES.items():
        spec = load_problem(ROOT / "problems" / f"{name}.toml").spec
        trial, static = read_trials(spec)
        text, knee = load_knee(spec)
        cal = calibrate(static, spec.marker_set, knee, spec.static_frames)
        _, leg = build_leg(text, knee, cal, name)
        frames = np.arange(0, trial.n_frames, args.every)
        t0 = time.perf_counter()
        fit_trial(leg, knee, cal, trial, spec.marker_set, frames[:2], spec.solver, frame_solver="least_squares",
                  compile=True)
        print(f"{label:<10} least-squares derivatives compiled or loaded in {time.perf_counter() - t0:.1f} s",
              flush=True)
        gs_ref = None
        for slabel, solver, compiled in SOLVERS:
            t0 = time.perf_counter()
            fit = fit_trial(leg, knee, cal, trial, spec.marker_set, frames, spec.solver, frame_solver=solver,
                            compile=compiled)
            wall = time.perf_counter() - t0
            ok = fit.solved
            fps = ok.sum() / fit.solve_time_s[ok].sum()
            rms = float(np.sqrt(np.nanmean(fit.marker_mm[ok] ** 2)))
            closure = float(np.nanmax(fit.closure_mm[ok]))
            gs = knee_grood_suntay(leg, fit.configurations[ok])
            gs_ref = gs if gs_ref is None else gs_ref
            dgs = float(np.degrees(np.abs(gs[:, :3] - gs_ref[:, :3]).max())) if gs.shape == gs_ref.shape else np.nan
            ratio = f" ({fps / os_fps:5.2f} x OpenSim's hinge)" if os_fps else ""
            print(f"{label:<10} {slabel:<24} {int(ok.sum())}/{len(frames)} solved, {fps:7.1f} frames/s{ratio}, "
                  f"the whole fit {wall:5.2f} s; {fit.iterations[ok].mean():.2f} iterations a frame; marker RMS "
                  f"{rms:.4f} mm, closure max {closure:.1e} mm, knee angles {dgs:.1e} deg from IPOPT's", flush=True)
            key = f"{label.replace('-', '').lower()}_{solver}{'_compiled' if compiled else ''}"
            out.append(f"{key}_fps={fps:.1f}")
        # baseline: a new build for every frame (IPOPT, warm start kept), same frames as far as --rebuild-frames
        nb = min(args.rebuild_frames, len(frames))
        t0 = time.perf_counter()
        for f in frames[:nb]:
            fit_trial(leg, knee, cal, trial, spec.marker_set, np.array([f]), replace(spec.solver), frame_solver="ipopt")
        print(f"{label:<10} IPOPT, built anew per frame: {nb / (time.perf_counter() - t0):.1f} frames/s", flush=True)
    print(" ".join(out))


if __name__ == "__main__":
    main()
