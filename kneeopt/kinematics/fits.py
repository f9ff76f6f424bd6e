"""Geometry fits of seed 001 section 3.1: plane (SVD), circle and sphere (Gauss-Newton), projection on a plane.

All lengths are in the unit of the input points (metres inside kneeopt). Every
fit returns a named result with its residuals and a conditioning measure, and
flags an ill-conditioned problem instead of returning a silently wrong answer.
"""

from __future__ import annotations

from collections.abc import Iterable
from typing import NamedTuple, TypeVar, cast

import numpy as np
import numpy.typing as npt

from ..errors import DataError
from ..geometry.rotations import FloatArray

#: a fit whose condition number exceeds this is flagged ``ill_conditioned``
ILL_CONDITIONED = 1e8


def _points(points: npt.ArrayLike, dim: int, least: int, what: str) -> FloatArray:
    p: FloatArray = np.asarray(points, dtype=float)
    if p.ndim != 2 or p.shape[1] != dim:
        raise DataError(f"{what} needs an (n, {dim}) array of points, got shape {p.shape}")
    if p.shape[0] < least:
        raise DataError(f"{what} needs at least {least} points, got {p.shape[0]}")
    if not np.isfinite(p).all():
        raise DataError(f"{what}: point {int(np.flatnonzero(~np.isfinite(p).all(axis=1))[0])} is not finite")
    return p


# --------------------------------------------------------------------------- plane


class PlaneFit(NamedTuple):
    """Orthogonal least-squares plane ``normal . (x - point) = 0`` (seed Eq. 3.14-3.19).

    normal : (3,) unit normal (third right singular vector of the centred points)
    point : (3,) centroid of the points (on the plane, Eq. 3.17)
    d : float, offset with ``normal . x + d = 0``
    residuals : (n,) signed distances of the points to the plane
    rms : float
    singular_values : (3,) of the centred points, descending
    condition : float, s1 / s2; large means the points are nearly collinear and the normal undefined
    ill_conditioned : bool, True when ``s2 <= s1 / ILL_CONDITIONED`` (collinear) or ``s3 >= 0.9 s2``
        (no dominant plane: the normal is not determined)
    """

    normal: FloatArray
    point: FloatArray
    d: float
    residuals: FloatArray
    rms: float
    singular_values: FloatArray
    condition: float
    ill_conditioned: bool


def fit_plane(points: npt.ArrayLike) -> PlaneFit:
    """Fit a plane to (n, 3) points, n >= 3, minimising orthogonal distances."""
    p = _points(points, 3, 3, "plane fit")
    c = p.mean(axis=0)
    _, s, Vt = np.linalg.svd(p - c, full_matrices=False)
    n = Vt[2] / np.linalg.norm(Vt[2])
    r = (p - c) @ n
    cond = float(s[0] / s[1]) if s[1] > 0 else np.inf
    ill = bool(cond > ILL_CONDITIONED or (s[1] > 0 and s[2] >= 0.9 * s[1]))
    return PlaneFit(n, c, float(-n @ c), r, float(np.sqrt(np.mean(r**2))), s, cond, ill)


class PlaneProjection(NamedTuple):
    """Points projected on a plane and written in the plane's frame (seed Eq. 3.20-3.23).

    projected : (n, 3) projections in the original frame
    planar : (n, 2) coordinates (x_p, y_p) in the plane frame (z_p = 0)
    distances : (n,) signed distances of the original points to the plane
    R : (3, 3) columns i_p, j_p, k_p of the plane frame (k_p = the normal)
    origin : (3,) origin of the plane frame (the plane's point)
    """

    projected: FloatArray
    planar: FloatArray
    distances: FloatArray
    R: FloatArray
    origin: FloatArray


def plane_frame(normal: npt.ArrayLike, origin: npt.ArrayLike,
                x_hint: npt.ArrayLike | None = None) -> tuple[FloatArray, FloatArray]:
    """Right-handed frame (R, origin) with z along ``normal`` and x along ``x_hint`` projected on the plane
    (Eq. 3.22; default x hint: the coordinate axis least aligned with the normal)."""
    k = np.asarray(normal, float)
    k = k / np.linalg.norm(k)
    if x_hint is None:
        x_hint = np.eye(3)[int(np.argmin(np.abs(k)))]
    i = np.asarray(x_hint, float) - (np.asarray(x_hint, float) @ k) * k
    if np.linalg.norm(i) < 1e-12:
        raise DataError("x_hint is parallel to the plane normal")
    i = i / np.linalg.norm(i)
    j = np.cross(k, i)
    return np.column_stack([i, j, k]), np.asarray(origin, float)


def project_onto_plane(points: npt.ArrayLike, plane: PlaneFit, x_hint: npt.ArrayLike | None = None) -> PlaneProjection:
    """Project (n, 3) points onto a plane along its normal and express them in the plane frame.

    ``x_hint`` orients the plane's x axis (the seed uses the direction from the centroid to one
    projected point: pass ``projected_point - plane.point``).
    """
    p = _points(points, 3, 1, "projection onto a plane")
    n = plane.normal / np.linalg.norm(plane.normal)
    dist = (p - plane.point) @ n
    proj = p - dist[:, None] * n
    R, o = plane_frame(n, plane.point, x_hint)
    planar = ((proj - o) @ R)[:, :2]  # Eq. 3.23: R^T (r_p - r_0)
    return PlaneProjection(proj, planar, dist, R, o)


