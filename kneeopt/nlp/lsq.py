"""A solver made for one problem shape solved thousands of times: a small least squares under equality constraints.

The per-frame fit of a marker trial (:mod:`kneeopt.kinds.markers.mko`) minimises a sum of squared residuals
``f(x)`` (the objective of a :class:`~kneeopt.nlp.problem.BuiltNLP`) subject to equality constraints
``g(x) = 0`` (the knee's closures), from a start close to the answer (the previous frame's). IPOPT solves it
as a general NLP, with a barrier, a filter and a call from Python per solve; :class:`ConstrainedLeastSquares`
solves the same built problem (the same ``f``, ``g`` and data ``p``, so the same answers) by a sequential
quadratic programme with the exact Hessian of the Lagrangian ``L = f + lambda^T g``:

- each iteration evaluates ``f``, its gradient, ``g``, its Jacobian ``J`` and ``H = d2L/dx2`` in one call of
  one CasADi function (exact derivatives of the twin's expressions, the ones IPOPT is given);
- the step solves the KKT system ``[H, J^T; J, 0] [dx; lambda] = [-grad f; -g]`` by the null-space method:
  ``J^T = [Y Z] [R; 0]`` (QR), the range step ``Y R^-T (-g)`` restores the constraints to first order and the
  null-space step minimises the quadratic model on their tangent space, by the eigenvalues of the reduced
  Hessian ``Z^T H Z``: a negative one counts by its size (far from a minimum), so the step is a descent
  direction, and those near zero (directions along which nothing changes, such as the spin of a ligament
  chain about its own axis) are left out, so the step does not wander along them;
- a backtracking (Armijo) line search on the exact penalty ``f + nu |g|_1`` (``nu`` above the multipliers
  and at least ``penalty``)
  takes the step or a fraction of it; near the answer the full step is taken and the convergence is
  quadratic.

It stops when the step is below ``step_tol`` (in the variables' units: rad, m) with the constraints below
``constraint_tol`` (their units, mm for closures); the last step is taken. A solve that does not get there
says why in its status ('maximum iterations exceeded', 'line search failed', 'non-finite value', 'rank-deficient
constraint Jacobian', 'outside the variable bounds'), never 'solved'.

The problem must have equality constraints only and no bound that is active at the answer (the tangent
coordinates of a configuration, bounded by +-pi, are such variables): the bounds are checked at the answer,
not enforced on the way.
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca
import numpy as np

from ..errors import DataError
from ..geometry.rotations import FloatArray
from .problem import BuiltNLP

#: the statuses of a solve that did not reach the tolerances
FAILURES = ("maximum iterations exceeded", "line search failed", "non-finite value",
            "rank-deficient constraint Jacobian", "outside the variable bounds")


@dataclass(frozen=True)
class LeastSquaresOptions:
    """Settings of :class:`ConstrainedLeastSquares`.

    Attributes
    ----------
    max_iter : int
        Iterations (each one evaluation of the derivatives, plus one per backtracking).
    step_tol : float
        The largest entry of the last step [variables' units: rad, m] at convergence.
    constraint_tol : float
        The largest constraint residual at convergence [constraints' units: mm for closures].
    armijo : float
        Sufficient decrease of the penalty, as a fraction of its directional derivative.
    min_step : float
        The smallest fraction of a step the line search tries before it fails.
    penalty : float
        The least weight ``nu`` of the constraints in the line search's penalty (per unit of constraint, the
        objective's units: mm^2 of weighted marker residual per mm of closure), so that a step that restores the
        constraints counts where the multipliers are near zero.
    """

    max_iter: int = 100
    step_tol: float = 1e-10
    constraint_tol: float = 1e-10
    armijo: float = 1e-4
    min_step: float = 1e-10
    penalty: float = 1.0


@dataclass(frozen=True)
class LeastSquaresResult:
    """One solve: 'solved' or why not, the iterations, the point ``x`` (n,), the multipliers (m,), the objective
    and the largest constraint residual at ``x`` (as evaluated in the last iteration before the last step)."""

    status: str
    iterations: int
    x: FloatArray
    multipliers: FloatArray
    objective: float


class ConstrainedLeastSquares:
    """The SQP of the module docstring for a built NLP (see there).

    Parameters
    ----------
    built : BuiltNLP
        Its objective, constraints (all equalities: ``lbg == ubg``), bounds and data layout are used; its data
        values are not (each :meth:`solve` is given its own ``p``).
    options : LeastSquaresOptions, optional

    Raises
    ------
    DataError
        A constraint with a range (``lbg < ubg``).
    """

    def __init__(self, built: BuiltNLP, options: LeastSquaresOptions | None = None):
        if np.any(built.lbg != built.ubg):
            k = int(np.flatnonzero(built.lbg != built.ubg)[0])
            raise DataError(f"problem '{built.problem.name}': constraint '{built.constraints[k]}' has a range; "
                            "the least-squares solver takes equality constraints only")
        self.options = options or LeastSquaresOptions()
        self.n, self.m, self.n_p = built.n_variables, built.n_constraints, int(built.p.numel())
        self.lbx, self.ubx, self.target = built.lbx.copy(), built.ubx.copy(), built.lbg.copy()
        x, p = built.x, built.p
        lam = ca.SX.sym("lam", self.m)
        g = built.g - ca.DM(self.target) if self.m else ca.SX(0, 1)
        lagrangian = built.f + (ca.dot(lam, g) if self.m else 0)
        H, grad_L = ca.hessian(lagrangian, x)
        grad_f = ca.gradient(built.f, x)
        J = ca.jacobian(g, x) if self.m else ca.SX(0, self.n)
        del grad_L
        # one input [x; p; lambda] and one output [f; grad f; g; J (row-major); H (row-major)]
        out = ca.vertcat(built.f, grad_f, g, ca.vec(ca.densify(J).T), ca.vec(ca.densify(H).T))
        self.function = ca.Function("kkt", [ca.vertcat(x, p, lam)], [out])
        self._in = np.zeros(self.n + self.n_p + self.m)
        self._out = np.zeros(int(out.numel()))
        self._buffer, self._eval = self.function.buffer()
        self._buffer.set_arg(0, memoryview(self._in))
        self._buffer.set_res(0, memoryview(self._out))
        n, m = self.n, self.m
        self._cuts = np.cumsum([1, n, m, m * n])

    # ------------------------------------------------------------------ evaluation
    def evaluate(self, x: FloatArray, p: FloatArray, lam: FloatArray
                 ) -> tuple[float, FloatArray, FloatArray, FloatArray, FloatArray]:
        """``f``, ``grad f`` (n,), ``g - target`` (m,), ``J`` (m, n) and ``H`` (n, n) of the Lagrangian with
        multipliers ``lam`` (m,) at ``x`` (n,) and data ``p`` (copies)."""
        n, m = self.n, self.m
        self._in[:n] = x
        self._in[n:n + self.n_p] = p
        self._in[n + self.n_p:] = lam
        self._eval()
        o = self._out.copy()
        a, b, c, d = self._cuts
        return float(o[0]), o[a:b], o[b:c], o[c:d].reshape(m, n), o[d:].reshape(n, n)

    # ------------------------------------------------------------------ the step
    def step(self, grad: FloatArray, g: FloatArray, J: FloatArray, H: FloatArray) -> tuple[FloatArray, FloatArray] | None:
        """The SQP step ``dx`` (n,) and the new multipliers (m,), by the null-space method with the reduced
        Hessian made positive definite (see the module docstring); None when ``J`` (m, n) is rank-deficient."""
        n, m = self.n, self.m
        if m == 0:
            dx = -_solve_positive(H, grad)
            return dx, np.zeros(0)
        Q, R = np.linalg.qr(J.T, mode="complete")
        R1 = R[:m]
        d = np.abs(np.diag(R1))
        if d.min() <= 1e-12 * max(d.max(), 1.0):
            return None
        Y, Z = Q[:, :m], Q[:, m:]
        dx = Y @ np.linalg.solve(R1.T, -g)
        if m < n:
            rz = Z.T @ (grad + H @ dx)
            dx = dx - Z @ _solve_positive(Z.T @ H @ Z, rz)
        lam = np.linalg.solve(R1, -(Y.T @ (grad + H @ dx)))
        return dx, lam

    # ------------------------------------------------------------------ solving
    def solve(self, x0: FloatArray, p: FloatArray, multipliers: FloatArray | None = None) -> LeastSquaresResult:
        """Solve from ``x0`` (n,) with data ``p`` (the built NLP's layout), the Hessian's first multipliers
        ``multipliers`` (m,; default zero: a previous solve's are a good start)."""
        o = self.options
        x = np.array(x0, dtype=float)
        lam = np.zeros(self.m) if multipliers is None else np.array(multipliers, dtype=float)
        f, grad, g, J, H = self.evaluate(x, p, lam)
        nu = 0.0
        for it in range(1, o.max_iter + 1):
            if not (np.isfinite(f) and np.isfinite(grad).all() and np.isfinite(H).all() and np.isfinite(g).all()):
                return LeastSquaresResult("non-finite value", it, x, lam, f)
            st = self.step(grad, g, J, H)
            if st is None:
                return LeastSquaresResult("rank-deficient constraint Jacobian", it, x, lam, f)
            dx, lam_new = st
            g_max = float(np.abs(g).max()) if self.m else 0.0
            if np.abs(dx).max() <= o.step_tol and g_max <= o.constraint_tol:
                x = x + dx
                ok = bool(np.all(x >= self.lbx) and np.all(x <= self.ubx))
                return LeastSquaresResult("solved" if ok else "outside the variable bounds", it, x, lam_new, f)
            g1 = float(np.abs(g).sum())
            nu = max(nu, o.penalty, 1.1 * float(np.abs(lam_new).max())) if self.m else 0.0
            phi0 = f + nu * g1
            slope = float(grad @ dx) - nu * g1
            a = 1.0
            while True:
                xt = x + a * dx
                ft, gradt, gt, Jt, Ht = self.evaluate(xt, p, lam_new)
                phit = ft + nu * float(np.abs(gt).sum())
                # rounding: a change of the penalty below its last digits is no increase
                if np.isfinite(phit) and phit <= phi0 + o.armijo * a * slope + 1e-15 * abs(phi0):
                    break
                a *= 0.5
                if a < o.min_step:
                    return LeastSquaresResult("line search failed", it, x, lam, f)
            x, lam = xt, lam_new
            f, grad, g, J, H = ft, gradt, gt, Jt, Ht
        return LeastSquaresResult("maximum iterations exceeded", o.max_iter, x, lam, f)


def _solve_positive(A: FloatArray, b: FloatArray) -> FloatArray:
    """``A^+ b`` for a symmetric ``A`` (k, k) made positive semi-definite: by its eigenvalues, those below
    ``1e-9`` of the largest in size count as zero (directions that change neither the objective nor the
    constraints, such as a ligament chain's spin about its own axis: the step does not move along them) and a
    negative one counts by its size (a descent direction where the curvature is negative)."""
    w, V = np.linalg.eigh(A)
    a = np.abs(w)
    keep = a > 1e-9 * max(float(a.max()), 1e-300)
    out: FloatArray = V[:, keep] @ ((V[:, keep].T @ b) / a[keep])
    return out
