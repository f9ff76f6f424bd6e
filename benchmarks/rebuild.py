"""Build once, solve many: the cost of building an NLP against re-solving it with new data, in one process.

A built NLP takes its data (reference values, driver values, prescribed lengths) as
CasADi parameters (:meth:`kneeopt.nlp.problem.BuiltNLP.set_data`), so a new data set needs a
solve, not a build. Two problems:

- estimate20 (``problems/ciszkiewicz2014_estimate20.toml``): re-solved against the reference
  shifted by a small constant translation (a new reference motion of the same poses).
- the 4-DoF adjustment of ``problems/arredondo2019_synthetic.toml`` (all four ligaments in one
  NLP): re-solved against the prescribed lengths scaled by 1.01.

For each: the first build (twin, expressions; the IPOPT solver is created at the first solve),
the first solve, and the median re-solve with new data (the solver object kept). Each re-solve's
answer is checked against a fresh build and solve of the same data.

Usage: ``python benchmarks/rebuild.py [--repeats 5]``. The last line is
``estimate20_build_s=B1 estimate20_resolve_s=S1 adjustment_build_s=B2 adjustment_resolve_s=S2``.
"""

from __future__ import annotations

import argparse
import sys as _sys
import time
import warnings
from pathlib import Path as _Path

_sys.path.insert(0, str(_Path(__file__).resolve().parents[1]))  # run from a checkout without installing

import numpy as np  # noqa: E402

ROOT = _Path(__file__).resolve().parents[1]


def _timed(f, *a, **kw):
    t0 = time.perf_counter()
    out = f(*a, **kw)
    return out, time.perf_counter() - t0


def _measure(name, problem_of, new_data: dict, repeats: int) -> tuple[float, float]:
    from kneeopt.nlp.problem import build_nlp, solve_nlp

    built, build_s = _timed(build_nlp, problem_of())
    first, first_s = _timed(solve_nlp, built)
    resolve = []
    for _ in range(repeats):
        built.set_data(**new_data)
        sol, dt = _timed(solve_nlp, built)
        resolve.append(dt)
    fresh = build_nlp(problem_of())
    fresh.set_data(**new_data)
    check = solve_nlp(fresh)
    diff = max(abs(sol.parameters[k] - check.parameters[k]) for k in sol.parameters) * 1e3
    resolve_s = float(np.median(resolve))
    print(f"{name}: {len(built.data_names)} data arrays ({built.p_values.size} values), "
          f"{built.n_variables} variables; build {build_s:.3f} s, first solve {first_s:.3f} s "
          f"({first.status}), re-solve with new data {resolve_s:.3f} s median of {repeats} ({sol.status}); "
          f"build / re-solve = {build_s / resolve_s:.2f}, build + first solve / re-solve = "
          f"{(build_s + first_s) / resolve_s:.2f}; re-solve differs from a fresh build by {diff:.2e} mm")
    return build_s, resolve_s


def main(repeats: int = 5) -> int:
    from kneeopt.kinds.estimation import estimation_problem, load_estimation
    from kneeopt.kinds.knee4dof.kind import (
        closest_poses,
        flexion_per_pose,
        place_in_workspace,
        prescribed_lengths,
        read_workspace_poses,
    )
    from kneeopt.kinds.knee4dof.model import insertions_of
    from kneeopt.kinds.knee4dof.nlp import adjustment_problem, core_mechanism
    from kneeopt.kinds.registry import load_problem

    spec = load_estimation(ROOT / "problems" / "ciszkiewicz2014_estimate20.toml")
    probe = estimation_problem(spec)
    from kneeopt.nlp.problem import build_nlp

    names = build_nlp(probe).data_names
    shifted = {}
    for n in names:
        if n.endswith(("reference_px", "reference_py", "reference_pz")):
            shifted[n] = build_nlp(probe).data(n) + 0.2  # mm
    e_build, e_resolve = _measure("estimate20", lambda: probe, shifted, repeats)

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        k4 = load_problem(ROOT / "problems" / "arredondo2019_synthetic.toml").spec
        ws = read_workspace_poses(k4)
        goals, _ = place_in_workspace(k4, ws)
        core = core_mechanism(insertions_of(k4.mechanism), radius=k4.mechanism.value("theta1_origin_y"))
        _, nlp, _ = closest_poses(k4, core, goals)
        prescribed = prescribed_lengths(k4, ws, flexion_per_pose(k4, ws, nlp.q))

    def adjustment():
        a = k4.adjustment
        return adjustment_problem(core, nlp.q, prescribed, bound_mm=a.bound_mm, regularisation=a.regularisation,
                                  weight=a.weight_per_mm, options=k4.options)

    longer = {f"{lig}.lengths": L * 1.01 for lig, L in prescribed.items()}
    a_build, a_resolve = _measure("adjustment", adjustment, longer, repeats)
    print(f"estimate20_build_s={e_build:.4f} estimate20_resolve_s={e_resolve:.4f} "
          f"adjustment_build_s={a_build:.4f} adjustment_resolve_s={a_resolve:.4f}")
    return 0


if __name__ == "__main__":
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=5)
    raise SystemExit(main(ap.parse_args().repeats))
