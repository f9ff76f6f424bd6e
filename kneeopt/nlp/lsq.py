"""A solver made for one problem shape solved thousands of times: a small least squares under equality constraints.

The per-frame fit of a marker trial (:mod:`kneeopt.kinds.markers.mko`) minimises a sum of squared residuals
``f(x) = |r(x)|^2`` (the objective of a :class:`~kneeopt.nlp.problem.BuiltNLP`) subject to equality constraints
``g(x) = 0`` (the knee's closures), from a start close to the answer (the previous frame's). IPOPT solves it
as a general NLP, with a barrier, a filter and a call from Python per solve; :class:`ConstrainedLeastSquares`
solves the same built problem (the same ``f``, ``g`` and data ``p``, so the same answers) on the constraint
manifold, by Newton steps with the exact Hessian of the Lagrangian ``L = f + lambda^T g``:

- each evaluation gives ``f``, its gradient, ``g``, its Jacobian ``J`` and the Hessian ``H`` of the Lagrangian
  in one call of one CasADi function (exact derivatives of the twin's expressions, the ones IPOPT is given;
  evaluated by CasADi, or compiled: :meth:`ConstrainedLeastSquares.use`, :mod:`kneeopt.nlp.compiled`);
- the step solves the KKT system ``[H, J^T; J, 0] [dx; lambda] = [-grad f; -g]`` by the null-space method:
  ``J^T = [Y Z] [R; 0]`` (QR), the range step ``Y R^-T (-g)`` and the null-space step minimising the quadratic
  model on the constraints' tangent space, by Cholesky's factor of the reduced Hessian ``Z^T H Z`` where it is
  well positive definite, else by its eigenvalues. Those near zero (directions along which nothing changes,
  such as the spin of a ligament chain about its own axis) are left out, so the step does not wander along
  them, and held as extra constraint rows afterwards while they stay such directions
  (:meth:`ConstrainedLeastSquares.step`). Where the reduced Hessian has a negative eigenvalue (far from a
  minimum, where large residuals bend the objective), ``H`` is replaced by Gauss and Newton's
  ``2 J_r^T J_r + d2(lambda^T g)/dx2`` (when ``r`` is given), and any eigenvalue still negative shifts all of
  them up (Levenberg and Marquardt's damping), so the step is a descent direction;
- a step longer than ``max_step`` is shortened; after the step, where the constraints are off by more than
  ``restore_tol``, minimum-norm Newton steps ``-J^+ g`` bring the point back onto them
  (:meth:`ConstrainedLeastSquares.project`), and a backtracking (Armijo) line search on the exact penalty
  ``f + nu |g|_1`` (``nu`` above the multipliers and at least ``penalty``) takes the step or a fraction of it.
  Near the answer the full step is taken and the convergence is quadratic.

It stops when the step is below ``step_tol`` (in the variables' units: rad, m); the last step is taken, and with
it the constraints' residual left at that point (its range part solves ``g + J dx = 0``: what remains is of the
order of the step's square). Points are brought back onto the constraints to ``constraint_tol`` (their units,
mm for closures) where they are off by more than ``restore_tol``. A solve that does not get there
says why in its status (:data:`FAILURES`), never 'solved'.

The problem must have equality constraints only and no bound that is active at the answer (the tangent
coordinates of a configuration, bounded by +-pi, are such variables): the bounds are checked at the answer,
not enforced on the way.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, NamedTuple

import casadi as ca
import numpy as np
from scipy.linalg.lapack import dgeqrf, dorgqr, dpotrf, dpotrs, dsyevd, dtrtrs

from ..errors import DataError
from ..geometry.rotations import FloatArray
from .problem import BuiltNLP

#: the statuses of a solve that did not reach the tolerances
FAILURES = ("maximum iterations exceeded", "line search failed", "non-finite value",
            "rank-deficient constraint Jacobian", "outside the variable bounds", "constraints not restored")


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
        The constraint residual [constraints' units: mm for closures] that bringing a point back onto them
        reaches (:meth:`ConstrainedLeastSquares.project`).
    armijo : float
        Sufficient decrease of the penalty, as a fraction of its directional derivative.
    min_step : float
        The smallest fraction of a step the line search tries before it fails.
    max_step : float
        The largest entry of a step [rad, m]: a longer one is shortened to it (the constraints' linearisation holds
        near the point only; far from the answer the quadratic model is not to be trusted further).
    noise : float
        The objective's rounding noise, relative: the line search takes a step that raises it by no more (near the
        answer a Newton step's decrease is below what the objective's rounding resolves: the positions of the
        markers, some 1 m from the lab's origin, are known to some 1e-15 m, their squared residuals to some 1e-12
        of their sum).
    penalty : float
        The least weight ``nu`` of the constraints in the line search's penalty ``f + nu |g|_1`` (per unit of
        constraint, in the objective's units), so that restoring the constraints counts where the multipliers are
        near zero.
    restore_tol : float
        The constraints' residual [their units] above which a point is brought back onto them
        (:meth:`ConstrainedLeastSquares.project`); below it, the steps' own range part restores them.
    max_projections : int
        Newton steps back onto the constraints after a step (:meth:`ConstrainedLeastSquares.project`).
    """

    max_iter: int = 100
    step_tol: float = 1e-10
    constraint_tol: float = 1e-10
    armijo: float = 1e-4
    min_step: float = 1e-10
    max_step: float = 0.2
    max_projections: int = 20
    restore_tol: float = 1e-2
    penalty: float = 1.0
    noise: float = 1e-11


