"""IPOPT against the seed's evolutionary baseline on the same estimation problem, in one process.

The problem is ``problems/ciszkiewicz2014_estimate20.toml``: 20 parameters within +-5 mm of the
seed's initial set, against the motion of its published set at alpha = 0, 10, ..., 80 deg.

- IPOPT: kneeopt's NLP (closures and flexion as hard constraints), build and solve timed.
- Baseline: differential evolution (scipy) on the seed's objective Eq. 2.23, the Grood-Suntay
  indicators of Eq. 2.21 plus a penalty r for flexion angles without a real solution. Each
  candidate is evaluated by the seed's closed-form vector method (Eq. 2.1-2.9, the assembly branch
  of the reference) on a grid of the input angle delta, interpolated at the reference's alpha. It
  stops as the seed's did: no improvement for ``--stall`` generations, ``--generations``, or
  ``--time-limit`` seconds. Its best parameters are then scored with the same exact objective as
  IPOPT's (closures solved at every alpha), so both objectives are comparable.

The centre part times the closed-form point closest to the screw axes against an evolutionary
search for the same g (seed Eq. 2.20) on the reference motion.

Usage: ``python benchmarks/estimation.py [--time-limit 120] [--generations 3000] [--seed 0]``.
The last line is ``ipopt_s=T1 ipopt_objective=F1 baseline_s=T2 baseline_objective=F2``.
"""

from __future__ import annotations

import sys as _sys
from pathlib import Path as _Path

_sys.path.insert(0, str(_Path(__file__).resolve().parents[1]))  # run from a checkout without installing

import argparse
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]


def exact_objective(spec, values_si: dict) -> float:
    """Eq. 2.23 without penalty with the exact kinematics (closures solved at each alpha); inf if infeasible."""
    from kneeopt.kinds.estimation.sensitivity import _gs_display, _motion, _sigma

    mech = spec.mechanism.with_parameters(values_si)
    motion, ok, _ = _motion(mech, spec)
    if not ok.all():
        return float("inf")
    target = _gs_display(spec.reference)
    w = {k: v for k, v in spec.weights.items() if v > 0}
    ranges = {k: float(target[k].max() - target[k].min()) for k in w}
    return _sigma(_gs_display(motion), target, ranges, w) / 100.0


def make_baseline_objective(spec, names, grid_points=1441, signs=(-1, 1), penalty=1e3):
    from kneeopt.geometry import grood_suntay_from_poses
    from kneeopt.kinematics.vector_method import SphericalKneeGeometry, vector_method
    from kneeopt.units import MM

    mech = spec.mechanism
    delta = np.radians(np.linspace(0.0, 180.0, grid_points))
    ref = spec.reference.grood_suntay()
    alpha_r = ref[:, 0]
    w = {k: v for k, v in spec.weights.items() if v > 0}
    col = {"beta": 1, "gamma": 2, "px": 3, "py": 4, "pz": 5}
    scale = {"beta": np.pi / 180, "gamma": np.pi / 180, "px": MM, "py": MM, "pz": MM}
    ranges = {k: float(ref[:, col[k]].max() - ref[:, col[k]].min()) / scale[k] for k in w}  # deg, mm

    def f(x_mm):
        m = mech.with_parameters(dict(zip(names, x_mm)), display=True)
        g = SphericalKneeGeometry.from_mechanism(m)
        r = vector_method(g, delta, signs)
        ok = r.valid
        if ok.sum() < 2:
            return penalty * (1.0 + len(alpha_r) * np.pi)
        T = np.tile(np.eye(4), (int(ok.sum()), 1, 1))
        T[:, :3, :3] = r.R[ok]
        T[:, :3, 3] = r.p[ok]
        gs = grood_suntay_from_poses(T)
        a = gs[:, 0]
        o = np.argsort(a)
        a = a[o]
        covered = (alpha_r >= a[0]) & (alpha_r <= a[-1])
        if not covered.all():  # the seed's penalty: flexion range unsatisfactory / no real solution
            gap = np.maximum(a[0] - alpha_r, 0.0) + np.maximum(alpha_r - a[-1], 0.0)
            return penalty * (1.0 + float(gap.sum()))  # graded, so that the population can climb out
        total = 0.0
        for k, wk in w.items():
            xs = np.interp(alpha_r, a, gs[o, col[k]])
            total += wk * np.mean(((xs - ref[:, col[k]]) / scale[k]) ** 2) / ranges[k] ** 2
        return total

    return f