# --------------------------------------------------------------------------- circle and sphere


class CircleFit(NamedTuple):
    """Geometric least-squares circle (seed Eq. 3.24-3.26).

    center : (2,); radius : float
    residuals : (n,) ``|x_i - center| - radius``
    rms : float; iterations : Gauss-Newton steps; converged : bool
    condition : condition number of the final Jacobian; ill_conditioned : bool
    """

    center: FloatArray
    radius: float
    residuals: FloatArray
    rms: float
    iterations: int
    converged: bool
    condition: float
    ill_conditioned: bool


class SphereFit(NamedTuple):
    """Geometric least-squares sphere (seed Eq. 3.27-3.29); fields as :class:`CircleFit` with a (3,) centre."""

    center: FloatArray
    radius: float
    residuals: FloatArray
    rms: float
    iterations: int
    converged: bool
    condition: float
    ill_conditioned: bool


def algebraic_ball(points: npt.ArrayLike) -> tuple[FloatArray, float, float]:
    """Linear (Kasa) circle/sphere fit: solve ``2 c . x + k = |x|^2`` in least squares.

    Returns centre (d,), radius and the condition number of the linear system; the start of
    the Gauss-Newton fits.
    """
    p: FloatArray = np.asarray(points, float)
    scale = max(float(np.abs(p - p.mean(0)).max()), 1e-300)
    m = p.mean(axis=0)
    q = (p - m) / scale
    A = np.column_stack([2.0 * q, np.ones(len(q))])
    b = np.sum(q**2, axis=1)
    sol, *_ = np.linalg.lstsq(A, b, rcond=None)
    s = np.linalg.svd(A, compute_uv=False)
    cond = float(s[0] / s[-1]) if s[-1] > 0 else np.inf
    c = sol[:-1]
    r2 = sol[-1] + c @ c
    centre: FloatArray = c * scale + m
    return centre, float(np.sqrt(max(r2, 0.0)) * scale), cond


#: a start guess ``(centre(s), radius)`` for the Gauss-Newton fits
BallStart = tuple[npt.ArrayLike, float]


def _gauss_newton_ball(p: FloatArray, radius: float | None, start: BallStart | None, max_iter: int,
                       tol: float) -> tuple[FloatArray, float, FloatArray, int, bool, float] | None:
    dim = p.shape[1]
    m = p.mean(axis=0)
    scale = max(float(np.abs(p - m).max()), 1e-300)
    q = (p - m) / scale
    if start is None:
        c0, r0, cond_lin = algebraic_ball(q)
    else:
        c0 = (np.asarray(start[0], float) - m) / scale
        r0 = float(start[1]) / scale
        cond_lin = 1.0
    fixed = radius is not None
    if radius is not None:  # i.e. fixed
        r0 = float(radius) / scale
    if not np.isfinite(c0).all() or cond_lin > 1e12:
        return None
    u = np.append(c0, r0)
    converged = False
    it = 0
    J: FloatArray | None = None
    for it in range(1, max_iter + 1):  # noqa: B007 (the count is returned)
        diff = q - u[:dim]
        ri = np.linalg.norm(diff, axis=1)
        if (ri < 1e-300).any():
            ri = np.maximum(ri, 1e-300)
        res = ri - u[dim]
        J = np.column_stack([-diff / ri[:, None], -np.ones(len(q))])  # d(res)/d(c, r), Eq. 3.26/3.29 up to sign
        Jf = J[:, :dim] if fixed else J
        step, *_ = np.linalg.lstsq(Jf, -res, rcond=None)
        if fixed:
            step = np.append(step, 0.0)
        u = u + step
        if np.linalg.norm(step) <= tol * (1.0 + np.linalg.norm(u)):
            converged = True
            break
    diff = q - u[:dim]
    ri = np.linalg.norm(diff, axis=1)
    J = np.column_stack([-diff / np.maximum(ri, 1e-300)[:, None], -np.ones(len(q))])
    s = np.linalg.svd(J[:, :dim] if fixed else J, compute_uv=False)
    cond = float(s[0] / s[-1]) if s[-1] > 0 else np.inf
    center: FloatArray = u[:dim] * scale + m
    r = float(u[dim] * scale)
    res_out: FloatArray = np.linalg.norm(p - center, axis=1) - r
    return center, r, res_out, it, converged, cond


_Ball = TypeVar("_Ball", CircleFit, SphereFit)