@dataclass(frozen=True)
class LeastSquaresResult:
    """One solve: 'solved' or why not, the iterations, the point ``x`` (n,), the multipliers (m,) and the
    objective (as evaluated in the last iteration, before its step)."""

    status: str
    iterations: int
    x: FloatArray
    multipliers: FloatArray
    objective: float


class Evaluator:
    """A CasADi function of one dense column evaluated in place: ``buffer`` holds its input, ``out`` its output."""

    def __init__(self, fn: ca.Function):
        self.function = fn
        self.buffer = np.zeros(fn.nnz_in(0))
        self.out = np.zeros(fn.nnz_out(0))
        self._buf, self._eval = fn.buffer()
        # CasADi's stubs ask for a size its Python binding does not take: a memoryview of the array is all
        bind: Any = self._buf
        arrays: tuple[Any, Any] = (self.buffer, self.out)  # numpy's stubs do not say it exports a buffer
        bind.set_arg(0, memoryview(arrays[0]))
        bind.set_res(0, memoryview(arrays[1]))

    def __call__(self) -> FloatArray:
        self._eval()
        return self.out.copy()


class _Point(NamedTuple):
    """One evaluation at input ``z = [x; p; lambda]``: ``f``, ``grad f`` (n,), ``g - target`` (m,), ``J`` (m, n),
    the Hessian of the Lagrangian ``H`` (n, n), and whether all of them are finite."""

    z: FloatArray
    f: float
    grad: FloatArray
    g: FloatArray
    J: FloatArray
    H: FloatArray
    finite: bool