def run_baseline(spec, time_limit, generations, stall, seed, popsize):
    from scipy.optimize import differential_evolution

    from kneeopt.units import to_display

    names = [fp.name for fp in spec.free]
    units = [spec.mechanism.parameter(n).unit for n in names]
    bounds = [(to_display(fp.lower, u), to_display(fp.upper, u)) for fp, u in zip(spec.free, units)]
    f = make_baseline_objective(spec, names)
    x0 = np.array([spec.mechanism.parameter(n).display_value for n in names])  # the same start as IPOPT
    state = {"best": np.inf, "since": 0, "gen": 0, "t0": time.perf_counter(), "why": "generations limit"}

    def callback(xk, convergence=None):
        state["gen"] += 1
        fx = f(xk)
        if fx < state["best"] * (1 - 1e-9):
            state["best"], state["since"] = fx, 0
        else:
            state["since"] += 1
        if state["since"] >= stall:
            state["why"] = f"no improvement in {stall} generations"
            return True
        if time.perf_counter() - state["t0"] > time_limit:
            state["why"] = f"time limit {time_limit:g} s"
            return True
        return False

    t0 = time.perf_counter()
    res = differential_evolution(f, bounds, maxiter=generations, popsize=popsize, seed=seed, tol=0, polish=False,
                                 callback=callback, init="latinhypercube", updating="immediate", x0=x0)
    dt = time.perf_counter() - t0
    x = dict(zip(names, res.x))
    return dt, res.fun, x, state, res.nfev


def centre_benchmark(spec, seed):
    from scipy.optimize import differential_evolution

    from kneeopt.kinematics.centre import joint_centre
    from kneeopt.kinematics.screw import successive_screw_axes
    from kneeopt.units import MM

    motion = spec.reference
    from kneeopt.kinematics.screw import closest_point_to_lines

    res = joint_centre(motion)
    reps = 200
    t0 = time.perf_counter()
    for _ in range(reps):  # the fixed-frame centre: screw axes and the closest point
        a = successive_screw_axes(motion, frame="fixed")
        closest_point_to_lines(a.points, a.directions)
    t_axes_point = (time.perf_counter() - t0) / reps
    ax = successive_screw_axes(motion, frame="fixed")
    ax = ax._replace(points=ax.points[ax.defined], directions=ax.directions[ax.defined])
    t0 = time.perf_counter()
    for _ in range(reps):  # the closest point alone, given the axes (what the search is given)
        closest_point_to_lines(ax.points, ax.directions)
    t_closed = (time.perf_counter() - t0) / reps
    P = np.eye(3)[None] - ax.directions[:, :, None] * ax.directions[:, None, :]

    def g(x_mm):
        r = np.einsum("nij,nj->ni", P, x_mm[None] * MM - ax.points)
        return float(np.sqrt(np.sum(r * r)))

    t0 = time.perf_counter()
    de = differential_evolution(g, [(-100, 100)] * 3, seed=seed, tol=1e-14, atol=0, maxiter=5000, polish=False)
    t_ea = time.perf_counter() - t0
    return t_closed, t_axes_point, res.fixed.g, t_ea, de.fun, np.linalg.norm(de.x * MM - res.fixed.point) / MM


