"""Benchmark: a 1,000-pose sweep of the spherical knee, Pinocchio solver against the vector method.

Both run in this process on the same driver values (delta across the feasible interval, 0.5 deg
inside each end); the best of 10 repeats is reported, as this machine is shared and noisy.
The vector method (seed 000 Eq. 2.1-2.9, vectorised with numpy) is the ceiling: a closed form
for this one mechanism, where the solver is general.

    python benchmarks/sweep.py [--poses 1000] [--repeats 5]

Ends with the line ``pinocchio_poses_per_s=N vector_method_poses_per_s=M``.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from kneeopt.kinematics.solver import ClosedLoopSolver  # noqa: E402
from kneeopt.kinematics.vector_method import SphericalKneeGeometry, vector_method  # noqa: E402
from kneeopt.model import load_mechanism  # noqa: E402
from kneeopt.units import DEG, MM  # noqa: E402

URDF = Path(__file__).resolve().parents[1] / "urdf" / "ciszkiewicz2014_spherical.urdf"


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--poses", type=int, default=1000)
    ap.add_argument("--repeats", type=int, default=10)
    args = ap.parse_args(argv)
    mech = load_mechanism(URDF)
    solver = ClosedLoopSolver(mech, "delta")
    start = solver.solve(60 * DEG)
    lo, hi = solver.interval_end(start, -1), solver.interval_end(start, +1)
    values = np.linspace(lo + 0.5 * DEG, hi - 0.5 * DEG, args.poses)
    print(f"spherical knee, delta from {values[0] / DEG:.2f} to {values[-1] / DEG:.2f} deg, {args.poses} poses "
          f"(feasible interval [{lo / DEG:.4f}, {hi / DEG:.4f}] deg)")
    geom = SphericalKneeGeometry.from_mechanism(mech)
    t_pin, t_vm = [], []
    for _ in range(args.repeats):
        t0 = time.perf_counter()
        path = solver.track(values, start.q, find_intervals=False)
        t_pin.append(time.perf_counter() - t0)
        t0 = time.perf_counter()
        vm = vector_method(geom, values, (-1, 1))
        t_vm.append(time.perf_counter() - t0)
    assert path.feasible.all() and vm.valid.all()
    from kneeopt.kinematics.state import Kinematics

    kin = Kinematics(mech)
    err = 0.0
    for k, s in enumerate(path.solutions):
        kin.update(s.q, jacobians=False)
        err = max(err, float(np.abs(kin.position("B1") - vm.b1[k]).max()), float(np.abs(kin.position("B2") - vm.b2[k]).max()))
    pin_rate = args.poses / min(t_pin)
    vm_rate = args.poses / min(t_vm)
    print(f"pinocchio solver: best {min(t_pin) * 1e3:.1f} ms, median {np.median(t_pin) * 1e3:.1f} ms; "
          f"{path.iterations / args.poses:.2f} Newton iterations a pose; largest closure residual "
          f"{path.max_residual / MM:.1e} mm")
    print(f"vector method:    best {min(t_vm) * 1e3:.2f} ms, median {np.median(t_vm) * 1e3:.2f} ms")
    print(f"largest B1/B2 difference between the two: {err / MM:.1e} mm; solver/vector-method speed ratio "
          f"{pin_rate / vm_rate:.3f}")
    print(f"pinocchio_poses_per_s={pin_rate:.0f} vector_method_poses_per_s={vm_rate:.0f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
