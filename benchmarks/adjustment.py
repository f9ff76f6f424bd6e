"""Insertion-point adjustment of the four ligaments over the 60 MRI poses: IPOPT (the NLP layer) and Gauss-Newton.

Run from the project root: ``python benchmarks/adjustment.py``. The reached poses come from
``problems/arredondo2019_mri.toml``'s pipeline (placement, sequential start, closest-pose NLP); the timed part is
the adjustment only. IPOPT's time counts building the NLP with CasADi and solving it (both are printed);
Gauss-Newton is the thesis's, one ligament after another, in the same process. Target: IPOPT under 0.5 s.
"""

from __future__ import annotations

import sys as _sys
from pathlib import Path as _Path

_sys.path.insert(0, str(_Path(__file__).resolve().parents[1]))  # run from a checkout without installing

import sys
import time
import warnings
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]


def main(repeats: int = 5) -> int:
    from kneeopt.kinds.knee4dof.dh import rrpp_poses
    from kneeopt.kinds.knee4dof.kind import run_knee4dof
    from kneeopt.kinds.knee4dof.ligaments import all_lengths, gauss_newton_adjust
    from kneeopt.kinds.knee4dof.model import LIGAMENTS, insertions_of
    from kneeopt.kinds.knee4dof.nlp import core_mechanism, solve_adjustment
    from kneeopt.kinds.registry import load_problem

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        spec = load_problem(ROOT / "problems" / "arredondo2019_mri.toml").spec
        spec.multistart = type(spec.multistart)()  # no multi-start here
        out = run_knee4dof(spec)
    q, prescribed = out.nlp.q, out.prescribed
    r = spec.mechanism.value("theta1_origin_y")
    T = rrpp_poses(q, r)
    start = insertions_of(spec.mechanism)
    core = core_mechanism(start, radius=r)
    ipopt, build, gn = [], [], []
    for _ in range(repeats):
        ins, sol = solve_adjustment(core, q, prescribed, bound_mm=20.0, options=spec.options)
        build.append(sol.build_time_s)
        ipopt.append(sol.solve_time_s)
        t0 = time.perf_counter()
        res = {lig: gauss_newton_adjust(T, prescribed[lig], start.femur[lig], start.tibia[lig]) for lig in LIGAMENTS}
        gn.append(time.perf_counter() - t0)
    after = all_lengths(T, ins)
    print(f"poses: {len(q)}, ligaments: {len(LIGAMENTS)}, repeats: {repeats} (median times)")
    print(f"IPOPT status: {sol.status}, iterations: {sol.iterations}, build (CasADi) {np.median(build):.3f} s")
    for lig in LIGAMENTS:
        rms = np.sqrt(np.mean((after[lig] - prescribed[lig]) ** 2)) * 1e3
        print(f"{lig}: IPOPT rms {rms:.4f} mm (box +-20 mm); Gauss-Newton rms {res[lig].rms * 1e3:.4f} mm, "
              f"{res[lig].iterations} iterations (unbounded)")
    t1 = float(np.median(np.add(build, ipopt)))
    t2 = float(np.median(gn))
    print(f"IPOPT: build {np.median(build):.4f} s + solve {np.median(ipopt):.4f} s = {t1:.4f} s")
    print(f"ratio gauss_newton/ipopt: {t2 / t1:.2f}; target ipopt (build + solve) < 0.5 s: "
          f"{'met' if t1 < 0.5 else 'NOT met'}")
    print(f"ipopt_s={t1:.4f} gauss_newton_s={t2:.4f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