def bridge_benchmark(spec, built, reps=500):
    """One objective + gradient + constraint Jacobian with the CasADi twin, against what a Pinocchio
    callback would need for the same derivatives: the model rebuilt for each of 1 + p parameter values
    (finite differences in the parameters) and kinematics with Jacobians at every sample."""
    import pinocchio as pin

    f, g, jg = built.function("f"), built.function("grad_f"), built.function("jac_g")
    x = built.x0
    t0 = time.perf_counter()
    for _ in range(reps):
        f(x)
        g(x)
        jg(x)
    t_twin = (time.perf_counter() - t0) / reps
    mech, Q = spec.mechanism, built.configurations(x)
    names = [fp.name for fp in spec.free]
    t0 = time.perf_counter()
    n = 20
    for _ in range(n):
        for k in range(len(names) + 1):
            m = mech.with_parameters({names[k % len(names)]: mech.value(names[k % len(names)]) + 1e-7})
            model = m.pinocchio.model
            data = model.createData()
            for q in Q:
                pin.computeJointJacobians(model, data, q)
                pin.updateFramePlacements(model, data)
    t_cb = (time.perf_counter() - t0) / n
    return t_twin, t_cb


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--problem", default=str(ROOT / "problems" / "ciszkiewicz2014_estimate20.toml"))
    ap.add_argument("--time-limit", type=float, default=120.0, help="baseline time limit [s]")
    ap.add_argument("--generations", type=int, default=3000)
    ap.add_argument("--stall", type=int, default=100, help="generations without improvement before stopping")
    ap.add_argument("--popsize", type=int, default=10, help="population per parameter (scipy's popsize)")
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args(argv)

    from kneeopt.kinds.estimation import estimation_problem, load_estimation
    from kneeopt.nlp.problem import build_nlp, solve_nlp

    spec = load_estimation(args.problem)
    # IPOPT: problem set-up (initial assembly), build and solve
    t0 = time.perf_counter()
    problem = estimation_problem(spec)
    t1 = time.perf_counter()
    built = build_nlp(problem)
    sol = solve_nlp(built)
    t2 = time.perf_counter()
    ipopt_total = t2 - t0
    print(f"IPOPT: status {sol.status}, objective {sol.objective:.3e}, {sol.iterations} iterations; "
          f"initial assembly {t1 - t0:.3f} s, build {built.build_time_s:.3f} s, solve {sol.solve_time_s:.3f} s, "
          f"total {ipopt_total:.3f} s")
    exact_ipopt = exact_objective(spec, sol.parameters)
    print(f"IPOPT parameters scored by the exact objective: {exact_ipopt:.3e}")

    t_twin, t_cb = bridge_benchmark(spec, built)
    print(f"bridge: twin objective+gradient+constraint Jacobian {t_twin * 1e6:.0f} us; a Pinocchio callback's "
          f"kinematics alone for the same derivatives {t_cb * 1e3:.2f} ms ({t_cb / t_twin:.0f} times more)")

    dt, fbest, x, state, nfev = run_baseline(spec, args.time_limit, args.generations, args.stall, args.seed, args.popsize)
    xs = {n: v * 1e-3 for n, v in x.items()}
    exact_base = exact_objective(spec, xs)
    print(f"baseline (differential evolution): {state['gen']} generations, {nfev} evaluations, stopped by "
          f"{state['why']}; {dt:.1f} s; its own objective {fbest:.3e}, exact objective {exact_base:.3e}")

    tc, ta, gc, te, ge, dx = centre_benchmark(spec, args.seed)
    print(f"centre from the same screw axes: closed form {tc * 1e6:.1f} us (g = {gc:.3e} m), evolutionary search "
          f"{te:.3f} s (g = {ge:.3e} m, {dx:.2e} mm from the closed form): {te / tc:.0f} times slower; "
          f"screw axes and closed form together {ta * 1e6:.0f} us ({te / ta:.0f} times)")
    print(f"speed-up of IPOPT over the baseline: {dt / ipopt_total:.0f}")
    print(f"ipopt_s={ipopt_total:.4f} ipopt_objective={exact_ipopt:.3e} baseline_s={dt:.2f} baseline_objective={exact_base:.3e}")


if __name__ == "__main__":
    main()