class ConstrainedLeastSquares:
    """The solver of the module docstring for a built NLP (see there).

    Parameters
    ----------
    built : BuiltNLP
        Its objective, constraints (all equalities: ``lbg == ubg``), bounds and data layout are used; its data
        values are not (each :meth:`solve` is given its own ``p``).
    residual : CasADi column of (built.x, built.p), optional
        ``r`` with ``|r|^2`` the objective (checked at the built start), for the Gauss-Newton Hessian far from
        the answer.
    options : LeastSquaresOptions, optional

    Attributes
    ----------
    functions : list of casadi.Function
        ``kkt`` (``[x; p; lambda]`` -> ``[f; grad f; g; J; H]``, matrices row-major) and, with a residual, ``gn``
        (-> ``[J_r; d2(lambda^T g)/dx2]``): what :meth:`use` may replace by compiled ones.

    Raises
    ------
    DataError
        A constraint with a range (``lbg < ubg``); a residual whose squares do not sum to the objective.
    """

    def __init__(self, built: BuiltNLP, residual: ca.SX | None = None, options: LeastSquaresOptions | None = None):
        if np.any(built.lbg != built.ubg):
            k = int(np.flatnonzero(built.lbg != built.ubg)[0])
            raise DataError(f"problem '{built.problem.name}': constraint '{built.constraints[k]}' has a range; "
                            "the least-squares solver takes equality constraints only")
        self.options = options or LeastSquaresOptions()
        self.n, self.m, self.n_p = built.n_variables, built.n_constraints, int(built.p.numel())
        self.lbx, self.ubx, self.target = built.lbx.copy(), built.ubx.copy(), built.lbg.copy()
        x, p = built.x, built.p
        n, m = self.n, self.m
        lam = ca.SX.sym("lam", m)
        z = ca.vertcat(x, p, lam)
        g = built.g - ca.DM(self.target) if m else ca.SX(0, 1)
        H, _ = ca.hessian(built.f + (ca.dot(lam, g) if m else 0), x)
        J = ca.jacobian(g, x) if m else ca.SX(0, n)
        self.functions = [ca.Function("kkt", [z], [ca.vertcat(built.f, ca.gradient(built.f, x), g, _flat(J), _flat(H))])]
        self.n_r = 0 if residual is None else int(residual.numel())
        if residual is not None:
            H_c = ca.hessian(ca.dot(lam, g), x)[0] if m else ca.SX(n, n)
            self.functions.append(ca.Function("gn", [z], [ca.vertcat(_flat(ca.jacobian(residual, x)), _flat(H_c))]))
            r0 = np.array(ca.Function("r", [x, p], [residual])(built.x0, built.p_values), dtype=float).reshape(-1)
            f0 = built.objective(built.x0)
            if not abs(f0 - float(r0 @ r0)) <= 1e-9 * (1.0 + abs(f0)):
                raise DataError(f"problem '{built.problem.name}': the residual's squares sum to {float(r0 @ r0):.9g}, "
                                f"the objective is {f0:.9g}")
        self.use(self.functions)
        #: directions (n, r) along which nothing changes, held fixed while they stay such (:meth:`step`)
        self.still: FloatArray | None = None
        self._cuts = np.cumsum([1, n, m, m * n])

    def use(self, functions: list[ca.Function]) -> None:
        """Evaluate with ``functions`` (the same as :attr:`functions`, e.g. compiled: :mod:`kneeopt.nlp.compiled`)."""
        self._kkt = Evaluator(functions[0])
        self._gn = Evaluator(functions[1]) if len(functions) > 1 else None

    # ------------------------------------------------------------------ evaluation
    def evaluate(self, x: FloatArray, p: FloatArray, lam: FloatArray) -> _Point:
        """What an iteration needs (:class:`_Point`, copies) at ``x`` (n,) with data ``p`` and multipliers
        ``lam`` (m,) in the Hessian of the Lagrangian."""
        n, m = self.n, self.m
        z = self._kkt.buffer
        z[:n] = x
        z[n:n + self.n_p] = p
        z[n + self.n_p:] = lam
        o = self._kkt()
        a, b, c, d = self._cuts
        return _Point(z.copy(), float(o[0]), o[a:b], o[b:c], o[c:d].reshape(m, n), o[d:].reshape(n, n),
                      math.isfinite(float(o.sum())))

    def gauss_newton(self, pt: _Point) -> FloatArray:
        """``2 J_r^T J_r + d2(lambda^T g)/dx2`` (n, n) at the point of ``pt``."""
        assert self._gn is not None
        n = self.n
        self._gn.buffer[:] = pt.z
        o = self._gn()
        J_r = o[:self.n_r * n].reshape(self.n_r, n)
        out: FloatArray = 2.0 * J_r.T @ J_r + o[self.n_r * n:].reshape(n, n)
        return out

    # ------------------------------------------------------------------ the step
    def step(self, pt: _Point) -> tuple[FloatArray, FloatArray] | None:
        """The step ``dx`` (n,) and the new multipliers (m,), by the null-space method with the reduced Hessian
        made positive semi-definite (see the module docstring); None when ``J`` (m, n) is rank-deficient.

        Directions along which neither the objective nor the constraints change (found where the reduced
        Hessian's eigenvalues say so, e.g. a ligament chain's spin about its own axis) are kept in
        :attr:`still` and held as extra constraint rows ``still^T dx = 0`` while they stay such directions (the
        objective's Hessian and the constraints' Jacobian vanish along them): the reduced Hessian is then
        positive definite near the answer, and Cholesky's factor takes the place of the eigenvalues."""
        S = self.still
        if S is not None:
            scale_H, scale_J = float(np.abs(pt.H).max()), float(np.abs(pt.J).max()) if self.m else 1.0
            if (float(np.abs(pt.H @ S).max()) > 1e-9 * scale_H
                    or (self.m and float(np.abs(pt.J @ S).max()) > 1e-9 * scale_J)):
                self.still = S = None
        if S is None:
            out = self._null_space_step(pt, pt.J, pt.g)
        else:
            out = self._null_space_step(pt, np.vstack([pt.J, S.T]), np.concatenate([pt.g, np.zeros(S.shape[1])]))
        if out is None:
            return None
        dx, lam, still = out
        if still is not None and still.shape[1]:
            self.still = still
        return dx, lam[:self.m]

    def _null_space_step(self, pt: _Point, C: FloatArray, c: FloatArray
                         ) -> tuple[FloatArray, FloatArray, FloatArray | None] | None:
        """The step for constraint rows ``C`` (k, n) with values ``c`` (k,): ``dx``, the multipliers (k,), and the
        directions the eigenvalues found to change nothing (n, r) (None where Cholesky's factor was used)."""
        n, k = self.n, len(c)
        H = pt.H
        if not k:
            u, negative, null = _solve_psd(H, pt.grad)
            if negative and self._gn is not None:
                u, _, null = _solve_psd(self.gauss_newton(pt), pt.grad)
                null = None
            return -u, np.zeros(0), None if null is None else null
        qr, tau, _, info = dgeqrf(C.T.copy())  # C^T = Q [R; 0]
        d = np.abs(qr.diagonal())
        if info != 0 or d.min() <= 1e-12 * max(float(d.max()), 1.0):
            return None
        full = np.zeros((n, n))
        full[:, :k] = qr
        Q = dorgqr(full, tau)[0]
        Y, Z = Q[:, :k], Q[:, k:]
        R1 = qr[:k]  # its upper triangle is R
        dy = Y @ dtrtrs(R1, -c, lower=0, trans=1)[0]
        u, negative, null = _solve_psd(Z.T @ H @ Z, Z.T @ (pt.grad + H @ dy))
        if negative and self._gn is not None:
            H = self.gauss_newton(pt)
            u, _, null = _solve_psd(Z.T @ H @ Z, Z.T @ (pt.grad + H @ dy))
            null = None
        dx = dy - Z @ u
        lam = dtrtrs(R1, -(Y.T @ (pt.grad + H @ dx)), lower=0)[0]
        return dx, lam, None if null is None else Z @ null

    # ------------------------------------------------------------------ solving
    def project(self, x: FloatArray, p: FloatArray, lam: FloatArray, point: _Point) -> tuple[FloatArray, _Point] | None:
        """Back onto the constraints from ``x`` (whose evaluation is ``point``) where they are off by more than
        ``restore_tol``: minimum-norm Newton steps ``x - J^T (J J^T)^-1 g`` until ``|g| <= constraint_tol``; None
        when they do not get there in ``max_projections`` steps or the residual grows."""
        o = self.options
        if not self.m or float(np.abs(point.g).max()) <= o.restore_tol:
            return x, point
        last = np.inf
        for _ in range(o.max_projections + 1):
            size = float(np.abs(point.g).max())
            if not math.isfinite(size) or size >= last:
                return None
            if size <= o.constraint_tol:
                return x, point
            last = size
            J = point.J
            L, info = dpotrf(J @ J.T, lower=1, clean=0)
            if info != 0:
                return None
            x = x - J.T @ dpotrs(L, point.g, lower=1)[0]
            point = self.evaluate(x, p, lam)
        return None

    def solve(self, x0: FloatArray, p: FloatArray, multipliers: FloatArray | None = None) -> LeastSquaresResult:
        """Solve from ``x0`` (n,) with data ``p`` (the built NLP's layout), the Hessian's first multipliers
        ``multipliers`` (m,; default zero: a previous solve's are a good start)."""
        o = self.options
        lam = np.zeros(self.m) if multipliers is None else np.array(multipliers, dtype=float)
        x = np.array(x0, dtype=float)
        start = self.project(x, p, lam, self.evaluate(x, p, lam))
        if start is None:
            return LeastSquaresResult("constraints not restored", 0, x, lam, float("nan"))
        x, point = start
        nu = 0.0
        for it in range(1, o.max_iter + 1):
            f = point.f
            if not point.finite:
                return LeastSquaresResult("non-finite value", it, x, lam, f)
            st = self.step(point)
            if st is None:
                return LeastSquaresResult("rank-deficient constraint Jacobian", it, x, lam, f)
            dx, lam_new = st
            big = float(np.abs(dx).max())
            # the step's range part solves g + J dx = 0, so after a step this small the constraints are off by its
            # square times their curvature: what is left of them here is taken away with it (the caller's
            # read-back measures them at the answer)
            if big <= o.step_tol and (not self.m or float(np.abs(point.g).max()) <= o.restore_tol):
                x = x + dx
                ok = bool(np.all(x >= self.lbx) and np.all(x <= self.ubx))
                return LeastSquaresResult("solved" if ok else "outside the variable bounds", it, x, lam_new, f)
            if big > o.max_step:  # beyond the linearisation's reach: a shorter step, the same direction
                dx = dx * (o.max_step / big)
            # the exact penalty f + nu |g|_1 (nu above the multipliers): the points are on the constraints to
            # within restore_tol, and a step that restores them may raise f
            g1 = float(np.abs(point.g).sum()) if self.m else 0.0
            nu = max(nu, o.penalty, 1.1 * float(np.abs(lam_new).max())) if self.m else 0.0
            phi = f + nu * g1
            slope = float(point.grad @ dx) - nu * g1
            a = 1.0
            while True:
                xt = x + a * dx
                trial = self.project(xt, p, lam_new, self.evaluate(xt, p, lam_new))
                # rounding: a change of the penalty within the objective's noise is no increase
                if trial is not None and (trial[1].f + nu * float(np.abs(trial[1].g).sum())
                                          <= phi + o.armijo * a * slope + o.noise * abs(f)):
                    break
                a *= 0.5
                if a < o.min_step:
                    return LeastSquaresResult("line search failed", it, x, lam, f)
            (x, point), lam = trial, lam_new
        return LeastSquaresResult("maximum iterations exceeded", o.max_iter, x, lam, point.f)


