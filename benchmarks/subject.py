"""Time the subject's knee: anatomy to mechanism, calibration against the MRI, and the cartilage query per pose
against coal's exact mesh distance (a ratio, both in this process). Prints the machine's load with the numbers.

    KNEEOPT_SHARED_DATA=../shared/data python benchmarks/subject.py [--repeat 3]

Targets: anatomy to mechanism under 10 s, calibration under 5 s (on a 2-core machine).
"""

from __future__ import annotations

import argparse
import os
import time
import warnings
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=3)
    args = ap.parse_args()
    from kneeopt.kinds.registry import load_problem
    from kneeopt.kinds.subject.run import _compartment_meshes, build_anatomical, calibrate, predict, read_inputs
    from kneeopt.surfaces.contact import coal_distance

    warnings.simplefilter("ignore")
    spec = load_problem(ROOT / "problems" / "jam_lenhart2015_subject.toml").spec
    t0 = time.perf_counter()
    inp = read_inputs(spec)
    read_s = time.perf_counter() - t0
    build, cal, ipopt = [], [], []
    for _ in range(args.repeat):
        t0 = time.perf_counter()
        ana = build_anatomical(spec, inp)
        build.append(time.perf_counter() - t0)
        pred = predict(inp, ana)  # the anatomical knee's errors, which the calibration's folds are judged beside
        t0 = time.perf_counter()
        c = calibrate(spec, inp, ana, pred)
        cal.append(time.perf_counter() - t0)
        ipopt.append(c.solve_time_s)
    gap = inp.gap
    halves = _compartment_meshes(inp, spec.side)
    poses = inp.mri_poses
    t0 = time.perf_counter()
    for T in poses:
        gap.at(T)
    ours = (time.perf_counter() - t0) / len(poses)
    t0 = time.perf_counter()
    for T in poses[::4]:
        for f, t in halves:
            coal_distance(f, t, T)
    coal = (time.perf_counter() - t0) / len(poses[::4])
    load = os.getloadavg()
    print(f"load average {load[0]:.2f} {load[1]:.2f} {load[2]:.2f} on {os.cpu_count()} cores")
    print(f"read meshes, ligaments, MRI: {read_s:.2f} s")
    print(f"anatomy to mechanism: median {np.median(build):.2f} s (min {min(build):.2f}, {args.repeat} runs); target 10 s")
    print(f"calibration (3 estimations, held-out sweeps): median {np.median(cal):.2f} s (min {min(cal):.2f}), "
          f"IPOPT's share {np.median(ipopt):.2f} s; target 5 s")
    print(f"cartilage query {ours * 1e3:.2f} ms/pose, coal's mesh distance {coal * 1e3:.2f} ms/pose "
          f"(both compartments): {coal / ours:.1f} x faster")


if __name__ == "__main__":
    main()
