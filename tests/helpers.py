"""Domain assertion helpers shared by the tests."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pinocchio as pin

ROOT = Path(__file__).resolve().parents[1]
SPHERICAL_URDF = ROOT / "urdf" / "ciszkiewicz2014_spherical.urdf"


def assert_loop_closed(solver, q, tol_m: float = 1e-12):
    """Every closure residual of ``solver``'s mechanism at ``q`` is below ``tol_m`` [m]."""
    res = float(solver.closure_residual(np.atleast_2d(q)).max())
    assert res < tol_m, f"closure residual {res:.3e} m exceeds {tol_m:.1e} m"


def random_configuration(model, rng, scale=0.6):
    """A configuration near neutral: ``pin.integrate(neutral, scale * N(0, 1))``."""
    return pin.integrate(model, pin.neutral(model), scale * rng.standard_normal(model.nv))


def fd_jacobian_on_manifold(f, model, q, h=1e-7):
    """Central finite differences of ``f(q)`` along the tangent space: columns d f / d v_k."""
    f0 = np.asarray(f(q))
    J = np.empty((f0.size, model.nv))
    for k in range(model.nv):
        e = np.zeros(model.nv)
        e[k] = h
        fp = np.asarray(f(pin.integrate(model, q, e))).reshape(-1)
        fm = np.asarray(f(pin.integrate(model, q, -e))).reshape(-1)
        J[:, k] = (fp - fm) / (2 * h)
    return J