def _flat(A: ca.SX) -> ca.SX:
    """A matrix as a dense column, row after row."""
    return ca.vec(ca.densify(A).T)


def _solve_psd(A: FloatArray, b: FloatArray) -> tuple[FloatArray, bool, FloatArray | None]:
    """``A^+ b`` for a symmetric ``A`` (k, k) made positive semi-definite, whether ``A`` has a negative
    eigenvalue, and the eigenvectors (k, r) of its eigenvalues counted as zero: by Cholesky's factor where ``A``
    is positive definite with no pivot below 1e-9 of its largest diagonal entry (the exact Newton step; no
    eigenvectors: None), else by :func:`_pseudo_solve`."""
    L, info = dpotrf(A, lower=1, clean=0)
    if info == 0 and float(L.diagonal().min()) ** 2 > 1e-9 * float(A.diagonal().max()):
        out: FloatArray = dpotrs(L, b, lower=1)[0]
        return out, False, None
    w, V, info = dsyevd(A)
    if info != 0:
        w, V = np.linalg.eigh(A)
    negative = bool(w.min() < -_tiny(w))
    return _pseudo_solve(w, V, b), negative, None if negative else V[:, np.abs(w) <= _tiny(w)]


def _tiny(w: FloatArray) -> float:
    """Eigenvalues below this in size count as zero: 1e-9 of the largest."""
    return 1e-9 * max(float(np.abs(w).max()), 1e-300)


def _pseudo_solve(w: FloatArray, V: FloatArray, b: FloatArray) -> FloatArray:
    """``A^+ b`` for ``A = V diag(w) V^T`` made positive semi-definite: eigenvalues below :func:`_tiny` in size
    count as zero (the step does not move along them); where one is negative, all are shifted up by twice its
    size (Levenberg and Marquardt's damping)."""
    tiny = _tiny(w)
    keep = np.abs(w) > tiny
    if w.min() < -tiny:
        w = w - 2.0 * w.min()
        keep = np.ones_like(keep)
    out: FloatArray = V[:, keep] @ ((V[:, keep].T @ b) / w[keep])
    return out