def _fit_ball(points: npt.ArrayLike, dim: int, radius: float | None, start: BallStart | None, max_iter: int,
              tol: float, cls: type[_Ball], what: str) -> _Ball:
    p = _points(points, dim, dim + (0 if radius is not None else 1), what)
    out = _gauss_newton_ball(p, radius, start, max_iter, tol)
    if out is None:
        nan = np.full(len(p), np.nan)
        return cls(np.full(dim, np.nan), np.nan, nan, np.nan, 0, False, np.inf, True)
    center, r, res, it, conv, cond = out
    return cls(center, r, res, float(np.sqrt(np.mean(res**2))), it, conv, cond, bool(cond > ILL_CONDITIONED or not conv))


def fit_circle(points: npt.ArrayLike, radius: float | None = None, start: BallStart | None = None, max_iter: int = 100, tol: float = 1e-14) -> CircleFit:
    """Fit a circle to (n, 2) points by Gauss-Newton from the algebraic fit.

    Parameters
    ----------
    points : (n, 2) array, n >= 3 (n >= 2 with a fixed radius)
    radius : float, optional
        Keep the radius fixed and fit the centre only (the seed's constant-radius
        circles of MT1, Fig. 5.10b).
    start : (center, radius), optional
        Initial guess instead of the algebraic fit.

    Collinear points (no finite circle) give ``ill_conditioned=True`` and NaN values.
    """
    return _fit_ball(points, 2, radius, start, max_iter, tol, CircleFit, "circle fit")


def fit_sphere(points: npt.ArrayLike, radius: float | None = None, start: BallStart | None = None, max_iter: int = 100, tol: float = 1e-14) -> SphereFit:
    """Fit a sphere to (n, 3) points by Gauss-Newton from the algebraic fit (see :func:`fit_circle`).

    Coplanar points do not determine a sphere: ``ill_conditioned`` is then True.
    """
    return _fit_ball(points, 3, radius, start, max_iter, tol, SphereFit, "sphere fit")


class CommonRadiusFit(NamedTuple):
    """Circles (or spheres) with one common radius fitted to several groups of points at once.

    centers : (k, d); radius : float; residuals : list of (n_i,) arrays; rms : float;
    iterations : int; converged : bool; condition : float; ill_conditioned : bool
    """

    centers: FloatArray
    radius: float
    residuals: list[FloatArray]
    rms: float
    iterations: int
    converged: bool
    condition: float
    ill_conditioned: bool


def fit_common_radius(groups: Iterable[npt.ArrayLike], start: BallStart | None = None, max_iter: int = 100, tol: float = 1e-14) -> CommonRadiusFit:
    """Gauss-Newton fit of k circles/spheres sharing one radius to k groups of (n_i, d) points.

    Unknowns are the k centres and the radius; the start is, unless given as
    ``(centers (k, d), radius)``, a free fit of all points together followed by the
    fixed-radius fit of each group (the seed's sequential procedure of MT1).
    """
    gs = [_points(g, np.asarray(g).shape[1] if np.asarray(g).ndim == 2 else 0, 2, "common-radius fit") for g in groups]
    if len(gs) < 1:
        raise DataError("common-radius fit needs at least one group")
    dim = gs[0].shape[1]
    if any(g.shape[1] != dim for g in gs):
        raise DataError("all groups of a common-radius fit must have the same dimension")
    k = len(gs)
    if start is None:
        allp = np.vstack(gs)
        free = (fit_circle if dim == 2 else fit_sphere)(allp)
        r0 = free.radius
        cs = [(fit_circle if dim == 2 else fit_sphere)(g, radius=r0, start=(free.center, r0)).center for g in gs]
        start = (np.array(cs), r0)
    u = np.append(np.asarray(start[0], float).reshape(-1), float(start[1]))
    it, conv = 0, False
    J: FloatArray | None = None
    for it in range(1, max_iter + 1):  # noqa: B007 (the count is returned)
        res: list[FloatArray] = []
        rows: list[FloatArray] = []
        for j, g in enumerate(gs):
            diff = g - u[j * dim : (j + 1) * dim]
            ri = np.maximum(np.linalg.norm(diff, axis=1), 1e-300)
            res.append(ri - u[-1])
            Jg = np.zeros((len(g), k * dim + 1))
            Jg[:, j * dim : (j + 1) * dim] = -diff / ri[:, None]
            Jg[:, -1] = -1.0
            rows.append(Jg)
        J = np.vstack(rows)
        step, *_ = np.linalg.lstsq(J, -np.concatenate(res), rcond=None)
        u = u + step
        if np.linalg.norm(step) <= tol * (1.0 + np.linalg.norm(u)):
            conv = True
            break
    centers = u[:-1].reshape(k, dim)
    residuals = [np.linalg.norm(g - c, axis=1) - u[-1] for g, c in zip(gs, centers)]
    # J is None only when max_iter < 1 (then svd raises, as it always did)
    s = np.linalg.svd(cast(FloatArray, J), compute_uv=False)
    cond = float(s[0] / s[-1]) if s[-1] > 0 else np.inf
    allr = np.concatenate(residuals)
    return CommonRadiusFit(centers, float(u[-1]), residuals, float(np.sqrt(np.mean(allr**2))), it, conv, cond,
                           bool(cond > ILL_CONDITIONED or not conv))
